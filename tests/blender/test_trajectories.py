# SPDX-License-Identifier: GPL-3.0-or-later
"""Constraints and trajectories through the operators (§5.2, Fig. 12–13; issue 10).

The scene is the articulated arm of Fig. 13 (``scenes.articulated_arm``):
the upper arm and the forearm are two embeddings registered pose to pose
from the straight arm (frame 1) onto the arm turned at the shoulder and bent
at the elbow (frame 13); the forearm is the active embedding.  Locations are
drawing-plane points as seen at the current frame.
"""

from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import arm  # noqa: E402  (tools/)
import harness  # noqa: E402  (tests/blender/harness.py)
import scenes  # noqa: E402
from harness import FakeOperator, event as _event  # noqa: E402
from transient_embeddings.core.edits import TRAJECTORY_TOLERANCE  # noqa: E402
from transient_embeddings.grease_pencil import active as gp_active  # noqa: E402
from transient_embeddings.grease_pencil import drawing_io as dio  # noqa: E402
from transient_embeddings.grease_pencil import session, store  # noqa: E402
from transient_embeddings.operators import edit_trajectory as edit_module  # noqa: E402
from transient_embeddings.operators.edit_trajectory import TRANSIENT_OT_edit_trajectory  # noqa: E402
from transient_embeddings.ui import panels  # noqa: E402

LAYER = "Arm"
ELBOW = tuple(arm.joints()[1])

extension = pytest.fixture(scope="module", autouse=True)(scenes.registered_extension)


def gp():
    return bpy.data.objects["GP"]


def model():
    return session.get_model(gp(), LAYER)


def state():
    """The stored data (tokens left out) and every drawing of every layer."""
    obj = gp()
    stored = dict(obj.data[session.PROP]["layers"])
    stored = {k: {f: v for f, v in dict(e).items() if f not in ("token", "baked_token")}
              for k, e in stored.items()}
    stored = {k: {f: (v.to_dict() if hasattr(v, "to_dict") else v) for f, v in e.items()}
              for k, e in stored.items()}
    drawings_ = [(la.name, [(f.frame_number, dio.drawing_fingerprint(f.drawing)) for f in la.frames])
                 for la in obj.data.layers]
    return repr(stored), drawings_


def refused(op, match, **kw):
    before = state()
    with pytest.raises(RuntimeError, match=match):
        op(**kw)
    assert state() == before


@pytest.fixture
def arm_scene():
    obj, upper, fore, n_upper = scenes.articulated_arm(LAYER)
    return SimpleNamespace(upper=upper, fore=fore, n_upper=n_upper)


def elbow_gaps(m, a):
    """Gap at the elbow between the forearm's and the upper arm's bone strokes
    (fractions of the arm's length) in every inbetween, frames 2..12."""
    gaps = []
    for f in range(2, 13):
        U = m.evaluate_embedding(m.embedding(a.upper), 0, f)
        F = m.evaluate_embedding(m.embedding(a.fore), 0, f)
        first = np.arange(a.n_upper)               # the forward strokes (the frame-1 drawing's)
        gaps.append(arm.elbow_gap(U.subset(first), F.subset(first)))
    return np.array(gaps)


def follow_at_the_elbow(a, frame=1):
    bpy.context.scene.frame_set(frame)
    assert gp().transient_state.active_embedding_id == a.fore
    assert bpy.ops.transient.add_constraint(location=ELBOW, follow=True) == {'FINISHED'}
    return model().embedding(a.fore).constraints[-1]


# -- the done-when of issue 10 -------------------------------------------------------------

