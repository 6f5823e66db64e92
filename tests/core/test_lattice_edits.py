# SPDX-License-Identifier: GPL-3.0-or-later
"""Lattice edits after a lattice is built (§6 "Strokes & lattices", SPEC F1):
cells added, removed and filled with a brush, the cell size changed, hidden embeddings."""

import numpy as np
import pytest

import drawings
from transient_embeddings.core import grid
from transient_embeddings.core.animation import LayerAnimation
from transient_embeddings.core.errors import AnimationError

H = 0.25


def bent(e, bend=0.4, dx=0.6, angle=0.3):
    """Key corners: the rest corners turned, bent and moved (a smooth deformation)."""
    V = e.lattice.corners
    c = V.mean(axis=0)
    ca, sa = np.cos(angle), np.sin(angle)
    W = (V - c) @ np.array([[ca, -sa], [sa, ca]]).T
    W[:, 1] += bend * W[:, 0] ** 2
    return W + c + [dx, 0.2]


def animated():
    """A ball moved, turned and bent from frame 1 to 13, with a breakdown at 7 holding its
    own strokes and an end key holding strokes (backward strokes) — every key carries strokes."""
    ball = drawings.rough_ball((0.0, 0.0), 0.5, seed=0)
    m = LayerAnimation.from_key_drawings({1: ball}, end_frame=13, cell_size=H)
    e = m.embeddings[0]
    m.set_key_lattice(e.id, 13, bent(e))
    m.split_interval(7)
    e = m.embeddings[0]
    carried = e.lattice.apply(e.lattice.embed(ball.points), e.keys[-1].V)
    m.set_key_strokes(e.id, 13, drawings.restroke(ball.with_points(carried), seed=3, jitter=0.004,
                                                  split_prob=0.0))
    return m


def hausdorff(a, b):
    from scipy.spatial import cKDTree
    return max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max())


def frames(m):
    return range(m.boundaries[0], m.boundaries[-1])


def test_added_cells_keep_the_key_deformations_and_accept_a_constraint():
    m = animated()
    e = m.embeddings[0]
    far = e.lattice.corners.max(axis=0) + [0.6, 0.0]          # right of the lattice
    with pytest.raises(AnimationError, match=r"transient\.edit_cells"):
        m.add_constraint(e.id, far)
    before = {f: m.evaluate(f).points for f in frames(m)}
    cells = m.brush_cells(e.id, [far], 0.1)
    added = m.edit_cells(e.id, "ADD", cells)
    new = m.embeddings[0]
    assert added >= len(cells) and new.lattice.is_connected()
    K = e.lattice.n_corners
    # old corners keep their positions at every key; the old cells are a prefix
    assert np.array_equal(new.lattice.cells[:e.lattice.n_cells], e.lattice.cells)
    for k0, k1 in zip(e.keys, new.keys):
        assert np.array_equal(k1.V[:K], k0.V)
        assert np.all(np.isfinite(k1.V))
    # new corners next to old cells follow the nearest cell's map: no fold in the new cells
    for k in new.keys:
        assert np.all(new.lattice.triangle_areas(k.V)[2 * e.lattice.n_cells:] > 0)
    cid = m.add_constraint(new.id, far)
    assert cid == 0
    c = m.embeddings[0].constraints[0]
    assert np.allclose(m.embeddings[0].constraint_position(c, new.lattice.corners), far)
    # strokes still show everywhere, close to what they were (ARAP is global: not identical)
    for f in frames(m):
        assert m.evaluate(f).n_points == len(before[f])


@pytest.mark.parametrize("radius", [0.3, 1.0])
def test_a_large_brush_continues_the_bend_without_folding(radius):
    # new corners placed by the ARAP solve with the old corners held: a brush four
    # cells wide beside the bent end-key lattice gives cells of at least half their
    # rest area (taken from the nearest cell alone, they fold: area < 0)
    m = animated()
    e = m.embeddings[0]
    far = e.lattice.corners.max(axis=0) + [radius + 0.05, 0.0]
    m.edit_cells(e.id, "ADD", m.brush_cells(e.id, [far, far + [0.0, -0.6]], radius))
    new = m.embeddings[0]
    for k0, k in zip(e.keys, new.keys):
        assert np.array_equal(k.V[:e.lattice.n_corners], k0.V)
        areas = new.lattice.triangle_areas(k.V)[2 * e.lattice.n_cells:]
        assert areas.min() > 0.5 * (0.5 * H * H)


def test_add_refuses_cells_already_there_and_bad_input():
    m = animated()
    e = m.embeddings[0]
    inside = e.lattice.cell_centers()[0]
    with pytest.raises(AnimationError, match="already"):
        m.edit_cells(e.id, "ADD", m.brush_cells(e.id, [inside], 0.0))
    with pytest.raises(AnimationError, match="mode"):
        m.edit_cells(e.id, "PAINT", [[0, 0]])
    with pytest.raises(AnimationError, match="radius"):
        m.brush_cells(e.id, [inside], -1.0)
    with pytest.raises(AnimationError, match="finite"):
        m.brush_cells(e.id, [[np.nan, 0.0]], 0.1)
    assert m.embeddings[0] is e


