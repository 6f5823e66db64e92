# SPDX-License-Identifier: GPL-3.0-or-later
"""Timing helpers the benchmark scripts share (bench only)."""

import time

import numpy as np


class Timed:
    """Wrap functions of modules or classes to collect the seconds of each call.

    ``Timed((module_or_class, "name"), ...)`` as a context manager; a
    classmethod stays a classmethod (called with the caller's class). ``clock``
    is the timer (wall clock by default).
    """

    def __init__(self, *targets, clock=time.perf_counter):
        self.targets = targets
        self.clock = clock
        self.times = {name: [] for _, name in targets}

    def __enter__(self):
        self.saved = []
        clock = self.clock
        for owner, name in self.targets:
            raw = vars(owner)[name]
            fn = raw.__func__ if isinstance(raw, classmethod) else raw
            self.saved.append((owner, name, raw))

            def wrapped(*args, _fn=fn, _name=name, **kwargs):
                t0 = clock()
                try:
                    return _fn(*args, **kwargs)
                finally:
                    self.times[_name].append(clock() - t0)
            setattr(owner, name, classmethod(wrapped) if isinstance(raw, classmethod) else wrapped)
        return self

    def __exit__(self, *exc):
        for owner, name, raw in self.saved:
            setattr(owner, name, raw)

    def median_ms(self, name):
        return 1e3 * float(np.median(self.times[name])) if self.times[name] else 0.0


def rss_mb():
    """The resident memory of this process, MB (Linux ``/proc``; NaN elsewhere)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def undo_step_mb(fn, steps, warm=1):
    """What one undo step of ``fn`` adds to the memory of this process, MB: the growth
    of the resident set over ``steps`` calls each pushed as an undo step (Blender's
    ``ed.undo_push``), after ``warm`` calls without (the extension's caches filled)."""
    import bpy
    for _ in range(warm):
        fn()
    bpy.ops.ed.undo_push(message="bench")
    before = rss_mb()
    for i in range(steps):
        fn()
        bpy.ops.ed.undo_push(message=f"bench {i}")
    return (rss_mb() - before) / steps
