# SPDX-License-Identifier: GPL-3.0-or-later
"""Drawing world-space lines and points in the 3D viewport (``gpu``).

A root module: the interface's overlay and the operators' modal tools both
draw with :func:`draw_geometry` (which overlay layers a running tool draws
itself: :mod:`.overlay_claims`).
"""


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
