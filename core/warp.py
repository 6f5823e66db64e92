# SPDX-License-Identifier: GPL-3.0-or-later
"""The shift of shift-and-trace (§4.1): similarities and an interactive ARAP lattice warp.

§4.1 lets "any combination of tools" produce the target transformation T*
of an embedding's next key lattice; the paper implements translation,
rotation and scaling, and "an ARAP deformation tool similar to the Warp
tool in TVPaint Animation". This module is that tool's engine (SPEC F3):

- :func:`similarity` — the linear steps (move, turn, scale about a centre);
- :func:`arap_deform` — the as-rigid-as-possible deformation of a
  triangulated lattice under point constraints: the local/global iteration
  of Sorkine & Alexa 2007 over the lattice triangles, whose global step is
  the area-weighted KKT system of :class:`.arap.ARAPFactor` (the same
  Lagrange formulation as the interpolation, Appendix A) factorized once
  per constraint set, and whose local step is the closed-form best rotation
  of each triangle;
- :class:`LatticeWarp` — the state of one warp, TVPaint-like: dragging a
  point of the lattice pins it to the mouse, points dragged before stay
  pinned where they were left, the lattice follows as rigidly as possible
  (one pin: a translation; two or more: it bends);
- :class:`WarpPreview` — what the lattice being warped carries, drawn by
  the tool while dragging: the strokes at the next key and a few
  inbetweens (the gliding registration itself is
  :class:`.registration.Glide`).

``transient.warp_lattice`` drives :class:`LatticeWarp` from mouse events
and its ``execute`` replays the recorded steps, so the modal tool and a
script give the same lattice bit for bit. No ``bpy`` here.

Example
-------
>>> from transient_embeddings.core.lattice import Lattice
>>> lat = Lattice([(i, j) for i in range(4) for j in range(3)], 0.1)
>>> warp = LatticeWarp(lat, lat.corners)
>>> warp.drag((0.05, 0.05), (0.15, 0.05))     # one pin: the lattice translates
True
>>> bool(np.allclose(warp.V, lat.corners + (0.1, 0.0)))
True
"""

import numpy as np

from .arap import ARAPFactor, BilinearConstraints, triangle_areas
from .bilinear import bilinear_weights
from .errors import InterpolationError

#: Local/global iterations at most per solve, and the convergence threshold:
#: the largest corner move of an iteration relative to the lattice's largest
#: coordinate magnitude (at least 1).
MAX_ITERATIONS = 100
TOLERANCE = 1e-10
#: Iterations per mouse move while dragging (warm-started from the last move).
INTERACTIVE_ITERATIONS = 10
#: A click this close to a pin (in cell sizes) drags that pin again.
PIN_PICK = 0.3


def similarity(V, offset=(0.0, 0.0), angle=0.0, scale=(1.0, 1.0), center=None):
    """Corners scaled and turned about a centre, then moved (§4.1's linear tools).

    Parameters
    ----------
    V : (K, 2) array_like of float
        Lattice corners.
    offset : (2,) array_like of float
        Translation applied last.
    angle : float
        Rotation in radians, counter-clockwise in the drawing plane.
    scale : (2,) array_like of float
        Scale along u and v (before the rotation).
    center : (2,) array_like of float, optional
        Fixed point of the scale and rotation (default: the mean of ``V``).

    Returns
    -------
    (K, 2) float64
        ``((V - c) * scale) @ R(angle).T + c + offset``.
    """
    V = np.asarray(V, dtype=np.float64)
    c = V.mean(axis=0) if center is None else np.asarray(center, dtype=np.float64)
    co, si = np.cos(angle), np.sin(angle)
    R = np.array([[co, -si], [si, co]])
    return ((V - c) * np.asarray(scale, dtype=np.float64)) @ R.T + c + np.asarray(offset, dtype=np.float64)


