# SPDX-License-Identifier: GPL-3.0-or-later
"""Constraint edits (§5.2): unedited trajectories are refit whenever the
embedding's constraints or keys change, handles, reset, move, activation,
chains across breakdowns and embeddings, leaders, and the stored form."""

import numpy as np
import pytest

import arm
from transient_embeddings.core import storage
from transient_embeddings.core.animation import LayerAnimation
from transient_embeddings.core.errors import AnimationError

H = 0.1
SHOULDER, ELBOW = (0.0, 0.0), (UPPER := arm.UPPER, 0.0)


def rotated(e, angle, about=(0.0, 0.0)):
    c, s = np.cos(angle), np.sin(angle)
    return (e.lattice.corners - about) @ np.array([[c, -s], [s, c]]).T + about


def upper_arm_model():
    """The upper arm alone (outline and bone), keys at 0 and 12."""
    strokes, n_upper = arm.arm_pose()
    upper = strokes.subset(np.arange(n_upper))
    return LayerAnimation.from_key_drawings({0: upper}, end_frame=12, cell_size=H)


def bone_length(model, frame):
    """Length of the upper arm's bone stroke at ``frame`` / its drawn length."""
    s = model.evaluate(frame)
    a, b = s.points[s.offsets[-2]], s.points[s.offsets[-1] - 1]
    return float(np.hypot(*(b - a))) / UPPER


def turned_with(order, shape_first=False):
    """The upper arm turned by 90° about the shoulder at its end key, with a
    constraint at the shoulder and one at the elbow: the first of ``order``
    is added before the key is turned, the second after. ``shape_first``
    marks the first one's trajectory as shaped by the user (what every
    trajectory was before unedited ones were refit)."""
    model = upper_arm_model()
    eid = model.embeddings[0].id
    first = model.add_constraint(eid, order[0])
    if shape_first:
        c = model.embedding(eid).constraint(first)
        model.set_trajectory(eid, first, 0, c.trajectories[0])
    model.set_key_lattice(eid, 12, rotated(model.embedding(eid), np.pi / 2))
    model.add_constraint(eid, order[1])
    return model


def test_two_unedited_constraints_in_either_order_give_the_same_inbetweens():
    a = turned_with((SHOULDER, ELBOW))
    b = turned_with((ELBOW, SHOULDER))
    for f in range(12):
        pa, pb = a.evaluate(f).points, b.evaluate(f).points
        assert np.abs(pa - pb).max() < 1e-6, f
    la = [bone_length(a, f) for f in range(1, 12)]
    lb = [bone_length(b, f) for f in range(1, 12)]
    assert min(la) > 0.95 and np.allclose(la, lb, atol=1e-6)
    # a frozen first trajectory (what every trajectory was before unedited
    # ones were refit): the inbetweens depend on the order
    fa, fb = (turned_with(order, shape_first=True) for order in ((SHOULDER, ELBOW), (ELBOW, SHOULDER)))
    frozen = max(np.abs(fa.evaluate(f).points - fb.evaluate(f).points).max() for f in range(12))
    refit = max(np.abs(a.evaluate(f).points - b.evaluate(f).points).max() for f in range(12))
    print(f"inbetweens, shoulder-then-elbow vs elbow-then-shoulder: refit {refit:.2e}, "
          f"frozen first trajectory {frozen:.3f} (drawing units; the upper arm is {UPPER})")
    assert frozen > 0.1


def test_an_edited_trajectory_keeps_its_handles_and_others_are_refit_with_it():
    model = upper_arm_model()
    eid = model.embeddings[0].id
    model.set_key_lattice(eid, 12, rotated(model.embedding(eid), np.pi / 2))
    ce = model.add_constraint(eid, ELBOW)
    cs = model.add_constraint(eid, SHOULDER)
    tr = model.embedding(eid).constraint(ce).trajectories[0]
    cp = tr.control_points
    handle = cp[0, 1] + [0.3, -0.2]
    model.set_handles(eid, ce, 0, start_handle=handle)
    c = model.embedding(eid).constraint(ce)
    assert c.edited == (True,)
    assert np.array_equal(c.trajectories[0].control_points[0, 1], handle)
    assert np.array_equal(c.trajectories[0].start, tr.start) and np.array_equal(c.trajectories[0].end, tr.end)
    # the shoulder's (unedited) trajectory is the fit of its path with the elbow held
    shoulder_before = model.embedding(eid).constraint(cs).trajectories[0]
    model.remove_constraint(eid, cs)
    cs2 = model.add_constraint(eid, SHOULDER)
    assert model.embedding(eid).constraint(cs2).trajectories[0] == shoulder_before
    # moving the key keeps the edited trajectory's handle offsets
    model.set_key_lattice(eid, 12, rotated(model.embedding(eid), np.pi / 3))
    moved = model.embedding(eid).constraint(ce).trajectories[0].control_points
    assert np.allclose(moved[0, 1] - moved[0, 0], handle - cp[0, 0], atol=1e-12)
    # reset: back to the default path, marked unedited
    model.reset_trajectory(eid, ce, 0)
    c = model.embedding(eid).constraint(ce)
    assert c.edited == (False,)
    fresh = upper_arm_model()
    fresh.set_key_lattice(0, 12, rotated(fresh.embedding(0), np.pi / 3))
    fresh.add_constraint(0, SHOULDER)
    fresh.add_constraint(0, ELBOW)
    assert np.allclose(c.trajectories[0].control_points,
                       fresh.embedding(0).constraints[1].trajectories[0].control_points, atol=1e-9)