def test_the_articulated_arm_stays_connected_at_the_elbow(arm_scene):
    free = elbow_gaps(model(), arm_scene)
    c = follow_at_the_elbow(arm_scene)
    m = model()
    leader = m.embedding(arm_scene.upper)
    assert c.leader == (arm_scene.upper, leader.constraints[0].id)
    assert np.allclose(leader.constraint_position(leader.constraints[0], leader.lattice.corners), ELBOW)
    held = elbow_gaps(m, arm_scene)
    print(f"elbow gap / arm length over frames 2..12: without the constraint max {free.max():.4f}, "
          f"with the forearm following the upper arm max {held.max():.2e}")
    assert held.max() <= 0.005
    assert free.max() > 0.05           # without it the forearm drifts off the elbow
    # the output layer shows the model's inbetweens (connected there too)
    bpy.context.scene.frame_set(7)
    out = dio.read_drawing(gp().data.layers[LAYER + " (inbetweens)"].get_frame_at(7).drawing, m.plane)
    assert np.allclose(out.points, m.evaluate(7).points, atol=1e-5)


def test_follow_at_a_later_frame_maps_the_point_back(arm_scene):
    m = model()
    up = m.embedding(arm_scene.upper)
    V, _ = m.lattice_at(up, 0, 7)
    seen = up.lattice.apply(up.lattice.embed(np.array([ELBOW])), V)[0]   # the elbow as seen at 7
    bpy.context.scene.frame_set(7)
    assert bpy.ops.transient.add_constraint(location=tuple(seen), follow=True) == {'FINISHED'}
    m = model()
    lc = m.embedding(arm_scene.upper).constraints[0]
    up = m.embedding(arm_scene.upper)
    assert np.allclose(up.constraint_position(lc, up.lattice.corners), ELBOW, atol=1e-6)
    fc = m.embedding(arm_scene.fore).constraints[0]
    # the follower is where the leader's point is now; the leader's new constraint
    # moved it off its free path by at most the trajectory fit's tolerance
    assert np.allclose(m.constraint_point(arm_scene.fore, fc.id, 7),
                       m.constraint_point(arm_scene.upper, lc.id, 7), atol=1e-9)
    # on the point's free path within the fit's tolerance (the trajectory runs at uniform
    # arc-length speed, so at frame 7 it may be a little ahead of or behind that path's
    # point: the upper arm's lattice ends at the elbow since New Embedding shrinks it)
    tol = TRAJECTORY_TOLERANCE * up.lattice.cell_size
    curve = lc.trajectories[0](np.linspace(0.0, 1.0, 2001))
    assert np.hypot(*(curve - seen).T).min() < 2 * tol
    assert np.hypot(*(m.constraint_point(arm_scene.fore, fc.id, 7) - seen)) < 0.05 * up.lattice.cell_size


def test_follow_refusals_reuse_and_the_finest_leader(arm_scene):
    # at frame 14 only the embedding of the frame-13 drawing is shown: nothing to follow
    bpy.context.scene.frame_set(14)
    gp_active.set_active_embedding(gp(), model(), 14, model().embeddings_at(14)[0][0].id)
    refused(bpy.ops.transient.add_constraint, "no other embedding shown at frame 14 covers",
            location=tuple(arm.joints(*scenes.ARM_POSE)[1]), follow=True)
    bpy.context.scene.frame_set(1)
    gp_active.set_active_embedding(gp(), model(), 1, arm_scene.fore)
    refused(bpy.ops.transient.add_constraint, "outside the lattice of embedding",
            location=(0.0, 0.0), follow=True)       # the shoulder: not in the forearm
    # a coarser embedding over the upper arm's bone also covers the elbow
    scenes.select_strokes(gp(), LAYER, 1, [arm_scene.n_upper - 1])
    gp_active.set_active_embedding(gp(), model(), 1, arm_scene.upper)
    assert bpy.ops.transient.new_embedding(cell_size=0.4) == {'FINISHED'}
    coarse = model().embeddings[-1].id
    # the upper arm already has a constraint at the elbow: the follower reuses it
    gp_active.set_active_embedding(gp(), model(), 1, arm_scene.upper)
    assert bpy.ops.transient.add_constraint(location=ELBOW) == {'FINISHED'}
    gp_active.set_active_embedding(gp(), model(), 1, arm_scene.fore)
    c = follow_at_the_elbow(arm_scene)
    m = model()
    assert c.leader == (arm_scene.upper, 0) and len(m.embedding(arm_scene.upper).constraints) == 1
    assert m.embedding(coarse).lattice.cell_size > m.embedding(arm_scene.upper).lattice.cell_size
    # the panel lists both leaders; set_leader switches to the coarse one and back to none
    layout = draw_constraints_panel()
    leaders = [e for e in layout.log if e[:2] == ("set", "transient.set_leader")]
    assert {v for *_, v in leaders} == {-1, arm_scene.upper, coarse}
    assert bpy.ops.transient.set_leader(leader_id=coarse) == {'FINISHED'}
    m = model()
    assert m.embedding(arm_scene.fore).constraint(c.id).leader[0] == coarse
    assert len(m.embedding(coarse).constraints) == 1        # the leader got a constraint there
    refused(bpy.ops.transient.set_leader, "does not cover constraint", leader_id=99)
    assert bpy.ops.transient.set_leader(leader_id=-1) == {'FINISHED'}
    assert model().embedding(arm_scene.fore).constraint(c.id).leader is None
    bpy.ops.ed.undo_push(message="before")
    before = state()
    assert bpy.ops.transient.set_leader('EXEC_DEFAULT', True, leader_id=arm_scene.upper) == {'FINISHED'}
    assert bpy.ops.ed.undo() == {'FINISHED'}
    assert state() == before


