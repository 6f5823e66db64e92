# SPDX-License-Identifier: GPL-3.0-or-later
"""What the constraint and trajectory operators share: the active constraint
at the current frame, points seen at the current frame, leader candidates."""

from bpy.props import FloatVectorProperty

from ..grease_pencil import active as gp_active
from . import utils


def active_constraint(context):
    """(object, layer name, model, active embedding, its segment here, its active
    constraint, frame), or OperatorInputError."""
    obj, name, model, frame, e, s = utils.active_here(context)
    return obj, name, model, e, s, gp_active.active_constraint(obj, e), frame


def location_property():
    """The ``location`` property of the operators acting at a point seen at the current frame."""
    return FloatVectorProperty(name="Location", size=2, subtype='XYZ', options={'SKIP_SAVE'},
                               description="Point in the drawing plane, as seen at the current frame")


def rest_point(model, e, frame, location, what="the point"):
    """Start-key position of the point of ``e`` seen at ``location`` at ``frame``."""
    p = model.rest_point(e.id, frame, location)
    if p is None:
        raise utils.OperatorInputError(
            f"{what} ({location[0]:.4g}, {location[1]:.4g}) is outside the lattice of embedding {e.id} "
            f"at frame {frame}; use Edit Cells (transient.edit_cells) to add cells there")
    return p


def leader_candidates(model, e, frame, location):
    """Embeddings other than ``e`` shown at ``frame`` whose lattice covers
    ``location`` there, finest first (smallest cell size, then id)."""
    under = [x for x in utils.embeddings_under(model, frame, location) if x.id != e.id]
    return sorted(under, key=lambda x: (x.lattice.cell_size, x.id))


def no_leader_error(obj, name, frame, location):
    """The refusal of a follower with no leader under ``location``: it names
    the embeddings of other layers that cover the point (a leader must be on
    the follower's layer)."""
    where = f"({location[0]:.4g}, {location[1]:.4g})"
    elsewhere = utils.covering_layers(obj, name, frame, location)
    if elsewhere:
        found = ", ".join(f"embedding {eid} on layer '{layer}'" for layer, eid in elsewhere)
        return utils.OperatorInputError(
            f"the leader must be on the same layer ('{name}'): {found} covers {where} at frame "
            f"{frame}, but no other embedding of '{name}' does; move the strokes onto one layer "
            "to make one follow the other")
    return utils.OperatorInputError(f"no other embedding shown at frame {frame} covers {where}; "
                                    "a follower needs a leader under its point")


def leader_constraint(m, leader, frame, location):
    """Id of ``leader``'s constraint at the point seen at ``location`` at
    ``frame`` (within a quarter cell there), added when it has none; runs on
    the model being edited ``m``."""
    rest = m.rest_point(leader.id, frame, location)
    if rest is None:
        raise utils.OperatorInputError(f"embedding {leader.id} does not cover "
                                       f"({location[0]:.4g}, {location[1]:.4g}) at frame {frame}")
    cid = m.constraint_near(leader.id, rest, 0.25 * leader.lattice.cell_size)
    return m.add_constraint(leader.id, rest) if cid is None else cid