def arap_deform(triangles, weights, V_rest, constraints, targets, factor=None, V_init=None,
                max_iterations=MAX_ITERATIONS, tolerance=TOLERANCE):
    """ARAP deformation of a triangulated lattice under point constraints.

    Minimizes ``sum_j w_j || P_j V - R_j P_j V_rest ||^2`` over the corners V
    and one rotation R_j per triangle (``P_j`` centres the triangle's corners),
    subject to ``C V = targets`` for the constraint rows C: alternately the
    best rotations for the current V (local step, closed form) and the best V
    for those rotations (global step, one solve of the factorized KKT
    system). Stops after ``max_iterations`` or when no corner moves more than
    ``tolerance`` times the lattice's extent.

    Parameters
    ----------
    triangles : (T, 3) array_like of int
    weights : (T,) array_like of float
        Positive triangle weights (the rest areas in :class:`LatticeWarp`).
    V_rest : (K, 2) array_like of float
        Shape to stay close to (the lattice at the start of the drag).
    constraints : BilinearConstraints
        M points of the lattice (cell, bilinear uv) to hold.
    targets : (M, 2) array_like of float
        Where the constrained points go.
    factor : ARAPFactor, optional
        The factorization of these triangles, weights and constraints
        (returned by an earlier call; reused, not checked).
    V_init : (K, 2) array_like of float, optional
        Starting corners (default: the global solve with every R_j = I).
    max_iterations : int
    tolerance : float

    Returns
    -------
    V : (K, 2) float64
        Deformed corners; ``C V = targets`` to solver precision.
    factor : ARAPFactor
        The factorization used (pass it back for the next call).

    Raises
    ------
    InterpolationError
        The constraints cannot all be met (e.g. more than four in one cell)
        or the solve produced non-finite values.
    """
    tri = np.asarray(triangles, dtype=np.int64)
    V_rest = np.asarray(V_rest, dtype=np.float64)
    K = len(V_rest)
    if factor is None:
        factor = ARAPFactor(tri, weights, constraints, n_corners=K)
    D = factor.C @ V_rest                         # mean rows of untouched pieces: stay
    D[:factor.n_constraints] = np.asarray(targets, dtype=np.float64)
    rest = V_rest[tri]
    rest = rest - rest.mean(axis=1, keepdims=True)      # (T, 3, 2) centred rest triangles
    w = factor.weights
    flat = tri.ravel()
    scale = max(float(np.abs(V_rest).max()), 1.0)

    def solve(rot_cos, rot_sin):
        g = np.empty_like(rest)
        g[..., 0] = rot_cos[:, None] * rest[..., 0] - rot_sin[:, None] * rest[..., 1]
        g[..., 1] = rot_sin[:, None] * rest[..., 0] + rot_cos[:, None] * rest[..., 1]
        g *= w[:, None, None]
        b = np.stack([np.bincount(flat, g[..., 0].ravel(), minlength=K),
                      np.bincount(flat, g[..., 1].ravel(), minlength=K)], axis=1)
        return factor.solve(b, D)

    T = len(tri)
    V = solve(np.ones(T), np.zeros(T)) if V_init is None else np.array(V_init, dtype=np.float64)
    for _ in range(max_iterations):
        cur = V[tri]
        cur = cur - cur.mean(axis=1, keepdims=True)
        a = np.einsum("tkd,tkd->t", rest, cur)
        b = np.einsum("tk,tk->t", rest[..., 0], cur[..., 1]) - np.einsum("tk,tk->t", rest[..., 1], cur[..., 0])
        r = np.hypot(a, b)
        ok = r > 1e-300
        co = np.where(ok, a / np.where(ok, r, 1.0), 1.0)
        si = np.where(ok, b / np.where(ok, r, 1.0), 0.0)
        V_new = solve(co, si)
        moved = float(np.abs(V_new - V).max())
        V = V_new
        if moved <= tolerance * scale:
            break
    return V, factor