def test_handles_refuse_bad_input_and_change_nothing():
    model = upper_arm_model()
    cid = model.add_constraint(0, ELBOW)
    before = storage.to_dict(model)
    with pytest.raises(AnimationError, match="finite"):
        model.set_handles(0, cid, 0, start_handle=(np.nan, 0.0))
    with pytest.raises(AnimationError, match="segments 0..0"):
        model.set_handles(0, cid, 3, start_handle=(0.0, 0.0))
    with pytest.raises(AnimationError, match="no constraint 7"):
        model.set_handles(0, 7, 0, start_handle=(0.0, 0.0))
    assert storage.to_dict(model) == before


def broken_down():
    """The upper arm turned by 90° over frames 0..12, split at 6 (a breakdown),
    a constraint at the elbow over both segments."""
    model = upper_arm_model()
    model.set_key_lattice(0, 12, rotated(model.embedding(0), np.pi / 2))
    cid = model.add_constraint(0, ELBOW)
    model.split_interval(6)
    return model, cid


def g1_error(u, v):
    u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
    return abs(u[0] * v[1] - u[1] * v[0]), float(u @ v)


def test_aligned_handles_keep_a_breakdown_g1():
    model, cid = broken_down()
    tr0, tr1 = model.embedding(0).constraint(cid).trajectories
    free = model.copy()
    handle = tr1.control_points[0, 1] + [0.2, 0.25]
    free.set_handles(0, cid, 1, start_handle=handle)
    fc = free.embedding(0).constraint(cid)
    cross, _ = g1_error(fc.trajectories[0].end_tangent, fc.trajectories[1].start_tangent)
    assert cross > 1e-3            # a free handle breaks the tangent
    model.set_handles(0, cid, 1, start_handle=handle, aligned=True)
    c = model.embedding(0).constraint(cid)
    cross, dot = g1_error(c.trajectories[0].end_tangent, c.trajectories[1].start_tangent)
    assert cross < 1e-6 and dot > 0
    # the opposite handle kept its length, and both are edited now
    assert np.isclose(np.linalg.norm(c.trajectories[0].end_tangent), np.linalg.norm(tr0.end_tangent))
    assert c.edited == (True, True)
    assert np.array_equal(c.trajectories[0].start, tr0.start)


def test_chain_across_embeddings_with_g1_and_aligned_drag():
    model = upper_arm_model()
    model.set_key_lattice(0, 12, rotated(model.embedding(0), np.pi / 3))
    cid = model.add_constraint(0, ELBOW)
    model.trace(0, mode="NEW_EMBEDDING")            # the traced drawing starts embedding 1
    b = model.embeddings[-1]
    chained = [c for c in b.constraints if c.chain_prev == (0, cid)]
    assert len(chained) == 1                         # trace chains like split does
    nxt = b.id
    model.set_key_lattice(nxt, 24, rotated(model.embedding(nxt), np.pi / 4, about=(0.0, 0.0)))
    c2 = chained[0].id
    model.align_chain_g1(nxt, c2)
    ta = model.embedding(0).constraint(cid).trajectories[-1]
    tb = model.embedding(nxt).constraint(c2).trajectories[0]
    assert np.allclose(ta.end, tb.start, atol=1e-9)
    cross, dot = g1_error(ta.end_tangent, tb.start_tangent)
    assert cross < 1e-6 and dot > 0
    # an aligned drag of the incoming handle turns the chained one
    model.set_handles(0, cid, 0, end_handle=ta.control_points[-1, 2] + [0.1, -0.15], aligned=True)
    ta = model.embedding(0).constraint(cid).trajectories[-1]
    tb = model.embedding(nxt).constraint(c2).trajectories[0]
    cross, dot = g1_error(ta.end_tangent, tb.start_tangent)
    assert cross < 1e-6 and dot > 0


