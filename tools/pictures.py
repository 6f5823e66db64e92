# SPDX-License-Identifier: GPL-3.0-or-later
"""Pictures of the demo, the gallery and the manual: contact sheets, labels, PNG and GIF.

A development tool, never shipped in the extension. Files are written and
labels are set in a real font (the scalable font Pillow ships) by Pillow,
which ``tools/venv.sh`` installs in the project's environments; under a
Blender executable, ``tools/demo_blender.py`` says how to add it.

Kept by hand: :func:`resize`, an exact area average (two small matrix
products). Pillow's ``BOX`` filter samples the box at output pixel centres
instead of integrating coverage (3 → 2 pixels gives all of the middle pixel
to the first output), which changes rendered lines by up to a fifth of a
gray level per pixel; the sheets keep the area average they always had.
"""

import functools
import io

import numpy as np
from PIL import Image, ImageDraw, ImageFont


@functools.lru_cache(maxsize=None)
def _font(height):
    """(font, baseline row): Pillow's scalable font, the largest whose capitals,
    parentheses and descenders fit a line ``height`` pixels high."""
    for size in range(height * 2, 3, -1):
        font = ImageFont.load_default(size)
        _, top, _, bottom = font.getbbox("H0(),gy", anchor="ls")
        if bottom - top <= height:
            return font, -top
    return ImageFont.load_default(4), height - 1


def text_mask(text, height):
    """(height, width) float coverage in [0, 1] of ``text`` set on a line ``height`` high."""
    font, baseline = _font(int(height))
    width = max(1, int(np.ceil(font.getlength(text))) + 1) if text else 1
    img = Image.new("L", (width, int(height)), 0)
    ImageDraw.Draw(img).text((0, baseline), text, font=font, fill=255, anchor="ls")
    return np.asarray(img, np.float32) / 255.0


def draw_text(canvas, text, top, left, color=(0, 0, 0), height=14):
    """Blend ``text`` in ``color`` into the (H, W, 3) uint8 ``canvas``; returns its width."""
    m = text_mask(text, height)
    h = min(m.shape[0], canvas.shape[0] - top)
    w = min(m.shape[1], canvas.shape[1] - left)
    if h <= 0 or w <= 0:
        return 0
    region = canvas[top:top + h, left:left + w].astype(np.float32)
    a = m[:h, :w, None]
    canvas[top:top + h, left:left + w] = np.rint(
        region * (1.0 - a) + np.asarray(color, np.float32) * a).astype(np.uint8)
    return m.shape[1]


def _overlap(n_in, n_out):
    """(n_out, n_in) area weights: how much of output pixel i input pixel j covers."""
    edges = np.arange(n_out + 1) * (n_in / n_out)
    j = np.arange(n_in)
    lo = np.maximum(edges[:-1, None], j[None, :])
    hi = np.minimum(edges[1:, None], j[None, :] + 1)
    w = np.clip(hi - lo, 0.0, None)
    return w / w.sum(axis=1, keepdims=True)


def resize(img, height, width):
    """Area-average resample of a (H, W) float image to (height, width)."""
    return _overlap(img.shape[0], height) @ img @ _overlap(img.shape[1], width).T


def contact_sheet(sections, pad=8, title=None, text_height=14):
    """Assemble sections of labelled cells into one RGB uint8 image.

    ``sections``: [(heading, [(label, rgb, (h, w) float gray or (h, w, 3) RGB image)], columns)];
    the images of one section share one size. Labels and headings are set on
    lines ``text_height`` pixels high.
    """
    th = int(text_height)
    blocks = []
    for heading, cells, columns in sections:
        if not cells:
            continue
        ch, cw = cells[0][2].shape[:2]
        rows = (len(cells) + columns - 1) // columns
        row_h = th + 3 + ch + pad
        bw = max(columns * (cw + pad) - pad, text_mask(heading, th).shape[1])
        block = np.full((th + 6 + rows * row_h, bw, 3), 255, np.uint8)
        draw_text(block, heading, 0, 0, (30, 30, 30), th)
        for i, (label, color, img) in enumerate(cells):
            r, c = divmod(i, columns)
            top, left = th + 6 + r * row_h, c * (cw + pad)
            draw_text(block, label, top, left + 1, color, th)
            y = top + th + 3
            px = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
            block[y:y + ch, left:left + cw] = px[..., None] if px.ndim == 2 else px   # gray or RGB
            block[y + ch, left:left + cw] = 200                  # a baseline under each cell
        blocks.append(block)
    width = max(b.shape[1] for b in blocks) + 2 * pad
    parts = []
    if title:
        t = np.full((th + 2 * pad + 4, width, 3), 255, np.uint8)
        draw_text(t, title, pad + 4, pad, (0, 0, 0), th)
        parts.append(t)
    for blk in blocks:
        row = np.full((blk.shape[0] + 2 * pad, width, 3), 255, np.uint8)
        row[pad:pad + blk.shape[0], pad:pad + blk.shape[1]] = blk
        parts.append(row)
    return np.concatenate(parts, axis=0)


def write_png(path, image):
    """Write a (H, W) gray or (H, W, 3) RGB uint8 image as PNG; returns ``path``."""
    Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8)).save(path, format="PNG")
    return path


def gif_bytes(frames, delays, levels=16):
    """Animated GIF bytes of (H, W) float gray frames (0 black .. 1 white), looping.

    Gray is quantized to ``levels`` shades of one global palette; ``delays``
    are in hundredths of a second (GIF's unit). Pillow stores each frame
    after the first as the rectangle that changed.
    """
    q = [np.clip(np.rint(np.asarray(f) * (levels - 1)), 0, levels - 1).astype(np.uint8)
         for f in frames]
    palette = []
    for i in range(levels):
        v = int(round(255 * i / (levels - 1)))
        palette += [v, v, v]
    images = []
    for img in q:
        p = Image.fromarray(img, "P")
        p.putpalette(palette)
        images.append(p)
    out = io.BytesIO()
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:], loop=0,
                   duration=[10 * int(d) for d in delays], disposal=1, optimize=False)
    return out.getvalue()


def read_gif(data):
    """(frames as (H, W) uint8 gray, delays in hundredths of a second) of GIF bytes."""
    img = Image.open(io.BytesIO(data))
    frames, delays = [], []
    for i in range(getattr(img, "n_frames", 1)):
        img.seek(i)
        frames.append(np.asarray(img.convert("L"), np.uint8).copy())
        delays.append(int(round(img.info.get("duration", 0) / 10)))
    return frames, delays