# -- the active constraint ------------------------------------------------------------------

def test_the_active_constraint_is_chosen_per_embedding(arm_scene):
    bpy.context.scene.frame_set(1)
    refused(bpy.ops.transient.reset_trajectory, "has no constraint; add one first")
    for p in (ELBOW, (1.4, 0.0)):
        assert bpy.ops.transient.add_constraint(location=p) == {'FINISHED'}
    obj = gp()
    assert gp_active.active_constraint_id(obj, arm_scene.fore) == 1       # the last one added
    assert bpy.ops.transient.select_constraint(constraint_id=0) == {'FINISHED'}
    assert gp_active.active_constraint_id(obj, arm_scene.fore) == 0
    assert bpy.ops.transient.select_constraint(location=(1.38, 0.01)) == {'FINISHED'}
    assert gp_active.active_constraint_id(obj, arm_scene.fore) == 1
    refused(bpy.ops.transient.select_constraint, "no constraint of embedding", location=(5.0, 5.0))
    # another embedding keeps its own choice
    gp_active.set_active_embedding(obj, model(), 1, arm_scene.upper)
    assert bpy.ops.transient.add_constraint(location=(0.5, 0.0)) == {'FINISHED'}
    assert gp_active.active_constraint_id(obj, arm_scene.fore) == 1
    # removing without an index removes the active one
    gp_active.set_active_embedding(obj, model(), 1, arm_scene.fore)
    assert bpy.ops.transient.remove_constraint() == {'FINISHED'}
    assert [c.id for c in model().embedding(arm_scene.fore).constraints] == [0]


def broken_down(a):
    """The forearm with a constraint at the elbow, the animation split at 7
    (a breakdown), the current frame 9 (segment 1)."""
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.add_constraint(location=ELBOW) == {'FINISHED'}
    assert bpy.ops.transient.split_interval(frame=7) == {'FINISHED'}
    bpy.context.scene.frame_set(9)
    return model().embedding(a.fore).constraints[0]


def test_switching_a_constraint_off_from_the_current_key_on(arm_scene):
    c = broken_down(arm_scene)
    assert c.active == (True, True)
    assert bpy.ops.transient.set_constraint_active(active=False) == {'FINISHED'}
    assert model().embedding(arm_scene.fore).constraint(c.id).active == (True, False)
    bpy.context.scene.frame_set(3)
    assert bpy.ops.transient.set_constraint_active(active=False) == {'FINISHED'}
    assert model().embedding(arm_scene.fore).constraint(c.id).active == (False, False)
    assert bpy.ops.transient.set_constraint_active(active=True) == {'FINISHED'}
    assert model().embedding(arm_scene.fore).constraint(c.id).active == (True, True)


