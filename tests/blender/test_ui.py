# SPDX-License-Identifier: GPL-3.0-or-later
"""The interface: panels, the embedding list, dope sheet menus, preferences, overlay.

Runs on the headless ``bpy`` module (5.0.1 and 5.3.0). A real ``UILayout``
only exists while Blender redraws a region, which never happens headless, so
``draw`` functions are called with :class:`FakeLayout`: it records every
call and checks it the way Blender would — the property exists on the data
(``bl_rna``), the operator exists and each property set on its button exists
with a valid value, the UIList and menu classes are registered, icons are
real icon names. The overlay's geometry is checked numerically; drawing it
needs a GPU, which background mode does not have (``draw`` must be a no-op).
"""

from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import drawings  # noqa: E402
import harness  # noqa: E402  (tests/blender/harness.py)
import scenes  # noqa: E402  (tests/blender/scenes.py)
import transient_embeddings as package  # noqa: E402
from transient_embeddings.grease_pencil import drawing_io as dio  # noqa: E402
from transient_embeddings.grease_pencil import bake, session, store  # noqa: E402
from transient_embeddings.operators import utils  # noqa: E402
from transient_embeddings.operators import warp_lattice  # noqa: E402
from transient_embeddings.operators.register_embeddings import TRANSIENT_OT_register  # noqa: E402
from transient_embeddings import overlay_claims, preferences, viewport_draw  # noqa: E402
from transient_embeddings.ui import embedding_list, menus, overlay, panels  # noqa: E402

LAYER = "Lines"
ICONS = set(bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys())


class FakeOperatorProperties:
    def __init__(self, idname, log):
        module, name = idname.split(".")
        self._rna = getattr(getattr(bpy.ops, module), name).get_rna_type()  # KeyError if unknown
        self._idname, self._log = idname, log

    def __setattr__(self, name, value):
        if name.startswith("_"):
            return object.__setattr__(self, name, value)
        prop = self._rna.properties.get(name)
        assert prop is not None, f"{self._idname} has no property {name!r}"
        if prop.type == 'ENUM':
            assert value in prop.enum_items.keys(), f"{self._idname}.{name}: {value!r} is not an option"
        self._log.append(("set", self._idname, name, value))


class FakeLayout:
    """Records and checks UILayout calls (see module docstring)."""

    def __init__(self, log=None):
        self.log = [] if log is None else log

    def __setattr__(self, name, value):
        if name == "log":
            return object.__setattr__(self, name, value)
        assert name in {"alert", "active", "enabled", "use_property_split", "use_property_decorate",
                        "ui_units_x", "operator_context", "scale_y", "emboss"}, name

    @staticmethod
    def _icon(kw):
        icon = kw.get("icon", 'NONE')
        assert icon in ICONS, f"unknown icon {icon!r}"

    def _child(self, *args, **kw):
        return FakeLayout(self.log)

    row = column = box = split = grid_flow = column_flow = _child

    def label(self, text="", icon='NONE', **kw):
        self._icon({"icon": icon})
        self.log.append(("label", text))

    def separator(self, **kw):
        pass

    def prop(self, data, prop, **kw):
        self._icon(kw)
        assert prop in data.bl_rna.properties.keys(), f"{data.bl_rna.identifier} has no {prop!r}"
        self.log.append(("prop", data.bl_rna.identifier, prop))

    def operator(self, idname, **kw):
        self._icon(kw)
        self.log.append(("operator", idname, kw.get("text")))
        return FakeOperatorProperties(idname, self.log)

    def menu(self, menu, **kw):
        self._icon(kw)
        assert getattr(bpy.types, menu, None) is not None, f"no menu {menu}"
        self.log.append(("menu", menu))

    def template_list(self, listtype, list_id, dataptr, propname, active_dataptr, active_propname, **kw):
        cls = getattr(bpy.types, listtype, None)
        assert cls is not None and issubclass(cls, bpy.types.UIList), listtype
        assert dataptr.bl_rna.properties[propname].type == 'COLLECTION'
        assert active_dataptr.bl_rna.properties[active_propname].type == 'INT'
        self.log.append(("list", listtype, len(getattr(dataptr, propname))))

    # queries of the log
    def labels(self):
        return [e[1] for e in self.log if e[0] == "label"]

    def operators(self):
        return [e[1] for e in self.log if e[0] == "operator"]