def test_remove_refuses_cells_carrying_strokes_at_any_key():
    m = animated()
    e = m.embeddings[0]
    stroke_point = e.keys[0].strokes.points[0]
    with pytest.raises(AnimationError, match="carry strokes"):
        m.edit_cells(e.id, "REMOVE", m.brush_cells(e.id, [stroke_point], 0.0))
    assert m.embeddings[0] is e
    # a cell crossed only by an end-key stroke (taken back to rest) is refused too
    from transient_embeddings.core.lattice_edits import _stroke_cells
    end = e.keys[-1]
    rest = e.lattice.apply(e.lattice.embed_deformed(end.strokes.points, end.V, offsets=end.strokes.offsets))
    rows = e.lattice.embed(rest).cell
    assert _stroke_cells(e)[rows].all()


def test_remove_then_add_back_and_fill():
    m = animated()
    e = m.embeddings[0]
    # an empty margin cell: no stroke crosses it
    from transient_embeddings.core.lattice_edits import _stroke_cells
    free = np.flatnonzero(~_stroke_cells(e))
    assert len(free)
    # pick a free cell whose removal keeps the lattice connected
    for row in free:
        try:
            e.lattice.without_cells([row])
        except Exception:  # noqa: BLE001 - a cut cell: try the next
            continue
        break
    ij = e.lattice.cells[row]
    assert m.edit_cells(e.id, "REMOVE", [ij]) == 1
    r = m.embeddings[0]
    assert r.lattice.n_cells == e.lattice.n_cells - 1 and r.lattice.find_cells([ij])[0] == -1
    # corners kept their key positions
    _, cmap = e.lattice.without_cells([row])
    for k0, k1 in zip(e.keys, r.keys):
        assert np.array_equal(k1.V, k0.V[cmap])
    for f in frames(m):
        assert np.all(np.isfinite(m.evaluate(f).points))
    # FILL under the brush: the removed cell comes back when it became a hole
    lat = r.lattice
    if ij.tolist() in grid.hole_cells(lat.cells).tolist():
        assert m.edit_cells(e.id, "FILL", [ij]) == 1
    else:
        with pytest.raises(AnimationError, match="hole"):
            m.edit_cells(e.id, "FILL", [ij])
        assert m.embeddings[0].lattice is lat


def test_fill_fills_the_hole_under_the_brush():
    ring = [[(i + 0.5) * H, (j + 0.5) * H] for i in range(4) for j in range(4)
            if not (1 <= i <= 2 and 1 <= j <= 2)]
    from transient_embeddings.core.strokes import Strokes
    dots = Strokes.from_polylines([[p] for p in ring])
    m = LayerAnimation.from_key_drawings({1: dots}, end_frame=9, cell_size=H)
    e = m.embeddings[0]
    # from_strokes fills holes: make one by hand, then fill it back
    centre = [[1.5 * H, 1.5 * H]]
    m.edit_cells(e.id, "REMOVE", m.brush_cells(e.id, centre, 0.0))
    assert m.embeddings[0].lattice.n_cells == e.lattice.n_cells - 1
    assert m.edit_cells(e.id, "FILL", m.brush_cells(e.id, centre, 0.0)) == 1


def test_remove_refuses_splitting_the_lattice_and_constraint_cells():
    from transient_embeddings.core.strokes import Strokes
    dots = Strokes.from_polylines([[(0.1, 0.1)], [(2 * H + 0.1, 0.1)]])
    m = LayerAnimation.from_key_drawings({1: dots}, end_frame=9, cell_size=H)
    e = m.embeddings[0]
    bridge = (H + 0.1, 0.1)
    if e.lattice.embed([bridge]).outside[0]:
        pytest.skip("the builder joined the dots another way")
    with pytest.raises(AnimationError, match="split the lattice"):
        m.edit_cells(e.id, "REMOVE", m.brush_cells(e.id, [bridge], 0.0))
    m.add_constraint(e.id, bridge)
    with pytest.raises(AnimationError, match="constraint"):
        m.edit_cells(e.id, "REMOVE", m.brush_cells(e.id, [bridge], 0.0))


