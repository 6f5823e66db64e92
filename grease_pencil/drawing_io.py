# SPDX-License-Identifier: GPL-3.0-or-later
"""Read Grease Pencil v3 drawings into :class:`Strokes` and write strokes back.

This is the one file that touches stroke data of ``bpy.types.GreasePencilDrawing``
(SPEC §3: "reading GP drawings into core arrays and writing strokes back").
Every access is a bulk ``foreach_get``/``foreach_set`` on a numpy buffer of
the attribute's *native* dtype (a float64 buffer for a float attribute is
~250x slower: Blender then converts item by item).

Coordinates
-----------
Positions are the drawing's own (layer-local) coordinates; the layer and
object transforms are not applied. A drawing plane (:data:`PLANES`) names
which axes become the 2D ``points`` (u, v) and which one is carried as the
point attribute ``depth`` (F1: "the out-of-plane coordinate is carried
along unchanged").

Attributes
----------
``read_drawing`` carries every POINT attribute as ``point_attrs`` and every
CURVE attribute as ``stroke_attrs``, in its native dtype and natural shape
(:data:`DATA_TYPES`), except:

- ``position`` (it becomes ``points`` + ``depth``);
- internal attributes (names starting with ``.``: ``.selection``,
  ``.selection_handle_left``, ``.is_fill_guide``...): selection and edit
  state of the source strokes mean nothing on generated strokes;
- the curve-shape attributes in :data:`CURVE_SHAPE_ATTRIBUTES` (``curve_type``,
  Bézier handles, NURBS data): the engine works on polylines, so a Bézier or
  NURBS stroke is read as the polyline through its control points and
  written back as a POLY stroke;
- ``STRING`` attributes (``foreach_get`` cannot read them);
- an attribute named ``depth`` (:data:`DEPTH` is reserved for the
  out-of-plane coordinate).

Vertex groups (deform weights) are not attributes in RNA and are not carried.

Repeated writes
---------------
The frame handler writes the same drawing every frame with the same stroke
layout; a :class:`WriteRecord` passed to :func:`write_drawing` remembers
what was written so the next write sends only the attributes whose values
changed (and nothing at all, no depsgraph update, when none did). Every
attribute written costs twice: the ``foreach_set`` and, inside a frame
change, Blender un-sharing the array from the evaluated copy.

Data types
----------
``write_drawing`` recreates each attribute with a data type chosen in this
order: the ``data_types`` argument (e.g. :func:`attribute_types` of the
source drawing), :data:`BUILTIN_TYPES` for the names Grease Pencil itself
uses, the type of an attribute of that name already on the target drawing
(when its shape fits), and last the array's dtype and shape
(:func:`infer_data_type`). Reading then writing therefore recreates every
type exactly; the one ambiguity of inference alone is (N, 4) float, taken
as ``FLOAT_COLOR`` (not ``QUATERNION``/``FLOAT4``) unless told otherwise.
"""

import hashlib
import zlib

import bpy
import numpy as np

from ..core.errors import StrokeError
from .errors import DrawingError
from ..core.strokes import Strokes
from . import compat




#: Name of the point attribute holding the out-of-plane coordinate.
DEPTH = "depth"

#: Drawing planes: name -> (u axis, v axis, depth axis), axes 0=X, 1=Y, 2=Z.
#: For each plane the 2D points read unmirrored in the Blender view of that
#: name: FRONT (numpad 1, looking along +Y) shows +X right, +Z up; SIDE is the
#: *Right* view (numpad 3, looking along -X) with +Y right, +Z up; TOP
#: (numpad 7, looking along -Z) shows +X right, +Y up. In every plane u x v
#: points toward the viewer, so counter-clockwise in (u, v) is
#: counter-clockwise on screen. ``depth`` is the raw third coordinate (no
#: sign flip), so writing back restores positions bit for bit.
PLANES = {
    "FRONT": (0, 2, 1),
    "SIDE": (1, 2, 0),
    "TOP": (0, 1, 2),
}