def draw_panel(cls, context=None):
    layout = FakeLayout()
    cls.draw(SimpleNamespace(layout=layout), context or bpy.context)
    return layout


# -- scene ---------------------------------------------------------------------------

@pytest.fixture(scope="module", autouse=True)
def extension():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    package.register()
    yield
    package.unregister()


@pytest.fixture
def gp():
    obj = scenes.new_gp_object()
    data = obj.data
    layer = data.layers.new(LAYER)
    data.layers.active = layer
    dio.write_drawing(layer.frames.new(1).drawing, drawings.rough_ball((0.0, 0.0), 0.5, seed=0))
    dio.write_drawing(layer.frames.new(13).drawing, drawings.rough_ball((1.0, 0.3), 0.5, seed=1))
    bpy.context.scene.frame_set(7)
    return obj


def animate(obj):
    bpy.context.scene.frame_set(1)
    assert bpy.ops.transient.animate_layer() == {'FINISHED'}
    bpy.context.scene.frame_set(7)


# -- panels -----------------------------------------------------------------------------

def test_panels_are_in_the_transient_sidebar_tab():
    for cls in panels.classes:
        assert cls.is_registered
        assert (cls.bl_space_type, cls.bl_region_type, cls.bl_category) == ('VIEW_3D', 'UI', "Transient")
        if cls is not panels.VIEW3D_PT_transient:
            assert cls.bl_parent_id == "VIEW3D_PT_transient"


def test_panels_poll(gp):
    bpy.context.view_layer.objects.active = None
    assert not any(cls.poll(bpy.context) for cls in panels.classes)
    bpy.context.view_layer.objects.active = gp
    assert panels.VIEW3D_PT_transient.poll(bpy.context)
    assert not any(cls.poll(bpy.context) for cls in panels.classes[1:])  # layer not animated
    animate(gp)
    assert all(cls.poll(bpy.context) for cls in panels.classes)


def test_main_panel_offers_animate_on_a_plain_layer(gp):
    layout = draw_panel(panels.VIEW3D_PT_transient)
    assert "transient.animate_layer" in layout.operators()
    assert any("is not animated" in t for t in layout.labels())


def test_every_panel_draws_on_an_animated_layer(gp):
    animate(gp)
    bpy.ops.transient.register()
    bpy.ops.transient.add_constraint(location=(0.0, 0.0))
    embedding_list.refresh()
    drawn = {cls.__name__: draw_panel(cls) for cls in panels.classes if cls.poll(bpy.context)}
    assert len(drawn) == len(panels.classes)
    main = drawn["VIEW3D_PT_transient"]
    assert "Lines" in main.labels() and "transient.set_preview" in main.operators()
    intervals = drawn["VIEW3D_PT_transient_intervals"].labels()
    assert "1 – 12" in intervals and "13 – 24" in intervals
    emb = drawn["VIEW3D_PT_transient_embeddings"]
    assert ("list", "TRANSIENT_UL_embeddings", 1) in emb.log
    assert {"transient.new_embedding", "transient.trace", "transient.shift",
            "transient.warp_lattice"} <= set(emb.operators())
    reg = drawn["VIEW3D_PT_transient_registration"]
    assert ("set", "transient.register", "rigidity", 10) in reg.log
    assert "Next Register starts from this result" in reg.labels()     # issue 22 §6
    spacing = drawn["VIEW3D_PT_transient_spacing"]
    assert spacing.operators().count("transient.set_tick") == 11  # frames 2..12
    assert ("set", "transient.set_tick", "frame", 7) in spacing.log
    assert "transient.edit_spacing" in spacing.operators()
    assert ("prop", "TRANSIENT_PG_settings", "spacing_all_embeddings") in spacing.log
    assert ("set", "transient.set_spacing", "all_embeddings", False) in spacing.log
    cons = drawn["VIEW3D_PT_transient_constraints"]
    assert "transient.remove_constraint" in cons.operators()
    assert {"transient.bake", "transient.clear_bake"} <= set(drawn["VIEW3D_PT_transient_bake"].operators())
    display = drawn["VIEW3D_PT_transient_display"]
    assert ("prop", "TRANSIENT_PG_settings", "show_onion") in display.log