# -- handles ---------------------------------------------------------------------------------

def g1(u, v):
    u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
    return abs(u[0] * v[1] - u[1] * v[0]), float(u @ v)


def test_edit_trajectory_from_a_script_aligned_across_a_breakdown(arm_scene):
    c = broken_down(arm_scene)
    tr = c.trajectories[1]
    handle = tuple(tr.control_points[0, 1] + [0.15, 0.2])
    refused(bpy.ops.transient.edit_trajectory, "nothing to edit")
    refused(bpy.ops.transient.edit_trajectory, "finite", start_handle=(float("nan"), 0.0))
    assert bpy.ops.transient.edit_trajectory(start_handle=handle, aligned=False) == {'FINISHED'}
    free = model().embedding(arm_scene.fore).constraint(c.id)
    assert free.edited == (False, True)
    assert np.allclose(free.trajectories[1].control_points[0, 1], handle)
    assert np.array_equal(free.trajectories[1].start, tr.start) and np.array_equal(free.trajectories[1].end, tr.end)
    assert g1(free.trajectories[0].end_tangent, free.trajectories[1].start_tangent)[0] > 1e-3
    assert bpy.ops.transient.edit_trajectory(start_handle=handle, aligned=True) == {'FINISHED'}
    c = model().embedding(arm_scene.fore).constraint(c.id)
    cross, dot = g1(c.trajectories[0].end_tangent, c.trajectories[1].start_tangent)
    assert cross < 1e-6 and dot > 0
    assert c.edited == (True, True)
    # the inbetweens follow the edited path: the constrained point is on it
    m = model()
    e = m.embedding(arm_scene.fore)
    t = e.segments[1].spacing(10)
    assert np.allclose(m.constraint_point(e.id, c.id, 10), c.trajectories[1](t), atol=1e-9)
    # reset: back to the default path of that segment
    assert bpy.ops.transient.reset_trajectory() == {'FINISHED'}
    assert model().embedding(arm_scene.fore).constraint(c.id).edited == (True, False)


@pytest.fixture
def modal_context(arm_scene, monkeypatch):
    return harness.modal_context(monkeypatch, gp())


def output_at(frame):
    return dio.drawing_fingerprint(gp().data.layers[LAYER + " (inbetweens)"].get_frame_at(frame).drawing)


def test_edit_trajectory_modal_press_drag_release_is_one_edit(arm_scene, modal_context):
    c = broken_down(arm_scene)
    cp = c.trajectories[1].control_points
    op = FakeOperator(TRANSIENT_OT_edit_trajectory, aligned=True, start_handle=(0.0, 0.0), end_handle=(0.0, 0.0))
    op._set.clear()
    assert op.invoke(modal_context, _event('NONE')) == {'RUNNING_MODAL'}
    assert edit_module.preview is not None
    lines, points = edit_module.preview_geometry()
    assert len(lines) == 2 and len(points) == 3             # curve, handles; handles, ends, opposite
    before_out, before = output_at(9), state()
    grab = cp[-1, 2]
    assert op.modal(modal_context, _event('LEFTMOUSE', 'PRESS', grab + (0.01, 0.0))) == {'RUNNING_MODAL'}
    assert op.modal(modal_context, _event('MOUSEMOVE', 'NOTHING', grab + (0.11, -0.1))) == {'RUNNING_MODAL'}
    assert output_at(9) != before_out                         # the inbetweens follow the drag ...
    assert state()[0] == before[0]                            # ... nothing is stored yet
    assert op.modal(modal_context, _event('LEFTMOUSE', 'RELEASE', grab + (0.21, -0.2))) == {'FINISHED'}
    assert edit_module.preview is None
    got = model().embedding(arm_scene.fore).constraint(c.id).trajectories[1].control_points
    assert np.allclose(got[-1, 2], grab + (0.2, -0.2))       # the press's offset from the handle is kept
    assert np.array_equal(got[0, 0], cp[0, 0]) and np.array_equal(got[-1, 3], cp[-1, 3])
    assert np.allclose(op.end_handle, grab + (0.2, -0.2))    # the redo panel repeats it