#: data_type -> (numpy dtype, trailing shape, foreach property). Buffers use
#: the native dtype so foreach_get/set copy memory instead of converting.
#: ``BYTE_COLOR`` is carried as uint8 (the stored sRGB bytes) through the
#: ``color_srgb`` property (x/255 in, round(x*255) out: exact).
DATA_TYPES = {
    "FLOAT": (np.float32, (), "value"),
    "INT": (np.int32, (), "value"),
    "INT8": (np.int8, (), "value"),
    "BOOLEAN": (np.bool_, (), "value"),
    "FLOAT2": (np.float32, (2,), "vector"),
    "FLOAT_VECTOR": (np.float32, (3,), "vector"),
    "FLOAT4": (np.float32, (4,), "vector"),
    "FLOAT_COLOR": (np.float32, (4,), "color"),
    "BYTE_COLOR": (np.uint8, (4,), "color_srgb"),
    "QUATERNION": (np.float32, (4,), "value"),
    "FLOAT4X4": (np.float32, (4, 4), "value"),
    "INT16_2D": (np.int16, (2,), "value"),
    "INT32_2D": (np.int32, (2,), "value"),
}

#: The attributes Grease Pencil itself reads, with the domain and type it
#: expects (RNA does not enforce them: ``attributes.new('radius', 'INT', ...)``
#: succeeds, and GP would then read truncated radii).
BUILTIN_TYPES = {
    "radius": ("POINT", "FLOAT"),
    "opacity": ("POINT", "FLOAT"),
    "vertex_color": ("POINT", "FLOAT_COLOR"),
    "rotation": ("POINT", "FLOAT"),
    "delta_time": ("POINT", "FLOAT"),
    "cyclic": ("CURVE", "BOOLEAN"),
    "material_index": ("CURVE", "INT"),
    "start_cap": ("CURVE", "INT8"),
    "end_cap": ("CURVE", "INT8"),
    "softness": ("CURVE", "FLOAT"),
    "aspect_ratio": ("CURVE", "FLOAT"),
    "fill_color": ("CURVE", "FLOAT_COLOR"),
    "fill_opacity": ("CURVE", "FLOAT"),
    "fill_id": ("CURVE", "INT"),
    "hide_stroke": ("CURVE", "BOOLEAN"),
    "init_time": ("CURVE", "FLOAT"),
    "uv_rotation": ("CURVE", "FLOAT"),
    "uv_translation": ("CURVE", "FLOAT2"),
    "uv_scale": ("CURVE", "FLOAT2"),
}

#: Attributes describing curve shape beyond a polyline; never carried.
CURVE_SHAPE_ATTRIBUTES = frozenset((
    "curve_type", "handle_left", "handle_right", "handle_type_left", "handle_type_right",
    "nurbs_weight", "nurbs_order", "knots_mode", "resolution", "normal_mode"))

_DOMAINS = {"POINT": 0, "CURVE": 1}
_POLY = 1  # CURVE_TYPE_POLY


def _check_plane(plane):
    try:
        return PLANES[plane]
    except (KeyError, TypeError):
        raise DrawingError(f"unknown drawing plane {plane!r}; use one of {', '.join(PLANES)}") from None


def _enum_names(prop):
    return {item.value: item.identifier
            for item in bpy.types.Attribute.bl_rna.properties[prop].enum_items}


_DOMAIN_NAMES = _enum_names("domain")
_TYPE_NAMES = _enum_names("data_type")


def _table(attributes):
    """[(name, domain, data_type)] of every attribute, in collection order.

    Three bulk calls instead of three RNA property reads per attribute.
    """
    names = attributes.keys()
    domains = np.empty(len(names), np.int32)
    types = np.empty(len(names), np.int32)
    if names:
        attributes.foreach_get("domain", domains)
        attributes.foreach_get("data_type", types)
    return [(name, _DOMAIN_NAMES.get(int(dm), "?"), _TYPE_NAMES.get(int(dt), "?"))
            for name, dm, dt in zip(names, domains.tolist(), types.tolist())]


#: How to make linked or override data editable, as Blender's menus say it (5.0 and 5.3).
MAKE_LOCAL = "make it local (Object \u25b8 Relations \u25b8 Make Local \u25b8 Selected Objects and Data)"


def not_editable(owner, what="data"):
    """Why the extension must not write ``owner`` (an ID), or None.

    Linked data cannot be edited; a library override can, but Blender keeps
    none of this extension's edits of it on save (its custom property, new
    frames, layer settings are gone after reload), so it is refused the same way.
    """
    if owner.is_evaluated:
        return f"the {what} belongs to an evaluated copy of '{owner.name}'; write to the original"
    if not owner.is_editable or owner.library is not None:
        return f"the {what} belongs to '{owner.name}', which is linked from a library: {MAKE_LOCAL}"
    if owner.override_library is not None:
        return (f"the {what} belongs to '{owner.name}', a library override, whose edits by this "
                f"extension Blender does not save: {MAKE_LOCAL}")
    return None