def test_panels_outside_the_animation_and_without_active_embedding(gp):
    animate(gp)
    bpy.context.scene.frame_set(40)
    embedding_list.refresh()
    for cls in panels.classes:
        if cls.poll(bpy.context):
            draw_panel(cls)
    assert any("outside the animation" in t for t in draw_panel(panels.VIEW3D_PT_transient_intervals).labels())
    assert any("No active embedding" in t for t in draw_panel(panels.VIEW3D_PT_transient_spacing).labels())


def test_warnings_unsynced_keys_and_stale_bake(gp):
    animate(gp)
    layer = gp.data.layers[LAYER]
    bpy.ops.transient.bake()
    dio.write_drawing(layer.frames.new(19).drawing, drawings.rough_ball((1.5, 0.0), 0.4, seed=3))
    layout = draw_panel(panels.VIEW3D_PT_transient)
    assert "transient.sync_dopesheet" in layout.operators()
    assert any("new keys at 19" in t for t in layout.labels())
    assert "Sync pending: 1 key added" in layout.labels()
    assert any("out of date" in t for t in layout.labels())
    assert any("out of date" in t for t in draw_panel(panels.VIEW3D_PT_transient_bake).labels())


def test_bake_range_and_all_layers_are_not_remembered(gp):
    """Issue 21 §4: a range bake, cleared, then a plain Bake bakes the whole animation."""
    for op, props in (("bake", ("frame_start", "frame_end", "all_layers")), ("clear_bake", ("all_layers",))):
        rna = getattr(bpy.ops.transient, op).get_rna_type()
        # the UI reuses an operator's last options unless SKIP_SAVE (headless bpy.ops never does)
        assert all(rna.properties[p].is_skip_save for p in props), op
    animate(gp)
    assert bpy.ops.transient.bake(frame_start=3, frame_end=9, all_layers=True) == {'FINISHED'}
    assert bake.baked_range(gp, LAYER) == (3, 9)
    labels = draw_panel(panels.VIEW3D_PT_transient_bake).labels()
    assert any(t.startswith("Baked 3-9") for t in labels), labels
    assert bpy.ops.transient.clear_bake() == {'FINISHED'}
    assert bpy.ops.transient.bake() == {'FINISHED'}
    a, b = bake.baked_range(gp, LAYER)
    assert a <= 1 and b >= 13
    layout = draw_panel(panels.VIEW3D_PT_transient_bake)
    for prop, value in (("frame_start", 0), ("frame_end", 0), ("all_layers", False)):
        assert ("set", "transient.bake", prop, value) in layout.log
    assert ("set", "transient.clear_bake", "all_layers", False) in layout.log


def test_sync_pending_notice_in_the_panel_and_the_viewport_header(gp):
    """Issue 21 §2: keys added or deleted in the dope sheet are announced, with Sync."""
    animate(gp)
    layer = gp.data.layers[LAYER]
    header = FakeLayout()
    panels.draw_header_notice(SimpleNamespace(layout=header), bpy.context)
    assert header.log == []                                   # in sync: nothing
    for f in (19, 21):
        dio.write_drawing(layer.frames.new(f).drawing, drawings.rough_ball((1.5, 0.0), 0.4, seed=f))
    layer.frames.remove(13)
    text = "Sync pending: 2 keys added, 1 deleted"
    panels.draw_header_notice(SimpleNamespace(layout=header), bpy.context)
    assert header.labels() == [text] and header.operators() == ["transient.sync_dopesheet"]
    layout = draw_panel(panels.VIEW3D_PT_transient)
    assert text in layout.labels() and "transient.sync_dopesheet" in layout.operators()
    assert draw_header_notice_registered()
    assert bpy.ops.transient.sync_dopesheet() == {'FINISHED'}
    header = FakeLayout()
    panels.draw_header_notice(SimpleNamespace(layout=header), bpy.context)
    assert header.log == []
    assert panels.sync_pending_text({"added": [], "deleted": [4]}) == "Sync pending: 1 key deleted"