class LatticeWarp:
    """A key lattice being shifted and warped (§4.1, the TVPaint-like Warp tool).

    Affine steps (:meth:`apply_affine`) move the whole lattice and its pins;
    a drag (:meth:`begin_drag`, :meth:`drag_to` per mouse move,
    :meth:`end_drag`) pins the lattice point under the mouse and deforms the
    lattice by :func:`arap_deform` relative to its shape at the start of the
    drag, holding every earlier pin. Drags are factorized once (at
    :meth:`begin_drag`); mouse moves are warm-started
    :data:`INTERACTIVE_ITERATIONS`-step solves, and the final corners are
    solved from the drag's start so they do not depend on the mouse path.

    Parameters
    ----------
    lattice : core.lattice.Lattice
        The embedding's lattice (topology and rest corners).
    V : (K, 2) float64
        The key's corners at the start.

    Attributes
    ----------
    V : (K, 2) float64
        Current corners.
    pins : list of (cell, (2,) uv, (2,) target)
        Points dragged so far and where they were left.
    """

    def __init__(self, lattice, V):
        self.lattice = lattice
        self.V0 = np.array(V, dtype=np.float64)
        self.V = self.V0.copy()
        self.pins = []
        self.weights = triangle_areas(lattice.triangles, lattice.corners)
        self._drag = None

    @property
    def center(self):
        return self.V.mean(axis=0)

    # -- affine steps -----------------------------------------------------------
    def affine(self, offset=(0.0, 0.0), angle=0.0, scale=(1.0, 1.0), center=None):
        """Corners after a similarity about ``center`` (default the lattice centre); pure."""
        return similarity(self.V, offset, angle, scale, self.center if center is None else center)

    def apply_affine(self, offset=(0.0, 0.0), angle=0.0, scale=(1.0, 1.0), center=None):
        """Apply a similarity to the lattice; pins move with it."""
        c = self.center if center is None else np.asarray(center, dtype=np.float64)
        self.V = similarity(self.V, offset, angle, scale, c)
        self.pins = [(cell, uv, similarity(t[None], offset, angle, scale, c)[0])
                     for cell, uv, t in self.pins]
        return self.V

    # -- drags --------------------------------------------------------------------
    def locate(self, point):
        """(cell, uv) of a drawing-plane point in the current lattice, or None outside it."""
        emb = self.lattice.embed_deformed(np.asarray(point, dtype=np.float64).reshape(1, 2), self.V)
        if emb.outside[0]:
            return None
        return int(emb.cell[0]), np.array(emb.uv[0], dtype=np.float64)

    def begin_drag(self, point):
        """Start dragging the lattice point under ``point``; False when outside.

        A point within :data:`PIN_PICK` cells of a pin picks that pin up (it is
        dragged again instead of being pinned twice). Raises InterpolationError
        when the point cannot be pinned together with the earlier pins (e.g.
        five in one cell).
        """
        point = np.asarray(point, dtype=np.float64).reshape(2)
        kept, hit, picked = self.pins, None, None
        if self.pins:
            d = [float(np.hypot(*(point - t))) for _, _, t in self.pins]
            j = int(np.argmin(d))
            if d[j] <= PIN_PICK * self.lattice.cell_size:
                kept = self.pins[:j] + self.pins[j + 1:]
                hit, picked = self.pins[j][:2], (j, self.pins[j])
        if hit is None:
            hit = self.locate(point)
        if hit is None:
            return False
        cell, uv = hit
        pins = kept + [(cell, uv, None)]
        cons = BilinearConstraints.from_cells(self.lattice.cell_corners,
                                              [p[0] for p in pins], [p[1] for p in pins])
        factor = ARAPFactor(self.lattice.triangles, self.weights, cons, n_corners=self.lattice.n_corners)
        start = cons.positions(self.V)[-1]
        self.pins = kept
        self._drag = {"cell": cell, "uv": uv, "start": start, "picked": picked, "factor": factor,
                      "cons": cons, "V_rest": self.V.copy(), "V": self.V.copy()}
        return True

    @property
    def dragging(self):
        return self._drag is not None

    def drag_to(self, target, warm=True):
        """Corners with the dragged point at ``target`` (earlier pins held); pure
        except for the warm start kept for the next call."""
        d = self._drag
        if d is None:
            raise InterpolationError("no drag in progress")
        targets = np.array([p[2] for p in self.pins] + [np.asarray(target, dtype=np.float64)])
        V, _ = arap_deform(self.lattice.triangles, self.weights, d["V_rest"], d["cons"], targets,
                           factor=d["factor"], V_init=d["V"] if warm else None,
                           max_iterations=INTERACTIVE_ITERATIONS if warm else MAX_ITERATIONS)
        if warm:
            d["V"] = V
        return V

    def end_drag(self, target):
        """Finish the drag at ``target`` (solved from the drag's start, so the result
        does not depend on the mouse path); the point stays pinned there."""
        V = self.drag_to(target, warm=False)
        d = self._drag
        self.pins.append((d["cell"], d["uv"], np.asarray(target, dtype=np.float64).copy()))
        self.V = V
        self._drag = None
        return V

    def cancel_drag(self):
        """Drop the drag in progress; a pin it picked up goes back where it was."""
        d = self._drag
        if d is not None and d.get("picked") is not None:
            self.pins.insert(d["picked"][0], d["picked"][1])
        self._drag = None

    def drag(self, source, target):
        """One whole drag from ``source`` to ``target``; False when ``source`` is outside."""
        if not self.begin_drag(source):
            return False
        self.end_drag(target)
        return True

    def set_corners(self, V):
        """Make ``V`` (K, 2) the current corners (a gliding registration's result);
        the pins follow the lattice (each where its lattice point now is)."""
        if self._drag is not None:
            raise InterpolationError("set the corners between drags, not during one")
        self.V = np.array(V, dtype=np.float64)
        if self.pins:
            cells = np.array([p[0] for p in self.pins], dtype=np.int64)
            uv = np.array([p[1] for p in self.pins], dtype=np.float64)
            w = bilinear_weights(uv)
            at = np.einsum("pk,pkd->pd", w, self.V[self.lattice.cell_corners[cells]])
            self.pins = [(c, u, t) for (c, u, _), t in zip(self.pins, at)]
        return self.V