def check_editable(data, what="drawing"):
    """Raise :class:`DrawingError` unless ``data`` (an ID or a struct inside one) may be edited.

    RNA itself does not refuse: ``add_strokes`` and ``foreach_set`` happily
    modify a Grease Pencil linked from a library (changes that are lost on
    reload), a library override (the same on save) or an evaluated copy
    (overwritten at the next evaluation). See :func:`not_editable`.
    """
    reason = not_editable(data.id_data, what)
    if reason is not None:
        raise DrawingError(reason)


def _carried(name, domain, data_type):
    """True for the attributes read_drawing carries (see module docstring)."""
    return not (name == "position" or name == DEPTH or name.startswith(".")
                or name in CURVE_SHAPE_ATTRIBUTES or domain not in _DOMAINS
                or data_type not in DATA_TYPES)


def _get(attribute, data_type, count):
    """(count, ...) array of one attribute, native dtype."""
    dtype, shape, prop = DATA_TYPES[data_type]
    if data_type == "BYTE_COLOR":
        buf = np.empty(count * 4, np.float32)
        if count:
            attribute.data.foreach_get(prop, buf)
        return np.rint(buf * 255.0).astype(np.uint8).reshape(count, 4)
    buf = np.empty((count,) + shape, dtype)
    if count:
        attribute.data.foreach_get(prop, buf.reshape(-1))
    return buf


def _native(data_type, values):
    """The buffer ``foreach_set`` takes for ``values`` (native dtype, contiguous)."""
    if data_type == "BYTE_COLOR":
        return (np.clip(np.rint(np.asarray(values, np.float64)), 0, 255) / 255.0).astype(np.float32)
    return np.ascontiguousarray(values, dtype=DATA_TYPES[data_type][0])


def _set(attribute, data_type, values, buf=None):
    """Write one attribute; returns the native buffer written."""
    if buf is None:
        buf = _native(data_type, values)
    attribute.data.foreach_set(DATA_TYPES[data_type][2], buf.reshape(-1))
    return buf


def attribute_types(drawing):
    """{name: (domain, data_type)} of the attributes :func:`read_drawing` carries.

    Pass it as ``data_types`` to :func:`write_drawing` to recreate exactly the
    source types (it is only needed for (N, 4) float attributes that are not
    colours, e.g. ``QUATERNION``).
    """
    return {name: (domain, data_type) for name, domain, data_type in _table(drawing.attributes)
            if _carried(name, domain, data_type)}


def read_drawing(drawing, plane="FRONT", validate=True):
    """The strokes of a GP drawing as :class:`Strokes`.

    Parameters
    ----------
    drawing : bpy.types.GreasePencilDrawing
    plane : {'FRONT', 'SIDE', 'TOP'}
        Which coordinates become ``points`` (see :data:`PLANES`).
    validate : bool
        Refuse non-finite positions (any of the three coordinates, the
        out-of-plane one included) and check the result.

    Returns
    -------
    Strokes
        ``points`` (N, 2) float64; ``offsets`` (S + 1,) int64;
        ``point_attrs[DEPTH]`` (N,) float64 plus every carried POINT
        attribute; ``stroke_attrs`` every carried CURVE attribute (native
        dtypes, shapes from :data:`DATA_TYPES`).

    Raises
    ------
    DrawingError
        Unknown plane; with ``validate``, a point with a NaN or infinite
        coordinate (the message gives how many and the first one).
    StrokeError
        With ``validate``, an inconsistent result.
    """
    u, v, d = _check_plane(plane)
    attributes = drawing.attributes
    n_points = attributes.domain_size("POINT")
    n_strokes = attributes.domain_size("CURVE")
    offsets = np.zeros(n_strokes + 1, np.int32)
    if n_strokes:  # an empty drawing has no offsets array (foreach_get refuses)
        drawing.curve_offsets.foreach_get("value", offsets)
    positions = _get(attributes["position"], "FLOAT_VECTOR", n_points) if n_points else np.zeros((0, 3), np.float32)
    if validate:
        _check_finite(positions, offsets)
    point_attrs = {DEPTH: positions[:, d].astype(np.float64)}
    stroke_attrs = {}
    for name, domain, data_type in _table(attributes):
        if not _carried(name, domain, data_type):
            continue
        if domain == "POINT":
            point_attrs[name] = _get(attributes[name], data_type, n_points)
        else:
            stroke_attrs[name] = _get(attributes[name], data_type, n_strokes)
    if validate:
        _check_finite_attributes(point_attrs, stroke_attrs, offsets)
    points = np.empty((n_points, 2))
    points[:, 0] = positions[:, u]
    points[:, 1] = positions[:, v]
    return Strokes(points, offsets.astype(np.int64),
                   point_attrs, stroke_attrs, validate=validate)


