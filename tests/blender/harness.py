# SPDX-License-Identifier: GPL-3.0-or-later
"""Shared harness of the Blender tests: modal tools driven headless, and the
real gpu drawing path run off-screen in a subprocess.

Modal tools: background Blender runs ``execute`` for ``'INVOKE_DEFAULT'``
(there is no event), so a tool's ``invoke``/``modal`` run on a
:class:`FakeOperator` fed synthetic events (:func:`event`) whose ``(x, y)``
are drawing-plane coordinates, in a :func:`modal_context` whose mouse points
straight at them (:func:`..operators.modal.mouse_to_plane` patched).

:func:`expect_error` runs an operator that must refuse, changing nothing.

Off-screen drawing: :func:`run_offscreen` runs a script body in a fresh
Python (``gpu.init()`` must not touch the test process; bpy 5.3 only) with
:data:`OFFSCREEN_PRELUDE` before it (the checkout loaded, the extension
registered, :func:`render` and :func:`ball_object` defined), and returns the
integers it prints after ``PIXELS``; it skips where there is no headless GPU.
"""

import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from transient_embeddings.operators import modal  # noqa: E402

TESTS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# -- modal tools, headless -----------------------------------------------------------

from operator_standin import FakeOperator  # noqa: E402,F401  (tools/operator_standin.py)


def event(kind, value='PRESS', at=(0.0, 0.0), **more):
    """A synthetic event of type ``kind`` at drawing-plane point ``at`` (``more``: e.g. ``shift``)."""
    return SimpleNamespace(type=kind, value=value, x=float(at[0]), y=float(at[1]), **more)


def modal_context(monkeypatch, obj, **area):
    """A 3D-viewport-like context on ``obj`` and a mouse that points straight at
    plane coordinates (the event's ``x``, ``y``); ``area`` adds attributes to
    the area (e.g. ``header_text_set``)."""
    monkeypatch.setattr(modal, "mouse_to_plane", lambda context, event, *a: np.array([event.x, event.y]))
    return SimpleNamespace(
        area=SimpleNamespace(type='VIEW_3D', tag_redraw=lambda: None, **area), region_data=object(),
        window_manager=SimpleNamespace(modal_handler_add=lambda op: None), workspace=None,
        scene=bpy.context.scene, object=obj, active_object=obj)


def in_main_region(context):
    """``context`` (a :func:`modal_context`) as the viewport's main region, where a
    toolbar tool's click runs its operator (:func:`..operators.modal.is_tool_click`)."""
    return SimpleNamespace(**vars(context), region=SimpleNamespace(type='WINDOW', width=200, height=100),
                           space_data=SimpleNamespace(type='VIEW_3D'))


def expect_error(op, match, state, /, **kwargs):
    """Run operator ``op(**kwargs)``, which must fail with a report matching ``match``
    (no traceback) and leave ``state()`` as it was; returns the report."""
    before = state()
    with pytest.raises(RuntimeError, match=match) as info:
        op(**kwargs)
    assert "Traceback" not in str(info.value)
    assert state() == before
    return str(info.value)


# -- the gpu path, off-screen in a subprocess ------------------------------------------

#: Why an off-screen test skips on a bpy without ``gpu.init()`` (5.0.1).
NO_GPU_INIT = "this bpy build has no gpu.init(): no GPU drawing headless"

#: What every off-screen script starts with; ``{tests!r}`` is the tests folder.
OFFSCREEN_PRELUDE = r"""
import sys
sys.path.insert(0, {tests!r})
import conftest  # noqa: F401  (loads the checkout as transient_embeddings)
import bpy, gpu, mathutils, numpy as np
import drawings
import transient_embeddings as package
from transient_embeddings import viewport_draw
from transient_embeddings.grease_pencil import drawing_io as dio, session
gpu.init()
package.register()


def ball_object(keys=((1, (0.0, 0.0)),), layer_name="Lines"):
    '''Object "GP" whose active layer holds a rough ball (radius 0.5, seed i) at each
    (frame, centre) of ``keys``; returns (object, layer).'''
    data = bpy.data.grease_pencils.new("GP")
    obj = bpy.data.objects.new("GP", data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    layer = data.layers.new(layer_name)
    data.layers.active = layer
    for i, (frame, centre) in enumerate(keys):
        dio.write_drawing(layer.frames.new(frame).drawing, drawings.rough_ball(centre, 0.5, seed=i))
    return obj, layer


def render(lines, points, size, fill=1.8, draw=None):
    '''(size * size, 4) float RGBA pixels of ``draw(lines, points, (size, size))``
    (default :func:`viewport_draw.draw_geometry`) into a cleared off-screen buffer,
    the front view fitted so that ``lines`` span ``fill`` of it (of 2); rows from the bottom.'''
    allpts = np.concatenate([p for _, p, _ in lines])
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    s = fill / max(hi[0] - lo[0], hi[2] - lo[2])
    M = mathutils.Matrix(((s, 0, 0, -s * (lo[0] + hi[0]) / 2), (0, 0, s, -s * (lo[2] + hi[2]) / 2),
                          (0, 0.01, 0, 0), (0, 0, 0, 1)))
    off = gpu.types.GPUOffScreen(size, size)
    with off.bind():
        fb = gpu.state.active_framebuffer_get()
        fb.clear(color=(0.0, 0.0, 0.0, 0.0))
        with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
            gpu.matrix.load_matrix(M)
            gpu.matrix.load_projection_matrix(mathutils.Matrix.Identity(4))
            (draw or viewport_draw.draw_geometry)(lines, points, (size, size))
        px = np.array(fb.read_color(0, 0, size, size, 4, 0, 'FLOAT').to_list()).reshape(-1, 4)
    off.free()
    return px
"""


def run_offscreen(body, tmp_path, name="offscreen.py", timeout=180):
    """Run ``body`` after :data:`OFFSCREEN_PRELUDE` in a separate Python; returns the
    integers of the line it prints starting ``PIXELS``.

    Skips (pytest) on a bpy without ``gpu.init()`` and where the subprocess
    finds no GPU context; fails with the subprocess's stderr when it fails otherwise.
    """
    if not hasattr(__import__("gpu"), "init"):
        pytest.skip(NO_GPU_INIT)
    script = tmp_path / name
    script.write_text(OFFSCREEN_PRELUDE.format(tests=TESTS) + body)
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=timeout)
    line = [ln for ln in run.stdout.splitlines() if ln.startswith("PIXELS")]
    if run.returncode != 0 and not line and "gpu" in run.stderr.lower() and "init" in run.stderr.lower():
        pytest.skip(f"no GPU context here: {run.stderr.strip().splitlines()[-1]}")
    assert run.returncode == 0, run.stderr[-2000:]
    return tuple(int(x) for x in line[0].split()[1:])


# -- the stored model, as hand edits and older files hold it -----------------------------------------

def stored_embeddings(entry):
    """The stored (packed, layout 4) embedding groups of an entry, in order."""
    from transient_embeddings.grease_pencil import encoding
    return encoding.listed(entry["model"]["embeddings"])


def edit_packed(group, old, new):
    """Hand-edit a packed embedding's text (a pipeline script's edit: the token stays)."""
    assert old in group["tree"], old
    group["tree"] = group["tree"].replace(old, new, 1)


def unpack_stored_model(entry):
    """Rewrite an entry's stored model as layout 3 (0.3 and before) stored it: every
    embedding a tree of groups in a list. The token stays (what an older file or
    a hand edit holds); returns the stored model group to poke at."""
    from transient_embeddings.grease_pencil import store
    plain = store.decode(entry["model"])
    entry["model"] = store.encode(plain)
    return entry["model"]