def draw_header_notice_registered():
    return any(getattr(f, "__name__", "") == "draw_header_notice"
               for f in getattr(bpy.types.VIEW3D_HT_header.draw, "_draw_funcs", []))


def test_warnings_unreadable_stored_data(gp):
    animate(gp)
    for entry in gp.data[session.PROP]["layers"].values():
        entry["model"]["boundaries"] = [5, 1]
    store.invalidate(gp.data)
    assert not any(cls.poll(bpy.context) for cls in panels.classes[1:])
    layout = draw_panel(panels.VIEW3D_PT_transient)
    labels = " ".join(layout.labels())
    assert "Preview paused" in labels and "boundaries" in labels


def test_panel_on_an_unreadable_stored_layout(gp):
    gp.data[session.PROP] = {"version": 999}
    store.invalidate(gp.data)
    layout = draw_panel(panels.VIEW3D_PT_transient)
    assert "Stored data cannot be read" in layout.labels()


# -- embedding list ----------------------------------------------------------------------

def test_embedding_list_rows_follow_the_frame_and_edits(gp):
    animate(gp)
    ui = bpy.context.window_manager.transient_ui
    embedding_list.refresh()
    assert [(r.eid, r.kinds, r.segment) for r in ui.embeddings] == [(0, "S1 E13", 0)]
    m = session.get_model(gp, LAYER)
    assert tuple(ui.embeddings[0].color) == pytest.approx(m.embeddings[0].color)
    assert ui.embeddings[0].n_strokes == m.embeddings[0].keys[0].strokes.n_strokes
    assert not embedding_list.refresh()  # nothing changed: nothing written
    bpy.context.scene.frame_set(15)      # the frame handler refreshes the rows
    assert [r.eid for r in ui.embeddings] == [1]
    bpy.context.scene.frame_set(7)
    bpy.ops.transient.set_fade(mode='OUT')
    embedding_list.refresh()
    assert ui.embeddings[0].fade == 'OUT'
    bpy.context.view_layer.objects.active = None
    embedding_list.refresh()
    assert len(ui.embeddings) == 0


def test_embedding_list_at_a_frame_change_reuses_the_handlers_layer_and_keeps_nothing(gp, monkeypatch):
    """At the end of a frame change the list takes the model the frame handler just
    wrote (the source or the output layer active alike), the same rows as resolving
    the layer; nothing of it outlives the frame change."""
    from transient_embeddings.grease_pencil import active as gp_active, runtime
    animate(gp)
    ui = bpy.context.window_manager.transient_ui
    resolved = []
    slow = gp_active.animated_layer_name
    monkeypatch.setattr(gp_active, "animated_layer_name", lambda obj: resolved.append(1) or slow(obj))
    for active, frame in ((LAYER, 15), (LAYER + " (inbetweens)", 7)):
        gp.data.layers.active = gp.data.layers[active]
        bpy.context.scene.frame_set(frame)
        assert resolved == [] and not runtime._SHOWN
        fast = [(r.eid, r.kinds, r.segment, r.fade) for r in ui.embeddings]
        ui.embeddings.clear()
        embedding_list.refresh()                # outside a frame change: resolved
        assert resolved and [(r.eid, r.kinds, r.segment, r.fade) for r in ui.embeddings] == fast
        resolved.clear()
    assert fast == [(0, "S1 E13", 0, ui.embeddings[0].fade)]