def test_edit_trajectory_modal_cancel_restores_exactly(arm_scene, modal_context):
    c = broken_down(arm_scene)
    cp = c.trajectories[1].control_points
    before = state()
    for cancel in ('ESC', 'RIGHTMOUSE'):
        op = FakeOperator(TRANSIENT_OT_edit_trajectory, aligned=True, start_handle=(0.0, 0.0),
                          end_handle=(0.0, 0.0))
        op._set.clear()
        op.invoke(modal_context, _event('NONE'))
        op.modal(modal_context, _event('LEFTMOUSE', 'PRESS', cp[0, 1]))
        op.modal(modal_context, _event('MOUSEMOVE', 'NOTHING', cp[0, 1] + (0.3, 0.3)))
        assert state() != before                              # the output shows the drag
        assert op.modal(modal_context, _event(cancel)) == {'CANCELLED'}
        assert state() == before and edit_module.preview is None
    # a press away from both handles starts no drag and says so
    op = FakeOperator(TRANSIENT_OT_edit_trajectory, aligned=True)
    op._set.clear()
    op.invoke(modal_context, _event('NONE'))
    assert op.modal(modal_context, _event('A')) == {'RUNNING_MODAL'} and op.aligned is False
    op.modal(modal_context, _event('LEFTMOUSE', 'PRESS', (9.0, 9.0)))
    assert op.reports and "Press on a handle" in op.reports[-1][1]
    assert op.modal(modal_context, _event('ESC')) == {'CANCELLED'}
    assert state() == before


# -- sketch ----------------------------------------------------------------------------------

def guide_stroke(a, frame=9):
    """A guide layer holding one selected stroke bulging off the forearm's elbow path."""
    c = model().embedding(a.fore).constraints[0]
    e = model().embedding(a.fore)
    tr = c.trajectories[e.segment_at(frame)]
    p0, p1 = tr.start, tr.end
    s = np.linspace(0.0, 1.0, 40)[:, None]
    n = np.array([-(p1 - p0)[1], (p1 - p0)[0]])
    pts = p0 + s * (p1 - p0) + 0.4 * np.sin(np.pi * s) * n + 0.002 * np.sin(40 * s)
    import drawings
    layer = gp().data.layers.new("Guide")
    dio.write_drawing(layer.frames.new(1).drawing, drawings.to_strokes([pts], [np.full(40, 0.01)]))
    gp().data.layers.active = gp().data.layers[LAYER]
    scenes.select_strokes(gp(), "Guide", frame, [0])
    return pts


def test_sketch_trajectory_from_a_guide_stroke(arm_scene):
    broken_down(arm_scene)
    refused(bpy.ops.transient.sketch_trajectory, "no stroke is selected on a guide layer")
    pts = guide_stroke(arm_scene)
    refused(bpy.ops.transient.sketch_trajectory, "layer 'Arm' is animated", layer=LAYER)
    bpy.ops.ed.undo_push(message="before")
    assert bpy.ops.transient.sketch_trajectory('EXEC_DEFAULT', True) == {'FINISHED'}
    c = model().embedding(arm_scene.fore).constraints[0]
    tr = c.trajectories[1]
    assert c.edited == (False, True)
    # the sketch's endpoints are the trajectory's already: the fit runs through its middle
    assert np.allclose(tr(0.5), pts[20], atol=0.03)
    assert gp().data.layers["Guide"].get_frame_at(1).drawing.attributes.domain_size("CURVE") == 0
    assert bpy.ops.ed.undo() == {'FINISHED'}
    assert gp().data.layers["Guide"].get_frame_at(1).drawing.attributes.domain_size("CURVE") == 1
    assert model().embedding(arm_scene.fore).constraints[0].edited == (False, False)
    bpy.context.scene.frame_set(9)
    assert bpy.ops.transient.sketch_trajectory(delete_stroke=False) == {'FINISHED'}
    assert gp().data.layers["Guide"].get_frame_at(1).drawing.attributes.domain_size("CURVE") == 1


