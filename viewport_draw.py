# SPDX-License-Identifier: GPL-3.0-or-later
"""Drawing world-space lines and points in the 3D viewport (``gpu``), and which
lattices a running tool draws itself.

A root module: the interface's overlay and the operators' modal tools both
draw with :func:`draw_geometry`; a modal tool that draws a lattice of its
own (``transient.warp_lattice``) adds and removes its own draw handler and
says so with :func:`claim_lattice`, so the overlay leaves that layer's
stored lattices out while it runs (:func:`lattice_claimed`).
"""

_CLAIMS = {}


def claim_lattice(owner, object_name, layer_name):
    """``owner`` draws the lattices of (object, layer) until :func:`release_lattice`."""
    _CLAIMS[owner] = (object_name, layer_name)


def release_lattice(owner):
    _CLAIMS.pop(owner, None)


def lattice_claimed(object_name, layer_name):
    """True while a running tool draws the lattices of (object, layer) itself."""
    return (object_name, layer_name) in _CLAIMS.values()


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