@pytest.mark.parametrize("new_size", [H / 2, 2 * H, 0.3])
def test_set_cell_size_keeps_the_inbetweens_within_half_a_cell(new_size):
    m = animated()
    e = m.embeddings[0]
    cid = m.add_constraint(e.id, e.keys[0].strokes.points[5])
    before = {f: m.evaluate(f).points for f in frames(m)}
    m.set_cell_size(e.id, new_size)
    new = m.embeddings[0]
    assert new.lattice.cell_size == new_size and new.lattice.is_connected()
    assert np.array_equal(new.lattice.origin, e.lattice.origin)
    # every start stroke segment is covered, constraint kept
    assert new.lattice.embed(new.keys[0].strokes.points).n_outside == 0
    assert new.constraint(cid) is not None
    # A key whose strokes were an exact copy of the carried forward strokes (the
    # breakdown of a split) is a near copy in the new lattice: both sets then show,
    # cross-faded, so the inbetweens are compared as point sets (both ways).
    bound = 0.5 * max(new_size, H)
    worst = max(hausdorff(m.evaluate(f).points, before[f]) for f in frames(m))
    assert worst <= bound, (worst, bound)
    # the key frames themselves show the key strokes exactly
    assert np.allclose(m.evaluate(1).points, e.keys[0].strokes.points, atol=1e-9)


def test_set_cell_size_refuses_bad_sizes():
    m = animated()
    e = m.embeddings[0]
    for bad in (0.0, -1.0, np.nan, "big", H):
        with pytest.raises(AnimationError):
            m.set_cell_size(e.id, bad)
    assert m.embeddings[0] is e


def test_rest_location_inverts_the_lattice_at_a_frame():
    m = animated()
    e = m.embeddings[0]
    p = e.lattice.cell_centers()[3]
    V, _ = m.lattice_at(e, 0, 4)
    seen = e.lattice.apply(e.lattice.embed(p[None]), V)[0]
    assert np.allclose(m.rest_location(e.id, seen, 4), p, atol=1e-9)
    assert np.array_equal(m.rest_location(e.id, p, 1), p)
    with pytest.raises(AnimationError, match="not shown"):
        m.rest_location(e.id, p, 40)


def test_evaluate_leaves_hidden_embeddings_out():
    a = drawings.rough_ball((0.0, 0.0), 0.5, seed=0)
    b = drawings.rough_ball((2.0, 0.0), 0.5, seed=1)
    m = LayerAnimation.from_key_drawings({1: a}, end_frame=9, cell_size=H)
    eb = m.add_embedding(1, b, H)
    full = m.evaluate(4)
    only_a = m.evaluate(4, hidden={eb})
    assert only_a.n_points == a.n_points
    assert np.array_equal(only_a.points, full.points[:a.n_points])
    assert m.evaluate(4, hidden=()).equals(full)


def test_the_output_holds_the_last_key_from_the_end_on():
    """Issue 21 §3: what the output shows after bn is the last key, as the source holds it."""
    a = drawings.rough_ball((0.0, 0.0), 0.5, seed=0)
    b = drawings.rough_ball((1.0, 0.3), 0.5, seed=1)
    m = LayerAnimation.from_key_drawings({1: a, 13: b}, end_frame=25, cell_size=H)
    assert m.boundaries == (1, 13, 25)
    assert [m.shown_frame(f) for f in (0, 1, 12.5, 24, 25, 1000)] == [0, 1, 12.5, 24, 13, 13]
    assert m.evaluate(25).n_strokes == 0
    assert m.evaluate_shown(1000).equals(m.evaluate(13))
    assert m.evaluate_shown(0).n_strokes == 0
    assert m.evaluate_shown(7).equals(m.evaluate(7))


def test_new_embedding_shrinks_the_lattice_it_separates_strokes_from():
    """Issue 22 §2: after the forearm is separated, the upper arm's lattice no
    longer reaches it; the upper arm keeps its motion and the cells added with
    Edit Cells."""
    import arm
    strokes, n_upper = arm.arm_pose()
    m = LayerAnimation.from_key_drawings({0: strokes}, end_frame=12, cell_size=0.1)
    e = m.embeddings[0]
    m.set_key_lattice(e.id, 12, bent(e, bend=0.1, dx=0.2, angle=0.4))
    above = np.array([0.3, e.lattice.corners[:, 1].max() + 0.15])      # an added patch over the upper arm
    m.edit_cells(e.id, "ADD", m.brush_cells(e.id, [above], 0.05))
    e = m.embeddings[0]
    hand = strokes.subset([strokes.n_strokes - 1]).points[-1:]            # the forearm's far end
    assert not e.lattice.embed(hand).outside[0]
    V12 = e.lattice.apply(e.lattice.embed(strokes.subset(np.arange(n_upper)).points), e.keys[-1].V)
    fore = m.separate_strokes(e.id, np.arange(n_upper, strokes.n_strokes))
    up = m.embedding(e.id)
    assert up.lattice.n_cells < e.lattice.n_cells
    assert up.lattice.embed(hand).outside[0]                                # no longer reaching the hand
    assert not up.lattice.embed(above[None]).outside[0]                     # the artist's cells stay
    assert up.lattice.embed(up.keys[0].strokes.points).outside.sum() == 0
    # its motion: the upper arm's strokes go where they went at the end key
    carried = up.lattice.apply(up.lattice.embed(up.keys[0].strokes.points), up.keys[-1].V)
    assert np.abs(carried - V12).max() < 1e-9
    assert m.embedding(fore).lattice.embed(hand).outside[0] == False        # noqa: E712
