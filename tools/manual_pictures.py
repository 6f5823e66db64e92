# SPDX-License-Identifier: GPL-3.0-or-later
"""The pictures of docs/manual.md: each tool's overlay drawn over a Workbench
render of the drawing.

Every picture is built the way a user would build it, through the
``transient.*`` operators, then rendered with Workbench from an orthographic
camera, and the viewport overlay of :mod:`transient_embeddings.ui.overlay`
(what the user sees with that tool) is drawn off-screen with the same
camera's matrices and composited over the render. Off-screen drawing needs
``gpu.init()``, i.e. the bpy 5.3 module::

    .venv/py3.13-bpy5.3.0/bin/python tools/manual_pictures.py [out_dir]

Prints one line per picture written.
"""

import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import demo_blender as demo  # noqa: E402
import drawings  # noqa: E402

OUT = os.path.join(os.path.dirname(HERE), "docs", "images", "manual")
LAYER = "Lines"
W, H = 420, 250
SCALE = 2        # rendered and drawn at twice the size, then averaged down (anti-aliasing)
#: A light grey film (the overlay's white marks show on it, as on the viewport's grey).
BACKGROUND = 0.85


class Pictures:
    """Builds the scenes, renders them and draws the overlay over the render."""

    def __init__(self, bpy, pkg, out):
        import numpy as np
        self.bpy, self.pkg, self.out, self.np = bpy, pkg, out, np
        from transient_embeddings.grease_pencil import drawing_io, session
        from transient_embeddings.ui import overlay
        self.dio, self.session, self.overlay = drawing_io, session, overlay
        self.tmp = tempfile.mkdtemp(prefix="manual_")
        self.written = []

    # -- scenes -------------------------------------------------------------------------
    def new_scene(self, keys):
        """An empty file with GP object ``GP`` whose layer holds ``keys`` {frame: Strokes}, animated."""
        bpy = self.bpy
        bpy.ops.wm.read_factory_settings(use_empty=True)
        data = bpy.data.grease_pencils.new("GP")
        obj = bpy.data.objects.new("GP", data)
        bpy.context.scene.collection.objects.link(obj)
        bpy.context.view_layer.objects.active = obj
        mat = bpy.data.materials.new("Ink")
        bpy.data.materials.create_gpencil_data(mat)
        data.materials.append(mat)
        layer = data.layers.new(LAYER)
        data.layers.active = layer
        for f, strokes in keys.items():
            self.dio.write_drawing(layer.frames.new(f).drawing, strokes)
        bpy.context.scene.frame_set(min(keys))
        self.op("animate_layer")
        return obj

    def op(self, name, **props):
        result = getattr(self.bpy.ops.transient, name)(**props)
        assert result == {'FINISHED'}, (name, result)
        return result

    def model(self):
        return self.session.get_model(self.bpy.data.objects["GP"], LAYER)

    def bouncing_ball(self):
        """A ball at 1, 13 (low, squashed) and 25, registered key to key; a constraint
        on its top, chained with G1 tangents into the next embedding."""
        obj = self.new_scene({1: drawings.rough_ball((0.0, 0.0), 0.5, seed=0),
                              13: drawings.rough_ball((1.2, -0.5), 0.5, squash=0.8, seed=1),
                              25: drawings.rough_ball((2.4, 0.0), 0.5, seed=2)})
        for f in (1, 13):
            self.bpy.context.scene.frame_set(f)
            self.op("register")
        self.bpy.context.scene.frame_set(1)
        self.op("add_constraint", location=(0.0, 0.3))
        self.session.edit_model(obj, LAYER, lambda m: m.chain_constraint(0, 0, 1, g1=True))
        return obj

    # -- pictures -----------------------------------------------------------------------
    def render(self, frame):
        """(H, W, 3) float RGB of a Workbench render of ``frame`` on :data:`BACKGROUND`."""
        np, bpy = self.np, self.bpy
        sc = bpy.context.scene
        sc.frame_set(frame)
        path = os.path.join(self.tmp, "render.png")
        bpy.ops.render.render()
        bpy.data.images["Render Result"].save_render(path, scene=sc)
        img = bpy.data.images.load(path)
        w, h = img.size
        px = np.empty(w * h * 4, np.float32)
        img.pixels.foreach_get(px)
        bpy.data.images.remove(img)
        px = px.reshape(h, w, 4)[::-1]
        return px[..., :3] * px[..., 3:] + BACKGROUND * (1.0 - px[..., 3:])

    def overlay_rgba(self, camera, w, h):
        """(h, w, 4) float premultiplied RGBA of the overlay seen by ``camera``."""
        import gpu
        np, bpy = self.np, self.bpy
        lines, points = self.overlay.geometry(bpy.context)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        proj = camera.calc_matrix_camera(depsgraph, x=w, y=h)
        view = camera.matrix_world.inverted()
        lines = [(rgba, pts, width * SCALE) for rgba, pts, width in lines]
        points = [(rgba, pts, size * SCALE) for rgba, pts, size in points]
        off = gpu.types.GPUOffScreen(w, h)
        with off.bind():
            fb = gpu.state.active_framebuffer_get()
            fb.clear(color=(0.0, 0.0, 0.0, 0.0))
            with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
                gpu.matrix.load_matrix(view)
                gpu.matrix.load_projection_matrix(proj)
                self.overlay.draw_geometry(lines, points, (w, h))
            px = np.array(fb.read_color(0, 0, w, h, 4, 0, 'FLOAT').to_list(), np.float32)
        off.free()
        return px.reshape(h, w, 4)[::-1]

    def picture(self, name, title, frame, switches, center, width, active=None, settings=None):
        """Render ``frame``, draw the overlay with ``switches`` on, write ``name``.png."""
        np, bpy = self.np, self.bpy
        w, h = W * SCALE, H * SCALE
        demo.setup_render(bpy, w, h)
        cam = demo.Camera(bpy, center, width, w, h).obj
        obj = bpy.data.objects["GP"]
        s = bpy.context.scene.transient_settings
        for switch, _ in self.overlay.LAYERS:
            setattr(s, switch, switch in switches)
        for k, v in (settings or {}).items():
            setattr(s, k, v)
        base = self.render(frame)
        if active is not None:
            obj.transient_state.active_embedding_id = active
        bpy.context.view_layer.update()
        rgba = self.overlay_rgba(cam, w, h)
        # the overlay's alpha blend was done against a transparent target: colour is premultiplied
        img = rgba[..., :3] + base * (1.0 - rgba[..., 3:])
        img = img.reshape(H, SCALE, W, SCALE, 3).mean(axis=(1, 3))
        canvas = np.full((H + 22, W, 3), 255, np.uint8)
        canvas[22:] = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
        demo.draw_text(canvas, title, 4, 6, (30, 30, 30), 2)
        path = os.path.join(self.out, name + ".png")
        demo.write_png(path, canvas)
        self.written.append(path)
        print(f"wrote {path}")

    # -- one per tool ---------------------------------------------------------------------
    def pick(self):
        obj = self.new_scene({1: drawings.rough_ball((0.0, 0.0), 0.5, seed=0),
                              13: drawings.rough_ball((1.2, -0.3), 0.5, squash=0.8, seed=1)})
        self.op("register")
        self._select(obj, 1, [0, 2])
        self.op("new_embedding")
        eid = self.model().embeddings[-1].id
        self.bpy.context.scene.frame_set(7)
        self.picture("pick_embedding", f"PICK: EMBEDDING {eid} IS ACTIVE", 7,
                     ("show_lattice", "show_constraints"), (0.6, -0.15), 2.6, active=eid)

    def constraint(self):
        self.bouncing_ball()
        self.picture("add_constraint", "A CONSTRAINT POINT AT FRAME 7", 7,
                     ("show_lattice", "show_constraints"), (0.6, -0.2), 2.4, active=0)

    def trajectory(self):
        self.bouncing_ball()
        self.picture("edit_trajectory", "TRAJECTORY, HANDLES, TICKS, CHAIN", 7,
                     ("show_chains", "show_trajectories", "show_constraints", "show_onion"),
                     (1.2, -0.2), 3.6, active=0, settings={"onion_frames": 3})

    def spacing(self):
        self.bouncing_ball()
        self.bpy.context.scene.frame_set(5)
        self.op("set_spacing", preset='EASE_IN', strength=1.5)
        self.picture("edit_spacing", "SPACING CHART: EASE IN, FRAME 5", 5,
                     ("show_spacing", "show_trajectories", "show_constraints", "show_lattice"),
                     (0.25, -0.12), 2.9, active=0)

    def follower(self):
        """The articulated arm of Fig. 13 (tools/arm.py): the forearm follows the
        upper arm at the elbow."""
        import arm
        import numpy as np
        straight, n_upper = arm.arm_pose(0.0, 0.0, seed=0)
        bent, _ = arm.arm_pose(np.radians(50.0), np.radians(60.0), seed=1)
        obj = self.new_scene({1: straight, 13: bent})
        self._select(obj, 1, range(n_upper, straight.n_strokes))
        self.op("new_embedding")
        self._select(obj, 1, [])
        m = self.model()
        uid, fid = sorted(e.id for e, _ in m.embeddings_starting(1))
        for eid, part in ((uid, range(n_upper)), (fid, range(n_upper, bent.n_strokes))):
            # each part registered onto its own strokes at 13
            self._select(obj, 13, part)
            self.bpy.context.scene.frame_set(1)
            obj.transient_state.active_embedding_id = eid
            self.op("register", all_embeddings=False, use_selection=True)
        self._select(obj, 13, [])
        self.bpy.context.scene.frame_set(1)
        obj.transient_state.active_embedding_id = fid
        self.op("add_constraint", location=(1.0, 0.0), follow=True)
        self.picture("follower", "THE FOREARM FOLLOWS AT THE ELBOW", 7,
                     ("show_lattice", "show_followers", "show_constraints"),
                     (0.6, 0.5), 3.4, active=fid)

    def _select(self, obj, frame, indices):
        np = self.np
        drawing = obj.data.layers[LAYER].get_frame_at(frame).drawing
        attr = drawing.attributes.get(".selection") or drawing.attributes.new(".selection", 'BOOLEAN', 'CURVE')
        n = drawing.attributes.domain_size(attr.domain)
        sel = np.zeros(n, bool)
        if attr.domain == 'CURVE':
            sel[list(indices)] = True
        else:
            offsets = np.zeros(drawing.attributes.domain_size("CURVE") + 1, np.int32)
            drawing.curve_offsets.foreach_get("value", offsets)
            for i in indices:
                sel[offsets[i]:offsets[i + 1]] = True
        attr.data.foreach_set("value", sel)
        self.bpy.context.scene.frame_set(frame)


def main(argv):
    import bpy
    import gpu
    if not hasattr(gpu, "init"):
        sys.exit("this bpy has no gpu.init(): run with the bpy 5.3 module (no off-screen drawing here)")
    gpu.init()
    out = argv[0] if argv else OUT
    only = argv[1:]
    os.makedirs(out, exist_ok=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    pkg, registered = demo.load_extension()
    try:
        p = Pictures(bpy, pkg, out)
        for make in [getattr(p, n) for n in (only or ('pick', 'constraint', 'trajectory', 'spacing', 'follower'))]:
            make()
    finally:
        if registered:
            pkg.unregister()


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
