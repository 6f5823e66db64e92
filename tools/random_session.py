# SPDX-License-Identifier: GPL-3.0-or-later
"""A seeded random session: operators with random and extreme arguments, hand key
edits, layer renames/moves/duplicates, undo/redo, save/reload, scrubbing.

After every step it checks what SPEC §6 promises:

- no traceback escaped (an operator's report never holds one; no handler
  failure that is not a TransientError, see ``state.unexpected_failures``);
- no hand-drawn layer changed, except by a step whose job is to change it:
  the stroke-writing operators (trace, split with end keys, remove
  interval, remove embedding with its strokes; the end-key layer's edit,
  apply and cancel), the retime that moves a key (move boundary, dope-sheet sync),
  the hand edits themselves, undo/redo and reload (a copy duplicated from
  an output joins the hand-drawn layers unchanged when the extension clears
  the identity it carried: no change);
- every output layer holds finite strokes;
- no stroke an artist drew is lost (issue 17): the strokes of the hand-drawn
  layers (every layer but the owned outputs) only go by a step whose job is
  to remove them, and by exactly what it removes — Remove Embedding with its
  strokes the embedding's own strokes (its start and breakdown keys), Remove
  Interval the key drawing it removes, Apply / Cancel End Key (and Remove
  Animation during an edit) the end key's strokes, nothing else — while the
  steps below make the identical copies, instanced keys, touch-ups and
  end-key-layer strokes those operators must leave alone: ``paste_copy`` (a
  paste in place of a stroke of a key drawing, half the time made its own
  embedding), ``instance_key`` (a key drawing instanced at a free frame, as a
  linked duplicate in the dope sheet makes), ``touch_up`` (strokes added by
  hand to a frame of an unlocked bake) and ``end_key_stroke`` (strokes drawn on
  the end-key layer at another frame or a new key); a touched-up baked drawing
  is always somewhere: in its bake, or on a hand-drawn layer once the bake is
  cleared;
- after a hand edit of a key drawing (and the update a tool's edit sends),
  every live animated layer in sync shows exactly its drawing at each key,
  whatever the fade tags (layers hiding an embedding excepted: their output
  leaves it out on purpose);
- after every split, the layer it split shows what it showed at every frame
  (a split is invisible until edited);
- at the end (and at every reload step) the file saves and reloads.

Run it headless (``make soak`` runs 2,000 steps; the test suite 200)::

    .venv/py3.13-bpy5.3.0/bin/python tools/random_session.py --steps 2000 [--seed N]

It prints the seed first, so a failure can be replayed.
"""

import argparse
import os
import random
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import devpkg  # noqa: E402

LAYER = "Lines"
#: Steps allowed to change hand-drawn layers (see the module docstring).
WRITERS = {"trace", "split_interval", "remove_interval", "move_boundary", "sync_dopesheet",
           "hand_stroke", "hand_key", "hand_delete_key", "hand_move_key", "undo", "redo",
           "reload", "rename", "duplicate", "remove_animation", "animate_layer", "move_layer",
           "preview", "hand_property",
           # issue 11: a stroke-erasing removal, the selection, the end-key layer's life
           "remove_embedding", "select_embedding_strokes", "end_key", "apply_end_key", "cancel_end_key",
           # issue 17: the paths that must lose no stroke
           "paste_copy", "instance_key", "end_key_stroke"}
#: Steps that may remove strokes of hand-drawn layers, each by exactly what it removes
#: (:meth:`RandomSession.allowed_loss`), and those that may remove anything (hand edits,
#: undo/redo and reload bring back or take away whatever the artist did).
REMOVERS = {"remove_embedding", "remove_interval", "apply_end_key", "cancel_end_key", "remove_animation",
            "end_key"}     # end_key: the end key being edited, redrawn by hand
ANY_LOSS = {"hand_stroke", "hand_key", "hand_delete_key", "hand_move_key", "undo", "redo", "reload"}


class SessionFailure(AssertionError):
    pass


def _extreme(rng, values):
    return values[rng.randrange(len(values))]


