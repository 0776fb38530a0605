"""Tracker (Open Source Physics) project files: ``.trk`` (XML) and ``.trz`` (zip) import.

Tracker stores a project as an OSP *XMLControl* document: nested ``<object class=...>``
elements whose fields are ``<property name=... type=...>`` (string, int, double, boolean,
object, collection, array). This module reads such a document safely (no entity expansion, no
external entities, no internal DTD subset, bounded sizes), builds a typed
:class:`TrackerProject` and reproduces the world coordinates Tracker exports.

Tracker's coordinate system (``ImageCoordSystem``) maps image position (u, v) of frame n to
world position (x, y) with the last coordinate key frame ≤ n (a step function), θ its angle,
``xscale``, ``yscale`` its scales (px per world unit), ``du = u − xorigin``, ``dv = v − yorigin``::

    x =  cos θ · du / xscale − sin θ · dv / yscale
    y = −sin θ · du / xscale − cos θ · dv / yscale

(the inverse of Tracker's world → image affine map ``u = xscale (cos θ x − sin θ y) + xorigin``,
``v = −yscale (sin θ x + cos θ y) + yorigin``). When ``referenceframe`` names a point-mass track,
the origin of frame n is that track's image position instead (held from its last marked frame
≤ n, or its first one before it), angle and scale still from ``coords``.

Pixels: Tracker's image coordinates are Java2D image space, where pixel (i, j) covers
[i, i + 1) × [j, j + 1), so a pixel centre sits at (i + 0.5, j + 0.5). robocal's convention
(OpenCV) puts (0, 0) at the centre of the top-left pixel, i.e. ``uv_robocal = uv_tracker − 0.5``
(:data:`TRACKER_PIXEL_OFFSET`). :func:`export_tracker_track` and ``robocal import-tracker``
keep the positions exactly as stored in the file; :func:`tracker_plane_mapping` converts its
origin to robocal's convention (and says so).

Bridge to the measurement stage: ``tracker_plane_mapping(project, frame)`` returns a
:class:`TrackerPlaneMapping` — origin (robocal px), angle (rad), scale (px per unit),
``mm_per_unit`` and the (3, 3) ``world_to_image_matrix`` — from which a plane calibration
(pixels → plane mm) can be built without knowing Tracker's file format::

    project = read_tracker_project("session.trz")
    m = tracker_plane_mapping(project, frame=0)
    xy_mm = m.image_to_world(uv_robocal) * m.mm_per_unit

It refuses a non-uniform scale (``xscale`` ≠ ``yscale``) and, unless told otherwise, videos
with geometry-changing filters.
"""

from __future__ import annotations

import math
import os
import re
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
from defusedxml import DefusedXmlException, DTDForbidden
from defusedxml.ElementTree import DefusedXMLParser, ParseError
from numpy.typing import ArrayLike, NDArray

from robocal.errors import InputError
from robocal.io import write_csv

__all__ = [
    "GEOMETRIC_FILTERS",
    "LENGTH_UNIT_MM",
    "MAX_XML_BYTES",
    "TRACKER_PIXELS_COMMENT",
    "TRACKER_PIXEL_OFFSET",
    "CalibrationPoints",
    "ClipInfo",
    "OffsetOrigin",
    "OspArray",
    "OspObject",
    "PointMassTrack",
    "TapeMeasure",
    "TrackerCoords",
    "TrackerExport",
    "TrackerPlaneMapping",
    "TrackerProject",
    "VideoInfo",
    "export_tracker_track",
    "parse_osp_xml",
    "read_tracker_project",
    "read_tracker_xml",
    "tracker_plane_mapping",
    "write_tracker_csv",
]

#: Largest .trk document accepted (bytes, after decompression for a .trz).
MAX_XML_BYTES = 64 * 2**20
#: Largest sparse array index accepted (frame numbers).
MAX_ARRAY_INDEX = 10_000_000
#: Deepest object / array nesting accepted.
MAX_DEPTH = 64
#: Most entries accepted in a .trz archive.
MAX_ZIP_ENTRIES = 10_000
#: Tracker pixel coordinates minus robocal (OpenCV) pixel coordinates — px.
TRACKER_PIXEL_OFFSET = 0.5
#: Comment line that marks a CSV whose u, v are Tracker pixels (read_track_csv shifts them).
TRACKER_PIXELS_COMMENT = "pixels: tracker (robocal px + 0.5)"
#: Millimetres per length unit, for the units Tracker offers (others map to None).
LENGTH_UNIT_MM: dict[str, float] = {
    "nm": 1e-6,
    "um": 1e-3,
    "µm": 1e-3,
    "mm": 1.0,
    "cm": 10.0,
    "dm": 100.0,
    "m": 1000.0,
    "km": 1e6,
    "in": 25.4,
    "ft": 304.8,
    "yd": 914.4,
    "mi": 1609344.0,
}
#: Video filters that change the pixel geometry (positions are in the filtered image).
GEOMETRIC_FILTERS = ("PerspectiveFilter", "RadialDistortionFilter", "RotateFilter", "ResizeFilter")

_TRACKER = "org.opensourcephysics.cabrillo.tracker."
_REFUSE_DTD = (
    "refusing XML with entity declarations or an internal DTD subset (entity expansion and "
    "external entities are a known attack; Tracker never writes them)"
)


def _short(cls: str) -> str:
    """``org.x.y.PointMass`` → ``PointMass``; ``A$FrameData`` → ``A$FrameData``."""
    return cls.rsplit(".", 1)[-1]


# =========================================================================== safe reading
class _TrackerXMLParser(DefusedXMLParser):
    """defusedxml's parser, refusing entity declarations, external references and internal
    DTD subsets, but accepting the bare ``<!DOCTYPE object SYSTEM "osp10.dtd">`` that OSP
    writes for validated documents (the external DTD is never loaded)."""

    def __init__(self) -> None:
        super().__init__(forbid_dtd=False, forbid_entities=True, forbid_external=True)
        self.parser.StartDoctypeDeclHandler = self._robocal_start_doctype

    @staticmethod
    def _robocal_start_doctype(
        name: str, sysid: str | None, pubid: str | None, has_internal_subset: bool
    ) -> None:
        if has_internal_subset:
            raise DTDForbidden(name, sysid, pubid)


def _bad_zip_name(name: str) -> bool:
    parts = re.split(r"[\\/]", name)
    return (
        name.startswith(("/", "\\"))
        or bool(re.match(r"^[A-Za-z]:", name))
        or any(p == ".." for p in parts)
    )


def _choose_trk(names: Sequence[str], stem: str) -> tuple[str, str | None]:
    """Pick the .trk entry of a .trz: the one named like the archive, else the first."""
    if len(names) == 1:
        return names[0], None
    stems = [PurePosixPath(n).stem for n in names]
    pick = next((n for n, s in zip(names, stems, strict=True) if s == stem), None)
    how = "the one named like the archive"
    if pick is None:
        pick = next((n for n, s in zip(names, stems, strict=True) if s.startswith(stem)), None)
    if pick is None:
        pick, how = names[0], "the first"
    return (
        pick,
        f"the archive holds {len(names)} .trk files ({', '.join(names)}); using {how}: {pick}",
    )


