# SPDX-License-Identifier: GPL-3.0-or-later
"""Enabling and disabling the extension; preferences; the command line.

Runs on the headless ``bpy`` module (5.0.1 and 5.3.0). The extension is
enabled by calling the package's ``register()`` (what Blender's add-on
manager does) and disabled by ``unregister()``.
"""

import os

import pytest

bpy = pytest.importorskip("bpy")

import drawings  # noqa: E402
import scenes  # noqa: E402  (tests/blender/scenes.py)
import transient_embeddings as package  # noqa: E402
from transient_embeddings import blender_registration, cli, preferences  # noqa: E402
from transient_embeddings import operators, ui  # noqa: E402
from transient_embeddings.grease_pencil import drawing_io as dio  # noqa: E402
from transient_embeddings.grease_pencil import handlers, preview, session, store  # noqa: E402
from transient_embeddings.ui import (embedding_list, keymaps, menus, overlay, panels, tools,  # noqa: E402
                                     properties)

HAS_CLI = hasattr(bpy.utils, "register_cli_command")


def all_classes():
    return (operators.classes + preferences.classes + properties.classes + embedding_list.classes
            + panels.classes + menus.classes)


def _handler_lists():
    h = bpy.app.handlers
    return {name: list(getattr(h, name)) for name in
            ("frame_change_pre", "frame_change_post", "depsgraph_update_post", "load_post",
             "undo_post", "redo_post")}


def _keymap_items():
    kc = bpy.context.window_manager.keyconfigs.addon
    return [(km.name, kmi.idname, kmi.type, kmi.ctrl, kmi.alt)
            for km in kc.keymaps for kmi in km.keymap_items if kmi.idname.startswith("transient.")]


def _menu_funcs():
    return [f for name in menus.MENUS for f in getattr(getattr(bpy.types, name).draw, "_draw_funcs", [])
            if f is menus.draw_entries]


def enabled_state():
    return {
        "classes": [cls.is_registered for cls in all_classes()],
        "ops": hasattr(bpy.ops.transient, "shift") and bpy.ops.transient.shift.poll is not None,
        "props": [hasattr(bpy.types.Scene, "transient_settings"), hasattr(bpy.types.Object, "transient_state"),
                  hasattr(bpy.types.WindowManager, "transient_ui")],
        "runtime": handlers.handlers_registered(),
        # the embedding list subscribes to the data side's handlers instead of adding its own
        "list_handlers": int(embedding_list._on_change in handlers._SUBSCRIBERS),
        "keymaps": _keymap_items(),
        "cli": cli.is_registered(),
        "overlay": overlay._handle is not None,
        "menus": len(_menu_funcs()),
    }


def test_enable_and_disable_three_times(capfd):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    baseline = _handler_lists()
    for _ in range(3):
        package.register()
        on = enabled_state()
        assert all(on["classes"]) and on["ops"] and all(on["props"])
        assert on["runtime"] and on["list_handlers"] == 1
        # the toolbar tools' keymaps ("3D View Tool: <mode>, <tool>": a click) and the W shortcut
        tool_keys = [k for k in on["keymaps"] if k[0].startswith("3D View Tool: ")]
        shortcuts = [k for k in on["keymaps"] if k not in tool_keys]
        assert sorted(k[0] for k in shortcuts) == sorted(km.name for km, _ in keymaps.addon_keymaps)
        assert all(k[1:] == ("transient.warp_lattice", 'W', True, True) for k in shortcuts)
        assert len(shortcuts) == 2
        assert len(tool_keys) == len(tools._registered) > 0
        assert all(k[2:] == ('LEFTMOUSE', False, False) for k in tool_keys)
        assert on["cli"] == HAS_CLI
        assert on["overlay"] and on["menus"] == len(menus.MENUS)

        package.unregister()
        off = enabled_state()
        assert not any(off["classes"]) and not any(off["props"])
        assert not off["runtime"] and off["list_handlers"] == 0
        assert off["keymaps"] == [] and keymaps.addon_keymaps == []
        assert not off["cli"] and not off["overlay"] and off["menus"] == 0
        assert _handler_lists() == baseline
    out, err = capfd.readouterr()
    assert "Traceback" not in out + err and "Error" not in err


def test_modules_register_in_order_and_unregister_in_mirror_order(monkeypatch):
    calls = []
    mods = blender_registration.MODULES
    for m in mods:
        monkeypatch.setattr(m, "register", lambda m=m: calls.append(("on", m.__name__)))
        monkeypatch.setattr(m, "unregister", lambda m=m: calls.append(("off", m.__name__)))
    package.register()
    package.unregister()
    names = [n for _, n in calls]
    k = len(mods)
    assert [c for c, _ in calls] == ["on"] * k + ["off"] * k
    assert names[:k] == names[k:][::-1]
    assert names[:k] == [f"transient_embeddings.{n}" for n in
                         ("preferences", "grease_pencil.active", "grease_pencil.handlers", "operators", "ui",
                          "cli")]
    # inside ui/ the same discipline (the preferences, a root module, come first of all)
    assert [m.__name__.rsplit(".", 1)[1] for m in ui._MODULES][:1] == ["properties"]


def test_a_reload_between_enables_leaves_one_copy_of_each_handler():
    package.register()
    try:
        handlers.register()  # idempotent
        lists = _handler_lists()
        assert sum(f is handlers.on_frame_change for f in lists["frame_change_pre"]) == 1
    finally:
        package.unregister()


# -- preferences ----------------------------------------------------------------------

