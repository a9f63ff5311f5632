"""Photo metadata: the XMP packet and EXIF/GPS fields of an image file (interpreted by
:mod:`envlight.metadata`), their copy in a merged EXR's header, and the EXIF exposure time."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from envlight.errors import InputError
from envlight.io.exr import read_exr_attributes
from envlight.io.headers import LDR_SUFFIXES, _check_input_path
from envlight.io.libs import _pillow_unguarded, _short

#: EXIF tags read for :mod:`envlight.metadata` (Exif IFD and IFD0), by number.
EXIF_TAGS = {0x9003: "DateTimeOriginal", 0x9011: "OffsetTimeOriginal", 0x9010: "OffsetTime", 0x0132: "DateTime"}

#: GPS IFD tags (EXIF 2.3 §4.6.6), by number.
GPS_TAGS = {
    1: "GPSLatitudeRef", 2: "GPSLatitude", 3: "GPSLongitudeRef", 4: "GPSLongitude",
    5: "GPSAltitudeRef", 6: "GPSAltitude", 7: "GPSTimeStamp", 29: "GPSDateStamp",
}


#: Largest XMP packet accepted (a standard JPEG APP1 packet is at most 65502 bytes;
#: PNG/TIFF packets may be larger but GPano needs only a few hundred bytes).
MAX_XMP_BYTES = 1 << 20


@dataclass(frozen=True)
class RawPhotoMetadata:
    """Metadata bytes and values as stored in an image file, before any interpretation.

    ``xmp``: the XMP packet (None if absent); ``exif``/``gps``: tag name -> value, with
    EXIF rationals as floats and rational triples as tuples of floats; ``problems``: why
    something could not be read (the file is still usable).
    """

    xmp: bytes | None
    exif: dict[str, Any]
    gps: dict[str, Any]
    problems: tuple[str, ...] = ()


def _plain(value: Any) -> Any:
    """EXIF values (IFDRational, tuples of them) as plain floats/tuples/str/bytes; a
    rational with a zero denominator (Pillow's nan or inf) becomes None, so no non-finite
    number leaves the reader."""
    if isinstance(value, tuple):
        return tuple(_plain(v) for v in value)
    if isinstance(value, (str, bytes, int)):
        return value
    try:
        number = float(value)  # IFDRational
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        return str(value)
    return number if math.isfinite(number) else None


def read_photo_metadata(path: str | os.PathLike[str]) -> RawPhotoMetadata:
    """Read the XMP packet and the EXIF (Exif IFD, IFD0 date, GPS IFD) of an image file.

    Uses Pillow's container parsing (JPEG APP1, PNG iTXt, TIFF tag 700) for the XMP bytes;
    if Pillow finds none in a JPEG, the first 256 KiB are scanned for an ``<x:xmpmeta``
    packet. Never raises for bad metadata: what cannot be read is listed in ``problems``.
    An EXR gives what ``envlight hdr`` copied into its header from the bracket's photos
    (:func:`photo_metadata_attributes`), other HDR inputs an empty record.
    """
    path = Path(path)
    _check_input_path(path)
    if path.suffix.lower() == ".exr":
        raw = _exr_photo_metadata(path)
    elif path.suffix.lower() in LDR_SUFFIXES:
        raw = _ldr_photo_metadata(path)
    else:
        return RawPhotoMetadata(None, {}, {})
    if raw.xmp is not None and len(raw.xmp) > MAX_XMP_BYTES:
        return dataclasses.replace(raw, xmp=None, problems=(*raw.problems, f"XMP packet of {len(raw.xmp)} bytes ignored (over {MAX_XMP_BYTES})"))
    return raw


def _ldr_photo_metadata(path: Path) -> RawPhotoMetadata:
    """XMP (Pillow, else a scan of a JPEG's first 256 KiB) and EXIF/GPS of a photo.

    Pillow refuses a PNG whose text chunk decompresses past ``PngImagePlugin.MAX_TEXT_CHUNK``
    (1 MiB, so a zip bomb stops there) or whose text chunks pass ``MAX_TEXT_MEMORY`` (a
    ValueError): that metadata is ignored with a problem line, and the file is read again
    with Pillow skipping such chunks, so the rest (EXIF, GPS) still counts.
    """
    problems: list[str] = []
    xmp: bytes | None = None
    exif: dict[str, Any] = {}
    gps: dict[str, Any] = {}
    for skip_oversized in (False, True):
        try:
            xmp = _pillow_photo_metadata(path, exif, gps, problems, skip_oversized=skip_oversized)
            break
        except ValueError as exc:
            oversized = any(word in str(exc) for word in ("too large", "Too much memory"))
            problems.append(f"{'oversized metadata ignored' if oversized else 'metadata unreadable'} ({_short(exc)})")
            if skip_oversized or not oversized:
                break
            exif.clear()
            gps.clear()
        except Exception as exc:
            problems.append(f"metadata unreadable ({_short(exc)})")
            break
    if xmp is None and path.suffix.lower() in (".jpg", ".jpeg"):
        with open(path, "rb") as fh:
            head = fh.read(256 * 1024)
        start = head.find(b"<x:xmpmeta")
        if start >= 0:
            end = head.find(b"</x:xmpmeta>", start)
            xmp = head[start : end + len(b"</x:xmpmeta>")] if end >= 0 else head[start:]
    return RawPhotoMetadata(xmp, exif, gps, tuple(problems))


def _pillow_photo_metadata(path: Path, exif: dict[str, Any], gps: dict[str, Any], problems: list[str], *, skip_oversized: bool) -> bytes | None:
    """The XMP packet Pillow finds, filling ``exif``/``gps``; ``skip_oversized``: Pillow's
    ``LOAD_TRUNCATED_IMAGES`` on meanwhile (under :data:`_PIL_LOCK`), which makes it skip a
    PNG text chunk over its limit instead of raising (nothing is decoded here)."""
    from PIL import ImageFile

    with _pillow_unguarded() as Image:
        before = ImageFile.LOAD_TRUNCATED_IMAGES
        ImageFile.LOAD_TRUNCATED_IMAGES = skip_oversized or before
        try:
            with Image.open(path) as im:
                packet = im.info.get("xmp")
                if isinstance(packet, str):
                    packet = packet.encode("utf-8")
                try:
                    tags = im.getexif()
                    for ifd, names, target in ((tags.get_ifd(0x8769), EXIF_TAGS, exif), (tags, EXIF_TAGS, exif), (tags.get_ifd(0x8825), GPS_TAGS, gps)):
                        for number, name in names.items():
                            if number in ifd and name not in target:
                                target[name] = _plain(ifd[number])
                except Exception as exc:  # Pillow raises many types on corrupt EXIF
                    problems.append(f"EXIF unreadable ({_short(exc)})")
                return packet or None
        finally:
            ImageFile.LOAD_TRUNCATED_IMAGES = before


#: EXR header attributes that carry a photo's metadata through ``envlight hdr`` into the
#: merged EXR: the XMP packet (text) and the EXIF / GPS fields envlight reads (JSON).
METADATA_ATTRIBUTES = {"xmp": "envlight:xmp", "exif": "envlight:exif", "gps": "envlight:gps"}


def _json_tags(tags: dict[str, Any]) -> str:
    def plain(value: Any) -> Any:
        if isinstance(value, bytes):
            return {"bytes": value.hex()}
        if isinstance(value, tuple):
            return [plain(v) for v in value]
        return value

    return json.dumps({name: plain(value) for name, value in tags.items()}, sort_keys=True)


def _tags_from_json(text: str) -> dict[str, Any]:
    def restore(value: Any) -> Any:
        if isinstance(value, dict) and set(value) == {"bytes"}:
            return bytes.fromhex(str(value["bytes"]))  # ValueError if not hex: the attribute is unreadable
        if isinstance(value, list):
            return tuple(restore(v) for v in value)
        if isinstance(value, float) and not math.isfinite(value):  # JSON NaN / Infinity
            return None
        return value

    tags = json.loads(text)
    if not isinstance(tags, dict):
        raise ValueError("not a JSON object")
    return {str(name): restore(value) for name, value in tags.items()}


def photo_metadata_attributes(raw: RawPhotoMetadata) -> dict[str, str]:
    """EXR string attributes holding ``raw`` (:data:`METADATA_ATTRIBUTES`), for an EXR made
    from photos (a merged bracket) to keep their place, time and GPano heading; read back by
    :func:`read_photo_metadata`. Empty parts are left out."""
    out: dict[str, str] = {}
    if raw.xmp is not None:
        out[METADATA_ATTRIBUTES["xmp"]] = raw.xmp.decode("utf-8", "replace")
    for part, tags in (("exif", raw.exif), ("gps", raw.gps)):
        if tags:
            out[METADATA_ATTRIBUTES[part]] = _json_tags(tags)
    return out


def _exr_photo_metadata(path: Path) -> RawPhotoMetadata:
    """The photo metadata an EXR carries in :data:`METADATA_ATTRIBUTES` (none: empty)."""
    try:
        header = read_exr_attributes(path)
    except InputError as exc:
        return RawPhotoMetadata(None, {}, {}, (str(exc),))
    problems: list[str] = []
    xmp = header.get(METADATA_ATTRIBUTES["xmp"])
    packet = str(xmp).encode("utf-8") if xmp is not None else None
    parts: dict[str, dict[str, Any]] = {"exif": {}, "gps": {}}
    for part in parts:
        text = header.get(METADATA_ATTRIBUTES[part])
        if text is None:
            continue
        try:
            parts[part] = _tags_from_json(str(text))
        except (ValueError, RecursionError) as exc:  # json.JSONDecodeError is a ValueError; RecursionError: nested too deeply
            problems.append(f"EXR attribute {METADATA_ATTRIBUTES[part]} unreadable ({_short(exc)})")
    return RawPhotoMetadata(packet, parts["exif"], parts["gps"], tuple(problems))


#: EXIF tag numbers of ExposureTime (seconds, a rational) and of the Exif sub-IFD.
EXIF_EXPOSURE_TIME = 0x829A
EXIF_IFD = 0x8769


def read_exposure_time(path: str | os.PathLike[str]) -> float | None:
    """The EXIF ``ExposureTime`` of an image file in seconds, or None if it has none.

    Read with Pillow from the Exif sub-IFD (or IFD0, where some writers put it). The value
    is returned as stored (it may be 0 or negative in a broken file: callers validate);
    a missing, unreadable or 0/0 rational gives None.
    """
    path = Path(path)
    _check_input_path(path)
    if path.suffix.lower() not in LDR_SUFFIXES:
        return None
    try:
        with _pillow_unguarded() as Image:  # "Corrupt EXIF data" and similar silenced
            with Image.open(path) as im:
                exif = im.getexif()
                value = exif.get_ifd(EXIF_IFD).get(EXIF_EXPOSURE_TIME, exif.get(EXIF_EXPOSURE_TIME))
    except Exception:  # Pillow raises many types on corrupt metadata; the pixels may still be fine
        return None
    if value is None:
        return None
    try:
        seconds = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return seconds if math.isfinite(seconds) else None