def _check_finite_attributes(point_attrs, stroke_attrs, offsets):
    """DrawingError naming the attribute when a float value (radius, opacity...) is NaN
    or infinite: the same rule as positions, so no such value gets into a model."""
    for domain, attrs in (("point", point_attrs), ("stroke", stroke_attrs)):
        for name, a in attrs.items():
            if a.dtype.kind != "f" or not a.size or np.isfinite(a).all():   # flat: ~20x a per-row .all
                continue
            finite = np.isfinite(a).reshape(len(a), -1).all(axis=1)
            bad = np.flatnonzero(~finite)
            first = int(bad[0])
            stroke = first if domain == "stroke" else int(np.searchsorted(offsets, first, side="right")) - 1
            raise DrawingError(f"{len(bad)} {domain}(s) have a NaN or infinite '{name}' (first in "
                               f"stroke {stroke}); fix those values in the drawing and try again")


def _check_finite(positions, offsets):
    """DrawingError naming the count when a position (any axis) is NaN or infinite."""
    if np.isfinite(positions).all():    # flat: ~20x faster than per row
        return
    finite = np.isfinite(positions).all(axis=1)
    bad = np.flatnonzero(~finite)
    first = int(bad[0])
    stroke = int(np.searchsorted(offsets, first, side="right")) - 1
    raise DrawingError(
        f"{len(bad)} of {len(positions)} point(s) have a NaN or infinite coordinate "
        f"(the first: point {first - int(offsets[stroke])} of stroke {stroke}, at "
        f"{tuple(float(x) for x in positions[first])}); fix or delete those strokes")


def infer_data_type(values):
    """The GP attribute data type that stores ``values`` (rows, ...) exactly.

    bool -> BOOLEAN; int8 -> INT8; other integers -> INT; (2,) int16 ->
    INT16_2D; (2,) other integers -> INT32_2D; (4,) uint8 -> BYTE_COLOR;
    floats: () FLOAT, (2,) FLOAT2, (3,) FLOAT_VECTOR, (4,) FLOAT_COLOR,
    (4, 4) FLOAT4X4. Returns None when no type fits.
    """
    values = np.asarray(values)
    kind, shape = values.dtype.kind, values.shape[1:]
    if kind == "b":
        return "BOOLEAN" if shape == () else None
    if kind in "iu":
        if shape == ():
            return "INT8" if values.dtype == np.int8 else "INT"
        if shape == (2,):
            return "INT16_2D" if values.dtype == np.int16 else "INT32_2D"
        if shape == (4,) and values.dtype == np.uint8:
            return "BYTE_COLOR"
        return None
    if kind == "f":
        return {(): "FLOAT", (2,): "FLOAT2", (3,): "FLOAT_VECTOR",
                (4,): "FLOAT_COLOR", (4, 4): "FLOAT4X4"}.get(shape)
    return None


def _fits(data_type, values):
    """True when ``values`` can be stored in an attribute of ``data_type``."""
    entry = DATA_TYPES.get(data_type)
    if entry is None or data_type not in compat.ATTRIBUTE_TYPES:
        return False
    dtype, shape, _ = entry
    if values.shape[1:] != shape:
        return False
    kind = values.dtype.kind
    if dtype is np.bool_:
        return kind in "biu"
    if np.dtype(dtype).kind in "iu" and data_type != "BYTE_COLOR":
        return kind in "biu"
    return kind in "biuf"