def read_tracker_xml(path: str | os.PathLike[str]) -> tuple[bytes, str, list[str], list[str]]:
    """Read the XML of a ``.trk`` file, or of the ``.trk`` inside a ``.trz`` archive.

    Parameters
    ----------
    path : path-like
        A ``.trk`` (XML) or ``.trz`` (zip) file.

    Returns
    -------
    data : bytes
        The XML document (at most :data:`MAX_XML_BYTES`).
    source : str
        Name for messages: the file, or ``ARCHIVE!MEMBER`` for a .trz.
    members : list of str
        All entry names of the archive (empty for a .trk).
    notes : list of str
        What was chosen, when there was a choice.

    Raises
    ------
    InputError
        Missing file, not a zip, a zip entry with an absolute path or ``..``, no .trk inside,
        an encrypted or oversized .trk.
    """
    p = Path(path)
    src = str(path)
    if not p.exists():
        raise InputError("file not found", source=src)
    if p.is_dir():
        raise InputError("expected a .trk or .trz file, got a folder", source=src)
    if p.suffix.lower() != ".trz" and not zipfile.is_zipfile(p):
        size = p.stat().st_size
        if size > MAX_XML_BYTES:
            raise InputError(
                f"expected a Tracker project of at most {MAX_XML_BYTES} bytes, got {size}",
                source=src,
            )
        try:
            return p.read_bytes(), src, [], []
        except OSError as exc:
            raise InputError(f"cannot read file: {exc.strerror}", source=src) from None
    try:
        zf = zipfile.ZipFile(p)
    except zipfile.BadZipFile:
        raise InputError(
            "expected a zip archive (a .trz is a zip holding a .trk)", source=src
        ) from None
    except OSError as exc:
        raise InputError(f"cannot read file: {exc.strerror}", source=src) from None
    with zf:
        infos = zf.infolist()
        if len(infos) > MAX_ZIP_ENTRIES:
            raise InputError(
                f"expected at most {MAX_ZIP_ENTRIES} archive entries, got {len(infos)}", source=src
            )
        for info in infos:
            if _bad_zip_name(info.filename):
                raise InputError(
                    f"refusing a zip entry with an absolute path or '..': {info.filename!r}",
                    source=src,
                )
        names = [i.filename for i in infos]
        trks = [i.filename for i in infos if i.filename.lower().endswith(".trk") and not i.is_dir()]
        if not trks:
            listing = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
            raise InputError(
                f"expected a .trk project inside the .trz archive, found none "
                f"(entries: {listing or 'none'})",
                source=src,
            )
        member, note = _choose_trk(trks, p.stem)
        info = zf.getinfo(member)
        member_src = f"{src}!{member}"
        if info.flag_bits & 0x1:
            raise InputError("the .trk entry is encrypted", source=member_src)
        if info.file_size > MAX_XML_BYTES:
            raise InputError(
                f"expected a .trk of at most {MAX_XML_BYTES} bytes, the archive says "
                f"{info.file_size} (refusing a possible zip bomb)",
                source=member_src,
            )
        try:
            with zf.open(info) as fh:
                data = fh.read(MAX_XML_BYTES + 1)
        except (zipfile.BadZipFile, OSError, NotImplementedError, EOFError) as exc:
            raise InputError(
                f"cannot decompress the .trk entry: {exc}", source=member_src
            ) from None
        if len(data) > MAX_XML_BYTES:
            raise InputError(
                f"the .trk decompresses to more than {MAX_XML_BYTES} bytes "
                "(refusing a possible zip bomb)",
                source=member_src,
            )
    return data, member_src, names, [note] if note else []


# =========================================================================== OSP XMLControl
@dataclass(frozen=True)
class OspArray:
    """An OSP array property: sparse (``[n]`` children) or a ``{...}`` number string.

    Attributes
    ----------
    cls : str
        Java array class (``[D``, ``[[D``, ``[Lorg...FrameData;``).
    items : dict of int to value
        Element index → value, holes (Java ``null``) left out.
    length : int
        One more than the largest index (or the element count of a ``{...}`` string).
    """

    cls: str
    items: Mapping[int, Any]
    length: int


@dataclass(frozen=True)
class OspObject:
    """An OSP ``<object class=...>``: its Java class and its properties.

    Attributes
    ----------
    cls : str
        Fully qualified Java class name.
    props : dict of str to value
        Property name → str, int, float, bool, OspObject, list (collection), OspArray or None.
    path : str
        Where it sits in the document (``/tracks/item[2]``), for messages.
    """

    cls: str
    props: Mapping[str, Any]
    path: str = ""

    @property
    def short_class(self) -> str:
        """The class name without its package."""
        return _short(self.cls)


_INDEX = re.compile(r"\[(\d+)\]\Z")
_TOKENS = re.compile(r"\s*(\{|\}|,|[^{},\s]+)")


def _scalar(text: str, base: str, where: str, source: str) -> Any:
    if text == "null":
        return None
    try:
        if base in "IJSB":
            return int(text)
        if base == "Z":
            if text not in ("true", "false"):
                raise ValueError
            return text == "true"
        return float(text)
    except ValueError:
        raise InputError(
            f"{where}: expected a number in the array, got {text!r}", source=source
        ) from None


def _parse_braces(text: str, cls: str, where: str, source: str) -> OspArray:
    """Parse ``{1,2,{3,null}}`` (OSP's compact primitive arrays) into nested OspArrays."""
    base = cls.lstrip("[")[:1] or "D"
    tokens = _TOKENS.findall(text or "")
    if "".join(tokens) != re.sub(r"\s+", "", text or ""):
        raise InputError(f"{where}: malformed array string {text[:60]!r}", source=source)
    pos = 0

    def parse(depth: int) -> OspArray:
        nonlocal pos
        if depth > MAX_DEPTH:
            raise InputError(f"{where}: arrays nested deeper than {MAX_DEPTH}", source=source)
        if pos >= len(tokens) or tokens[pos] != "{":
            raise InputError(f"{where}: expected '{{' in array string {text[:60]!r}", source=source)
        pos += 1
        items: dict[int, Any] = {}
        n = 0
        if pos < len(tokens) and tokens[pos] == "}":
            pos += 1
            return OspArray(cls[depth:] or cls, items, 0)
        while True:
            if pos >= len(tokens):
                raise InputError(f"{where}: unterminated array string", source=source)
            tok = tokens[pos]
            if tok == "{":
                value: Any = parse(depth + 1)
            elif tok in ",}":
                raise InputError(f"{where}: empty element in array string", source=source)
            else:
                value = _scalar(tok, base, where, source)
                pos += 1
            if value is not None:
                items[n] = value
            n += 1
            if pos >= len(tokens):
                raise InputError(f"{where}: unterminated array string", source=source)
            if tokens[pos] == ",":
                pos += 1
                continue
            if tokens[pos] == "}":
                pos += 1
                return OspArray(cls[depth:] or cls, items, n)
            raise InputError(f"{where}: expected ',' or '}}' in array string", source=source)

    arr = parse(0)
    if pos != len(tokens):
        raise InputError(f"{where}: text after the array string", source=source)
    return arr