def test_sketch_trajectory_deletes_the_guide_stroke_at_its_key_only(arm_scene):
    """A guide drawing instanced at another key (a linked duplicate) keeps its stroke
    there: the key the stroke was taken from gets its own copy first (issue 17)."""
    broken_down(arm_scene)
    guide_stroke(arm_scene)
    gp().data.layers["Guide"].frames.copy(1, 30, instance_drawing=True)
    assert bpy.ops.transient.sketch_trajectory('EXEC_DEFAULT', True) == {'FINISHED'}
    guide = gp().data.layers["Guide"]
    assert guide.get_frame_at(1).drawing.attributes.domain_size("CURVE") == 0
    assert guide.get_frame_at(30).drawing.attributes.domain_size("CURVE") == 1


# -- chains ------------------------------------------------------------------------------------

def ready_to_chain(a, offset):
    """The embedding holding the frame-13 drawing (13 -> 25) shifted by ``offset``,
    a constraint at the elbow of the upper arm, frame 7; returns that embedding's id."""
    obj = gp()
    m = model()
    nxt = [e for e, _ in m.embeddings_starting(13)][0].id
    bpy.context.scene.frame_set(14)
    gp_active.set_active_embedding(obj, m, 14, nxt)
    assert bpy.ops.transient.shift(offset=offset, angle=0.4) == {'FINISHED'}
    bpy.context.scene.frame_set(1)
    gp_active.set_active_embedding(obj, model(), 1, a.upper)
    assert bpy.ops.transient.add_constraint(location=ELBOW) == {'FINISHED'}
    bpy.context.scene.frame_set(7)
    return nxt


def test_chain_constraint_into_the_next_embedding_with_g1(arm_scene):
    nxt = ready_to_chain(arm_scene, (0.3, 0.2))
    bpy.ops.ed.undo_push(message="before")
    before = state()
    assert bpy.ops.transient.chain_constraint('EXEC_DEFAULT', True, use_g1=True) == {'FINISHED'}
    m = model()
    ca = m.embedding(arm_scene.upper).constraints[0]
    [cb] = [c for c in m.embedding(nxt).constraints if c.chain_prev == (arm_scene.upper, ca.id)]
    ta, tb = ca.trajectories[-1], cb.trajectories[0]
    assert np.allclose(ta.end, tb.start, atol=1e-9)
    cross, dot = g1(ta.end_tangent, tb.start_tangent)
    assert cross < 1e-6 and dot > 0
    refused(bpy.ops.transient.chain_constraint, "already chained")
    assert bpy.ops.ed.undo() == {'FINISHED'}
    assert state() == before


def test_trace_into_a_new_embedding_chains_the_constraints(arm_scene):
    m = model()
    last = m.embeddings_at(14)[0][0].id          # the frame-13 drawing's embedding, 13 -> 25
    bpy.context.scene.frame_set(14)
    gp_active.set_active_embedding(gp(), m, 14, last)
    bent_elbow = tuple(arm.joints(*scenes.ARM_POSE)[1])
    assert bpy.ops.transient.add_constraint(location=bent_elbow) == {'FINISHED'}
    assert bpy.ops.transient.trace(mode='NEW_EMBEDDING') == {'FINISHED'}
    m = model()
    [new] = [e for e, _ in m.embeddings_starting(25)]
    [chained] = new.constraints
    assert chained.chain_prev == (last, 0)
    assert np.allclose(new.constraint_position(chained, new.lattice.corners),
                       m.embedding(last).constraints[0].trajectories[-1].end, atol=1e-9)


# -- move, panel ---------------------------------------------------------------------------------