def test_embedding_list_draw_item(gp):
    animate(gp)
    embedding_list.refresh()
    ui = bpy.context.window_manager.transient_ui
    layout = FakeLayout()
    embedding_list.TRANSIENT_UL_embeddings.draw_item(
        SimpleNamespace(), bpy.context, layout, ui, ui.embeddings[0], 0, gp.transient_state,
        "active_embedding", 0)
    assert "Embedding 0" in layout.labels() and "S1 E13" in layout.labels()
    assert ("prop", "TRANSIENT_PG_embedding_item", "color") in layout.log
    with pytest.raises((AttributeError, TypeError, RuntimeError)):
        ui.embeddings[0].color = (1.0, 0.0, 0.0)  # read-only copy of the model


# -- menus, preferences, redo panel --------------------------------------------------------

def test_dope_sheet_menu(gp):
    layout = FakeLayout()
    menus.DOPESHEET_MT_transient.draw(SimpleNamespace(layout=layout), bpy.context)
    ops = layout.log
    assert ("set", "transient.split_interval", "make_end_keys", False) in ops
    assert ("set", "transient.split_interval", "make_end_keys", True) in ops
    assert "transient.remove_interval" in layout.operators()


def test_dope_sheet_entries_only_in_grease_pencil_mode_on_animated_layers(gp):
    def entries(mode):
        layout = FakeLayout()
        context = SimpleNamespace(space_data=SimpleNamespace(mode=mode), object=gp, active_object=gp)
        menus.draw_entries(SimpleNamespace(layout=layout), context)
        return [e for e in layout.log if e[0] == "menu"]
    assert entries('GPENCIL') == []        # not animated yet
    animate(gp)
    assert entries('GPENCIL') == [("menu", "DOPESHEET_MT_transient")]
    assert entries('DOPESHEET') == []


def test_default_rigidity_preference_is_the_sidebar_register_default(gp, monkeypatch, tmp_path):
    # the preference once did nothing for the sidebar: its Register passed the scene's 10
    animate(gp)
    settings = bpy.context.scene.transient_settings
    prefs = SimpleNamespace(**{k: getattr(preferences.get(), k)
                               for k in ("default_cell_size", "default_rigidity", "source_dim")})
    prefs.default_rigidity = 25
    monkeypatch.setattr(preferences, "get", lambda context=None: prefs)

    def passed():
        log = draw_panel(panels.VIEW3D_PT_transient_registration).log
        return {e[1]: e[3] for e in log if e[0] == "set" and e[2] == "rigidity"}
    assert settings.rigidity == 25
    assert passed() == {"transient.register": 25, "transient.warp_lattice": 25}   # Register and Glide
    prefs.default_rigidity = 3                         # follows the preference until the scene sets its own
    assert passed() == {"transient.register": 3, "transient.warp_lattice": 3}
    settings.rigidity = 40
    prefs.default_rigidity = 7
    assert settings.rigidity == 40 and passed()["transient.register"] == 40
    path = str(tmp_path / "rigidity.blend")              # the scene's own value is saved with it
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    assert bpy.context.scene.transient_settings.rigidity == 40


def test_registration_panel_says_where_register_starts(gp):
    animate(gp)
    reg = draw_panel(panels.VIEW3D_PT_transient_registration)
    assert "Register starts from the start key" in reg.labels()
    # Register and Start Over, with the sidebar's settings
    assert [e[2] for e in reg.log if e[0] == "operator"][:2] == ["Register", "Start Over"]
    assert [e[3] for e in reg.log if e[:3] == ("set", "transient.register", "reset")] == [False, True]
    bpy.ops.transient.register()
    labels = draw_panel(panels.VIEW3D_PT_transient_registration).labels()
    assert "Next Register starts from this result" in labels
    assert "Start Over starts from the start key" in labels
    bpy.ops.transient.register(reset=True)      # starts over, and ends where the first did
    assert "Next Register starts from this result" in draw_panel(panels.VIEW3D_PT_transient_registration).labels()