def _parse_property(el: Any, where: str, source: str, depth: int) -> Any:
    if depth > MAX_DEPTH:
        raise InputError(f"{where}: objects nested deeper than {MAX_DEPTH}", source=source)
    ptype = el.get("type")
    text = el.text or ""
    if ptype == "string":
        return text
    if ptype in ("int", "double"):
        try:
            return int(text.strip()) if ptype == "int" else float(text.strip())
        except ValueError:
            raise InputError(
                f"{where}: expected {'an integer' if ptype == 'int' else 'a number'}, "
                f"got {text.strip()[:40]!r}",
                source=source,
            ) from None
    if ptype == "boolean":
        value = text.strip()
        if value not in ("true", "false"):
            raise InputError(f"{where}: expected true or false, got {value[:40]!r}", source=source)
        return value == "true"
    if ptype == "object":
        objs = [c for c in el if c.tag == "object"]
        if not objs:
            if text.strip() in ("", "null"):
                return None
            raise InputError(f"{where}: expected an <object> element", source=source)
        return _parse_object(objs[0], where, source, depth + 1)
    props = [c for c in el if c.tag == "property"]
    if ptype == "collection":
        return [
            _parse_property(c, f"{where}/{c.get('name', 'item')}[{i}]", source, depth + 1)
            for i, c in enumerate(props)
        ]
    if ptype == "array":
        cls = el.get("class", "")
        if len(props) == 1 and props[0].get("name") == "array" and props[0].get("type") == "string":
            return _parse_braces(props[0].text or "", cls, where, source)
        items: dict[int, Any] = {}
        for c in props:
            m = _INDEX.match(c.get("name", ""))
            if m is None:
                raise InputError(
                    f"{where}: expected array elements named [n], got {c.get('name')!r}",
                    source=source,
                )
            idx = int(m.group(1))
            if idx > MAX_ARRAY_INDEX:
                raise InputError(
                    f"{where}: array index {idx} beyond the limit {MAX_ARRAY_INDEX}", source=source
                )
            value = _parse_property(c, f"{where}[{idx}]", source, depth + 1)
            if value is not None and idx not in items:
                items[idx] = value
        length = max(items) + 1 if items else 0
        return OspArray(cls, items, length)
    raise InputError(
        f"{where}: expected a property type string, int, double, boolean, object, collection "
        f"or array, got {ptype!r}",
        source=source,
    )


def _parse_object(el: Any, where: str, source: str, depth: int) -> OspObject:
    if depth > MAX_DEPTH:
        raise InputError(f"{where}: objects nested deeper than {MAX_DEPTH}", source=source)
    if el.tag != "object":
        raise InputError(f"{where}: expected an <object> element, got <{el.tag}>", source=source)
    props: dict[str, Any] = {}
    for child in el:
        if child.tag != "property":
            raise InputError(
                f"{where}: expected <property> elements inside <object>, got <{child.tag}>",
                source=source,
            )
        name = child.get("name")
        if name is None:
            raise InputError(f"{where}: a <property> without a name", source=source)
        if name not in props:  # OSP reads the first of equally named properties
            props[name] = _parse_property(child, f"{where}/{name}", source, depth + 1)
    return OspObject(el.get("class", ""), props, where or "/")


def parse_osp_xml(data: bytes, source: str = "<xml>") -> OspObject:
    """Parse an OSP XMLControl document safely into nested :class:`OspObject` values.

    Parameters
    ----------
    data : bytes
        The XML document.
    source : str
        File name for messages.

    Returns
    -------
    OspObject
        The root object.

    Raises
    ------
    InputError
        ``refusing XML with entity declarations ...`` for entity declarations, external
        references or an internal DTD subset; not well-formed XML; not an OSP document.
    """
    parser = _TrackerXMLParser()
    try:
        parser.feed(data)
        root = parser.close()
    except DefusedXmlException:
        raise InputError(_REFUSE_DTD, source=source) from None
    except ParseError as exc:
        raise InputError(f"expected well-formed XML: {exc}", source=source) from None
    if root.tag != "object":
        raise InputError(
            f"expected an OSP XMLControl document (root <object>), got <{root.tag}>", source=source
        )
    return _parse_object(root, "", source, 0)


# --------------------------------------------------------------------------- typed getters
_KINDS: dict[str, tuple[type, ...]] = {
    "text": (str,),
    "integer": (int,),
    "number": (int, float),
    "boolean": (bool,),
    "object": (OspObject,),
    "collection": (list,),
    "array": (OspArray,),
}


def _get(obj: OspObject, name: str, kind: str, source: str, *, required: bool = False) -> Any:
    value = obj.props.get(name)
    if value is None:
        if required:
            raise InputError(
                f"{obj.path}: expected a property {name!r} ({kind}) in {obj.short_class}",
                source=source,
            )
        return None
    types = _KINDS[kind]
    ok = isinstance(value, types) and not (kind != "boolean" and isinstance(value, bool))
    if not ok:
        raise InputError(
            f"{obj.path}/{name}: expected {kind}, got {type(value).__name__}", source=source
        )
    return float(value) if kind == "number" else value


def _finite(value: float, what: str, source: str) -> float:
    if not math.isfinite(value):
        raise InputError(f"{what}: expected a finite number, got {value}", source=source)
    return value


def _number_row(arr: Any, n: int, where: str, source: str) -> list[float]:
    """A row of ``n`` finite numbers from a (dense) OspArray."""
    if not isinstance(arr, OspArray) or arr.length != n or len(arr.items) != n:
        raise InputError(f"{where}: expected {n} numbers", source=source)
    out = []
    for i in range(n):
        v = arr.items[i]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{where}: expected {n} numbers", source=source)
        out.append(_finite(float(v), where, source))
    return out


def _ro(a: ArrayLike, dtype: Any = float) -> NDArray:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


