# SPDX-License-Identifier: GPL-3.0-or-later
"""The Blender data side: Grease Pencil v3 data in and out of the engine.

Everything here may import ``bpy``; nothing in ``core/`` may. Only this
package reads or writes Blender data: operators and panels call
:mod:`.session`, which calls the rooms below it. Top to bottom (each room
imports only rooms further down; ``tools/layering.py`` checks it and draws
the picture in ``docs/architecture.md``):

- :mod:`.handlers` — every ``bpy.app.handlers`` entry (frame change, load,
  undo/redo, depsgraph) and the interface's subscriptions.
- :mod:`.guides`, :mod:`.active` — guide layers for sketched trajectories;
  what is active on an object (layer, embedding, constraint:
  ``Object.transient_state``, registered here, below the interface).
- :mod:`.session` — the facade: animate a layer, edit its model by value
  (``edit_model``), key drawings in and out, preview, bake, sync, status.
- :mod:`.end_key` — the end-key layer (an end key's strokes for redrawing).
- :mod:`.runtime`, :mod:`.sync`, :mod:`.bake`, :mod:`.preview` — the live
  output written on a frame change; source keys versus interval boundaries
  and changed key drawings; inbetweens as ``GENERATED`` keyframes; the
  source's dimming and render exclusion.
- :mod:`.ownership`, :mod:`.visibility` — which layers are ours (identity, the
  check before every write); which embeddings the output shows.
- :mod:`.store` — the model persisted as a custom property on the GP
  data-block (encoding, validation on load) and the cache of loaded models.
- :mod:`.layers`, :mod:`.state` — layers and frames (output placement,
  display settings, moving and removing keys); per-layer runtime state.
- :mod:`.drawing_io` — the one place that reads a GP drawing into
  :class:`~..core.strokes.Strokes` and writes strokes back (bulk
  ``foreach_get``/``foreach_set`` only), plus a drawing's fingerprint.
- :mod:`.compat`, :mod:`.errors` — Blender 5.0 / 5.3 differences; the typed
  errors of this side.

Importing this package registers nothing; ``handlers.register()`` adds the
handlers (called by the add-on's ``register``).
"""