def test_preferences_id_is_the_package_and_defaults_without_an_add_on_entry():
    assert preferences.ADDON_ID == package.__name__ == "transient_embeddings"
    package.register()
    try:
        prefs = preferences.get()
        assert (prefs.default_cell_size, prefs.default_rigidity, prefs.source_dim) == (0.0, 10, 0.25)
        addon = bpy.context.preferences.addons.new()
        addon.module = preferences.ADDON_ID
        try:
            real = preferences.get()
            assert isinstance(real, preferences.TRANSIENT_AP_preferences)
            real.default_rigidity = 4
            real.source_dim = 0.5
            assert preferences.get().default_rigidity == 4
            assert preview.dim_preference() == 0.5  # the data side reads the same preference
        finally:
            bpy.context.preferences.addons.remove(addon)
    finally:
        package.unregister()


# -- command line -----------------------------------------------------------------------

def _animated_file(tmp_path, name="scene.blend"):
    obj = scenes.new_gp_object()
    data = obj.data
    for lname, dx in (("A", 0.0), ("B", 3.0)):
        layer = data.layers.new(lname)
        dio.write_drawing(layer.frames.new(1).drawing, drawings.rough_ball((dx, 0.0), 0.5, seed=1))
        dio.write_drawing(layer.frames.new(9).drawing, drawings.rough_ball((dx + 1, 0.5), 0.5, seed=2))
        session.animate_layer(obj, layer)
    path = str(tmp_path / name)
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return path


@pytest.fixture
def enabled():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    package.register()
    yield
    package.unregister()


def _generated(obj, layer_name):
    out = obj.data.layers[layer_name + " (inbetweens)"]
    return [f.frame_number for f in out.frames if f.keyframe_type == 'GENERATED']


def test_cli_bake_bakes_every_layer_and_saves(enabled, tmp_path, capsys):
    path = _animated_file(tmp_path)
    assert cli.main(["bake"]) == 0
    assert "baked 2 layer(s), 0 failed" in capsys.readouterr().out
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=path)
    obj = bpy.data.objects["GP"]
    for name in ("A", "B"):
        assert _generated(obj, name) == list(range(1, 18))
        assert session.layer_status(obj, name)["baked"]


def test_cli_bake_range_and_output(enabled, tmp_path):
    path = _animated_file(tmp_path)
    out = str(tmp_path / "baked.blend")
    assert cli.main(["bake", "--frame-start", "2", "--frame-end", "4", "--output", out]) == 0
    assert os.path.exists(out)
    bpy.ops.wm.open_mainfile(filepath=out)
    assert _generated(bpy.data.objects["GP"], "A") == [2, 3, 4]
    bpy.ops.wm.open_mainfile(filepath=path)  # the original was not overwritten
    assert not session.layer_status(bpy.data.objects["GP"], "A")["baked"]


def test_cli_failed_save_exits_1_with_one_line(enabled, tmp_path, capsys):
    # docs/farm.md's example once wrote into a folder that did not exist: the
    # save raised out of cli.main (a traceback, no exit code)
    path = _animated_file(tmp_path)
    out = tmp_path / "missing" / "shot.baked.blend"
    capsys.readouterr()
    assert cli.main(["bake", "--output", str(out)]) == 1
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.startswith(cli.COMMAND)]
    assert len(lines) == 1 and "could not save" in lines[0] and str(out) in lines[0]
    assert "No such file or directory" in lines[0] and "Traceback" not in captured.err
    assert "baked 2 layer(s), 0 failed, not saved" in captured.out
    assert not out.exists()
    bpy.ops.wm.open_mainfile(filepath=path)  # the original was not overwritten either
    assert not session.layer_status(bpy.data.objects["GP"], "A")["baked"]


def test_cli_bad_arguments_and_failures(enabled, tmp_path, capsys):
    _animated_file(tmp_path)
    assert cli.main([]) == 2
    assert cli.main(["frobnicate"]) == 2
    assert cli.main(["bake", "--frame-start", "5", "--frame-end", "2"]) == 2
    assert cli.main(["--help"]) == 0
    # unreadable stored data on one layer: the other is baked, the status says so
    grease_pencil = bpy.data.objects["GP"].data
    for entry in grease_pencil[session.PROP]["layers"].values():
        if entry["name"] == "B":
            entry["model"]["boundaries"] = [5, 1]
    store.invalidate(grease_pencil)  # edited in place: as if loaded from a damaged file
    capsys.readouterr()
    assert cli.main(["bake", "--no-save"]) == 1
    captured = capsys.readouterr()
    assert "GP / B" in captured.err and "baked 1 layer(s), 1 failed" in captured.out
    assert _generated(bpy.data.objects["GP"], "A") == list(range(1, 18))


def test_cli_never_saved_file(enabled):
    data = bpy.data.grease_pencils.new("GP")
    obj = bpy.data.objects.new("GP", data)
    bpy.context.scene.collection.objects.link(obj)
    layer = data.layers.new("A")
    dio.write_drawing(layer.frames.new(1).drawing, drawings.rough_ball())
    session.animate_layer(obj, layer)
    assert cli.main(["bake"]) == 1  # baked, but there is nowhere to save it
    assert cli.main(["bake", "--no-save"]) == 0


@pytest.mark.skipif(not HAS_CLI, reason="bpy.utils.register_cli_command is missing in this build")
def test_cli_command_registration():
    assert not cli.is_registered()
    package.register()
    try:
        assert cli.is_registered()
        cli.register()  # idempotent: still one command
        assert cli.is_registered()
    finally:
        package.unregister()
    assert not cli.is_registered()
    cli.unregister()  # idempotent