# =========================================================================== typed project
@dataclass(frozen=True, eq=False)
class TrackerCoords:
    """Tracker's image coordinate system: key frames and their step-function lookup.

    Attributes
    ----------
    frames : ndarray of shape (n_keys,), int
        Key frame numbers, ascending, the first 0. Values hold until the next key frame.
    origin : ndarray of shape (n_keys, 2)
        Image position of the world origin (``xorigin``, ``yorigin``) — Tracker px.
    angle : ndarray of shape (n_keys,)
        Angle of the world x axis measured counter-clockwise from the image u axis — rad
        (the file stores degrees).
    scale : ndarray of shape (n_keys, 2)
        ``xscale``, ``yscale`` — px per world unit.
    fixed_origin, fixed_angle, fixed_scale : bool
        Tracker's flags; a fixed quantity takes the value of the last stored key frame for all
        frames (what Tracker's loader does).
    """

    frames: NDArray[np.int64]
    origin: NDArray[np.float64]
    angle: NDArray[np.float64]
    scale: NDArray[np.float64]
    fixed_origin: bool = True
    fixed_angle: bool = True
    fixed_scale: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "frames", _ro(self.frames, np.int64))
        object.__setattr__(self, "origin", _ro(self.origin).reshape(-1, 2))
        object.__setattr__(self, "angle", _ro(self.angle).reshape(-1))
        object.__setattr__(self, "scale", _ro(self.scale).reshape(-1, 2))
        k = len(self.frames)
        if k == 0 or {len(self.origin), len(self.angle), len(self.scale)} != {k}:
            raise InputError(f"expected one origin, angle and scale per key frame ({k})")
        if self.frames[0] != 0 or np.any(np.diff(self.frames) <= 0):
            raise InputError("expected ascending key frames starting at frame 0")
        if not (np.all(np.isfinite(self.origin)) and np.all(np.isfinite(self.angle))):
            raise InputError("expected finite coordinate-system origins and angles")
        if not np.all(np.isfinite(self.scale) & (self.scale > 0)):
            raise InputError("expected finite, positive coordinate-system scales (px per unit)")

    @classmethod
    def from_key_values(
        cls,
        frames: ArrayLike,
        origin: ArrayLike,
        angle_deg: ArrayLike,
        scale: ArrayLike,
        *,
        fixed_origin: bool = False,
        fixed_angle: bool = False,
        fixed_scale: bool = False,
    ) -> TrackerCoords:
        """Build the coordinate system as Tracker's loader does from stored key frames.

        Parameters
        ----------
        frames : array_like of shape (n,), int
            Frame numbers of the stored entries (frame 0 among them).
        origin : array_like of shape (n, 2)
            ``xorigin``, ``yorigin`` — px.
        angle_deg : array_like of shape (n,)
            ``angle`` — degrees, as in the file.
        scale : array_like of shape (n, 2)
            ``xscale``, ``yscale`` — px per unit.
        fixed_origin, fixed_angle, fixed_scale : bool
            A fixed quantity takes its last entry's value at every frame.
        """
        f = np.asarray(frames, dtype=np.int64).reshape(-1)
        order = np.argsort(f, kind="stable")
        f = f[order]
        o = np.asarray(origin, dtype=float).reshape(-1, 2)[order]
        a = np.radians(np.asarray(angle_deg, dtype=float).reshape(-1))[order]
        s = np.asarray(scale, dtype=float).reshape(-1, 2)[order]
        if len(f) == 0 or f[0] != 0:
            raise InputError("expected a coordinate-system entry for frame 0 (Tracker writes it)")
        if np.any(np.diff(f) == 0):
            raise InputError("expected one coordinate-system entry per frame")
        if fixed_origin:
            o = np.broadcast_to(o[-1], o.shape)
        if fixed_angle:
            a = np.broadcast_to(a[-1], a.shape)
        if fixed_scale:
            s = np.broadcast_to(s[-1], s.shape)
        if fixed_origin and fixed_angle and fixed_scale:
            f, o, a, s = f[:1], o[:1], a[:1], s[:1]
        return cls(f, o, a, s, fixed_origin, fixed_angle, fixed_scale)

    @property
    def n_keys(self) -> int:
        """Number of key frames."""
        return len(self.frames)

    def key_index(self, frame: ArrayLike) -> NDArray[np.intp]:
        """Index of the key frame in force at each frame (the last key frame ≤ frame).

        Parameters
        ----------
        frame : int or array_like of shape (n,)
            Video frame numbers (≥ 0).

        Returns
        -------
        ndarray of shape (n,) (or scalar shape for a scalar frame), int
        """
        f = np.asarray(frame)
        if f.size and (not np.issubdtype(f.dtype, np.integer) or np.any(f < 0)):
            raise InputError(f"expected frame numbers ≥ 0 (integers), got {frame!r}"[:200])
        return np.searchsorted(self.frames, f, side="right") - 1

    def values_at(self, frame: int) -> tuple[NDArray[np.float64], float, NDArray[np.float64]]:
        """``(origin (2,) px, angle rad, scale (2,) px/unit)`` in force at one frame."""
        i = int(self.key_index(np.int64(frame)))
        return self.origin[i].copy(), float(self.angle[i]), self.scale[i].copy()

    def _parts(self, frame: ArrayLike, n: int) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        idx = self.key_index(frame)
        if idx.shape not in ((), (n,)):
            raise InputError(f"expected one frame number or {n}, got shape {idx.shape}")
        idx = np.broadcast_to(idx, (n,))
        return self.origin[idx], np.cos(self.angle[idx]), np.sin(self.angle[idx]), self.scale[idx]

    def image_to_world(
        self, frame: ArrayLike, uv: ArrayLike, *, origin: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """World coordinates of image points, as Tracker computes them.

        Parameters
        ----------
        frame : int or array_like of shape (n,)
            Video frame number of each point (one number applies to all).
        uv : array_like of shape (n, 2)
            Image positions — Tracker px.
        origin : array_like of shape (n, 2) or (2,), optional
            Per-point image origin replacing the key frames' (a reference frame) — px.

        Returns
        -------
        ndarray of shape (n, 2)
            x, y in the project's length unit.
        """
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        o, c, s, sc = self._parts(frame, len(uv))
        if origin is not None:
            o = np.broadcast_to(np.asarray(origin, dtype=float).reshape(-1, 2), uv.shape)
        du = (uv[:, 0] - o[:, 0]) / sc[:, 0]
        dv = (uv[:, 1] - o[:, 1]) / sc[:, 1]
        return np.column_stack([c * du - s * dv, -s * du - c * dv])

    def world_to_image(
        self, frame: ArrayLike, xy: ArrayLike, *, origin: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Image positions of world points (the inverse of :meth:`image_to_world`).

        Parameters
        ----------
        frame : int or array_like of shape (n,)
            Video frame numbers.
        xy : array_like of shape (n, 2)
            World coordinates — length unit.
        origin : array_like of shape (n, 2) or (2,), optional
            Per-point image origin replacing the key frames' — px.

        Returns
        -------
        ndarray of shape (n, 2)
            u, v — Tracker px.
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        o, c, s, sc = self._parts(frame, len(xy))
        if origin is not None:
            o = np.broadcast_to(np.asarray(origin, dtype=float).reshape(-1, 2), xy.shape)
        x, y = xy[:, 0], xy[:, 1]
        return np.column_stack(
            [sc[:, 0] * (c * x - s * y) + o[:, 0], -sc[:, 1] * (s * x + c * y) + o[:, 1]]
        )


@dataclass(frozen=True, eq=False)
class PointMassTrack:
    """A point-mass track: the positions marked in the video.

    Attributes
    ----------
    name : str
    mass : float
        As stored (Tracker's mass unit).
    frame : ndarray of shape (n,), int
        Video frame numbers holding a position, ascending.
    uv : ndarray of shape (n, 2)
        Image positions — Tracker px.
    """

    name: str
    mass: float
    frame: NDArray[np.int64]
    uv: NDArray[np.float64]

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame", _ro(self.frame, np.int64).reshape(-1))
        object.__setattr__(self, "uv", _ro(self.uv).reshape(-1, 2))

    @property
    def n_positions(self) -> int:
        """Number of marked frames."""
        return len(self.frame)


@dataclass(frozen=True, eq=False)
class TapeMeasure:
    """A tape measure, or a calibration stick when ``stick`` is true.

    Attributes
    ----------
    name : str
    stick : bool
        Tracker's ``stickmode``: the world length is fixed and sets the scale.
    fixed_position, fixed_length, readonly : bool
        Tracker's ``fixedtape``, ``fixedlength``, ``readonly``.
    frame : ndarray of shape (k,), int
        Frames of the stored end positions (key frames).
    ends : ndarray of shape (k, 2, 2)
        End 1 and end 2 (u, v) per key frame — Tracker px.
    length_frame : ndarray of shape (m,), int
        Frames of the stored world lengths.
    world_length : ndarray of shape (m,)
        Stored world lengths — length unit. Read the scale from ``coords``, not from this:
        they can disagree in real files.
    """

    name: str
    stick: bool
    fixed_position: bool
    fixed_length: bool
    readonly: bool
    frame: NDArray[np.int64]
    ends: NDArray[np.float64]
    length_frame: NDArray[np.int64]
    world_length: NDArray[np.float64]

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame", _ro(self.frame, np.int64).reshape(-1))
        object.__setattr__(self, "ends", _ro(self.ends).reshape(-1, 2, 2))
        object.__setattr__(self, "length_frame", _ro(self.length_frame, np.int64).reshape(-1))
        object.__setattr__(self, "world_length", _ro(self.world_length).reshape(-1))

    def pixel_length(self) -> NDArray[np.float64]:
        """Image length of the tape at each key frame — px, shape (k,)."""
        return np.linalg.norm(self.ends[:, 1] - self.ends[:, 0], axis=1)

    def length_from_coords(self, coords: TrackerCoords) -> NDArray[np.float64]:
        """World length of the tape per key frame, through ``coords`` — length unit, (k,)."""
        w1 = coords.image_to_world(self.frame, self.ends[:, 0])
        w2 = coords.image_to_world(self.frame, self.ends[:, 1])
        return np.linalg.norm(w2 - w1, axis=1)


@dataclass(frozen=True, eq=False)
class CalibrationPoints:
    """A calibration-points track: two points with given world coordinates.

    Tracker stores no image positions for them; those follow from ``coords``.

    Attributes
    ----------
    name : str
    axes : str
        ``XY``, ``X`` or ``Y``: which coordinates the points set.
    frame : ndarray of shape (k,), int
        Key frames.
    world : ndarray of shape (k, 2, 2)
        Point 1 (x0, y0) and point 2 (x1, y1) per key frame — length unit.
    legacy : bool
        True when read from the older ``worldX0 … worldY1`` properties.
    """

    name: str
    axes: str
    frame: NDArray[np.int64]
    world: NDArray[np.float64]
    legacy: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame", _ro(self.frame, np.int64).reshape(-1))
        object.__setattr__(self, "world", _ro(self.world).reshape(-1, 2, 2))


@dataclass(frozen=True, eq=False)
class OffsetOrigin:
    """An offset-origin track: a point with given world coordinates.

    Attributes
    ----------
    name : str
    frame : ndarray of shape (k,), int
        Key frames.
    world : ndarray of shape (k, 2)
        x, y per key frame — length unit.
    legacy : bool
        True when read from the older ``worldX``, ``worldY`` properties.
    """

    name: str
    frame: NDArray[np.int64]
    world: NDArray[np.float64]
    legacy: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame", _ro(self.frame, np.int64).reshape(-1))
        object.__setattr__(self, "world", _ro(self.world).reshape(-1, 2))

    def image_position(self, coords: TrackerCoords) -> NDArray[np.float64]:
        """Image position of the point at each key frame — Tracker px, shape (k, 2)."""
        return coords.world_to_image(self.frame, self.world)


@dataclass(frozen=True)
class VideoInfo:
    """The project's video.

    Attributes
    ----------
    kind : str
        Video class without package (``XuggleVideo``, ``MovieVideo``, ``ImageVideo``...).
    path : str or None
        The path as stored in the file.
    resolved : str or None
        Where it was found: a file path, or ``ARCHIVE!MEMBER`` inside a .trz; None if not found.
    frame_count : int or None
    frame_rate : float or None
        As stored (Tracker rounds it to an integer) — frames per second.
    filters : tuple of str
        Video filter classes without package, in order.
    frame_times : tuple of float
        The video's frame start times when stored (``start_times``) — ms.
    """

    kind: str
    path: str | None
    resolved: str | None
    frame_count: int | None
    frame_rate: float | None
    filters: tuple[str, ...] = ()
    frame_times: tuple[float, ...] = ()

    @property
    def geometric_filters(self) -> tuple[str, ...]:
        """The filters that change pixel geometry (see :data:`GEOMETRIC_FILTERS`)."""
        return tuple(f for f in self.filters if f in GEOMETRIC_FILTERS)


@dataclass(frozen=True)
class ClipInfo:
    """The video clip: which frames are steps.

    Attributes
    ----------
    start_frame : int
    step_size : int
    step_count : int or None
        None when the file does not say (then every grid frame ≥ start_frame counts).
    start_time : float
        Time of the start frame — ms.
    """

    start_frame: int = 0
    step_size: int = 1
    step_count: int | None = None
    start_time: float = 0.0

    @property
    def end_frame(self) -> int | None:
        """Last frame of the clip, or None when unbounded."""
        if self.step_count is None:
            return None
        return self.start_frame + max(self.step_count - 1, 0) * self.step_size

    def includes(self, frame: ArrayLike) -> NDArray[np.bool_]:
        """Whether each frame is a step of the clip (Tracker's ``includesFrame``), shape (n,)."""
        f = np.asarray(frame, dtype=np.int64)
        k = f - self.start_frame
        ok = (k >= 0) & (k % self.step_size == 0)
        if self.step_count is not None:
            ok &= k // self.step_size < self.step_count
        return ok


@dataclass(frozen=True, eq=False)
class TrackerProject:
    """A Tracker project read from a .trk or .trz file.

    Attributes
    ----------
    source : str
        The file (``ARCHIVE!MEMBER`` for a .trz).
    version : str or None
        Tracker's ``semantic_version`` (or ``version``).
    image_size : tuple of float or None
        ``width``, ``height`` — px.
    length_unit : str
        World length unit of x, y (Tracker's default ``m`` when the file has none).
    video : VideoInfo or None
    clip : ClipInfo
    delta_t : float
        Frame duration — ms.
    coords : TrackerCoords
    reference_frame : str or None
        Name of the point-mass track whose position is the origin of exported x, y.
    point_masses, tapes, calibrations, offset_origins : tuple
        The tracks by kind, in file order.
    other_tracks : tuple of (str, str)
        ``(class, name)`` of tracks of other kinds (axes, protractors, models...).
    notes : tuple of str
        What the reader chose or noticed (several .trk in the archive, a broken video path...).
    """

    source: str
    version: str | None
    image_size: tuple[float, float] | None
    length_unit: str
    video: VideoInfo | None
    clip: ClipInfo
    delta_t: float
    coords: TrackerCoords
    reference_frame: str | None
    point_masses: tuple[PointMassTrack, ...]
    tapes: tuple[TapeMeasure, ...] = ()
    calibrations: tuple[CalibrationPoints, ...] = ()
    offset_origins: tuple[OffsetOrigin, ...] = ()
    other_tracks: tuple[tuple[str, str], ...] = ()
    notes: tuple[str, ...] = field(default=())

    @property
    def track_names(self) -> list[str]:
        """Names of the point-mass tracks."""
        return [t.name for t in self.point_masses]

    def track(self, name: str | None = None) -> PointMassTrack:
        """The point-mass track named ``name``; without a name, the only one.

        Raises
        ------
        InputError
            No point-mass track, an unknown or ambiguous name, or several tracks and no name.
        """
        names = self.track_names
        listing = ", ".join(repr(n) for n in names)
        if not names:
            others = ", ".join(f"{n!r} ({c})" for c, n in self.other_tracks + self._tool_names())
            raise InputError(
                "expected a point-mass track, the file has none"
                + (f" (its tracks: {others})" if others else ""),
                source=self.source,
            )
        if name is None:
            if len(names) > 1:
                raise InputError(
                    f"the file has {len(names)} point-mass tracks ({listing}): choose one with "
                    "--track NAME",
                    source=self.source,
                )
            return self.point_masses[0]
        hits = [t for t in self.point_masses if t.name == name]
        if not hits:
            raise InputError(
                f"no point-mass track named {name!r}; the file has: {listing}", source="--track"
            )
        if len(hits) > 1:
            raise InputError(
                f"{len(hits)} point-mass tracks are named {name!r}; rename one in Tracker",
                source=self.source,
            )
        return hits[0]

    def _tool_names(self) -> tuple[tuple[str, str], ...]:
        tools = [("CalibrationStick" if t.stick else "TapeMeasure", t.name) for t in self.tapes]
        tools += [("Calibration", c.name) for c in self.calibrations]
        tools += [("OffsetOrigin", o.name) for o in self.offset_origins]
        return tuple(tools)

    def times(self, frame: ArrayLike) -> NDArray[np.float64]:
        """Exported time of each frame: (starttime + (frame − startframe)·delta_t) / 1000 — s."""
        f = np.asarray(frame, dtype=float)
        return (self.clip.start_time + (f - self.clip.start_frame) * self.delta_t) / 1000.0

    def reference_origin(self, frame: ArrayLike) -> NDArray[np.float64] | None:
        """Image origin of the reference frame at each frame, or None without one.

        The origin is the reference track's position at its last marked frame ≤ frame (its
        first marked frame before that; the coordinate origin of frame 0 if it is empty).

        Returns
        -------
        ndarray of shape (n, 2) or None
            Tracker px.
        """
        if self.reference_frame is None:
            return None
        ref = self.track(self.reference_frame)
        f = np.asarray(frame, dtype=np.int64).reshape(-1)
        if ref.n_positions == 0:
            return np.broadcast_to(self.coords.origin[0], (len(f), 2)).copy()
        idx = np.clip(np.searchsorted(ref.frame, f, side="right") - 1, 0, None)
        return ref.uv[idx]

    def world_positions(self, track: PointMassTrack) -> NDArray[np.float64]:
        """x, y of every position of ``track`` as Tracker exports them, shape (n, 2) — unit."""
        return self.coords.image_to_world(
            track.frame, track.uv, origin=self.reference_origin(track.frame)
        )


@dataclass(frozen=True, eq=False)
class TrackerExport:
    """One track as Tracker exports it (the rows of ``robocal import-tracker``).

    Attributes
    ----------
    name : str
        Track name.
    frame : ndarray of shape (n,), int
        Video frame numbers (in the clip, holding a position).
    t : ndarray of shape (n,)
        s.
    uv : ndarray of shape (n, 2)
        Image positions as stored — Tracker px (robocal px = these − 0.5).
    xy : ndarray of shape (n, 2)
        World coordinates — ``length_unit``.
    length_unit : str
    reference_frame : str or None
    dropped : int
        Positions left out because their frame is not a step of the clip (Tracker leaves them
        out of its data too).
    source : str
    """

    name: str
    frame: NDArray[np.int64]
    t: NDArray[np.float64]
    uv: NDArray[np.float64]
    xy: NDArray[np.float64]
    length_unit: str
    reference_frame: str | None
    dropped: int
    source: str


# --------------------------------------------------------------------------- builders
def _coords(obj: OspObject | None, src: str) -> TrackerCoords:
    if obj is None:
        raise InputError("expected a 'coords' object (the coordinate system)", source=src)
    data = _get(obj, "framedata", "array", src, required=True)
    frames, origin, angle, scale = [], [], [], []
    for n in sorted(data.items):
        fd = data.items[n]
        if not isinstance(fd, OspObject):
            raise InputError(f"{obj.path}/framedata[{n}]: expected a FrameData object", source=src)
        vals = [_get(fd, k, "number", src, required=True)
                for k in ("xorigin", "yorigin", "angle", "xscale", "yscale")]  # fmt: skip
        for k, v in zip(("xorigin", "yorigin", "angle", "xscale", "yscale"), vals, strict=True):
            _finite(v, f"{obj.path}/framedata[{n}]/{k}", src)
        if vals[3] <= 0 or vals[4] <= 0:
            raise InputError(
                f"{obj.path}/framedata[{n}]: expected positive xscale, yscale (px per unit), "
                f"got {vals[3]}, {vals[4]}",
                source=src,
            )
        frames.append(n)
        origin.append(vals[0:2])
        angle.append(vals[2])
        scale.append(vals[3:5])
    if not frames or frames[0] != 0:
        raise InputError(
            "expected a coordinate-system entry for frame 0 in coords/framedata "
            f"(found frames {frames[:5]})",
            source=src,
        )
    flags = {
        k: bool(_get(obj, k, "boolean", src)) for k in ("fixedorigin", "fixedangle", "fixedscale")
    }
    return TrackerCoords.from_key_values(
        frames, origin, angle, scale,
        fixed_origin=flags["fixedorigin"], fixed_angle=flags["fixedangle"],
        fixed_scale=flags["fixedscale"],
    )  # fmt: skip


def _point_mass(obj: OspObject, name: str, src: str) -> PointMassTrack:
    data = _get(obj, "framedata", "array", src)
    frames, uv = [], []
    for n in sorted(data.items) if data is not None else []:
        fd = data.items[n]
        if not isinstance(fd, OspObject):
            raise InputError(f"{obj.path}/framedata[{n}]: expected a FrameData object", source=src)
        x = _get(fd, "x", "number", src, required=True)
        y = _get(fd, "y", "number", src, required=True)
        _finite(x, f"{fd.path}/x", src)
        _finite(y, f"{fd.path}/y", src)
        frames.append(n)
        uv.append((x, y))
    mass = _get(obj, "mass", "number", src)
    return PointMassTrack(name, 1.0 if mass is None else mass, np.array(frames, dtype=np.int64),
                          np.array(uv, dtype=float).reshape(-1, 2))  # fmt: skip


def _tape(obj: OspObject, name: str, src: str) -> TapeMeasure:
    data = _get(obj, "framedata", "array", src)
    frames, ends = [], []
    for n in sorted(data.items) if data is not None else []:
        fd = data.items[n]
        if not isinstance(fd, OspObject):
            raise InputError(f"{obj.path}/framedata[{n}]: expected a FrameData object", source=src)
        vals = [_finite(_get(fd, k, "number", src, required=True), f"{fd.path}/{k}", src)
                for k in ("x1", "y1", "x2", "y2")]  # fmt: skip
        frames.append(n)
        ends.append([vals[0:2], vals[2:4]])
    lengths = _get(obj, "worldlengths", "array", src)
    lf, wl = [], []
    for n in sorted(lengths.items) if lengths is not None else []:
        v = lengths.items[n]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{obj.path}/worldlengths[{n}]: expected a number", source=src)
        lf.append(n)
        wl.append(_finite(float(v), f"{obj.path}/worldlengths[{n}]", src))
    flag = {k: bool(_get(obj, k, "boolean", src))
            for k in ("stickmode", "fixedtape", "fixedlength", "readonly")}  # fmt: skip
    return TapeMeasure(
        name, flag["stickmode"], flag["fixedtape"], flag["fixedlength"], flag["readonly"],
        np.array(frames, dtype=np.int64), np.array(ends, dtype=float).reshape(-1, 2, 2),
        np.array(lf, dtype=np.int64), np.array(wl, dtype=float),
    )  # fmt: skip


def _world_rows(obj: OspObject, n_values: int, legacy_keys: Sequence[str], src: str):
    """Key frames and world coordinates of a Calibration or OffsetOrigin track."""
    arr = _get(obj, "world_coordinates", "array", src)
    if arr is not None:
        frames = sorted(arr.items)
        rows = [_number_row(arr.items[n], n_values, f"{obj.path}/world_coordinates[{n}]", src)
                for n in frames]  # fmt: skip
        return frames, rows, False
    if all(k in obj.props for k in legacy_keys):
        row = [_finite(_get(obj, k, "number", src, required=True), f"{obj.path}/{k}", src)
               for k in legacy_keys]  # fmt: skip
        return [0], [row], True
    return [], [], False


def _calibration(obj: OspObject, name: str, src: str) -> CalibrationPoints:
    frames, rows, legacy = _world_rows(obj, 4, ("worldX0", "worldY0", "worldX1", "worldY1"), src)
    axes = _get(obj, "axes", "text", src) or "XY"
    if axes not in ("XY", "X", "Y"):
        raise InputError(f"{obj.path}/axes: expected XY, X or Y, got {axes!r}", source=src)
    return CalibrationPoints(name, axes, np.array(frames, dtype=np.int64),
                             np.array(rows, dtype=float).reshape(-1, 2, 2), legacy)  # fmt: skip


def _offset_origin(obj: OspObject, name: str, src: str) -> OffsetOrigin:
    frames, rows, legacy = _world_rows(obj, 2, ("worldX", "worldY"), src)
    return OffsetOrigin(name, np.array(frames, dtype=np.int64),
                        np.array(rows, dtype=float).reshape(-1, 2), legacy)  # fmt: skip


def _video(
    clip: OspObject | None, path: Path, members: Sequence[str], src: str, notes: list[str]
) -> VideoInfo | None:
    video = _get(clip, "video", "object", src) if clip is not None else None
    if video is None:
        return None
    stored = _get(video, "path", "text", src)
    stored = stored.strip() if stored else None
    count = _get(video, "frame_count", "integer", src)
    if count is None and clip is not None:
        count = _get(clip, "video_framecount", "integer", src)
    rate = _get(video, "frame_rate", "number", src)
    filters = tuple(
        _short(f.cls) for f in (_get(video, "filters", "collection", src) or [])
        if isinstance(f, OspObject)
    )  # fmt: skip
    resolved = None
    if stored:
        posix = stored.replace("\\", "/")
        base = PurePosixPath(posix).name
        if members:
            norm = str(PurePosixPath(posix))
            exact = [m for m in members if m == norm]
            by_name = [m for m in members if PurePosixPath(m).name == base]
            hit = (exact or by_name or [None])[0]
            if hit is not None:
                resolved = f"{path}!{hit}"
                if not exact:
                    notes.append(f"video path {stored!r} is not in the archive; using {hit!r}")
        else:
            direct = Path(posix) if Path(posix).is_absolute() else path.parent / posix
            if direct.is_file():
                resolved = str(direct)
            elif (path.parent / base).is_file():
                resolved = str(path.parent / base)
                notes.append(f"video path {stored!r} is broken; using {base!r} next to the file")
        if resolved is None and members and (path.parent / base).is_file():
            resolved = str(path.parent / base)
            notes.append(f"video {base!r} is not in the archive; using the file next to it")
        if resolved is None:
            notes.append(f"video {stored!r} not found (neither as stored nor as {base!r} "
                         "next to the file)")  # fmt: skip
    starts = _get(video, "start_times", "array", src)
    times: tuple[float, ...] = ()
    if starts is not None and starts.length == len(starts.items):
        times = tuple(float(starts.items[i]) for i in range(starts.length)
                      if isinstance(starts.items[i], (int, float)))  # fmt: skip
    if len(times) >= 3 and len(times) == starts.length:
        gaps = np.diff(times)
        if np.ptp(gaps) > 0.5:
            notes.append(
                f"the video's frame spacing varies ({gaps.min():.2f}–{gaps.max():.2f} ms): "
                "Tracker's own export takes t from the video's frame times, this import from "
                "delta_t (INTERFACE.md)"
            )
    geo = [f for f in filters if f in GEOMETRIC_FILTERS]
    if geo:
        notes.append(
            f"video filters {', '.join(geo)} change the image geometry: positions are in the "
            "filtered image's pixels, not the raw video's"
        )
    return VideoInfo(_short(video.cls), stored, resolved, count, rate, filters, times)


def _clip(obj: OspObject | None, src: str) -> ClipInfo:
    if obj is None:
        return ClipInfo()
    start = _get(obj, "startframe", "integer", src)
    size = _get(obj, "stepsize", "integer", src)
    count = _get(obj, "stepcount", "integer", src)
    t0 = _get(obj, "starttime", "number", src)
    start = 0 if start is None else start
    size = 1 if size is None else size
    if start < 0 or size < 1 or (count is not None and count < 0):
        raise InputError(
            f"expected startframe ≥ 0, stepsize ≥ 1 and stepcount ≥ 0 in the video clip, got "
            f"{start}, {size}, {count}",
            source=src,
        )
    t0 = 0.0 if t0 is None or math.isnan(t0) else _finite(t0, "videoclip/starttime", src)
    return ClipInfo(start, size, count, t0)


_TRACK_KINDS = {
    _TRACKER + "PointMass": "pointmass",
    _TRACKER + "TapeMeasure": "tape",
    _TRACKER + "Calibration": "calibration",
    _TRACKER + "OffsetOrigin": "offset",
}


def _project(root: OspObject, path: Path, src: str, members: Sequence[str],
             notes: list[str]) -> TrackerProject:  # fmt: skip
    if root.short_class != "TrackerPanel":
        raise InputError(
            "expected a Tracker project (root object TrackerPanel), got "
            f"{root.cls or 'no class'!r}",
            source=src,
        )
    version = _get(root, "semantic_version", "text", src) or _get(root, "version", "text", src)
    w, h = _get(root, "width", "number", src), _get(root, "height", "number", src)
    unit = _get(root, "length_unit", "text", src)
    if unit is None or not unit.strip():
        unit = "m"
        notes.append("the file stores no length_unit; Tracker's default is m")
    clip_obj = _get(root, "videoclip", "object", src)
    control = _get(root, "clipcontrol", "object", src)
    delta_t = _get(control, "delta_t", "number", src) if control is not None else None
    if delta_t is None:
        raise InputError("expected clipcontrol/delta_t (the frame duration, ms)", source=src)
    if not (math.isfinite(delta_t) and delta_t > 0):
        raise InputError(f"expected clipcontrol/delta_t > 0 ms, got {delta_t}", source=src)
    coords = _coords(_get(root, "coords", "object", src), src)
    pms, tapes, cals, offsets, others = [], [], [], [], []
    for i, trk in enumerate(_get(root, "tracks", "collection", src) or []):
        if not isinstance(trk, OspObject):
            continue
        name = _get(trk, "name", "text", src)
        if name is None:
            name = f"(unnamed {trk.short_class} {i + 1})"
            notes.append(f"track {i + 1} ({trk.short_class}) has no name; calling it {name!r}")
        kind = _TRACK_KINDS.get(trk.cls)
        if kind == "pointmass":
            pms.append(_point_mass(trk, name, src))
        elif kind == "tape":
            tapes.append(_tape(trk, name, src))
        elif kind == "calibration":
            cals.append(_calibration(trk, name, src))
        elif kind == "offset":
            offsets.append(_offset_origin(trk, name, src))
        else:
            others.append((trk.short_class, name))
    ref = _get(root, "referenceframe", "text", src)
    if ref is not None and ref not in [p.name for p in pms]:
        raise InputError(
            f"referenceframe names {ref!r}, which is not a point-mass track of the file "
            f"(point-mass tracks: {', '.join(p.name for p in pms) or 'none'})",
            source=src,
        )
    video = _video(clip_obj, path, members, src, notes)
    return TrackerProject(
        source=src, version=version, image_size=None if w is None or h is None else (w, h),
        length_unit=unit.strip(), video=video, clip=_clip(clip_obj, src), delta_t=delta_t,
        coords=coords, reference_frame=ref, point_masses=tuple(pms), tapes=tuple(tapes),
        calibrations=tuple(cals), offset_origins=tuple(offsets), other_tracks=tuple(others),
        notes=tuple(notes),
    )  # fmt: skip


def read_tracker_project(path: str | os.PathLike[str]) -> TrackerProject:
    """Read a Tracker ``.trk`` or ``.trz`` project.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    TrackerProject

    Raises
    ------
    InputError
        Hostile XML (``refusing XML with entity declarations ...``), a hostile or empty
        archive, malformed XML, or a document that is not a Tracker project.
    """
    data, src, members, notes = read_tracker_xml(path)
    root = parse_osp_xml(data, src)
    return _project(root, Path(path), src, members, notes)


# =========================================================================== export
def export_tracker_track(project: TrackerProject, name: str | None = None) -> TrackerExport:
    """The rows Tracker exports for a point-mass track: frame, t, u, v, x, y.

    Only frames that hold a position and are steps of the clip (as in Tracker's data).

    Parameters
    ----------
    project : TrackerProject
    name : str, optional
        Track name; without it, the file's only point-mass track.

    Returns
    -------
    TrackerExport

    Raises
    ------
    InputError
        See :meth:`TrackerProject.track`; or no position in the clip.
    """
    track = project.track(name)
    keep = project.clip.includes(track.frame)
    if track.n_positions and not keep.any():
        raise InputError(
            f"track {track.name!r} has {track.n_positions} positions but none in the video clip "
            f"(frames {project.clip.start_frame}..{project.clip.end_frame}, step "
            f"{project.clip.step_size})",
            source=project.source,
        )
    if not track.n_positions:
        raise InputError(f"track {track.name!r} holds no positions", source=project.source)
    frame, uv = track.frame[keep], track.uv[keep]
    xy = project.coords.image_to_world(frame, uv, origin=project.reference_origin(frame))
    return TrackerExport(
        name=track.name, frame=_ro(frame, np.int64), t=_ro(project.times(frame)), uv=_ro(uv),
        xy=_ro(xy), length_unit=project.length_unit, reference_frame=project.reference_frame,
        dropped=int((~keep).sum()), source=project.source,
    )  # fmt: skip


def write_tracker_csv(path: str | os.PathLike[str], export: TrackerExport) -> Path:
    """Write ``frame, t, u, v, x, y`` (INTERFACE.md TRACK.csv for import-tracker), atomically.

    The comment lines name the source, the track and the length unit of x, y.
    """
    ref = f", relative to track {export.reference_frame!r}" if export.reference_frame else ""
    comments = [
        f"Tracker track {export.name!r} from {Path(export.source.split('!')[0]).name}: "
        f"u, v Tracker px (robocal px + {TRACKER_PIXEL_OFFSET}), x, y in {export.length_unit}"
        f"{ref}, t in s",
        f"length_unit: {export.length_unit}",
        TRACKER_PIXELS_COMMENT,
    ]
    cols: list[Iterable[Any]] = [export.frame, export.t, *export.uv.T, *export.xy.T]
    return write_csv(path, ["frame", "t", "u", "v", "x", "y"], cols, comments=comments)


# =========================================================================== bridge
@dataclass(frozen=True, eq=False)
class TrackerPlaneMapping:
    """The 2-D similarity of a Tracker coordinate system at one frame.

    World (x, y) in ``length_unit`` from robocal image pixels (u, v)::

        [x, y] = [[cos θ, −sin θ], [−sin θ, −cos θ]] · ([u, v] − origin) / scale

    (flip v so that world y points up, then rotate by −θ). Multiply by ``mm_per_unit`` for
    plane millimetres.

    Attributes
    ----------
    frame : int
        The frame it holds for.
    origin : ndarray of shape (2,)
        Image position of the world origin in **robocal** px (Tracker's − 0.5).
    angle : float
        Angle of the world x axis, counter-clockwise from the image u axis — rad.
    scale : float
        px per world unit.
    length_unit : str
    mm_per_unit : float or None
        Millimetres per ``length_unit`` (None for a unit robocal does not know).
    """

    frame: int
    origin: NDArray[np.float64]
    angle: float
    scale: float
    length_unit: str
    mm_per_unit: float | None

    @property
    def world_to_image_matrix(self) -> NDArray[np.float64]:
        """(3, 3) homogeneous map from world (x, y, 1) to robocal image (u, v, 1)."""
        c, s, k = math.cos(self.angle), math.sin(self.angle), self.scale
        return np.array(
            [[k * c, -k * s, self.origin[0]], [-k * s, -k * c, self.origin[1]], [0.0, 0.0, 1.0]]
        )

    def image_to_world(self, uv: ArrayLike) -> NDArray[np.float64]:
        """World x, y (length unit) of robocal pixels ``uv`` (n, 2) → (n, 2)."""
        d = (np.asarray(uv, dtype=float).reshape(-1, 2) - self.origin) / self.scale
        c, s = math.cos(self.angle), math.sin(self.angle)
        return np.column_stack([c * d[:, 0] - s * d[:, 1], -s * d[:, 0] - c * d[:, 1]])

    def world_to_image(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Robocal pixels of world points ``xy`` (n, 2, length unit) → (n, 2)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        c, s = math.cos(self.angle), math.sin(self.angle)
        rot = np.column_stack([c * xy[:, 0] - s * xy[:, 1], -(s * xy[:, 0] + c * xy[:, 1])])
        return rot * self.scale + self.origin


def tracker_plane_mapping(
    project: TrackerProject, frame: int = 0, *, allow_filters: bool = False
) -> TrackerPlaneMapping:
    """The similarity (origin, angle, scale) of the project's coordinate system at ``frame``.

    This is the bridge to the measurement stage: another module builds a plane calibration
    (pixels → plane mm) from it. It uses the stored coordinate system (``coords``), not the
    reference frame, and converts the origin to robocal's pixel convention.

    Parameters
    ----------
    project : TrackerProject
    frame : int
        Video frame number (the key frame in force there is used).
    allow_filters : bool
        Accept a project whose video has geometry-changing filters (its pixels are then
        those of the filtered image, not of the raw video).

    Returns
    -------
    TrackerPlaneMapping

    Raises
    ------
    InputError
        ``xscale`` ≠ ``yscale`` (not a similarity), or geometric video filters without
        ``allow_filters``.
    """
    origin, angle, scale = project.coords.values_at(frame)
    if not math.isclose(scale[0], scale[1], rel_tol=1e-9):
        raise InputError(
            f"frame {frame}: xscale {scale[0]} ≠ yscale {scale[1]} px per unit — not a "
            "similarity (Tracker's scales differ only when edited by hand)",
            source=project.source,
        )
    geo = project.video.geometric_filters if project.video is not None else ()
    if geo and not allow_filters:
        raise InputError(
            f"the video has geometry-changing filters ({', '.join(geo)}): Tracker's pixels are "
            "those of the filtered image, not the raw video's (pass allow_filters=True to accept)",
            source=project.source,
        )
    return TrackerPlaneMapping(
        frame=int(frame), origin=_ro(origin - TRACKER_PIXEL_OFFSET), angle=angle,
        scale=float(scale[0]), length_unit=project.length_unit,
        mm_per_unit=LENGTH_UNIT_MM.get(project.length_unit),
    )  # fmt: skip