class WarpPreview:
    """What a key lattice being warped carries, for the warp tool's own drawing (§4.1).

    While the artist drags, the tool shows the strokes of segment ``s``'s
    start key carried by the in-progress lattice of key ``s + 1`` (the
    forward strokes at the next key) and a few inbetweens of the segment:
    the ARAP interpolation (§5) towards that lattice at frames inside the
    segment, on a copy of the model (nothing is stored).  Per call that is
    one edit of the copy (no re-embedding: the next key's own strokes are
    not carried) and, per inbetween, one ARAP solve and one sparse product;
    the factorization is the embedding's cached one.

    Parameters
    ----------
    model : LayerAnimation
    eid : int
    s : int
        Segment index (the warp edits key ``s + 1``).
    n_inbetweens : int
        Frames shown inside the segment, evenly spread (fewer when the
        segment is shorter).

    Attributes
    ----------
    frames : list of int
        The inbetween frames.
    segments : (M, 2) int64
        Point-index pairs of the carried strokes' segments.
    depth : (M * 2,) float64
        The strokes' depth (out of the plane) at those endpoints.
    """

    def __init__(self, model, eid, s, n_inbetweens=3):
        self.model, self.eid, self.s = model, int(eid), int(s)
        e = model.embedding(eid)
        fwd, self.B, _ = e._carrier(self.s, "fwd")
        self.segments = fwd.segments()
        depth = fwd.point_attrs.get("depth")
        self.depth = (np.zeros(2 * len(self.segments)) if depth is None
                      else np.asarray(depth, dtype=np.float64)[self.segments].reshape(-1))
        f0, f1 = e.keys[self.s].frame, e.keys[self.s + 1].frame
        self.key_frame = f1
        inner = np.round(np.linspace(f0, f1, int(n_inbetweens) + 2)[1:-1]).astype(int)
        self.frames = sorted({int(f) for f in inner if f0 < f < f1})
        if self.frames:
            # the ARAP factorization depends on the lattice only: cached on the
            # embedding now, every edited copy below inherits it
            e.interpolation(self.s)

    def lines(self, points):
        """(2M, 2) segment endpoints of the carried strokes at ``points`` (N, 2)."""
        return points[self.segments].reshape(-1, 2)

    def key_lines(self, V):
        """(2M, 2) endpoints of the strokes carried to the next key by its corners ``V``."""
        return self.lines(self.B @ np.asarray(V, dtype=np.float64))

    def inbetween_lines(self, V):
        """[(frame, (2M, 2))] of the inbetweens with the next key's corners at ``V``."""
        if not self.frames:
            return []
        m = self.model.copy()
        m.set_key_lattice(self.eid, self.key_frame, V, carry_strokes=False)
        e = m.embedding(self.eid)
        return [(f, self.lines(self.B @ m.lattice_at(e, self.s, f)[0])) for f in self.frames]