def test_chain_constraint_links_the_one_it_meets_or_adds_one():
    model = upper_arm_model()
    model.set_key_lattice(0, 12, rotated(model.embedding(0), np.pi / 3))
    cid = model.add_constraint(0, ELBOW)
    model.trace(0, mode="NEW_EMBEDDING")
    nxt = model.embeddings[-1].id
    [link] = model.embedding(nxt).constraints
    model.set_chain(nxt, link.id, None)                 # unlinked ...
    assert model.chain_constraint(0, cid, nxt) == link.id   # ... and linked again, not duplicated
    assert len(model.embedding(nxt).constraints) == 1
    with pytest.raises(AnimationError, match="already chained"):
        model.chain_constraint(0, cid, nxt)
    with pytest.raises(AnimationError, match="must start where"):
        model.chain_constraint(nxt, link.id, 0)


def test_activation_from_a_key_on_and_move():
    model, cid = broken_down()
    model.set_constraint_active(0, cid, 1, False, onwards=True)
    assert model.embedding(0).constraint(cid).active == (True, False)
    model.set_constraint_active(0, cid, 0, False, onwards=True)
    assert model.embedding(0).constraint(cid).active == (False, False)
    model.set_constraint_active(0, cid, 0, True, onwards=True)
    model.move_constraint(0, cid, (0.5, 0.0))
    e = model.embedding(0)
    c = e.constraint(cid)
    assert np.allclose(e.constraint_position(c, e.lattice.corners), (0.5, 0.0))
    for s in range(2):
        assert np.allclose(c.trajectories[s].start, e.constraint_position(c, e.keys[s].V), atol=1e-9)
        assert np.allclose(c.trajectories[s].end, e.constraint_position(c, e.keys[s + 1].V), atol=1e-9)
    with pytest.raises(AnimationError, match="outside the lattice"):
        model.move_constraint(0, cid, (9.0, 9.0))


def test_leaders_and_points_at_a_frame():
    strokes, n_upper = arm.arm_pose()
    model = LayerAnimation.from_key_drawings({0: strokes}, end_frame=12, cell_size=H)
    fore = model.separate_strokes(0, np.arange(n_upper, strokes.n_strokes))
    model.set_key_lattice(0, 12, rotated(model.embedding(0), np.pi / 2))
    model.set_key_lattice(fore, 12, rotated(model.embedding(fore), np.pi / 2) + [0.3, 0.0])
    # a point seen at frame 6 maps back to the start key (and at the start key it is itself)
    assert np.array_equal(model.rest_point(0, 0, ELBOW), ELBOW)
    seen = model.constraint_point(0, model.add_constraint(0, ELBOW), 6)
    assert np.allclose(model.rest_point(0, 6, seen), ELBOW, atol=1e-9)
    assert model.rest_point(0, 6, (9.0, 9.0)) is None
    lead = model.constraint_near(0, ELBOW, 1e-6)
    cf = model.add_follower(0, lead, fore, location=ELBOW)
    for f in range(12):
        assert np.allclose(model.constraint_point(fore, cf, f), model.constraint_point(0, lead, f), atol=1e-9)
    other = model.add_constraint(0, (0.5, 0.0))
    model.set_leader(fore, cf, (0, other))
    assert model.embedding(fore).constraint(cf).leader == (0, other)
    with pytest.raises(AnimationError, match="cannot follow itself"):
        model.set_leader(fore, cf, (fore, cf))
    model.set_leader(fore, cf, None)
    assert model.embedding(fore).constraint(cf).leader is None


def test_stored_edited_flags_round_trip_and_old_entries_load():
    model, cid = broken_down()
    model.set_handles(0, cid, 1, start_handle=(1.2, 0.4))
    d = storage.to_dict(model)
    assert d["embeddings"][0]["constraints"][0]["edited"] == [0, 1]
    back = storage.from_dict(d)
    assert back.embedding(0).constraint(cid).edited == (False, True)
    # an entry saved before the field existed: nothing edited
    del d["embeddings"][0]["constraints"][0]["edited"]
    old = storage.from_dict(d)
    assert old.embedding(0).constraint(cid).edited == (False, False)
    d["embeddings"][0]["constraints"][0]["edited"] = [1]
    with pytest.raises(Exception, match="edited"):
        storage.from_dict(d)


def test_g1_at_a_breakdown():
    model, cid = broken_down()
    tr0 = model.embedding(0).constraint(cid).trajectories[0]
    model.set_handles(0, cid, 0, end_handle=tr0.control_points[-1, 2] + [0.2, -0.1])   # a kink
    model.align_breakdown_g1(0, cid, 6)
    c = model.embedding(0).constraint(cid)
    cross, dot = g1_error(c.trajectories[0].end_tangent, c.trajectories[1].start_tangent)
    assert cross < 1e-6 and dot > 0 and c.edited == (True, True)
    with pytest.raises(AnimationError, match="no breakdown key at frame 12"):
        model.align_breakdown_g1(0, cid, 12)


