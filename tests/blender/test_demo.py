# SPDX-License-Identifier: GPL-3.0-or-later
"""Smoke test of the Blender demo (tools/demo_blender.py) and its building blocks.

The demo itself runs once, small (48-pixel frames, every 6th frame) into
``tmp_path``: it must build both animations with the operators, bake, save a
.blend that holds the baked inbetweens without the extension, render, and
write a contact sheet, a GIF and the README copies. The picture helpers
(``tools/pictures.py``: PNG and GIF through Pillow, labels, the area resize)
are checked exactly on small inputs.
"""

import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import demo_blender as demo  # noqa: E402  (tools/, on sys.path through tests/conftest.py)
import pictures  # noqa: E402


# -- picture building blocks ---------------------------------------------------------------

def _load_pixels(path):
    img = bpy.data.images.load(str(path))
    w, h = img.size
    px = np.empty(w * h * img.channels, np.float32)
    img.pixels.foreach_get(px)
    channels = img.channels
    bpy.data.images.remove(img)
    return px.reshape(h, w, channels)[::-1]          # rows from the top


def test_png_writer_round_trips_through_blender(tmp_path):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (7, 5, 3), dtype=np.uint8)
    gray = rng.integers(0, 256, (4, 9), dtype=np.uint8)
    got = _load_pixels(pictures.write_png(str(tmp_path / "rgb.png"), rgb))
    assert np.array_equal(np.rint(got[..., :3] * 255).astype(np.uint8), rgb)
    got = _load_pixels(pictures.write_png(str(tmp_path / "gray.png"), gray))
    assert np.array_equal(np.rint(got[..., 0] * 255).astype(np.uint8), gray)


def test_gif_writer_round_trips():
    rng = np.random.default_rng(1)
    frames = [rng.random((90, 130)),                      # noise
              np.ones((90, 130)),
              np.ones((90, 130))]                         # unchanged
    frames[1][20:40, 30:70] = 0.0
    data = pictures.gif_bytes(frames, [4, 4, 50], levels=16)
    got, delays = pictures.read_gif(data)
    want = [np.rint(255 * np.clip(np.rint(f * 15), 0, 15) / 15).astype(np.uint8) for f in frames]
    assert delays == [4, 4, 50]
    assert len(got) == 3 and all(np.array_equal(g, w) for g, w in zip(got, want))


def test_text_resize_and_sheet():
    m = pictures.text_mask("B 12", 14)
    assert m.shape[0] == 14 and m.max() == 1.0 and m[0].max() < 1.0 and m[-1].max() < 1.0
    gap = pictures.text_mask("B", 14).shape[1]
    assert not m[:, gap:gap + 2].any()                                  # the space after B
    img = np.arange(24.0).reshape(4, 6)
    assert np.allclose(pictures.resize(img, 2, 3), img.reshape(2, 2, 3, 2).mean(axis=(1, 3)))
    assert np.allclose(pictures.resize(np.full((5, 7), 0.3), 11, 3), 0.3)
    # an exact area average where Pillow's BOX filter is not (3 -> 2 pixels)
    assert np.allclose(pictures.resize(np.array([[0.0, 1.0, 0.0]]), 1, 2), [[1 / 3, 1 / 3]])
    cell = np.ones((20, 30))
    cell[5:15, 10:20] = 0.0
    sheet = pictures.contact_sheet([("HEADING", [("1 KEY", (170, 20, 20), cell)] * 3, 2)])
    assert sheet.dtype == np.uint8 and sheet.shape[2] == 3
    assert (sheet[..., 0] > sheet[..., 1] + 100).any()            # a red key label
    assert (sheet.max(axis=2) == 0).sum() == 3 * 100                # the three black squares
    assert (sheet.max(axis=2) == 30).sum() == (pictures.text_mask("HEADING", 14) == 1).sum()


def test_arguments_after_double_dash_and_missing_scipy(monkeypatch, capsys):
    assert demo.script_args(["blender", "-b", "--python", "demo.py", "--", "--step", "2"]) == \
        ["--step", "2"]
    assert demo.script_args(["blender", "-b", "--python", "demo.py"]) == []
    assert demo.script_args(["demo.py", "--no-gif"]) == ["--no-gif"]
    assert demo.missing_requirements() is None
    monkeypatch.setitem(sys.modules, "scipy.sparse", None)    # import scipy.sparse now fails
    monkeypatch.setattr(demo, "inside_blender", lambda: True)
    message = demo.missing_requirements()
    assert "scipy" in message and "pip install scipy" in message and "extension" in message
    assert demo.main(["blender", "-b", "--python", "demo.py", "--"]) == 1
    err = capsys.readouterr().err
    assert "scipy is not available" in err and "Traceback" not in err


# -- the demo, small ------------------------------------------------------------------------

def test_demo_runs_small(tmp_path):
    lines = []
    registered = hasattr(bpy.types, "TRANSIENT_OT_animate_layer")
    docs = tmp_path / "docs"
    args = demo.parse_args(["--out", str(tmp_path), "--height", "48", "--step", "6",
                            "--docs", str(docs)])
    made = demo.run(args, log=lines.append)
    text = "\n".join(lines)
    assert "Register" in text and "Bake" in text and "contact sheet" in text

    ball, fish = made["facts"]["ball"], made["facts"]["fish"]
    assert [f for f, _ in ball["keys"]] == [1, 11, 13, 15, 23, 25]
    assert [k for _, k in ball["keys"]][1:-1] == ["BREAKDOWN"] * 4
    assert fish["strokes"][0] != fish["strokes"][1]
    assert fish["distance_after"] < 0.2 * fish["distance_before"]
    counts = made["counts"]
    assert counts["Ball"][0] == 7 and counts["Fish"][0] == fish["strokes"][0]
    assert counts["Fish"][12] == fish["strokes"][1]            # the second key, frame 13
    assert all(c > 0 for c in counts["Ball"] + counts["Fish"])

    for key in ("blend", "sheet", "gif"):
        assert (tmp_path / made[key]).is_file()
    assert sorted(p.name for p in docs.iterdir()) == ["contact_sheet.png", "demo.gif"]
    sheet = _load_pixels(made["sheet"])
    assert (sheet[..., :3].max(axis=2) < 0.3).sum() > 500      # strokes and text are dark
    frames, _ = pictures.read_gif(open(made["gif"], "rb").read())
    assert len(frames) == len(range(1, 25, 6))

    # The saved file holds the baked inbetweens: it renders without the extension.
    assert hasattr(bpy.types, "TRANSIENT_OT_animate_layer") == registered   # left as it was
    bpy.ops.wm.open_mainfile(filepath=made["blend"])
    for name, layer in (("Ball", "Ball"), ("Fish", "Fish")):
        data = bpy.data.objects[name].data
        out = data.layers[layer + " (inbetweens)"]
        assert [f.frame_number for f in out.frames] == list(range(1, 26))
        assert {f.keyframe_type for f in out.frames} == {"GENERATED"}
        assert data.layers[layer].hide                               # sources hidden for render
    assert bpy.context.scene.camera is not None
    assert bpy.context.scene.render.engine == 'BLENDER_WORKBENCH'
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