def test_move_constraint_at_the_current_frame(arm_scene):
    c = broken_down(arm_scene)
    m = model()
    e = m.embedding(arm_scene.fore)
    V, _ = m.lattice_at(e, 1, 9)
    target = e.lattice.apply(e.lattice.embed(np.array([[1.3, 0.0]])), V)[0]
    assert bpy.ops.transient.move_constraint(location=tuple(target)) == {'FINISHED'}
    e = model().embedding(arm_scene.fore)
    # the point seen there at frame 9 (before the move) is the one constrained now
    assert np.allclose(e.constraint_position(e.constraint(c.id), e.lattice.corners), (1.3, 0.0), atol=1e-6)
    refused(bpy.ops.transient.move_constraint, "outside the lattice", location=(9.0, 9.0))


def draw_constraints_panel():
    import test_ui  # noqa: F401  (its FakeLayout checks every call against Blender's RNA)
    layout = test_ui.FakeLayout()
    panels.VIEW3D_PT_transient_constraints.draw(SimpleNamespace(layout=layout), bpy.context)
    return layout


def test_constraints_panel(arm_scene):
    bpy.context.scene.frame_set(1)
    layout = draw_constraints_panel()
    assert "No constraint" in layout.labels()
    follow_at_the_elbow(arm_scene)
    layout = draw_constraints_panel()
    ops = layout.operators()
    for name in ("select_constraint", "remove_constraint", "add_constraint", "set_leader",
                 "set_constraint_active", "move_constraint", "edit_trajectory", "reset_trajectory",
                 "sketch_trajectory", "chain_constraint"):
        assert "transient." + name in ops, name
    assert ("set", "transient.set_leader", "leader_id", arm_scene.upper) in layout.log
    gp_active.set_active_embedding(gp(), model(), 1, arm_scene.upper)
    assert any(t.startswith("Leads embedding") for t in draw_constraints_panel().labels())


def test_chain_constraint_at_a_breakdown_aligns_g1(arm_scene):
    c = broken_down(arm_scene)
    bpy.context.scene.frame_set(3)                       # segment 0: the next key is the breakdown at 7
    tr = c.trajectories[0]
    assert bpy.ops.transient.edit_trajectory(end_handle=tuple(tr.control_points[-1, 2] + (0.1, 0.2)),
                                             aligned=False) == {'FINISHED'}
    refused(bpy.ops.transient.chain_constraint, "already goes on across the breakdown at frame 7",
            use_g1=False)
    assert bpy.ops.transient.chain_constraint(use_g1=True) == {'FINISHED'}
    c = model().embedding(arm_scene.fore).constraint(c.id)
    cross, dot = g1(c.trajectories[0].end_tangent, c.trajectories[1].start_tangent)
    assert cross < 1e-6 and dot > 0


OFFSCREEN_SCRIPT = r"""
import scenes
from transient_embeddings.operators import edit_trajectory as edit_module
obj, upper, fore, n_upper = scenes.articulated_arm("Arm")
bpy.ops.transient.add_constraint(location=(1.0, 0.0))
m = session.get_model(obj, "Arm")
e = m.embedding(fore)
cp = np.array(e.constraints[0].trajectories[0].control_points)
cp[0, 1] += (0.2, 0.3)
edit_module.preview = {"object": obj.name, "layer": "Arm", "plane": m.plane, "cp": cp, "others": [],
                       "color": (0.9, 0.1, 0.1), "drag": None}
lines, points = edit_module.preview_geometry()
px = render(lines, points, 96, fill=1.6)
drawn = px[px[:, 3] > 0.05]
red = drawn[(drawn[:, 0] > 2 * drawn[:, 1]) & (drawn[:, 0] > 2 * drawn[:, 2])]
white = drawn[np.all(drawn[:, :3] > 0.85, axis=1)]
print("PIXELS", len(drawn), len(red), len(white))
"""


def test_edit_trajectory_draws_its_curve_and_handles_offscreen(tmp_path):
    """The modal's own drawing (curve in the embedding's colour, white handles)
    through the real gpu path, in a separate process (``gpu.init()``, bpy 5.3)."""
    drawn, red, white = harness.run_offscreen(OFFSCREEN_SCRIPT, tmp_path)
    assert drawn > 200 and red > 100 and white > 50     # 509, 205, 148 when written


