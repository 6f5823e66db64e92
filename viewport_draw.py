# SPDX-License-Identifier: GPL-3.0-or-later
"""Drawing world-space lines and points in the 3D viewport (``gpu``), and which
overlay layers a running tool draws itself.

A root module: the interface's overlay and the operators' modal tools both
draw with :func:`draw_geometry`; a modal tool that draws a layer of the
overlay live (``transient.warp_lattice`` its lattice and pins,
``transient.edit_trajectory`` the trajectories and handles,
``transient.edit_spacing`` the spacing chart) adds and removes its own draw
handler and says so with :func:`claim`, so the overlay leaves those layers
of that Grease Pencil layer out while it runs (:func:`claimed`) and the
stored geometry is not drawn under the live one.
"""

#: owner -> (object name, layer name, frozenset of overlay layer names).
_CLAIMS = {}


def claim(owner, object_name, layer_name, what=("lattice",)):
    """``owner`` draws the overlay layers ``what`` (names as in
    ``ui.overlay.LAYERS``: "lattice", "pins", "trajectories", "spacing", ...) of
    (object, layer) itself until :func:`release` (a new claim by the same owner
    replaces its old one)."""
    _CLAIMS[owner] = (object_name, layer_name, frozenset((what,) if isinstance(what, str) else what))


def release(owner):
    """``owner`` no longer draws anything of the overlay's (no-op without a claim)."""
    _CLAIMS.pop(owner, None)


def claimed(object_name, layer_name, what):
    """True while a running tool draws overlay layer ``what`` of (object, layer) itself."""
    return any(o == object_name and n == layer_name and what in names
               for o, n, names in _CLAIMS.values())


def claim_lattice(owner, object_name, layer_name):
    """``owner`` draws the lattices (and their pins) of (object, layer) until :func:`release_lattice`."""
    claim(owner, object_name, layer_name, ("lattice", "pins"))


def release_lattice(owner):
    release(owner)


def lattice_claimed(object_name, layer_name):
    """True while a running tool draws the lattices of (object, layer) itself."""
    return claimed(object_name, layer_name, "lattice")


def draw_geometry(lines, points, viewport_size):
    """Draw world-space lines ``[(rgba, (2M, 3) float32, width)]`` and points
    ``[(rgba, (P, 3) float32, size)]`` with the current view matrices."""
    import gpu
    from gpu_extras.batch import batch_for_shader
    if not lines and not points:
        return
    gpu.state.blend_set('ALPHA')
    try:
        shader = gpu.shader.from_builtin('POLYLINE_UNIFORM_COLOR')
        for rgba, pts, width in lines:
            if not len(pts):
                continue
            shader.uniform_float("viewportSize", tuple(viewport_size))
            shader.uniform_float("lineWidth", width)
            shader.uniform_float("color", rgba)
            batch_for_shader(shader, 'LINES', {"pos": pts}).draw(shader)
        if points:
            shader = gpu.shader.from_builtin('POINT_UNIFORM_COLOR')
            for rgba, pts, size in points:
                gpu.state.point_size_set(size)
                shader.uniform_float("color", rgba)
                batch_for_shader(shader, 'POINTS', {"pos": pts}).draw(shader)
    finally:
        gpu.state.blend_set('NONE')