def _plan(strokes, data_types, existing):
    """[(name, domain, data_type, values)] of every attribute to write."""
    plan = []
    for domain, attrs in (("POINT", strokes.point_attrs), ("CURVE", strokes.stroke_attrs)):
        for name, values in attrs.items():
            if domain == "POINT" and name == DEPTH:
                continue
            if name == DEPTH:
                raise DrawingError(f"'{DEPTH}' is reserved for the out-of-plane coordinate of points")
            if name == "position" or name.startswith(".") or name in CURVE_SHAPE_ATTRIBUTES:
                raise DrawingError(f"attribute '{name}' is managed by Grease Pencil and cannot be written")
            if domain == "CURVE" and name in strokes.point_attrs:
                raise DrawingError(f"attribute '{name}' is both a point and a stroke attribute")
            values = np.asarray(values)
            data_type = None
            hint = (data_types or {}).get(name)
            if isinstance(hint, tuple):
                hint = hint[1] if hint[0] == domain else None
            builtin = BUILTIN_TYPES.get(name)
            old = existing.get(name)
            for candidate in (hint, builtin[1] if builtin and builtin[0] == domain else None,
                              old[1] if old and old[0] == domain else None, infer_data_type(values)):
                if candidate is not None and _fits(candidate, values):
                    data_type = candidate
                    break
            if data_type is None:
                raise DrawingError(
                    f"attribute '{name}' ({values.dtype}, shape {values.shape}) fits no Grease Pencil attribute type")
            plan.append((name, domain, data_type, values))
    return plan


class WriteRecord:
    """What :func:`write_drawing` last wrote into one drawing, so the next write
    of the same layout only sends the values that changed (the frame handler's
    case: within an interval only positions and radii move).

    A caller keeps one per drawing it writes repeatedly and passes it to every
    write; :func:`write_drawing` fills it. It is used only while it matches
    the drawing — same drawing (pointer), plane, point, stroke and attribute
    counts, stroke offsets, attribute names, dtypes and shapes, no
    ``data_types`` — and otherwise a full write refills it. Values changed
    behind its back with the counts kept (another script writing the same
    drawing, undo restoring it at the same address) are not seen: a caller
    that knows the drawing was replaced or edited calls :meth:`clear`.
    An array that is the very object last written is unchanged (Strokes' arrays
    are values, never modified in place): not compared again.
    """

    __slots__ = ("pointer", "plane", "n_points", "n_strokes", "n_attributes", "offsets",
                 "layout", "buffers", "sources")

    def __init__(self):
        self.clear()

    def clear(self):
        """Forget everything: the next write is a full one."""
        self.pointer = None
        self.plane = None
        self.n_points = self.n_strokes = self.n_attributes = -1
        self.offsets = None
        self.layout = None   # ((name, domain, data_type, dtype, trailing shape), ...)
        self.buffers = {}    # name -> native buffer last written ("position": (N, 3) float32)
        self.sources = {}    # name -> the array object those values came from (kept by reference)

    @property
    def valid(self):
        return self.pointer is not None

    def follow_copy(self, drawing):
        """``drawing`` was just copied (``frames.copy``) from the one this record last
        wrote: the record now describes the copy (the bake: what a frame does not
        change is not written, and stays shared with the previous frame's drawing)."""
        if self.valid:
            self.pointer = drawing.as_pointer()


def _layout_key(strokes):
    """(domain, name, dtype, trailing shape) of every attribute to write, in plan order."""
    out = [("POINT", k, v.dtype, v.shape[1:]) for k, v in strokes.point_attrs.items() if k != DEPTH]
    out += [("CURVE", k, v.dtype, v.shape[1:]) for k, v in strokes.stroke_attrs.items()]
    return tuple(out)


def _positions(strokes, axes):
    u, v, d = axes
    positions = np.empty((strokes.n_points, 3), np.float32)
    positions[:, u] = strokes.points[:, 0]
    positions[:, v] = strokes.points[:, 1]
    positions[:, d] = strokes.point_attrs.get(DEPTH, 0.0)
    return positions


