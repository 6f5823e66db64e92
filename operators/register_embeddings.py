# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from .. import preferences
from ..enum_items import COPY_ITEMS, PREALIGN_DESCRIPTION, PREALIGN_ITEMS
from . import utils


class TRANSIENT_OT_register(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Pose-to-pose: register the embeddings keyed at the current interval's start
    onto the next key drawing (its selected strokes, or all of them), from the
    end key's current lattice (or, with Start Over, from the start key)"""
    bl_idname = "transient.register"
    bl_label = "Register"

    use_selection: BoolProperty(
        name="Selected Destination",
        description="Register onto the selected strokes of the next key drawing "
                    "(all strokes when none is selected)",
        default=True)
    rigidity: IntProperty(name="Rigidity", default=10, min=0, soft_max=50, max=utils.MAX_RIGIDITY,
                          description="Regularize repetitions N_r (more is more rigid)")
    prealign: EnumProperty(name="Pre-alignment", items=PREALIGN_ITEMS, default='AUTO',
                           description=PREALIGN_DESCRIPTION)
    copy: EnumProperty(name="End Key Strokes", items=COPY_ITEMS, default='DESTINATION',
                       description="What the end key holds after registration")
    all_embeddings: BoolProperty(
        name="All Embeddings", default=True,
        description="Register every embedding keyed at the interval start (else the active one)")
    reset: BoolProperty(
        name="Start Over", default=False,
        description="Start from the interval's start key, as the first Register did, instead of "
                    "the end key's current lattice (the last Register or Shift); pins are kept")

    def invoke(self, context, event):
        if not self.properties.is_property_set("rigidity"):
            self.rigidity = preferences.get(context).default_rigidity
        return self.execute(context)

    def execute(self, context):
        try:
            obj, name = utils.target(context)
            model = session.get_model(obj, name)
            frame = utils.current_frame(context)
            _, start, _ = utils.interval(model, frame)
            if self.all_embeddings:
                chosen = [e for e, _ in model.embeddings_starting(start)]
            else:
                e, s = utils.active_embedding(obj, model, frame)
                if e.keys[s].frame != start:
                    raise utils.OperatorInputError(
                        f"the active embedding has no key at frame {start}; split there first")
                chosen = [e]
            if not chosen:
                raise utils.OperatorInputError(f"no embedding is keyed at frame {start}")
            # Group by the frame of the next key: its key drawing is the destination.
            groups = {}
            for e in chosen:
                groups.setdefault(e.keys[e.key_index(start) + 1].frame, []).append(e.id)
            destinations = {f: utils.registration_destination(obj, name, f, self.use_selection)
                            for f in groups}

            def fn(m):
                out = {}
                for dest_frame, eids in sorted(groups.items()):
                    out.update(m.register_many(eids, start, destinations[dest_frame],
                                               n_regularize=self.rigidity, prealign=self.prealign,
                                               copy=self.copy, reset=self.reset))
                return out
            results = session.edit_model(obj, name, fn)
        except TransientError as err:
            return utils.cancel(self, err)
        frames = ", ".join(str(f) for f in sorted(groups))
        # estimated on a sample of the source: the exact mean is another ~10 ms query
        dist = max((r.estimate_mean_distance() for r in results.values()), default=0.0)
        scaled = sum(r.prealign_mode == 'SIMILARITY' for r in results.values())
        verb = "Started over and registered" if self.reset else "Registered"
        self.report({'INFO'}, f"{verb} {len(results)} embedding(s) onto frame {frames} "
                              f"(mean distance {dist:.3g}" + (f", {scaled} with scale)" if scaled else ")"))
        return {'FINISHED'}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        for prop in ("use_selection", "rigidity", "prealign", "copy", "all_embeddings", "reset"):
            layout.prop(self, prop)
