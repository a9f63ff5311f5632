"""Photo-sphere metadata: Google GPano XMP and EXIF GPS/time → :class:`PhotoMetadata`.

Pure parsing of what :func:`envlight.io.read_photo_metadata` read from a file, plus the
placement of a partial (cropped) photo sphere into its full equirectangular canvas.
Nothing here raises on bad metadata: a missing or garbled field becomes ``None`` and a
line in ``warnings``, and detection runs as without it.

XMP is parsed with :mod:`xml.etree.ElementTree` (expat, standard library) rather than
Pillow's ``getxmp`` (which needs ``defusedxml``): a GPano packet is a few hundred bytes of
RDF, and the only XML attacks that matter for a packet read from an untrusted photo —
entity expansion ("billion laughs") and external entities — need a DTD, which XMP never
has, so any packet containing ``<!DOCTYPE`` or ``<!ENTITY`` is refused outright (what
defusedxml does by default). Packets are also size-capped by :mod:`envlight.io`.

Fields (Google "Photo Sphere XMP Metadata"; EXIF 2.32 / CIPA DC-008):

* ``GPano:PoseHeadingDegrees`` — compass heading of the panorama's centre column, [0, 360).
* ``GPano:FullPanoWidthPixels``/``FullPanoHeightPixels`` — the full equirect canvas;
  ``GPano:CroppedAreaImageWidthPixels``/``HeightPixels``, ``CroppedAreaLeftPixels``/
  ``TopPixels`` — where the stored image sits in it.
* EXIF ``GPSLatitude``/``Longitude`` (+ ``Ref``), ``GPSAltitude`` (+ ``Ref``);
  ``DateTimeOriginal`` (local wall-clock time) with ``OffsetTimeOriginal`` (EXIF 2.31,
  e.g. ``"+02:00"``); ``GPSDateStamp`` + ``GPSTimeStamp`` (UTC).

Capture time: ``DateTimeOriginal`` + ``OffsetTimeOriginal`` (or ``OffsetTime``) when both
are present; else the GPS UTC stamp; else ``DateTimeOriginal`` with a *guessed* offset of
``round(longitude / 15)`` hours (nominal solar time zone, wrong by an hour under daylight
saving and in many zones: a warning says so, and ``--utc-offset`` settles it); without a
longitude the local time cannot be placed and no time is used.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from datetime import datetime, timedelta, timezone
from typing import Any

import numpy as np

from envlight.errors import ParameterError, check_range
from envlight.frame import row_solid_angles

GPANO_NS = "http://ns.google.com/photos/1.0/panorama/"
_OFFSET = re.compile(r"^\s*([+-])(\d{1,2}):?(\d{2})\s*$")


@dataclass(frozen=True)
class PanoCrop:
    """Where a partial photo sphere's stored image sits in its full equirect canvas
    (GPano ``CroppedArea*`` / ``FullPano*``, in full-canvas pixels)."""

    full_width: int
    full_height: int
    left: int
    top: int
    width: int
    height: int

    @property
    def is_full(self) -> bool:
        return self.left == 0 and self.top == 0 and self.width == self.full_width and self.height == self.full_height

    def record(self) -> dict[str, int]:
        return {
            "full_width": self.full_width, "full_height": self.full_height,
            "left": self.left, "top": self.top, "width": self.width, "height": self.height,
        }


@dataclass(frozen=True)
class PhotoMetadata:
    """What a photo sphere says about where, when and which way it was taken.

    ``heading_deg``: compass heading of the panorama centre, [0, 360), or None.
    ``latitude``/``longitude`` (°, north/east positive), ``altitude_m`` or None.
    ``local_time``: the wall-clock capture time (naive) as stored; ``utc_offset_minutes``
    and ``time_utc`` (aware, UTC) when it can be placed; ``time_source`` says how
    ("exif-offset", "gps-utc", "longitude-guess", "override", or None).
    ``crop``: the GPano crop of a partial panorama (None for a full one).
    ``sources``: field -> where its value came from ("xmp", "exif", "override");
    ``warnings``: every field that was present but unusable, or assumed.
    """
    heading_deg: float | None = None
    latitude: float | None = None
    longitude: float | None = None
    altitude_m: float | None = None
    local_time: datetime | None = None
    utc_offset_minutes: int | None = None
    time_utc: datetime | None = None
    time_source: str | None = None
    projection: str | None = None
    crop: PanoCrop | None = None
    sources: dict[str, str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    @property
    def has_place_and_time(self) -> bool:
        return self.latitude is not None and self.longitude is not None and self.time_utc is not None

    def record(self) -> dict[str, Any]:
        """The JSON ``metadata`` block: every value found and used, and the warnings."""
        return {
            "found": bool(self.sources),
            "heading_deg": self.heading_deg,
            "latitude": self.latitude,
            "longitude": self.longitude,
            "altitude_m": self.altitude_m,
            "local_time": None if self.local_time is None else self.local_time.isoformat(),
            "utc_offset_minutes": self.utc_offset_minutes,
            "time_utc": None if self.time_utc is None else self.time_utc.isoformat(),
            "time_source": self.time_source,
            "projection": self.projection,
            "crop": None if self.crop is None else self.crop.record(),
            "sources": dict(sorted(self.sources.items())),
            "warnings": list(self.warnings),
        }


# --------------------------------------------------------------------------- XMP


def wrap_degrees(value: float) -> float:
    """``value`` in [0, 360): ``% 360`` alone gives 360.0 for a tiny negative angle (−1e-300)."""
    wrapped = value % 360.0
    return 0.0 if wrapped >= 360.0 else wrapped


def parse_gpano(xmp: bytes | None) -> tuple[dict[str, str], list[str]]:
    """The GPano properties of an XMP packet as strings, and warnings.

    Accepts both RDF forms: properties as attributes of ``rdf:Description`` and as child
    elements. A packet with a DTD (``<!DOCTYPE``/``<!ENTITY``), or that is not well-formed
    XML, yields no fields and a warning.
    """
    if not xmp:
        return {}, []
    if b"<!DOCTYPE" in xmp or b"<!ENTITY" in xmp:
        return {}, ["XMP packet refused: it declares a DTD/entities (never used by XMP; possible entity-expansion attack)"]
    start = xmp.find(b"<x:xmpmeta")
    end = xmp.rfind(b"</x:xmpmeta>")
    packet = xmp[start : end + len(b"</x:xmpmeta>")] if start >= 0 and end > start else xmp
    try:
        root = ET.fromstring(packet)
    except (ET.ParseError, LookupError, ValueError, RecursionError) as exc:  # LookupError: encoding='foo'
        return {}, [f"XMP packet is not well-formed XML ({type(exc).__name__}: {str(exc)[:120]}); GPano fields ignored"]
    found: dict[str, str] = {}
    for element in root.iter():
        for key, value in element.attrib.items():
            if key.startswith("{" + GPANO_NS + "}"):
                found.setdefault(key[len(GPANO_NS) + 2 :], value.strip())
        if isinstance(element.tag, str) and element.tag.startswith("{" + GPANO_NS + "}") and element.text:
            found.setdefault(element.tag[len(GPANO_NS) + 2 :], element.text.strip())
    return found, []


def _number(fields: dict[str, str], name: str, warnings: list[str], *, integer: bool = False) -> float | int | None:
    text = fields.get(name)
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        warnings.append(f"GPano:{name}={text!r} is not a number; ignored")
        return None
    if not math.isfinite(value):
        warnings.append(f"GPano:{name}={text!r} is not finite; ignored")
        return None
    if integer:
        if value != round(value) or value < 0:
            warnings.append(f"GPano:{name}={text!r} is not a non-negative integer; ignored")
            return None
        return int(round(value))
    return value


def _crop(fields: dict[str, str], warnings: list[str]) -> PanoCrop | None:
    names = ("FullPanoWidthPixels", "FullPanoHeightPixels", "CroppedAreaLeftPixels", "CroppedAreaTopPixels",
             "CroppedAreaImageWidthPixels", "CroppedAreaImageHeightPixels")
    if not any(n in fields for n in names):
        return None
    values = [_number(fields, n, warnings, integer=True) for n in names]
    if any(v is None for v in values):
        missing = [n for n, v in zip(names, values, strict=True) if v is None]
        warnings.append(f"GPano crop incomplete or invalid ({', '.join(missing)}); the image is taken as a full panorama")
        return None
    fw, fh, left, top, w, h = (int(v) for v in values)  # type: ignore[arg-type]
    if fw < 2 or fh < 1 or w < 1 or h < 1 or top + h > fh or w > fw or left >= fw:
        warnings.append(f"GPano crop {w}x{h}+{left}+{top} does not fit the full panorama {fw}x{fh}; ignored")
        return None
    if fw != 2 * fh:
        warnings.append(f"GPano full panorama {fw}x{fh} is not 2:1; crop ignored")
        return None
    crop = PanoCrop(fw, fh, left, top, w, h)
    return None if crop.is_full else crop


# --------------------------------------------------------------------------- EXIF


def _dms(value: Any) -> float | None:
    """EXIF degrees/minutes/seconds (a rational triple, or one number) → decimal degrees."""
    try:
        if isinstance(value, (tuple, list)):
            parts = [float(v) for v in value]
            if not 1 <= len(parts) <= 3:
                return None
            parts += [0.0] * (3 - len(parts))
            degrees = parts[0] + parts[1] / 60.0 + parts[2] / 3600.0
        else:
            degrees = float(value)
    except (TypeError, ValueError):
        return None
    return degrees if math.isfinite(degrees) else None


def _ref(value: Any) -> str:
    if isinstance(value, bytes):
        value = value.decode("ascii", "replace")
    return str(value).strip().strip("\x00").upper()[:1]


def parse_gps(gps: dict[str, Any]) -> tuple[dict[str, float], list[str]]:
    """Latitude, longitude (°, N/E positive) and altitude (m) from EXIF GPS tags."""
    out: dict[str, float] = {}
    warnings: list[str] = []
    for name, key, limit, negative in (("GPSLatitude", "latitude", 90.0, "S"), ("GPSLongitude", "longitude", 180.0, "W")):
        if name not in gps:
            continue
        degrees = _dms(gps[name])
        ref = _ref(gps.get(name + "Ref", ""))
        if degrees is None or not -limit <= degrees <= limit:
            warnings.append(f"EXIF {name}={gps[name]!r} is not a valid angle; ignored")
            continue
        if ref not in ("N", "S", "E", "W", ""):
            warnings.append(f"EXIF {name}Ref={gps.get(name + 'Ref')!r} is not N/S/E/W; {name} ignored")
            continue
        if ref == "":
            warnings.append(f"EXIF {name}Ref missing; {name} taken as {'north' if key == 'latitude' else 'east'}")
        out[key] = -degrees if ref == negative else degrees
    if "latitude" in out and "longitude" not in out or "longitude" in out and "latitude" not in out:
        warnings.append("EXIF GPS has only one of latitude/longitude; position unusable")
        out.pop("latitude", None)
        out.pop("longitude", None)
    if "GPSAltitude" in gps:
        try:
            altitude = float(gps["GPSAltitude"])
            below = _ref(gps.get("GPSAltitudeRef", b"\x00")) == "\x01" or gps.get("GPSAltitudeRef") in (1, b"\x01")
            if not math.isfinite(altitude) or abs(altitude) > 1e5:
                raise ValueError
            out["altitude_m"] = -altitude if below else altitude
        except (TypeError, ValueError):
            warnings.append(f"EXIF GPSAltitude={gps['GPSAltitude']!r} is not a valid altitude; ignored")
    return out, warnings


def parse_exif_datetime(text: Any) -> datetime | None:
    """EXIF ``"YYYY:MM:DD HH:MM:SS"`` (also with ``-`` or ``T``) → naive datetime, or None."""
    if isinstance(text, bytes):
        text = text.decode("ascii", "replace")
    if not isinstance(text, str):
        return None
    text = text.strip().strip("\x00").strip()
    match = re.match(r"^(\d{4})[:\-](\d{2})[:\-](\d{2})[ T](\d{2}):(\d{2}):(\d{2})(?:\.\d+)?$", text)
    if not match:
        return None
    try:
        return datetime(*(int(g) for g in match.groups()))  # type: ignore[misc]
    except ValueError:
        return None


def parse_utc_offset(text: Any) -> int | None:
    """EXIF ``OffsetTime*`` ``"+HH:MM"``/``"-HH:MM"`` → minutes east of UTC, or None."""
    if isinstance(text, bytes):
        text = text.decode("ascii", "replace")
    if not isinstance(text, str):
        return None
    match = _OFFSET.match(text.strip("\x00"))
    if not match:
        return None
    sign, hours, minutes = match.groups()
    total = int(hours) * 60 + int(minutes)
    if total > 14 * 60 or int(minutes) >= 60:
        return None
    return -total if sign == "-" else total


def _gps_utc(gps: dict[str, Any]) -> datetime | None:
    date, stamp = gps.get("GPSDateStamp"), gps.get("GPSTimeStamp")
    if date is None or stamp is None:
        return None
    try:
        h, m, s = (float(v) for v in stamp)
        day = parse_exif_datetime(f"{str(date).strip()} 00:00:00")
        if day is None or not (0 <= h < 24 and 0 <= m < 60 and 0 <= s < 61):
            return None
        return day.replace(tzinfo=timezone.utc) + timedelta(hours=h, minutes=m, seconds=s)
    except (TypeError, ValueError, OverflowError):  # OverflowError: past 9999-12-31
        return None


# --------------------------------------------------------------------------- all together


def parse_metadata(xmp: bytes | None, exif: dict[str, Any], gps: dict[str, Any], problems: tuple[str, ...] = ()) -> PhotoMetadata:
    """Interpret raw XMP bytes and EXIF/GPS tag dicts (as :func:`envlight.io.read_photo_metadata`
    returns them) into a :class:`PhotoMetadata`. Never raises on bad values."""
    warnings = list(problems)
    sources: dict[str, str] = {}
    fields, xmp_warnings = parse_gpano(xmp)
    warnings += xmp_warnings
    heading = _number(fields, "PoseHeadingDegrees", warnings)
    if heading is not None:
        heading = wrap_degrees(float(heading))
        sources["heading_deg"] = "xmp"
    projection = fields.get("ProjectionType")
    if projection is not None:
        sources["projection"] = "xmp"
        if projection.lower() != "equirectangular":
            warnings.append(f"GPano:ProjectionType={projection!r} is not 'equirectangular'; treated as equirectangular")
    crop = _crop(fields, warnings)
    if crop is not None:
        sources["crop"] = "xmp"
    place, gps_warnings = parse_gps(gps)
    warnings += gps_warnings
    for key in place:
        sources[key] = "exif"
    local = None
    if "DateTimeOriginal" in exif:
        local = parse_exif_datetime(exif["DateTimeOriginal"])
        if local is None:
            warnings.append(f"EXIF DateTimeOriginal={exif['DateTimeOriginal']!r} is not 'YYYY:MM:DD HH:MM:SS'; ignored")
        else:
            sources["local_time"] = "exif"
    offset = None
    for name in ("OffsetTimeOriginal", "OffsetTime"):
        if name in exif:
            offset = parse_utc_offset(exif[name])
            if offset is None:
                warnings.append(f"EXIF {name}={exif[name]!r} is not '+HH:MM'; ignored")
            else:
                sources["utc_offset_minutes"] = "exif"
                break
    metadata = PhotoMetadata(
        heading_deg=heading,
        latitude=place.get("latitude"),
        longitude=place.get("longitude"),
        altitude_m=place.get("altitude_m"),
        local_time=local,
        utc_offset_minutes=offset,
        projection=projection,
        crop=crop,
        sources=sources,
        warnings=tuple(warnings),
    )
    return resolve_time(metadata, gps_utc=_gps_utc(gps))


def to_utc(local: datetime, offset_minutes: int) -> datetime | None:
    """The wall-clock ``local`` at UTC``offset_minutes`` as an aware UTC datetime, or None
    when that instant falls outside :mod:`datetime`'s calendar (year 1 to 9999): e.g.
    9999-12-31 23:59 at −14:00, or 0001-01-01 00:00 at +11:00."""
    try:
        return local.replace(tzinfo=timezone(timedelta(minutes=offset_minutes))).astimezone(timezone.utc)
    except (OverflowError, ValueError):
        return None


def _outside_calendar(local: datetime, offset: int) -> str:
    hours, minutes = divmod(abs(offset), 60)
    return (f"capture time {local.isoformat()} at UTC{'-' if offset < 0 else '+'}{hours:02d}:{minutes:02d} is outside the calendar "
            "(years 1 to 9999) in UTC; time unused")


def resolve_time(metadata: PhotoMetadata, *, gps_utc: datetime | None = None) -> PhotoMetadata:
    """Fill ``time_utc``/``time_source`` from local time + offset, the GPS UTC stamp, or a
    longitude-based guess (see the module docstring), in that order. A time that cannot be
    placed in UTC (the calendar's ends, year 1 or 9999) is left unused with a warning."""
    warnings = list(metadata.warnings)
    local, offset = metadata.local_time, metadata.utc_offset_minutes
    source = None
    time_utc = None
    if local is not None and offset is not None:
        time_utc = to_utc(local, offset)
        if time_utc is None:
            warnings.append(_outside_calendar(local, offset))
        else:
            source = "override" if metadata.sources.get("utc_offset_minutes") == "override" or metadata.sources.get("local_time") == "override" else "exif-offset"
    elif gps_utc is not None:
        time_utc, source = gps_utc, "gps-utc"
        if local is not None:
            offset = int(round((local - gps_utc.replace(tzinfo=None)).total_seconds() / 900.0)) * 15
            if abs(offset) > 14 * 60:  # the wall clock disagrees with the GPS stamp by more than any zone
                warnings.append(f"capture time {local.isoformat()} is {offset / 60:+.4g} h from the GPS UTC stamp (over ±14 h); offset unused")
                offset = None
    elif local is not None and metadata.longitude is not None:
        east = (metadata.longitude + 180.0) % 360.0 - 180.0  # --lon accepts [-180, 360]
        offset = int(round(east / 15.0)) * 60
        time_utc = to_utc(local, offset)
        if time_utc is None:
            warnings.append(_outside_calendar(local, offset))
        else:
            source = "longitude-guess"
            warnings.append(
                f"capture time {local.isoformat()} has no UTC offset; assumed UTC{offset // 60:+d}:00 from the longitude "
                "(may be off by an hour or more: give --utc-offset)"
            )
    elif local is not None:
        warnings.append("capture time has no UTC offset and there is no longitude to guess one; time unused (give --utc-offset)")
    return replace(metadata, utc_offset_minutes=offset, time_utc=time_utc, time_source=source, warnings=tuple(warnings))


def apply_overrides(
    metadata: PhotoMetadata,
    *,
    latitude: float | None = None,
    longitude: float | None = None,
    time: datetime | None = None,
    heading_deg: float | None = None,
    utc_offset_minutes: int | None = None,
) -> PhotoMetadata:
    """Command-line values replace what the file said (``sources[...] = "override"``).

    ``time`` may be aware (its own offset wins) or naive (local wall-clock, placed by
    ``utc_offset_minutes``, the file's offset, or the longitude guess).
    """
    changes: dict[str, Any] = {}
    sources = dict(metadata.sources)
    for key, value in (("latitude", latitude), ("longitude", longitude), ("heading_deg", heading_deg)):
        if value is not None:
            changes[key] = wrap_degrees(float(value)) if key == "heading_deg" else float(value)
            sources[key] = "override"
    if time is not None:
        if time.tzinfo is not None and time.utcoffset() is not None:
            changes["utc_offset_minutes"] = int(time.utcoffset().total_seconds() // 60)  # type: ignore[union-attr]
            sources["utc_offset_minutes"] = "override"
            time = time.replace(tzinfo=None)
        changes["local_time"] = time
        sources["local_time"] = "override"
    if utc_offset_minutes is not None:
        changes["utc_offset_minutes"] = int(utc_offset_minutes)
        sources["utc_offset_minutes"] = "override"
    if not changes:
        return metadata
    # The time is re-derived from the (possibly overridden) local time and offset.
    warnings = tuple(w for w in metadata.warnings if not w.startswith("capture time"))
    updated = replace(metadata, **changes, sources=sources, time_utc=None, time_source=None, warnings=warnings)
    gps_utc = metadata.time_utc if metadata.time_source == "gps-utc" and "local_time" not in changes else None
    return resolve_time(updated, gps_utc=gps_utc)


# --------------------------------------------------------------------------- partial panoramas


def bound_canvas(metadata: PhotoMetadata, max_pixels: int) -> PhotoMetadata:
    """``metadata`` without its GPano crop when the declared full canvas has more than
    ``max_pixels`` pixels (``--max-pixels`` bounds what metadata can make envlight
    allocate, as it bounds the decoded image): the image is then taken as it is, and a
    warning says why."""
    crop = metadata.crop
    if crop is None or crop.full_width * crop.full_height <= max_pixels:
        return metadata
    return without_crop(metadata, f"GPano full panorama {crop.full_width}x{crop.full_height} has {crop.full_width * crop.full_height} "
                                  f"pixels, over --max-pixels={max_pixels}; crop ignored")


def without_crop(metadata: PhotoMetadata, warning: str | None) -> PhotoMetadata:
    """``metadata`` without its GPano crop (the image taken as it is), ``warning`` (if any)
    added to its warnings."""
    sources = {k: v for k, v in metadata.sources.items() if k != "crop"}
    warnings = metadata.warnings if warning is None else (*metadata.warnings, warning)
    return replace(metadata, crop=None, sources=sources, warnings=warnings)


def crop_for_image(metadata: PhotoMetadata, width: int, height: int) -> PhotoMetadata:
    """``metadata`` without its GPano crop when the stored image (``width × height``) is not
    the crop: a crop's image may be a scaled copy of it, but not of another shape — a 2:1
    panorama that still carries its partial source's XMP (an editor's export of a partial
    sphere, already in its canvas) would otherwise be stretched into the crop. Shapes agree
    when the scales ``width / crop.width`` and ``height / crop.height``, each give or take a
    pixel of rounding, agree within 2 %; else the image is taken as it is, and a warning
    says why. (A crop that is itself nearly 2:1 cannot be told from
    its canvas this way; envlight's own merges say they are placed:
    :data:`envlight.io.merged.PLACED_ATTRIBUTE`.)"""
    crop = metadata.crop
    if crop is None or width < 1 or height < 1:
        return metadata
    # the scales the two sides imply, each known to a pixel of rounding, agree within 2 %
    x_low, x_high = (width - 1) / crop.width, (width + 1) / crop.width
    y_low, y_high = (height - 1) / crop.height, (height + 1) / crop.height
    if max(x_low, y_low) <= 1.02 * min(x_high, y_high):
        return metadata
    return without_crop(metadata, f"GPano crop {crop.width}x{crop.height} is not the shape of the stored {width}x{height} image; crop ignored")


def place_in_canvas(pixels: np.ndarray, crop: PanoCrop, *, analysis_width: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Put a partial photo sphere's image into its full equirect canvas.

    The stored image (any size: it may be a scaled copy of the GPano crop) is resized to the
    crop's size at the canvas scale and pasted at (left, top), wrapping across the seam.
    ``analysis_width`` caps the canvas width (the crop is scaled with it), so a 16K-wide
    ``FullPanoWidthPixels`` does not cost a 16K canvas when detection runs at 2K.
    ``pixels`` ``(h, w)`` (placed as one channel) or ``(h, w, C)``, any ``C`` (resized four
    channels at a time: OpenCV's area resize takes no more at a non-integer ratio).
    Returns ``(canvas (H, W, C) float32, valid (H, W) bool)``; unknown pixels are 0 and
    ``valid`` False there.
    """
    import cv2

    scale = 1.0
    if analysis_width is not None and crop.full_width > analysis_width:
        scale = analysis_width / crop.full_width
    full_w = max(2, int(round(crop.full_width * scale)))
    full_h = max(1, full_w // 2)
    left = int(round(crop.left * scale)) % full_w
    top = min(int(round(crop.top * scale)), full_h - 1)
    w = min(max(1, int(round(crop.width * scale))), full_w)
    h = min(max(1, int(round(crop.height * scale))), full_h - top)
    image = np.asarray(pixels, dtype=np.float32)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.shape[:2] != (h, w):
        method = cv2.INTER_AREA if image.shape[1] > w else cv2.INTER_LINEAR
        image = np.concatenate([cv2.resize(image[:, :, c : c + 4], (w, h), interpolation=method).reshape(h, w, -1)
                                for c in range(0, image.shape[2], 4)], axis=2)
    canvas = np.zeros((full_h, full_w, image.shape[2]), dtype=np.float32)
    valid = np.zeros((full_h, full_w), dtype=bool)
    first = min(w, full_w - left)  # the columns before the seam, then the rest from column 0
    canvas[top : top + h, left : left + first] = image[:, :first]
    canvas[top : top + h, : w - first] = image[:, first:]
    valid[top : top + h, left : left + first] = True
    valid[top : top + h, : w - first] = True
    return canvas, valid


def fill_unknown(image: np.ndarray, valid: np.ndarray, ambient: np.ndarray) -> np.ndarray:
    """``image`` with its unknown pixels (``~valid``) set to the solid-angle mean radiance
    of the known ambient pixels (``valid & ambient``): ``L_fill = Σ L Ω / Σ Ω`` over them.

    Used for the ambient SH of a partial photo sphere, so the missing area counts neither
    as darkness nor as light. ``image`` (H, W, 3), masks (H, W) bool; returns a new float32
    array (the input unchanged where known; zeros everywhere if nothing is known).
    """
    image = np.asarray(image, dtype=np.float32)
    valid = np.asarray(valid, dtype=bool)
    h, w = valid.shape
    weights = row_solid_angles(h, w)[:, None] * (valid & np.asarray(ambient, dtype=bool))
    total = float(np.sum(weights))
    mean = np.einsum("hwc,hw->c", image.astype(np.float64), weights) / total if total > 0.0 else np.zeros(3)
    return np.where(valid[:, :, None], image, mean.astype(np.float32)[None, None, :]).astype(np.float32)


# --------------------------------------------------------------------------- command-line overrides


@dataclass(frozen=True)
class PhotoOverrides:
    """``--lat --lon --time --heading --utc-offset``: values that replace the file's."""

    latitude: float | None = None
    longitude: float | None = None
    time: datetime | None = None
    heading_deg: float | None = None
    utc_offset_minutes: int | None = None

    def __post_init__(self) -> None:

        if self.latitude is not None:
            check_range("lat", self.latitude, -90.0, 90.0)
        if self.longitude is not None:
            check_range("lon", self.longitude, -180.0, 360.0)
        if self.heading_deg is not None:
            check_range("heading", self.heading_deg)

        if self.utc_offset_minutes is not None and abs(self.utc_offset_minutes) > 14 * 60:
            raise ParameterError(f"utc-offset={self.utc_offset_minutes} min must be within ±14:00")
        if self.time is not None:
            own = self.time.utcoffset()
            if own is not None and abs(own) > timedelta(hours=14):
                raise ParameterError(f"time={self.time.isoformat()!r}: its UTC offset must be within ±14:00")
            local = self.time.replace(tzinfo=None)
            known = int(own.total_seconds() // 60) if own is not None else self.utc_offset_minutes
            offsets = (known,) if known is not None else (-14 * 60, 14 * 60)  # else placed by the file's offset
            if any(to_utc(local, minutes) is None for minutes in offsets):
                raise ParameterError(
                    f"time={self.time.isoformat()!r} cannot be placed in UTC: it must fall within years 1 to 9999 in UTC"
                    + ("" if known is not None else " at any offset within ±14:00 (0001-01-01T14:00 to 9999-12-31T10:00)")
                )

    def apply(self, metadata: PhotoMetadata) -> PhotoMetadata:
        return apply_overrides(
            metadata, latitude=self.latitude, longitude=self.longitude, time=self.time,
            heading_deg=self.heading_deg, utc_offset_minutes=self.utc_offset_minutes,
        )


def parse_time_option(text: str) -> datetime:
    """``--time``: ISO 8601 (``2024-06-21T12:00:00``, optional ``+02:00``/``Z``) or EXIF
    ``2024:06:21 12:00:00``; raises ParameterError naming the accepted forms."""

    value = parse_exif_datetime(text)
    if value is not None:
        return value
    try:
        return datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        raise ParameterError(
            f"time={text!r} is not a date-time: use ISO 8601 'YYYY-MM-DDTHH:MM:SS[+HH:MM]' or EXIF 'YYYY:MM:DD HH:MM:SS'"
        ) from None


def parse_offset_option(text: str) -> int:
    """``--utc-offset``: ``+HH:MM``/``-HH:MM`` or decimal hours (``-7``, ``5.5``) → minutes."""

    minutes = parse_utc_offset(text)
    if minutes is None:
        try:
            hours = float(text)
        except ValueError:
            hours = float("nan")
        if not (math.isfinite(hours) and abs(hours) <= 14):
            raise ParameterError(f"utc-offset={text!r} is not an offset: use '+HH:MM', '-HH:MM' or hours in [-14, 14]")
        minutes = int(round(hours * 60))
    return minutes