def test_preferences_and_redo_panel_draw():
    layout = FakeLayout()
    prefs = preferences.TRANSIENT_AP_preferences
    prefs.draw(SimpleNamespace(layout=layout, bl_rna=prefs.bl_rna), bpy.context)
    assert {e[2] for e in layout.log if e[0] == "prop"} == {
        "default_cell_size", "default_rigidity", "source_dim"}
    # the redo panel of transient.register: the operator's own properties
    layout = FakeLayout()
    rna = bpy.ops.transient.register.get_rna_type()
    TRANSIENT_OT_register.draw(SimpleNamespace(layout=layout, bl_rna=rna), bpy.context)
    assert [e[2] for e in layout.log if e[0] == "prop"] == [
        "use_selection", "rigidity", "prealign", "copy", "all_embeddings", "reset"]


# -- overlay -----------------------------------------------------------------------------------

def test_lattice_overlay_geometry(gp):
    animate(gp)
    gp.location = (1.0, 2.0, 3.0)
    bpy.context.view_layer.update()
    m = session.get_model(gp, LAYER)
    scene = overlay.ShownFrame(gp, gp.data.layers[LAYER], m, 7, -1)    # no active one: the first
    lines, points = overlay.lattice_layer(scene, None)
    shown = utils.shown_embeddings(m, 7)
    assert len(lines) == len(shown) and points == []
    (rgba, pts, width), (e, s) = lines[0], shown[0]
    assert rgba == tuple(e.color) + (0.8,) and width == overlay.LATTICE_WIDTH
    V, _ = m.lattice_at(e, s, 7)
    plane = V[e.lattice.edges()].reshape(-1, 2)
    assert pts.shape == (len(plane), 3) and pts.dtype == np.float32
    # front plane: (u, v) -> (x, z), then the object's translation
    assert np.allclose(pts[:, 0], plane[:, 0] + 1.0, atol=1e-6)
    assert np.allclose(pts[:, 1], 2.0, atol=1e-6)
    assert np.allclose(pts[:, 2], plane[:, 1] + 3.0, atol=1e-6)


def test_onion_skin_geometry(gp):
    animate(gp)
    m = session.get_model(gp, LAYER)
    layer = gp.data.layers[LAYER]
    lines = overlay.onion_lines(gp, layer, m, 7, 2, opacity=0.4)
    assert [round(rgba[3], 6) for rgba, _ in lines] == [0.4, 0.4, 0.2, 0.2]
    assert [rgba[:3] for rgba, _ in lines] == [overlay.ONION_BEFORE, overlay.ONION_AFTER] * 2
    strokes = m.evaluate(6)
    seg = strokes.segments()
    assert np.allclose(lines[0][1][:, [0, 2]], strokes.points[seg].reshape(-1, 2), atol=1e-6)
    # frames outside the animation are left out
    assert len(overlay.onion_lines(gp, layer, m, 1, 2)) == 2


def test_warp_preview_geometry(gp):
    animate(gp)
    m = session.get_model(gp, LAYER)
    e = m.embeddings[0]
    state = {"object": gp.name, "layer": LAYER, "plane": "FRONT", "lattice": e.lattice,
             "V": e.keys[-1].V + 0.5, "color": e.color, "pins": [(0.1, 0.2)], "mode": 'WARP'}
    rgb, pts, pins = warp_lattice.warp_lines(gp, gp.data.layers[LAYER], state)
    assert pts.shape == (2 * len(e.lattice.edges()), 3)
    assert np.allclose(pins, [[0.1, 0.0, 0.2]])


def test_overlay_draw_is_a_no_op_headless(gp):
    animate(gp)
    settings = bpy.context.scene.transient_settings
    settings.show_lattice = settings.show_onion = True
    warp_lattice.preview = None
    overlay.draw()
    assert overlay._broken is None
    assert overlay._handle is not None