class RandomSession:
    def __init__(self, seed, log=None):
        self.rng = random.Random(seed)
        self.seed = seed
        self.log = log or (lambda *_: None)
        self.known_output_ids = set()      # see output_ids
        self.package = devpkg.load()
        import bpy
        self.bpy = bpy
        from transient_embeddings.grease_pencil import drawing_io, ownership, state, store
        self.dio, self.ownership, self.state, self.store = drawing_io, ownership, state, store
        import drawings
        self.drawings = drawings
        self.tmp = tempfile.mkdtemp(prefix="transient_soak_")
        self.touched = set()     # drawing_fingerprint of every touched-up baked drawing
        self.allowed = None      # hand-drawn strokes the current step may remove (None: any)
        self.layers_before = None   # every layer's state before the current step (all_layers)

    # -- scene --------------------------------------------------------------------------
    def setup(self):
        bpy = self.bpy
        bpy.ops.wm.read_factory_settings(use_empty=True)
        self.package.register()
        data = bpy.data.grease_pencils.new("GP")
        obj = bpy.data.objects.new("GP", data)
        bpy.context.scene.collection.objects.link(obj)
        bpy.context.view_layer.objects.active = obj
        layer = data.layers.new(LAYER)
        data.layers.active = layer
        d = self.drawings
        self.dio.write_drawing(layer.frames.new(1).drawing, d.rough_ball((0.0, 0.0), 0.5, seed=0))
        self.dio.write_drawing(layer.frames.new(13).drawing, d.rough_ball((1.0, 0.3), 0.5, squash=0.8, seed=1))
        other = data.layers.new("Sketch")
        self.dio.write_drawing(other.frames.new(1).drawing, d.rough_ball((2.5, 0.0), 0.3, seed=2))
        self.dio.write_drawing(other.frames.new(6).drawing, d.rough_ball((2.5, 0.5), 0.3, seed=3))
        data.layers.active = layer
        bpy.context.scene.frame_set(1)
        self.op("animate_layer")
        bpy.ops.ed.undo_push(message="setup")   # background Blender starts with undo off

    @property
    def obj(self):
        return self.bpy.data.objects["GP"]

    def owned_outputs(self):
        data = self.obj.data
        out = []
        try:
            for _, entry in self.store.entries(data):
                try:
                    layer = self.ownership.output_layer(data, entry)
                except Exception:  # noqa: BLE001 - ambiguous identities: none counted
                    layer = None
                if layer is not None:
                    out.append(layer)
        except self.store.StoredDataError:
            pass
        return out

    def output_ids(self):
        """Identities of the owned outputs (a duplicate carrying one is not hand-drawn either).

        While the stored property is unreadable (a hand edit replaced it), the
        identities last read: the output layers still carry them, and Remove
        Animation, which clears such a property, removes them as the
        extension's own (every frame GENERATED); they were never hand-drawn."""
        ids = set()
        try:
            for _, entry in self.store.entries(self.obj.data):
                ids.add(self.store.int_field(entry, "output_id"))
        except self.store.StoredDataError:
            return set(self.known_output_ids)
        self.known_output_ids = ids - {0}
        return ids - {0}

    def hand_layer_list(self):
        from transient_embeddings.grease_pencil import layers as gl
        outs, ids = self.owned_outputs(), self.output_ids()
        values = gl.layer_ids(self.obj.data)
        return [layer for layer, v in zip(self.obj.data.layers, values)
                if all(layer != o for o in outs) and v not in ids]

    def layer_state(self, layer):
        return tuple((f.frame_number, f.keyframe_type,
                      self.dio.drawing_fingerprint(f.drawing) if f.drawing is not None else None)
                     for f in layer.frames)

    def hand_layers(self):
        return {layer.name: self.layer_state(layer) for layer in self.hand_layer_list()}

    def all_layers(self):
        """{name: state} of every layer (outputs and copies carrying an output's identity too)."""
        return {layer.name: self.layer_state(layer) for layer in self.obj.data.layers}

    def hand_strokes(self):
        """Total strokes of the hand-drawn layers' keys (a drawing counted at each key showing it)."""
        return sum(f.drawing.attributes.domain_size("CURVE") for layer in self.hand_layer_list()
                   for f in layer.frames if f.drawing is not None)

    def allowed_loss(self, kind):
        """How many hand-drawn strokes a step of ``kind`` may remove if it runs (None: any)."""
        from transient_embeddings.grease_pencil import active as gctx, end_key, session
        obj = self.obj
        if kind in ANY_LOSS:
            return None
        if kind not in REMOVERS:
            return 0
        if kind == "end_key":     # the step redraws the first key of the end-key layer by hand
            layer = obj.data.layers.get(f"{LAYER} (end key)")
            first = layer.frames[0].drawing if layer is not None and len(layer.frames) else None
            return first.attributes.domain_size("CURVE") if first is not None else 0
        try:
            name = gctx.animated_layer_name(obj)
            if name is None:
                return 0
            edit = end_key.end_key_edit(obj, name)
            model = session.get_model(obj, name)
        except Exception:  # noqa: BLE001 - unreadable or not animated: the step is refused
            return 0
        src = obj.data.layers.get(name)

        def strokes_at(layer, frame):
            fr = layer.get_frame_at(frame) if layer is not None else None
            return fr.drawing.attributes.domain_size("CURVE") if fr is not None and \
                fr.frame_number == frame and fr.drawing is not None else 0
        if kind in ("apply_end_key", "cancel_end_key", "remove_animation"):
            if edit is None or edit["layer"] is None:
                return 0
            return strokes_at(obj.data.layers.get(edit["layer"]), edit["frame"])
        if kind == "remove_interval":
            return max([strokes_at(src, f) for f in model.boundaries[:-1]] or [0])
        try:      # remove_embedding: the active embedding's start and breakdown strokes
            e, _ = gctx.active_embedding(obj, model, self.bpy.context.scene.frame_current)
        except Exception:  # noqa: BLE001 - no active embedding: refused
            return 0
        return sum(k.strokes.n_strokes for k in e.keys[:-1] if strokes_at(src, k.frame))

    # -- actions ------------------------------------------------------------------------
    def op(self, name, **kwargs):
        bpy = self.bpy
        fn = getattr(bpy.ops.transient, name)
        try:
            with bpy.context.temp_override(object=self.obj, active_object=self.obj):
                if not fn.poll():
                    return "poll"
                return fn('EXEC_DEFAULT', True, **kwargs)
        except RuntimeError as err:
            if "Traceback" in str(err):
                raise SessionFailure(f"{name}({kwargs}) raised a traceback:\n{err}") from None
            return "refused"
        except (TypeError, ValueError) as err:
            if "Converting py args to operator properties" in str(err):
                return "refused"      # Blender's RNA refused the value before the operator ran
            raise

    def frame(self):
        return _extreme(self.rng, [self.rng.randint(-3, 40)] * 6 + [-2 ** 31, 2 ** 31 - 1, 10 ** 7, 0])

    def number(self, scale=1.0):
        return _extreme(self.rng, [self.rng.uniform(-scale, scale)] * 8 +
                        [float("inf"), -float("inf"), float("nan"), 1e30, 0.0, 3.4e38])

    def activate(self):
        data = self.obj.data
        layers = list(data.layers)
        if layers:
            data.layers.active = layers[self.rng.randrange(len(layers))] if self.rng.random() < 0.25 \
                else (data.layers.get(LAYER) or layers[0])

    def step(self, i):
        rng, bpy = self.rng, self.bpy
        self.activate()
        kind = rng.choice(["register", "shift", "trace", "split_interval", "remove_interval",
                           "move_boundary", "set_spacing", "set_tick", "set_fade", "add_constraint",
                           "remove_constraint", "preview", "bake", "clear_bake", "sync_dopesheet",
                           "new_embedding", "pick_embedding", "warp", "scrub", "scrub", "scrub", "hand_stroke",
                           "hand_key", "hand_delete_key", "hand_move_key", "rename", "move_layer",
                           "duplicate", "undo", "redo", "reload", "animate_layer", "remove_animation",
                           "hand_property", "edit_cells", "set_cell_size", "end_key", "apply_end_key",
                           "cancel_end_key", "remove_embedding", "select_embedding_strokes", "display",
                           "paste_copy", "instance_key", "touch_up", "end_key_stroke",
                           "set_pivot", "clear_pivot", "set_constraint_weight", "set_constraint_sliding"])
        if kind in ("remove_animation", "reload", "hand_property") and rng.random() < 0.7:
            kind = "scrub"
        self.allowed = self.allowed_loss(kind)     # what the step may remove, seen before it runs
        scene = bpy.context.scene
        if kind == "register":
            self.op("register", rigidity=rng.choice([0, 3, 10, 10 ** 6]),
                    prealign=rng.choice(["NONE", "RIGID", "SIMILARITY"]),
                    copy=rng.choice(["DESTINATION", "FORWARD"]))
        elif kind == "shift":
            self.op("shift", offset=(self.number(), self.number()), angle=self.number(4),
                    scale=(rng.choice([1.0, 0.5, 2.0, self.number(3)]), rng.choice([1.0, self.number(3)])))
        elif kind == "trace":
            self.op("trace", mode=rng.choice(["BREAKDOWN", "NEW_EMBEDDING"]),
                    length=rng.choice([0, 5, 12, 10 ** 8, 2 ** 31 - 1]))
        elif kind == "split_interval":
            before = self.models()
            if self.op("split_interval", frame=self.frame(), make_end_keys=rng.random() < 0.5) == {'FINISHED'}:
                self.check_split(i, before)
        elif kind == "remove_interval":
            self.op("remove_interval", frame=self.frame())
        elif kind == "move_boundary":
            self.op("move_boundary", frame=self.frame(), new_frame=self.frame())
        elif kind == "set_spacing":
            self.op("set_spacing", preset=rng.choice(["LINEAR", "EASE_IN", "EASE_OUT", "EASE_IN_OUT"]),
                    strength=abs(self.number(4)) if rng.random() < 0.3 else 1.0)
        elif kind == "set_tick":
            self.op("set_tick", frame=self.frame(), value=rng.random())
        elif kind == "set_fade":
            self.op("set_fade", mode=rng.choice(["NONE", "IN", "OUT"]))
        elif kind == "add_constraint":
            self.op("add_constraint", location=(self.number(), self.number()))
        elif kind == "remove_constraint":
            self.op("remove_constraint", index=rng.choice([0, 1, 5, 2 ** 31 - 1]))
        elif kind == "set_pivot":
            where = (rng.uniform(-0.5, 1.5), rng.uniform(-0.5, 0.5)) if rng.random() < 0.7 \
                else (self.number(), self.number())
            self.op("set_pivot", location=where, path=rng.choice(["SPIRAL", "LINE"]))
        elif kind == "clear_pivot":
            self.op("clear_pivot")
        elif kind == "set_constraint_weight":
            self.op("set_constraint_weight", weight=rng.choice([0.0, 0.25, 0.5, 1.0, rng.random()]),
                    onwards=rng.random() < 0.5)
        elif kind == "set_constraint_sliding":
            self.op("set_constraint_sliding", sliding=rng.random() < 0.7, reach=rng.choice([0.5, 1.0, 4.0]))
        elif kind == "preview":
            self.op("set_preview", enabled=rng.random() < 0.7)
        elif kind == "bake":
            a = rng.choice([0, self.frame()])
            self.op("bake", frame_start=a, frame_end=rng.choice([0, a + rng.randint(-2, 30), self.frame()]))
        elif kind == "clear_bake":
            self.op("clear_bake")
        elif kind == "sync_dopesheet":
            self.op("sync_dopesheet")
        elif kind == "new_embedding":
            self.op("new_embedding", cell_size=rng.choice([0.0, 0.1, 1e-6, 1e30]))
        elif kind == "pick_embedding":
            self.op("pick_embedding", location=(self.number(), self.number()))
        elif kind == "warp":
            self.warp()
        elif kind == "scrub":
            scene.frame_set(rng.randint(-2, 40))
        elif kind.startswith("hand_") and kind != "hand_property":
            self.hand_edit(kind)
            self.obj.data.update_tag()          # what a Grease Pencil tool's edit sends
            bpy.context.view_layer.update()
            if kind == "hand_stroke":
                self.check_live_keys(i)
        elif kind == "hand_property":
            self.hand_property()
        elif kind == "rename":
            layers = list(self.obj.data.layers)
            if layers:
                layer = rng.choice(layers)
                layer.name = rng.choice([LAYER, f"{LAYER} (inbetweens)", "Ink", "Sketch", f"L{i}"])
        elif kind == "move_layer":
            layers = list(self.obj.data.layers)
            if layers:
                self.obj.data.layers.move(rng.choice(layers), rng.choice(["UP", "DOWN"]))
        elif kind == "duplicate":
            layers = list(self.obj.data.layers)
            if layers and len(layers) < 12:
                self.obj.data.layers.active = rng.choice(layers)
                with bpy.context.temp_override(object=self.obj, active_object=self.obj):
                    bpy.ops.grease_pencil.layer_duplicate(empty_keyframes=rng.random() < 0.5)
        elif kind in ("undo", "redo"):
            try:
                getattr(bpy.ops.ed, kind)()
            except RuntimeError:
                pass
        elif kind == "reload":
            self.reload()
        elif kind == "animate_layer":
            self.op("animate_layer", cell_size=rng.choice([0.0, 0.05, 1e30]))
        elif kind == "remove_animation":
            self.op("remove_animation")
        elif kind == "edit_cells":
            self.op("edit_cells", mode=rng.choice(["ADD", "REMOVE", "FILL"]),
                    location=(self.number(), self.number()),
                    radius=rng.choice([0.0, 0.05, 0.3, abs(self.number())]))
        elif kind == "set_cell_size":
            self.op("set_cell_size", cell_size=rng.choice([0.02, 0.05, 0.1, 0.3, 1e-6, 1e4]))
        elif kind == "end_key":
            self.op("edit_end_key")
            layer = self.obj.data.layers.get(f"{LAYER} (end key)")
            if layer is not None and len(layer.frames) and rng.random() < 0.5:   # the end key redrawn
                self.dio.write_drawing(layer.frames[0].drawing,
                                       self.drawings.rough_ball((rng.uniform(-1, 2), 0.0), 0.3, seed=i))
        elif kind in ("apply_end_key", "cancel_end_key", "select_embedding_strokes"):
            self.op(kind)
        elif kind == "remove_embedding":
            self.op("remove_embedding", delete_strokes=rng.random() < 0.5)
        elif kind == "display":
            self.op("set_embedding_display", mode=rng.choice(["HIDE", "SHOW", "SOLO", "SHOW_ALL"]),
                    embedding=rng.choice([-1, 0, 1, 2, 99]))
        elif kind in ("paste_copy", "instance_key", "touch_up", "end_key_stroke"):
            getattr(self, kind)(i)
        return kind

    # -- issue 17: identical copies, instanced keys, touch-ups, end-key-layer strokes ---------------
    def _updated(self):
        self.obj.data.update_tag()               # what a Grease Pencil tool's edit sends
        self.bpy.context.view_layer.update()

    def paste_copy(self, i):
        """Paste in place a copy of a stroke of the source key drawing shown now; half the
        time the copy (selected) becomes its own embedding with New Embedding."""
        layer = self.obj.data.layers.get(LAYER)
        fr = layer.get_frame_at(self.bpy.context.scene.frame_current) if layer is not None else None
        if fr is None or fr.drawing is None or not fr.drawing.attributes.domain_size("CURVE"):
            return
        s = self.dio.read_drawing(fr.drawing, validate=False)
        j = self.rng.randrange(s.n_strokes)
        try:
            self.dio.write_drawing(fr.drawing, s.subset(np.r_[np.arange(s.n_strokes), j]))
        except Exception:  # noqa: BLE001 - attribute layouts of odd drawings
            return
        self._updated()
        if self.rng.random() < 0.5:
            mask = np.zeros(s.n_strokes + 1, bool)
            mask[-1] = True
            self.dio.select_strokes(fr.drawing, mask)
            self.op("new_embedding")
            self.dio.select_strokes(layer.get_frame_at(fr.frame_number).drawing,
                                    np.zeros(s.n_strokes + 1, bool))

    def instance_key(self, i):
        """A key drawing of the source instanced at a free frame (a linked duplicate)."""
        layer = self.obj.data.layers.get(LAYER)
        if layer is None:
            return
        frames = [f.frame_number for f in layer.frames if f.drawing is not None]
        taken = {f.frame_number for f in layer.frames}
        free = [g for g in range(-2, 41) if g not in taken]
        if not frames or not free:
            return
        layer.frames.copy(self.rng.choice(frames), self.rng.choice(free), instance_drawing=True)
        self._updated()
        if self.rng.random() < 0.5:
            self.op("sync_dopesheet")

    def touch_up(self, i):
        """Strokes added by hand to a frame of a baked output (unlocked first)."""
        from transient_embeddings.core.strokes import Strokes
        try:
            items = self.store.entries(self.obj.data)
        except self.store.StoredDataError:
            return
        for _, entry in items:
            try:
                out = self.ownership.output_layer(self.obj.data, entry)
            except Exception:  # noqa: BLE001 - ambiguous identities
                continue
            if out is None or not self.store.int_field(entry, "baked"):
                continue                         # a live output is rewritten at every frame
            frames = [f.frame_number for f in out.frames if f.drawing is not None]
            if not frames or any(f.keyframe_type != "GENERATED" for f in out.frames):
                continue
            out.lock = False
            d = out.get_frame_at(self.rng.choice(frames)).drawing
            self.touched.discard(self.dio.drawing_fingerprint(d, selection=False))   # touched up again
            s = self.dio.read_drawing(d, validate=False)
            extra = self.drawings.rough_ball((self.rng.uniform(-1, 2), 0.0), 0.15, seed=i % 97, n_strokes=1)
            try:
                self.dio.write_drawing(d, Strokes.concatenate([s, extra]) if s.n_strokes else extra)
            except Exception:  # noqa: BLE001 - attribute layouts of odd drawings
                continue
            self.touched.add(self.dio.drawing_fingerprint(d, selection=False))
            return

    def end_key_stroke(self, i):
        """Strokes drawn on the end-key layer at another frame, or at a new key there."""
        layer = self.obj.data.layers.get(f"{LAYER} (end key)")
        if layer is None or not len(layer.frames):
            return
        extra = self.drawings.rough_ball((self.rng.uniform(-1, 2), 1.0), 0.2, seed=i % 97, n_strokes=2)
        taken = {f.frame_number for f in layer.frames}
        if self.rng.random() < 0.5:
            f = max(taken) + self.rng.randint(1, 6)
            d = layer.frames.new(f).drawing
        else:
            d = layer.frames[len(layer.frames) - 1].drawing     # the blank key after the end key
        if d is not None:
            from transient_embeddings.core.strokes import Strokes
            s = self.dio.read_drawing(d, validate=False)
            try:
                self.dio.write_drawing(d, Strokes.concatenate([s, extra]) if s.n_strokes else extra)
            except Exception:  # noqa: BLE001 - attribute layouts of odd drawings
                pass

    def warp(self):
        bpy = self.bpy
        fn = bpy.ops.transient.warp_lattice
        with bpy.context.temp_override(object=self.obj, active_object=self.obj):
            if not fn.poll():
                return
            try:
                fn('EXEC_DEFAULT', True, steps=[{"name": "s", "kind": "DRAG",
                                                "source": (self.number(), self.number()),
                                                "target": (self.number(), self.number())}])
            except RuntimeError as err:
                if "Traceback" in str(err):
                    raise SessionFailure(f"warp_lattice raised a traceback:\n{err}") from None
            except TypeError:
                pass   # a step form this Blender's RNA refuses before the operator runs

    def hand_edit(self, kind):
        rng, dio = self.rng, self.dio
        layers = [l for l in self.obj.data.layers if all(l != o for o in self.owned_outputs())]
        if not layers:
            return
        layer = rng.choice(layers)
        frames = [f.frame_number for f in layer.frames if f.drawing is not None]
        if kind == "hand_stroke" and frames:
            d = layer.frames[rng.randrange(len(layer.frames))].drawing
            if d is not None:
                s = dio.read_drawing(d, validate=False)
                extra = self.drawings.rough_ball((rng.uniform(-1, 2), 0.0), 0.2, seed=rng.randrange(99), n_strokes=2)
                from transient_embeddings.core.strokes import Strokes
                try:
                    dio.write_drawing(d, Strokes.concatenate([s, extra]) if s.n_strokes else extra)
                except Exception:  # noqa: BLE001 - attribute layouts of odd drawings
                    pass
        elif kind == "hand_key":
            f = rng.randint(-2, 40)
            if f not in [k.frame_number for k in layer.frames]:
                try:
                    dio.write_drawing(layer.frames.new(f).drawing,
                                      self.drawings.rough_ball((0.5, 0.0), 0.4, seed=rng.randrange(99)))
                except RuntimeError:
                    pass
        elif kind == "hand_delete_key" and len(frames) > 1:
            layer.frames.remove(rng.choice(frames))
        elif kind == "hand_move_key" and frames:
            f, g = rng.choice(frames), rng.randint(-2, 40)
            if g not in [k.frame_number for k in layer.frames]:
                layer.frames.move(f, g)

    def hand_property(self):
        data = self.obj.data
        prop = self.store.PROP
        rng = self.rng
        if prop not in data:
            return
        choice = rng.randrange(4)
        try:
            if choice == 0:
                data[prop] = rng.choice([5, "x", {"version": 0, "layers": {}}])
            elif choice == 1:
                for key in data[prop]["layers"].keys():
                    data[prop]["layers"][key]["source_opacity"] = "broken"
                    break
            elif choice == 2:
                data[prop]["version"] = 99
            else:
                for key in data[prop]["layers"].keys():
                    data[prop]["layers"][key] = 7
                    break
        except (TypeError, KeyError, AttributeError):
            pass

    def check_live_keys(self, i):
        """Every live, in-sync animated layer shows exactly its key drawing at each key."""
        from transient_embeddings.grease_pencil import display, key_io, session
        bpy = self.bpy
        obj = self.obj
        try:
            names = session.animated_layers(obj)
        except Exception:  # noqa: BLE001 - unreadable stored data: nothing is live
            return
        for name in names:
            try:
                status = session.layer_status(obj, name)
                model = session.get_model(obj, name)
            except Exception:  # noqa: BLE001 - not readable: nothing is live
                continue
            unsynced = status["unsynced"]
            if status["error"] or status["baked"] or unsynced["added"] or unsynced["deleted"]:
                continue
            hidden, solo = display.embedding_display(obj, name)
            if hidden or solo >= 0:
                continue   # hidden embeddings are left out of the output on purpose
            entry = self.ownership.find_entry(obj.data, name)[1]
            out = self.ownership.output_layer(obj.data, entry)
            if out is None or out.hide:
                continue
            for f in model.boundaries[:-1]:
                bpy.context.scene.frame_set(f)
                shown = self.dio.read_drawing(out.frames[0].drawing, validate=False)
                drawn = key_io.key_strokes(obj, name, f)
                if _signature(shown) != _signature(drawn):
                    raise SessionFailure(f"step {i}: layer '{name}' at key {f} shows "
                                         f"{shown.n_strokes} strokes, its drawing has {drawn.n_strokes}")

    def models(self):
        """{layer name: model} of the readable animated layers."""
        from transient_embeddings.grease_pencil import session
        out = {}
        try:
            names = session.animated_layers(self.obj)
        except Exception:  # noqa: BLE001 - unreadable stored data: no model
            return out
        for name in names:
            try:
                out[name] = session.get_model(self.obj, name)
            except Exception:  # noqa: BLE001 - not readable
                pass
        return out

    def check_split(self, i, before):
        """A split is invisible until edited (SPEC F2): the layer it split shows at
        every frame the same strokes as before (count, lengths, positions, radius,
        opacity)."""
        for name, model in self.models().items():
            old = before.get(name)
            if old is None or len(model.boundaries) != len(old.boundaries) + 1:
                continue
            for f in range(old.boundaries[0], old.boundaries[-1]):
                a, b = old.evaluate(f), model.evaluate(f)
                same = a.n_strokes == b.n_strokes and np.array_equal(a.offsets, b.offsets) \
                    and np.abs(a.points - b.points).max(initial=0) <= 1e-9 and all(
                        np.abs(np.asarray(a.point_attrs[k], float) - np.asarray(b.point_attrs[k], float))
                        .max(initial=0) <= 1e-9 for k in a.point_attrs)
                if not same:
                    raise SessionFailure(f"step {i}: the split of layer '{name}' changed frame {f} "
                                         f"({a.n_strokes} strokes before, {b.n_strokes} after)")

    def reload(self):
        bpy = self.bpy
        path = os.path.join(self.tmp, "soak.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.wm.open_mainfile(filepath=path)

    # -- checks ------------------------------------------------------------------------------
    def check(self, i, kind, before, strokes=None, allowed=None):
        bad = self.state.unexpected_failures()
        if bad:
            raise SessionFailure(f"step {i} ({kind}): a handler failed with a bug: {bad[-1]}")
        after = self.hand_layers()
        if kind not in WRITERS and after != before:
            changed = [n for n in set(before) | set(after) if before.get(n) != after.get(n)]
            new = [n for n in changed if n not in before and " (touch-ups)" in n]
            # A copy of an output (a duplicate carrying its identity, not counted as hand-drawn)
            # becomes a plain layer when the extension clears the copy's identity
            # (output.resolve): it joins the hand-drawn layers unchanged.
            new += [n for n in changed if n not in before and n in after and self.layers_before is not None
                    and self.layers_before.get(n) == after[n]]
            if set(changed) != set(new):   # only a touch-ups layer (a cleared bake) or a released copy may appear
                raise SessionFailure(f"step {i} ({kind}): hand-drawn layers changed: {changed}")
        if strokes is not None:
            now = self.hand_strokes()
            if allowed is not None and strokes - now > allowed:
                raise SessionFailure(f"step {i} ({kind}): {strokes - now} hand-drawn stroke(s) lost "
                                     f"(the step may remove {allowed})")
        self.check_touch_ups(i, kind)
        for out in self.owned_outputs():
            for f in out.frames:
                if f.drawing is None or not f.drawing.attributes.domain_size("POINT"):
                    continue
                s = self.dio.read_drawing(f.drawing, validate=False)
                if not np.all(np.isfinite(s.points)):
                    raise SessionFailure(f"step {i} ({kind}): output '{out.name}' frame "
                                         f"{f.frame_number} holds non-finite points")
        return after

    def check_touch_ups(self, i, kind):
        """Every touched-up baked drawing is in its bake or on a hand-drawn layer."""
        if not self.touched:
            return
        seen = {self.dio.drawing_fingerprint(f.drawing, selection=False)
                for layer in self.obj.data.layers for f in layer.frames if f.drawing is not None}
        missing = self.touched - seen
        if missing and kind not in ANY_LOSS:
            raise SessionFailure(f"step {i} ({kind}): {len(missing)} touched-up baked drawing(s) lost")
        self.touched -= missing      # undone, or deleted by hand

    def run(self, steps):
        self.setup()
        state = self.hand_layers()
        kinds = {}
        for i in range(steps):
            strokes = self.hand_strokes()
            self.layers_before = self.all_layers()
            kind = self.step(i)
            kinds[kind] = kinds.get(kind, 0) + 1
            state = self.check(i, kind, state, strokes, self.allowed)
        self.reload()
        self.check(steps, "final reload", self.hand_layers())
        return kinds


# -- undo/redo storms (issue 19 §2) ------------------------------------------------------

#: Steps of a storm's forward run: each is exactly one undo step.
STORM_KINDS = ("register", "shift", "split_interval", "remove_interval", "move_boundary", "set_spacing",
               "set_tick", "set_fade", "add_constraint", "bake", "clear_bake", "sync_dopesheet", "warp",
               "scrub", "hand_stroke", "hand_key", "hand_delete_key", "hand_move_key", "display", "trace",
               "edit_cells", "preview", "dope_sheet_move", "dope_sheet_move", "dope_sheet_move")


class UndoStorm(RandomSession):
    """A forward run of one-undo-step edits, then undo and redo at random, each single
    undo and redo checked against the state the forward run reached directly at that
    point (what the artist saw there).

    A hand edit pushes its undo step before the depsgraph update runs the extension's
    handlers, as Blender's dope sheet and drawing tools do: the retime of a moved key
    and the key drawing the model follows come after the pushed step.
    """

    def push(self, what):
        self.bpy.ops.ed.undo_push(message=what)

    def storm_step(self, i):
        rng, bpy = self.rng, self.bpy
        kind = rng.choice(STORM_KINDS)
        result = None
        if kind == "register":
            result = self.op("register", rigidity=rng.choice([3, 10]), prealign=rng.choice(["NONE", "RIGID"]))
        elif kind == "shift":
            result = self.op("shift", offset=(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)),
                             angle=rng.uniform(-0.5, 0.5))
        elif kind == "split_interval":
            result = self.op("split_interval", frame=rng.randint(2, 30), make_end_keys=rng.random() < 0.5)
        elif kind == "remove_interval":
            result = self.op("remove_interval", frame=rng.randint(1, 30))
        elif kind == "move_boundary":
            result = self.op("move_boundary", frame=rng.randint(1, 30), new_frame=rng.randint(1, 40))
        elif kind == "set_spacing":
            result = self.op("set_spacing", preset=rng.choice(["LINEAR", "EASE_IN", "EASE_OUT", "EASE_IN_OUT"]))
        elif kind == "set_tick":
            result = self.op("set_tick", frame=rng.randint(2, 30), value=rng.random())
        elif kind == "set_fade":
            result = self.op("set_fade", mode=rng.choice(["NONE", "IN", "OUT"]))
        elif kind == "add_constraint":
            result = self.op("add_constraint", location=(rng.uniform(-0.5, 1.5), rng.uniform(-0.5, 0.5)))
        elif kind == "bake":
            result = self.op("bake")
        elif kind in ("clear_bake", "sync_dopesheet"):
            result = self.op(kind)
        elif kind == "warp":
            c = (rng.uniform(0.0, 1.0), rng.uniform(-0.3, 0.3))
            result = self.op("warp_lattice", steps=[{"name": "s", "kind": "DRAG", "source": c,
                                                     "target": (c[0] + rng.uniform(-0.2, 0.2), c[1])}])
        elif kind == "display":
            result = self.op("set_embedding_display", mode=rng.choice(["HIDE", "SHOW", "SOLO", "SHOW_ALL"]),
                             embedding=rng.choice([0, 1, 2]))
        elif kind == "trace":
            result = self.op("trace", mode=rng.choice(["BREAKDOWN", "NEW_EMBEDDING"]), length=rng.choice([5, 12]))
        elif kind == "edit_cells":
            result = self.op("edit_cells", mode=rng.choice(["ADD", "REMOVE"]),
                             location=(rng.uniform(-0.5, 1.5), rng.uniform(-0.5, 0.5)), radius=0.1)
        elif kind == "preview":
            result = self.op("set_preview", enabled=rng.random() < 0.7)
        elif kind == "scrub":
            bpy.context.scene.frame_set(rng.randint(-2, 40))
        else:                                  # a hand edit: its step is pushed before the update
            self.dope_sheet_move() if kind == "dope_sheet_move" else self.hand_edit(kind)
            self.push(f"{i} {kind}")
            self.obj.data.update_tag()
            bpy.context.view_layer.update()
            return kind
        if result != {'FINISHED'}:
            self.push(f"{i} {kind}")
        return kind

    def dope_sheet_move(self):
        """Grab one key of the animated layer in the dope sheet and move it between its
        neighbours (the order kept: a move the extension retimes)."""
        layer = self.obj.data.layers.get(LAYER)
        frames = sorted(f.frame_number for f in layer.frames) if layer is not None else []
        if not frames:
            return
        i = self.rng.randrange(len(frames))
        lo = frames[i - 1] + 1 if i else frames[i] - 6
        hi = frames[i + 1] - 1 if i + 1 < len(frames) else frames[i] + 6
        choices = [g for g in range(lo, hi + 1) if g != frames[i]]
        if choices:
            layer.frames.move(frames[i], self.rng.choice(choices))

    def snapshot(self):
        """What the artist sees of the file: the frame, every hand-drawn layer, and for
        each animated layer its model, status and output drawings."""
        from transient_embeddings.core import storage
        from transient_embeddings.grease_pencil import display, session
        bpy, obj = self.bpy, self.obj
        out = {"frame": bpy.context.scene.frame_current, "hand": self.hand_layers()}
        try:
            names = session.animated_layers(obj)
        except Exception as err:  # noqa: BLE001 - unreadable stored data is a state too
            return dict(out, error=str(err))
        for name in names:
            try:
                model = session.get_model(obj, name)
                status = session.layer_status(obj, name)
                entry = self.ownership.find_entry(obj.data, name)[1]
                layer = self.ownership.output_layer(obj.data, entry)
                shown = None if layer is None else tuple(
                    (f.frame_number, self.dio.drawing_fingerprint(f.drawing)) for f in layer.frames
                    if f.drawing is not None)
                out[name] = (repr(storage.to_dict(model)), repr(status), shown,
                             display.embedding_display(obj, name))
            except Exception as err:  # noqa: BLE001
                out[name] = f"error: {err}"
        return out

    def storm(self, steps, moves):
        """Run ``steps`` forward, then ``moves`` undos and redos; returns the number checked."""
        bpy = self.bpy
        self.setup()
        bpy.context.preferences.edit.undo_steps = min(max(steps + 2, 32), 256)
        self.push("setup")
        seen = [self.snapshot()]
        kinds = []
        for i in range(steps):
            kinds.append(self.storm_step(i))
            self.check(i, kinds[-1], self.hand_layers())
            seen.append(self.snapshot())
        at, run = steps, []
        for j in range(moves):
            if not run:                 # runs of 1 to 8 undos or redos, across the history
                run = [self.rng.random() < 0.5] * self.rng.randint(1, 8)
            undo = at == steps or (at > 0 and run.pop())
            getattr(bpy.ops.ed, "undo" if undo else "redo")()
            at += -1 if undo else 1
            bad = self.state.unexpected_failures()
            if bad:
                raise SessionFailure(f"storm move {j}: a handler failed with a bug: {bad[-1]}")
            now = seen[at]
            got = self.snapshot()
            if got != now:
                parts = sorted(k for k in set(got) | set(now) if got.get(k) != now.get(k))
                raise SessionFailure(f"seed {self.seed}: after {'undo' if undo else 'redo'} {j} (back at step "
                                     f"{at}, {kinds[at - 1] if at else 'setup'}, then "
                                     f"{kinds[at] if at < steps else 'end'}): {parts} differ from the "
                                     f"direct run")
        return moves


