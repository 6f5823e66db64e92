# SPDX-License-Identifier: GPL-3.0-or-later
import bpy
from bpy.props import BoolProperty

from ..core.errors import TransientError
from ..grease_pencil import session
from . import trajectory_utils as tu
from . import utils


class TRANSIENT_OT_chain_constraint(utils.AnimatedLayerOperator, bpy.types.Operator):
    """Link the active constraint to the one it meets at the next key: where its
    embedding ends, the constraint of the embedding starting there at the same
    point (added when there is none), so the trajectories join (D1(0) = D0(1));
    optionally G1 (at a breakdown, where it goes on already, it aligns them) and
    with its speed matched there (C1 timing)"""
    bl_idname = "transient.chain_constraint"
    bl_label = "Chain Constraint"

    use_g1: BoolProperty(name="G1", default=True,
                         description="Align both tangents where the trajectories meet")
    match_speed: BoolProperty(name="Match Speed", default=False,
                              description="Adjust the spacing on both sides of the key so the point's "
                                          "speed is continuous there")

    def execute(self, context):
        try:
            obj, name, model, e, s, c, _ = tu.active_constraint(context)
            if s + 1 < e.n_segments:
                # the next key is a breakdown: the constraint already goes on across it
                return self._breakdown(obj, name, e, c, e.keys[s + 1].frame)
            end = c.trajectories[-1].end
            taken = [b for b in model.embeddings if any(x.chain_prev == (e.id, c.id) for x in b.constraints)]
            if taken:
                raise utils.OperatorInputError(f"constraint {c.id} of embedding {e.id} is already chained "
                                               f"into embedding {taken[0].id}")
            nxt = [b for b in model.embeddings if b.start_frame == e.end_frame and b.id != e.id
                   and not b.lattice.embed(end[None]).outside[0]]
            if not nxt:
                raise utils.OperatorInputError(
                    f"no embedding starts at frame {e.end_frame} (where embedding {e.id} ends) under "
                    f"the constraint's end point ({end[0]:.4g}, {end[1]:.4g}); trace or add one there")
            # prefer one that already has a constraint there, then the finest
            near = [b for b in nxt if model.constraint_near(b.id, end, 1e-3 * b.lattice.cell_size) is not None]
            b = sorted(near or nxt, key=lambda x: (x.lattice.cell_size, x.id))[0]
            cid = session.edit_model(obj, name, lambda m: m.chain_constraint(e.id, c.id, b.id, g1=self.use_g1,
                                                                         match_speed=self.match_speed))
        except TransientError as err:
            return utils.cancel(self, err)
        g1 = (" (G1)" if self.use_g1 else "") + (" (speed matched)" if self.match_speed else "")
        self.report({'INFO'}, f"Embedding {e.id}: constraint {c.id} continues as constraint {cid} of "
                              f"embedding {b.id} at frame {e.end_frame}{g1}")
        return {'FINISHED'}

    def _breakdown(self, obj, name, e, c, frame):
        if not (self.use_g1 or self.match_speed):
            raise utils.OperatorInputError(
                f"constraint {c.id} already goes on across the breakdown at frame {frame}; "
                "use G1 to align its tangents there, or Match Speed")

        def edit(m):       # on a copy: a refusal stores nothing
            if self.use_g1:
                m.align_breakdown_g1(e.id, c.id, frame)
            if self.match_speed:
                m.set_match_speed(e.id, c.id, frame)
        session.edit_model(obj, name, edit)
        what = " and ".join(w for w, on in (("G1", self.use_g1), ("speed matched", self.match_speed)) if on)
        self.report({'INFO'}, f"Embedding {e.id}: constraint {c.id} is {what} at the breakdown at frame {frame}")
        return {'FINISHED'}