def _same(a, b):
    """``array_equal`` that usually answers "no" from a strided sample of 64 values."""
    if b is None or a.shape != b.shape or a.dtype != b.dtype:
        return False
    fa, fb = a.reshape(-1), b.reshape(-1)
    step = max(len(fa) // 64, 1)
    return bool(np.array_equal(fa[::step], fb[::step]) and np.array_equal(fa, fb))


def _rewrite(drawing, strokes, plane, axes, record):
    """Write only the values that differ from ``record``; None when it does not apply.

    Returns True when something was written, False when the drawing already
    held exactly these values (nothing is touched, nothing is tagged).
    """
    if record.pointer != drawing.as_pointer() or record.plane != plane:
        return None
    if len(strokes.offsets) != len(record.offsets) or not np.array_equal(strokes.offsets, record.offsets):
        return None
    attributes = drawing.attributes
    if (attributes.domain_size("POINT") != record.n_points
            or attributes.domain_size("CURVE") != record.n_strokes
            or len(attributes) != record.n_attributes):
        return None
    if tuple(x[:2] + x[3:] for x in record.layout) != _layout_key(strokes):
        return None
    _check_shapes(strokes)
    buffers, sources = record.buffers, record.sources
    written = False
    for (domain, name, data_type, _, _) in record.layout:
        values = (strokes.point_attrs if domain == "POINT" else strokes.stroke_attrs)[name]
        if values is sources.get(name):
            continue       # the array last written (values are never modified in place)
        sources[name] = values
        buf = _native(data_type, values)
        if _same(buf, buffers.get(name)):
            continue
        if buf is values:  # no conversion: keep our own copy to compare with next time
            buf = buf.copy()
        buffers[name] = _set(attributes[name], data_type, values, buf)
        written = True
    positions = _positions(strokes, axes)
    if not _same(positions, buffers.get("position")):
        attributes["position"].data.foreach_set("vector", positions.reshape(-1))
        buffers["position"] = positions
        drawing.tag_positions_changed()
        written = True
    return written


def _remember(record, drawing, strokes, plane, plan, buffers):
    if not strokes.n_points:
        record.clear()   # an empty drawing: a full write is as cheap
        return
    attributes = drawing.attributes
    record.pointer = drawing.as_pointer()
    record.plane = plane
    record.n_points = attributes.domain_size("POINT")
    record.n_strokes = attributes.domain_size("CURVE")
    record.n_attributes = len(attributes)
    record.offsets = strokes.offsets.copy()
    record.layout = tuple((domain, name, data_type, np.asarray(values).dtype, np.shape(values)[1:])
                          for name, domain, data_type, values in plan)
    record.buffers = buffers
    record.sources = {name: values for name, _, _, values in plan}


def write_drawing(drawing, strokes, plane="FRONT", data_types=None, record=None, checked=False):
    """Replace the content of a GP drawing with ``strokes``.

    Afterwards the drawing holds exactly the non-empty strokes of
    ``strokes``, all of type POLY, with positions rebuilt from ``points`` and
    ``point_attrs[DEPTH]`` (0 where absent), one attribute per entry of
    ``point_attrs``/``stroke_attrs`` (types: see module docstring), plus
    ``position`` and ``curve_type``. Positions and float attributes are
    stored as float32 (values that are not float32-representable round).
    Other attributes are removed, except
    internal ones (``.selection``...) which are kept and reset to their
    zero default (nothing selected). Vertex groups are left alone. When the
    stroke sizes are those already in the drawing, strokes are kept and
    only values are overwritten (no reallocation). A drawing shared by
    several keyframes (instanced) changes at all of them.

    Strokes with zero points are dropped: Grease Pencil cannot hold an empty
    stroke (``add_strokes([0])`` makes a one-point stroke). Zero strokes
    clear the drawing.

    Parameters
    ----------
    drawing : bpy.types.GreasePencilDrawing
    strokes : Strokes
    plane : {'FRONT', 'SIDE', 'TOP'}
    data_types : dict of str -> data_type or (domain, data_type), optional
        Attribute types to use (e.g. ``attribute_types(source_drawing)``).
    record : WriteRecord, optional
        What the last write into this drawing wrote (see :class:`WriteRecord`);
        when it matches, only the attributes whose values differ are
        written (positions are tagged changed only when they changed), and
        internal attributes keep their values. Updated in place.
    checked : bool
        The caller has just checked that the data-block may be edited
        (:func:`check_editable`, once for its call): not checked again.

    Returns
    -------
    bool
        False when ``record`` showed that the drawing already held exactly
        these strokes (nothing was written or tagged), else True.

    Raises
    ------
    DrawingError
        Unknown plane, an attribute no GP type can hold, or a drawing that
        must not be edited (linked from a library, evaluated copy); raised
        before the drawing is touched.
    StrokeError
        Attribute arrays of the wrong length (also before any change).
    """
    axes = _check_plane(plane)
    if not checked:
        check_editable(drawing)
    if record is not None and record.valid and data_types is None:
        written = _rewrite(drawing, strokes, plane, axes, record)
        if written is not None:
            return written
    if record is not None:
        record.clear()
    _check_shapes(strokes)
    lengths = strokes.lengths
    if strokes.n_strokes and not lengths.all():
        strokes = strokes.subset(np.flatnonzero(lengths))
        lengths = strokes.lengths
    attributes = drawing.attributes
    existing = {name: (domain, data_type) for name, domain, data_type in _table(attributes)}
    plan = _plan(strokes, data_types, existing)

    # Topology. Unchanged offsets (the usual case for a frame handler within
    # an interval) keep the strokes and only reset internal attributes;
    # otherwise removing everything then adding is cheaper than
    # resize_strokes and gives kept (internal) attributes fresh zero values.
    n_old = attributes.domain_size("CURVE")
    same = False
    if n_old and n_old == len(lengths) and attributes.domain_size("POINT") == strokes.n_points:
        old = np.empty(n_old + 1, np.int32)
        drawing.curve_offsets.foreach_get("value", old)
        same = bool(np.array_equal(old, strokes.offsets))
    if not same:
        if n_old:
            drawing.remove_strokes()
        if len(lengths):
            drawing.add_strokes(lengths.tolist())

    # Attribute set first (new/remove may reallocate the attribute array and
    # invalidate attribute references), then the values.
    wanted = {name: (domain, data_type) for name, domain, data_type, _ in plan}
    for name, kind in existing.items():
        if name in ("position", "curve_type"):
            continue
        if name.startswith("."):
            if same and kind[1] in DATA_TYPES:
                count = strokes.n_points if kind[0] == "POINT" else len(lengths)
                dtype, shape, _ = DATA_TYPES[kind[1]]
                _set(attributes[name], kind[1], np.zeros((count,) + shape, dtype))
            continue
        if wanted.get(name) != kind:
            attributes.remove(attributes[name])
    for name, kind in wanted.items():
        if existing.get(name) != kind:
            attributes.new(name, kind[1], kind[0])
    buffers = {}
    if len(lengths):
        for name, _, data_type, values in plan:
            buf = _set(attributes[name], data_type, values)
            buffers[name] = buf.copy() if buf is values else buf
        positions = _positions(strokes, axes)
        attributes["position"].data.foreach_set("vector", positions.reshape(-1))
        buffers["position"] = positions
        curve_type = attributes.get("curve_type")
        if curve_type is not None and curve_type.data_type == "INT8":
            curve_type.data.foreach_set("value", np.full(len(lengths), _POLY, np.int8))
        drawing.tag_positions_changed()
    if record is not None:
        _remember(record, drawing, strokes, plane, plan, buffers)
    return True


def _check_shapes(strokes):
    """Row counts of every array (cheap; no pass over the values)."""
    o = strokes.offsets
    if o.ndim != 1 or len(o) < 1 or o[0] != 0 or o[-1] != strokes.n_points:
        raise StrokeError("stroke offsets must start at 0 and end at the number of points")
    for kind, attrs, rows in (("point", strokes.point_attrs, strokes.n_points),
                              ("stroke", strokes.stroke_attrs, strokes.n_strokes)):
        for name, values in attrs.items():
            if np.shape(values)[:1] != (rows,):
                raise StrokeError(f"{kind} attribute '{name}' has {np.shape(values)[:1]} rows, expected {rows}")


def _content(drawing, selection=True, record=None):
    """The byte chunks (bytes or contiguous arrays) of a drawing's content: its counts, offsets and every attribute's
    name, type and bytes, attributes in (domain, name) order (the selection ones,
    ``.selection*``, only with ``selection``). ``record``: a :class:`WriteRecord` that
    just wrote the drawing, whose buffers give those values' bytes (not read back)."""
    attributes = drawing.attributes
    n_points = attributes.domain_size("POINT")
    n_strokes = attributes.domain_size("CURVE")
    yield np.array([n_points, n_strokes], np.int64).tobytes()
    known = {} if record is None else dict(
        [((d, n, t), record.buffers[n]) for d, n, t, _, _ in record.layout if t != "BYTE_COLOR"]
        + [(("POINT", "position", "FLOAT_VECTOR"), record.buffers["position"])])
    if n_strokes:
        offsets = None if record is None else record.offsets
        if offsets is None:
            offsets = np.empty(n_strokes + 1, np.int32)
            drawing.curve_offsets.foreach_get("value", offsets)
        yield np.ascontiguousarray(offsets, np.int32)
    entries = sorted((domain, name, data_type) for name, domain, data_type in _table(attributes)
                     if selection or not name.startswith(".selection"))
    counts = {"POINT": n_points, "CURVE": n_strokes}
    for domain, name, data_type in entries:
        count = counts[domain] if domain in counts else attributes.domain_size(domain)
        yield f"\0{domain}\0{name}\0{data_type}\0".encode()
        attribute = None if (domain, name, data_type) in known else attributes[name]
        if attribute is None:
            yield np.ascontiguousarray(known[domain, name, data_type])
        elif data_type in DATA_TYPES:
            yield np.ascontiguousarray(_get(attribute, data_type, count))   # a buffer: no copy
        elif data_type == "STRING":  # no bulk access exists; rare enough to loop
            yield b"\0".join(item.value for item in attribute.data)


def drawing_fingerprint(drawing, selection=True):
    """Hex digest of a drawing's offsets and every attribute's name, type and bytes.

    Internal attributes are included (the selection ones, ``.selection*``,
    only with ``selection``: selecting strokes is no change of the drawing);
    attributes are taken in (domain, name) order, so two drawings with the
    same content have the same fingerprint whatever order their attributes
    were created in. Vertex groups are not covered (not reachable as attributes).
    """
    h = hashlib.blake2b(digest_size=20)
    for chunk in _content(drawing, selection):
        h.update(chunk)
    return h.hexdigest()


def drawing_checksum(drawing, record=None):
    """int32 Adler-32 of the same content as :func:`drawing_fingerprint`, the selection
    left out: several times cheaper, for telling whether a drawing changed since it
    was written (a bake's touch-ups), not for telling drawings apart. ``record``: the
    :class:`WriteRecord` that just wrote ``drawing`` (the same value, the values it
    wrote not read back; ignored when it is not that drawing's)."""
    if record is not None and (not record.valid or record.pointer != drawing.as_pointer()):
        record = None
    h = 1
    for chunk in _content(drawing, selection=False, record=record):
        h = zlib.adler32(chunk, h)
    return int(np.array([h], np.uint32).view(np.int32)[0])


def selected_strokes(drawing, n_strokes):
    """(S,) bool of the strokes with any point selected (``.selection`` on either domain)."""
    attr = drawing.attributes.get(".selection")
    if attr is None or n_strokes == 0:
        return np.zeros(n_strokes, bool)
    n = drawing.attributes.domain_size(attr.domain)
    buf = np.zeros(n, bool)
    if n:
        attr.data.foreach_get("value", buf)
    if attr.domain == "CURVE":
        return buf
    offsets = np.zeros(n_strokes + 1, np.int32)
    drawing.curve_offsets.foreach_get("value", offsets)
    sel = np.zeros(n_strokes, bool)
    lengths = np.diff(offsets)
    nz = lengths > 0
    sel[nz] = np.logical_or.reduceat(buf, offsets[:-1][nz]) if n else False
    return sel


def select_strokes(drawing, mask):
    """Select exactly the strokes where ``mask`` (S,) is True (``.selection``, kept on its
    domain: every point of a selected stroke on the point domain)."""
    check_editable(drawing, "drawing")
    n_strokes = drawing.attributes.domain_size("CURVE")
    mask = np.asarray(mask, bool).reshape(-1)
    if len(mask) != n_strokes:
        raise DrawingError(f"a selection of {len(mask)} strokes for a drawing of {n_strokes}")
    attr = drawing.attributes.get(".selection")
    if attr is None:
        attr = drawing.attributes.new(".selection", 'BOOLEAN', 'CURVE')
    if attr.domain == "CURVE":
        values = mask
    else:
        offsets = np.zeros(n_strokes + 1, np.int32)
        if n_strokes:
            drawing.curve_offsets.foreach_get("value", offsets)
        values = np.repeat(mask, np.diff(offsets))
    if len(values):
        attr.data.foreach_set("value", values)


def remove_strokes(drawing, indices):
    """Erase the strokes ``indices`` of a drawing (the others keep their order)."""
    check_editable(drawing, "drawing")
    indices = sorted({int(i) for i in indices})
    if indices:
        drawing.remove_strokes(indices=indices)


def shape_arrays(drawing):
    """(positions (N, 3) float32, radius (N,) float32 or None, offsets (S + 1,) int32):
    what tells whether a drawing's strokes changed, read in three bulk copies."""
    attributes = drawing.attributes
    n_points = attributes.domain_size("POINT")
    n_strokes = attributes.domain_size("CURVE")
    offsets = np.zeros(n_strokes + 1, np.int32)
    if n_strokes:
        drawing.curve_offsets.foreach_get("value", offsets)
    if not n_points:
        return np.zeros((0, 3), np.float32), None, offsets
    positions = _get(attributes["position"], "FLOAT_VECTOR", n_points)
    radius = attributes.get("radius")
    return positions, (None if radius is None else _get(radius, "FLOAT", n_points)), offsets