def test_overlay_geometry_follows_the_switches(gp):
    animate(gp)
    settings = bpy.context.scene.transient_settings
    warp_lattice.preview = None
    settings.show_lattice = settings.show_onion = False
    assert overlay.geometry(bpy.context) == ([], [])
    settings.show_lattice = True
    lines, points = overlay.geometry(bpy.context)
    e = session.get_model(gp, LAYER).embeddings[0]
    assert [(rgba, w) for rgba, _, w in lines] == [(e.color + (0.8,), overlay.LATTICE_WIDTH)]
    assert points == []
    settings.show_onion = True
    lines, _ = overlay.geometry(bpy.context)
    assert len(lines) == 4 + 1 and lines[0][2] == overlay.ONION_WIDTH
    # a warp in progress is drawn instead of the stored lattice, with its pins: by the
    # operator's own draw handler, which claims the layer's lattice from the overlay
    warp_lattice.preview = {"object": gp.name, "layer": LAYER, "plane": "FRONT", "lattice": e.lattice,
                            "V": e.keys[-1].V, "color": e.color, "pins": [(0.0, 0.0)], "mode": 'WARP'}
    overlay_claims.claim("transient.warp_lattice", gp.name, LAYER, ("lattice", "pins"))
    try:
        settings.show_onion = False
        assert overlay.geometry(bpy.context) == ([], [])
        lines, points = warp_lattice.preview_geometry()
        assert [rgba for rgba, _, _ in lines] == [e.color + (1.0,)] and len(points) == 1
    finally:
        warp_lattice.preview = None
        overlay_claims.release("transient.warp_lattice")


OFFSCREEN_BODY = r"""
from transient_embeddings.ui import overlay
obj, layer = ball_object()
bpy.ops.transient.animate_layer()
bpy.context.scene.transient_settings.show_lattice = True
lines, points = overlay.geometry(bpy.context)
point = [((1.0, 1.0, 1.0, 1.0), np.concatenate([p for _, p, _ in lines])[:1], 6.0)]
px = render(lines, point, 96, draw=overlay.draw_geometry)
drawn = px[px[:, 3] > 0.05]
red = drawn[(drawn[:, 0] > 2 * drawn[:, 1]) & (drawn[:, 0] > 2 * drawn[:, 2])]
white = drawn[np.all(drawn[:, :3] > 0.9, axis=1)]
print("PIXELS", len(drawn), len(red), len(white))
"""


def test_overlay_draws_into_an_offscreen_buffer(tmp_path):
    """The real gpu path (shaders, uniforms, batches) in a separate process:
    ``gpu.init()`` (bpy 5.3 module, software EGL) must not touch this one."""
    drawn, red, white = harness.run_offscreen(OFFSCREEN_BODY, tmp_path)
    # the lattice of embedding 0 is drawn in its colour (red), the point in white
    assert drawn > 300 and red > 0.8 * (drawn - white) and white > 0


def test_spacing_panel_lists_a_window_of_ticks_on_a_long_segment(gp):
    # issue 19: one Set Tick row per frame was 100,004 buttons on every redraw
    animate(gp)
    assert bpy.ops.transient.move_boundary(frame=25, new_frame=200_013) == {'FINISHED'}
    assert bpy.ops.transient.move_boundary(frame=13, new_frame=100_013) == {'FINISHED'}
    bpy.context.scene.frame_set(50_000)
    spacing = draw_panel(panels.VIEW3D_PT_transient_spacing)
    frames = [e[3] for e in spacing.log if e[:3] == ("set", "transient.set_tick", "frame")]
    assert frames == list(range(50_000 - 7, 50_000 + 8)) and len(frames) == panels.TICK_ROWS
    assert "Ticks 49993 – 50007 of 100,011 frames" in spacing.labels()
    assert any("Edit Spacing" in t for t in spacing.labels())
    model = session.get_model(gp, LAYER)
    chart = model.embeddings[0].segments[0].spacing
    values = [e[3] for e in spacing.log if e[:3] == ("set", "transient.set_tick", "value")]
    assert values == chart.ticks[frames[0] - chart.f0:frames[-1] - chart.f0 + 1].tolist()
    bpy.context.scene.frame_set(3)
    near_start = draw_panel(panels.VIEW3D_PT_transient_spacing)
    assert [e[3] for e in near_start.log if e[:3] == ("set", "transient.set_tick", "frame")] == list(range(2, 17))
