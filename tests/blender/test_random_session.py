# SPDX-License-Identifier: GPL-3.0-or-later
"""200 seeded random steps (tools/random_session.py): operators with random and
extreme arguments, hand key edits, layer renames/moves/duplicates, undo/redo,
save/reload. After every step no traceback escaped, no hand-drawn layer changed
except by a step whose job is to change it, every output is finite; the file
reloads. ``make soak`` runs 2,000 steps with a printed seed."""

import pytest

bpy = pytest.importorskip("bpy")

import random_session  # noqa: E402  (tools/, on sys.path through tests/conftest.py)
import transient_embeddings as package  # noqa: E402


def test_random_session_of_200_steps():
    try:
        kinds = random_session.run(seed=20261217, steps=200)
    finally:
        package.unregister()
        bpy.ops.wm.read_factory_settings(use_empty=True)
    assert sum(kinds.values()) == 200
    assert len(kinds) >= 25          # nearly every kind of step ran


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_undo_redo_storms_land_only_in_states_the_run_reached(seed):
    # issue 19 §2: after every single undo and redo the file is what the direct run
    # showed at that step (seeds 1-3 held a dope-sheet move undone to its old boundaries)
    try:
        assert random_session.storm(seed, steps=50, moves=50) == 50
    finally:
        package.unregister()
        bpy.ops.wm.read_factory_settings(use_empty=True)
