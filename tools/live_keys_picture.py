# SPDX-License-Identifier: GPL-3.0-or-later
"""The picture of docs/live_keys.md: a key redrawn, its inbetweens before and after.

A rough fish registered pose-to-pose from frame 1 onto frame 13 (turned,
bent, re-stroked); then key 13 is redrawn the way an artist fixes a pose
(three strokes erased, a tall dorsal fin drawn), with no operator: the
inbetweens follow. Workbench renders
of frames 1, 4, 7, 10, 13 before and after, as one contact sheet::

    .venv/py3.13-bpy5.3.0/bin/python tools/live_keys_picture.py [out.png]

(or ``blender -b --python tools/live_keys_picture.py -- out.png``). Prints
the stroke counts the output shows at the key before and after.
"""

import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import demo_blender as demo  # noqa: E402
import pictures  # noqa: E402
import drawings  # noqa: E402

FRAMES = (1, 4, 7, 10, 13)
OUT = os.path.join(os.path.dirname(HERE), "docs", "images", "live_keys.png")


def main(argv):
    import bpy
    import numpy as np
    path = argv[0] if argv else OUT
    bpy.ops.wm.read_factory_settings(use_empty=True)
    pkg, registered = demo.load_extension()
    d = demo.Demo(pkg)
    from transient_embeddings.core.strokes import Strokes
    try:
        data = bpy.data.grease_pencils.new("Fish")
        obj = bpy.data.objects.new("Fish", data)
        bpy.context.scene.collection.objects.link(obj)
        bpy.context.view_layer.objects.active = obj
        mat = bpy.data.materials.new("Ink")
        bpy.data.materials.create_gpencil_data(mat)
        data.materials.append(mat)
        layer = data.layers.new("Fish")
        data.layers.active = layer
        first = drawings.rough_fish(seed=1)
        second = drawings.restroke(drawings.rough_fish(seed=1, bend=0.15, offset=(0.35, 0.15), angle=0.12),
                                   seed=3)
        d.dio.write_drawing(layer.frames.new(1).drawing, first)
        d.dio.write_drawing(layer.frames.new(13).drawing, second)
        bpy.context.scene.frame_set(1)
        d.op("animate_layer")
        bpy.context.scene.frame_set(5)
        d.op("register")
        both = np.concatenate([first.points, second.points])
        lo, hi = both.min(axis=0), both.max(axis=0)
        span = hi - lo
        demo.setup_render(bpy, 150, 110)
        demo.Camera(bpy, tuple(0.5 * (lo + hi) + [0.0, 0.08 * span[1]]), 1.25 * float(span[0]), 150, 110)
        tmp = tempfile.mkdtemp(prefix="live_keys_")
        shown = {}

        def count(f):
            bpy.context.scene.frame_set(f)
            out = next(l for l in data.layers if l.name.endswith("(inbetweens)"))
            return d.dio.read_drawing(out.frames[0].drawing).n_strokes
        before = demo.render_frames(bpy, FRAMES, os.path.join(tmp, "before_%04d.png"))
        shown["before"] = count(13)
        # the artist redraws key 13: three strokes erased, a tall dorsal fin drawn
        drawing = layer.get_frame_at(13).drawing
        keep = d.dio.read_drawing(drawing)
        keep = keep.subset(np.arange(3, keep.n_strokes))
        lo13, hi13 = second.points.min(axis=0), second.points.max(axis=0)
        c, w, h = 0.5 * (lo13 + hi13), hi13[0] - lo13[0], hi13[1] - lo13[1]
        fin = [np.array([[c[0] - 0.15 * w, c[1] + 0.3 * h], [c[0] - 0.05 * w, c[1] + 0.75 * h],
                         [c[0] + 0.15 * w, c[1] + 0.3 * h]]) + 0.004 * k for k in range(3)]
        radius = float(np.median(keep.point_attrs["radius"]))
        redrawn = Strokes.concatenate([keep, drawings.to_strokes(fin, radii=[np.full(3, radius)] * 3)])
        d.dio.write_drawing(drawing, redrawn)
        data.update_tag()
        bpy.context.view_layer.update()          # what a Grease Pencil tool's edit sends
        after = demo.render_frames(bpy, FRAMES, os.path.join(tmp, "after_%04d.png"))
        shown["after"] = count(13)
        sheet = pictures.contact_sheet([
            ("KEY 13 AS FIRST DRAWN", [(f"FRAME {f}", (40, 40, 40), before[f]) for f in FRAMES], 5),
            ("KEY 13 REDRAWN: THE INBETWEENS FOLLOW", [(f"FRAME {f}", (40, 40, 40), after[f]) for f in FRAMES], 5),
        ], title="LIVE KEY DRAWINGS")
        os.makedirs(os.path.dirname(path), exist_ok=True)
        pictures.write_png(path, sheet)
        print(f"key 13 shows {shown['before']} strokes as drawn first, {shown['after']} after the redraw "
              f"(its drawing holds {redrawn.n_strokes}); notes: {d.session.layer_notes(obj, 'Fish')}")
        print(f"wrote {path}")
    finally:
        if registered:
            pkg.unregister()


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