def test_a_file_saved_before_edited_flags_loads(arm_scene, tmp_path):
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.add_constraint(location=ELBOW) == {'FINISHED'}
    layers = gp().data[session.PROP]["layers"]
    for key in layers.keys():
        for e in harness.unpack_stored_model(layers[key])["embeddings"]:   # as 0.3 stored it
            for c in e["constraints"]:
                del c["edited"]                       # what an earlier version stored
    path = str(tmp_path / "old.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    store.invalidate(gp().data)
    c = model().embedding(arm_scene.fore).constraints[0]
    assert c.edited == (False,)
    bpy.context.scene.frame_set(7)
    assert bpy.ops.transient.edit_trajectory(start_handle=(1.2, 0.3)) == {'FINISHED'}
    assert model().embedding(arm_scene.fore).constraints[0].edited == (True,)


# -- C1 timing across keys (issue 29) ----------------------------------------------------------

def chain_speeds(m, a, b, k):
    """Arc length per frame of the chained point one frame before and after the key ``k``."""
    p = [m.constraint_point(*a, k - 1), m.constraint_point(*b, k), m.constraint_point(*b, k + 1)]
    return float(np.hypot(*(p[1] - p[0]))), float(np.hypot(*(p[2] - p[1])))


def test_chain_with_match_speed_toggle_retime_undo_reload(arm_scene, tmp_path):
    obj = gp()
    nxt = ready_to_chain(arm_scene, (1.2, 0.6))
    assert bpy.ops.transient.chain_constraint('EXEC_DEFAULT', True, use_g1=True, match_speed=True) \
        == {'FINISHED'}
    m = model()
    ca = m.embedding(arm_scene.upper).constraints[0]
    [cb] = [c for c in m.embedding(nxt).constraints if c.chain_prev == (arm_scene.upper, ca.id)]
    a, b = (arm_scene.upper, ca.id), (nxt, cb.id)
    assert cb.match_speed
    v0, v1 = chain_speeds(m, a, b, 13)
    assert abs(v0 - v1) <= 0.05 * max(v0, v1), (v0, v1)
    stored = [(e.id, e.segments[-1].spacing if e.id == a[0] else e.segments[0].spacing)
              for e in (m.embedding(a[0]), m.embedding(b[0]))]
    # off at the chain's key: the stored charts time it again, exactly
    bpy.context.scene.frame_set(13)
    gp_active.set_active_embedding(obj, m, 13, nxt)
    bpy.ops.ed.undo_push(message="matched")
    matched = state()
    assert bpy.ops.transient.match_speed('EXEC_DEFAULT', True, enable=False) == {'FINISHED'}
    m = model()
    assert not m.embedding(nxt).constraint(cb.id).match_speed
    for eid, chart in stored:
        e = m.embedding(eid)
        s = e.n_segments - 1 if eid == a[0] else 0
        assert m.timing(e, s) == chart == e.segments[s].spacing
    assert bpy.ops.ed.undo() == {'FINISHED'}
    assert state() == matched and model().embedding(nxt).constraint(cb.id).match_speed
    # a retime (the key moved) keeps the speeds matched
    assert bpy.ops.transient.move_boundary(frame=13, new_frame=15) == {'FINISHED'}
    v0, v1 = chain_speeds(model(), a, b, 15)
    assert abs(v0 - v1) <= 0.05 * max(v0, v1), (v0, v1)
    path = str(tmp_path / "matched.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    m = model()
    assert m.embedding(nxt).constraint(cb.id).match_speed
    assert chain_speeds(m, a, b, 15) == (v0, v1)


def test_match_speed_refuses_off_a_key_and_unchained(arm_scene):
    bpy.context.scene.frame_set(1)
    gp_active.set_active_embedding(gp(), model(), 1, arm_scene.upper)
    assert bpy.ops.transient.add_constraint(location=ELBOW) == {'FINISHED'}
    refused(bpy.ops.transient.match_speed, "not chained")
    bpy.context.scene.frame_set(4)
    refused(bpy.ops.transient.match_speed, "not a key")