# -- constraints that cannot be met are refused (issue 22 §3) ---------------------

def test_a_constraint_on_an_existing_one_is_refused_and_nothing_changes():
    model = upper_arm_model()
    cid = model.add_constraint(0, ELBOW)
    before = model.embeddings
    near = (ELBOW[0] + 0.5e-3 * H, ELBOW[1])             # within 1e-3 of a cell
    for location in (ELBOW, near):
        with pytest.raises(AnimationError, match=f"already has constraint {cid} at .*Select Constraint"):
            model.add_constraint(0, location)
        assert model.embeddings is before
    other = model.add_constraint(0, (ELBOW[0] - 0.2 * H, ELBOW[1]))     # a fifth of a cell away: fine
    with pytest.raises(AnimationError, match=f"already has constraint {cid}"):
        model.move_constraint(0, other, near)
    assert len(model.embedding(0).constraints) == 2


def test_more_constraints_than_a_cell_can_meet_are_refused():
    model = upper_arm_model()
    e = model.embedding(0)
    cell = e.lattice.cell_corners[len(e.lattice.cell_corners) // 2]
    lo, hi = e.lattice.corners[cell].min(axis=0), e.lattice.corners[cell].max(axis=0)
    inside = [lo + (hi - lo) * f for f in ((0.2, 0.2), (0.8, 0.2), (0.8, 0.8), (0.2, 0.8))]
    ids = [model.add_constraint(0, p) for p in inside]
    before = model.embeddings
    with pytest.raises(AnimationError, match="cannot be met together with constraint"):
        model.add_constraint(0, lo + (hi - lo) * 0.5)      # a fifth in the same cell: C is rank 4
    assert model.embeddings is before and len(ids) == 4


def test_chain_and_follow_are_refused_on_an_existing_constraint():
    model = upper_arm_model()
    model.set_key_lattice(0, 12, rotated(model.embedding(0), np.pi / 3))
    cid = model.add_constraint(0, ELBOW)
    other = model.add_constraint(0, SHOULDER)
    model.trace(0, mode="NEW_EMBEDDING")               # carries both, chained
    nxt = model.embeddings[-1].id
    link = next(c for c in model.embedding(nxt).constraints if c.chain_prev == (0, cid))
    model.set_chain(nxt, link.id, (0, other))           # the elbow's end now continues another one
    before = model.embeddings
    with pytest.raises(AnimationError, match=f"already has constraint {link.id}"):
        model.chain_constraint(0, cid, nxt)              # would add a second one on the same point
    assert model.embeddings is before
    end = model.embedding(0).constraint(cid).trajectories[-1].end
    with pytest.raises(AnimationError, match=f"already has constraint {link.id}"):
        model.add_follower(0, cid, nxt, location=end)
    assert model.embeddings is before


def test_coincident_constraints_of_an_older_file_still_load_and_edit():
    model = upper_arm_model()
    cid = model.add_constraint(0, ELBOW)
    e = model.embedding(0)
    twin = e.constraint(cid).replace(id=cid + 1)
    old = LayerAnimation(model.boundaries, [e.replace(constraints=e.constraints + (twin,))])
    old.set_spacing(0, 0, old.embedding(0).segments[0].spacing)     # other edits go on
    with pytest.raises(AnimationError, match=f"already has constraint"):
        old.add_constraint(0, ELBOW)


def test_trace_and_split_carrying_coincident_constraints_are_refused():
    """The constraints a trace or a split carries into a new embedding meet the same rule."""
    model = upper_arm_model()
    model.set_key_lattice(0, 12, rotated(model.embedding(0), np.pi / 3))
    cid = model.add_constraint(0, ELBOW)
    e = model.embedding(0)
    c = e.constraint(cid)
    # an older file's pair 1/2000 of a cell apart (the solve copes; a new one there is refused)
    twin = c.replace(id=cid + 1, uv=c.uv + [5e-4, 0.0] if c.uv[0] < 0.5 else c.uv - [5e-4, 0.0])
    old = LayerAnimation(model.boundaries, [e.replace(constraints=e.constraints + (twin,))])
    old.evaluate(6)
    before = old.embeddings, old.boundaries
    with pytest.raises(AnimationError, match="already has constraint"):
        old.trace(0, mode="NEW_EMBEDDING")
    with pytest.raises(AnimationError, match="already has constraint"):
        old.split_interval(6, make_end_keys=True)
    assert (old.embeddings, old.boundaries) == before
    old.split_interval(6)                                    # a breakdown carries nothing new