def storm(seed, steps=50, moves=50, log=None):
    """One undo/redo storm (:class:`UndoStorm`); raises SessionFailure naming the move."""
    return UndoStorm(seed, log).storm(steps, moves)


def _signature(s):
    pts = np.round(np.asarray(s.points, dtype=np.float64), 5) + 0.0
    return sorted(pts[a:b].tobytes() for a, b in zip(s.offsets[:-1], s.offsets[1:]))


def run(seed, steps, log=None):
    """Run a session; raises SessionFailure naming the step. Returns {step kind: count}."""
    return RandomSession(seed, log).run(steps)


def _storms(first, count, steps):
    """``count`` storms of seeds ``first``.. (``--storms``); prints one line each."""
    package = devpkg.load()
    failed = []
    for seed in range(first, first + count):
        try:
            moves = storm(seed, steps, steps)
            print(f"storm seed {seed}: {steps} steps, {moves} undos and redos exact", flush=True)
        except SessionFailure as err:
            failed.append(seed)
            print(f"storm seed {seed}: FAILED {err}", flush=True)
        finally:
            package.unregister()
    print(f"storms: {count - len(failed)} of {count} exact" + (f"; failed seeds {failed}" if failed else ""))
    if failed:
        sys.exit(1)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--storms", type=int, default=0,
                   help="run this many undo/redo storms (seeds from --seed on) of --steps steps "
                        "and as many undos and redos, instead of one session")
    args = p.parse_args(argv)
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(2 ** 31)
    if args.storms:
        return _storms(seed, args.storms, args.steps)
    print(f"random session: seed {seed}, {args.steps} steps", flush=True)
    kinds = run(seed, args.steps)
    print("passed; steps by kind: " + ", ".join(f"{k} {n}" for k, n in sorted(kinds.items())))


if __name__ == "__main__":
    if "--" in sys.argv:   # blender -b --python tools/random_session.py -- --steps 200
        main(sys.argv[sys.argv.index("--") + 1:])
    else:
        main()

