# SPDX-License-Identifier: GPL-3.0-or-later
"""When Blender drops a running modal tool (issue 19 §1): ``cancel()`` gives back its
draw handler, overlay claims and preview state, and the ``load_pre`` handler does
the same for every tool still running (the backstop). Both called directly."""

import pytest

bpy = pytest.importorskip("bpy")

import harness  # noqa: E402
import scenes  # noqa: E402
from operator_standin import FakeCollection  # noqa: E402  (tools/)
from transient_embeddings import overlay_claims  # noqa: E402
from transient_embeddings.grease_pencil import handlers  # noqa: E402
from transient_embeddings.operators import edit_cells, edit_spacing, edit_trajectory, modal  # noqa: E402
from transient_embeddings.operators import warp_lattice  # noqa: E402

extension = pytest.fixture(scope="module", autouse=True)(scenes.registered_extension)


def _tools():
    steps = {k: v for k, v in warp_lattice.STEP_DEFAULTS.items() if k != "name"}
    return {
        "warp": (warp_lattice, lambda: harness.FakeOperator(
            warp_lattice.TRANSIENT_OT_warp_lattice, steps=FakeCollection(steps), glide=False,
            use_selection=True, rigidity=10)),
        "cells": (edit_cells, lambda: harness.FakeOperator(
            edit_cells.TRANSIENT_OT_edit_cells, mode='ADD', radius=0.0, location=(0.0, 0.0),
            path=FakeCollection({"location": (0.0, 0.0)}))),
        "spacing": (edit_spacing, lambda: harness.FakeOperator(
            edit_spacing.TRANSIENT_OT_edit_spacing, preset='NONE', strength=1.0,
            ticks=FakeCollection({"frame": 0, "value": 0.0}), all_embeddings=False)),
        "trajectory": (edit_trajectory, lambda: harness.FakeOperator(
            edit_trajectory.TRANSIENT_OT_edit_trajectory, aligned=True, start_handle=(0.0, 0.0),
            end_handle=(0.0, 0.0))),
    }


@pytest.fixture
def ctx(monkeypatch):
    obj = scenes.animated_balls()
    assert bpy.ops.transient.register() == {'FINISHED'}
    assert bpy.ops.transient.add_constraint(location=(0.0, 0.0)) == {'FINISHED'}
    bpy.context.scene.frame_set(4)
    return harness.modal_context(monkeypatch, obj)


def _start(ctx, name):
    module, make = _tools()[name]
    op = make()
    if name in ("cells", "trajectory"):
        op._set = {"mode", "radius"} if name == "cells" else set()
    handlers_before = len(modal.running())
    assert op.invoke(ctx, harness.event('NONE')) == {'RUNNING_MODAL'}
    assert module.preview is not None and op._handle is not None
    assert len(modal.running()) == handlers_before + 1
    for what in op.overlay_claims:
        assert overlay_claims.claimed("GP", "Lines", what)
    return module, op


def _released(module, op):
    assert module.preview is None and op._handle is None
    assert modal.running() == []
    for what in ("lattice", "pins", "trajectories", "spacing", "cells"):
        assert not overlay_claims.claimed("GP", "Lines", what)


@pytest.mark.parametrize("name", ["warp", "cells", "spacing", "trajectory"])
def test_cancel_gives_back_the_draw_handler_and_the_claims(ctx, name):
    module, op = _start(ctx, name)
    op.cancel(ctx)
    _released(module, op)
    op.cancel(ctx)            # twice (Blender may call it after the run ended): nothing left to do
    _released(module, op)


@pytest.mark.parametrize("name", ["warp", "cells", "spacing", "trajectory"])
def test_load_pre_releases_every_running_tool(ctx, name):
    module, op = _start(ctx, name)
    assert any(cb is modal.release_all for cb in handlers._BEFORE_LOAD)
    assert any(f is handlers.on_load_pre for f in bpy.app.handlers.load_pre)
    handlers.on_load_pre()
    _released(module, op)
    # a tool that ended normally is no longer listed
    module, op = _start(ctx, name)
    assert op.modal(ctx, harness.event('ESC')) == {'CANCELLED'}
    _released(module, op)
