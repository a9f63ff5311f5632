"""Image headers: the supported file types, ``(width, height)`` without decoding
(:func:`read_image_size`, with fallbacks that parse PNG, JPEG, TIFF and Radiance headers
by hand), and the size checks every reader applies before decoding."""

from __future__ import annotations

import os
import struct
from pathlib import Path

from envlight.errors import ImageShapeError, InputError
from envlight.io.libs import _pillow_unguarded, _short

LDR_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff")
HDR_SUFFIXES = (".exr", ".hdr", ".pic")
SUPPORTED_SUFFIXES = LDR_SUFFIXES + HDR_SUFFIXES


def _check_input_path(path: Path) -> None:
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, not an image file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: empty file (0 bytes)")
    if path.suffix.lower() not in SUPPORTED_SUFFIXES:
        allowed = ", ".join(SUPPORTED_SUFFIXES)
        raise InputError(f"{path}: unsupported file type {path.suffix!r} (allowed: {allowed})")


def _check_exists(path: Path) -> None:
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, not a file")


def read_image_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """(width, height) from the file header, without decoding the pixels."""
    path = Path(path)
    _check_input_path(path)
    suffix = path.suffix.lower()
    try:
        if suffix == ".exr":
            import OpenEXR

            header = OpenEXR.File(str(path), header_only=True).header()
            (x0, y0), (x1, y1) = header["dataWindow"]
            return int(x1 - x0 + 1), int(y1 - y0 + 1)
        if suffix in (".hdr", ".pic"):
            return _radiance_header_size(path)
        return _pillow_header_size(path)
    except InputError:
        raise
    except Exception as exc:  # decoder libraries raise many types
        raise InputError(f"{path}: not a readable {suffix[1:].upper()} image ({_short(exc)})") from None


def _checked_size(path: Path, *, allow_aspect: bool, max_pixels: int) -> tuple[int, int]:
    """The image's ``(width, height)`` from its header, refused (ImageShapeError) over
    ``max_pixels``, empty, or not 2:1 unless ``allow_aspect`` — before anything is decoded."""
    width, height = read_image_size(path)
    if width * height > max_pixels:
        raise ImageShapeError(
            f"{path}: {width}x{height} has {width * height} pixels, over --max-pixels={max_pixels}"
        )
    if width < 1 or height < 1:
        raise ImageShapeError(f"{path}: image has no pixels ({width}x{height})")
    if not allow_aspect and width != 2 * height:
        raise ImageShapeError(
            f"{path}: {width}x{height} is not a 2:1 equirectangular panorama (use --allow-aspect to accept it)"
        )
    return width, height


def _pillow_header_size(path: Path) -> tuple[int, int]:
    """(width, height) of a JPEG/PNG/TIFF from its header via Pillow, never decoding pixels.

    Pillow's decompression-bomb check (a warning above ``Image.MAX_IMAGE_PIXELS``, an error
    above twice that) is switched off here: the caller applies ``max_pixels`` itself, and
    under ``-W error`` the warning would otherwise turn a valid large image into a failure.
    """
    from PIL import UnidentifiedImageError

    with _pillow_unguarded() as Image:
        try:
            with Image.open(path) as im:
                return int(im.size[0]), int(im.size[1])
        except (UnidentifiedImageError, ValueError) as exc:
            # A float32 RGB TIFF, which Pillow cannot open, a PNG whose IHDR CRC is wrong, or
            # one whose metadata Pillow refuses (a text chunk decompressing past its
            # MAX_TEXT_CHUNK, a ValueError): the size is still in the header, so --max-pixels
            # can refuse a bomb by name and the decoder judges the pixels.
            size = _tiff_header_size(path) or _png_header_size(path) or _jpeg_header_size(path)
            if size is not None:
                return size
            if not isinstance(exc, UnidentifiedImageError):
                raise
            kind = path.suffix[1:].upper()
            raise InputError(f"{path}: not a {kind} image (unrecognised content: corrupt, truncated or mislabelled)") from None


def _png_header_size(path: Path) -> tuple[int, int] | None:
    """(width, height) from a PNG's IHDR chunk (PNG spec §11.2.2), CRC not checked, or None."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    width, height = struct.unpack(">II", head[16:24])
    return int(width), int(height)


def _jpeg_header_size(path: Path) -> tuple[int, int] | None:
    """(width, height) from a JPEG's SOFn frame header (ITU-T T.81 §B.2.2), reached by
    skipping segments by their lengths, or None."""
    with open(path, "rb") as fh:
        data = fh.read(1 << 20)
    pos = 2
    if data[:2] != b"\xff\xd8":
        return None
    while pos + 9 <= len(data) and data[pos] == 0xFF:
        marker = data[pos + 1]
        if marker == 0xFF:
            pos += 1
            continue
        length = int.from_bytes(data[pos + 2 : pos + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            return int.from_bytes(data[pos + 7 : pos + 9], "big"), int.from_bytes(data[pos + 5 : pos + 7], "big")
        if marker in (0xD9, 0xDA) or length < 2:
            return None
        pos += 2 + length
    return None


def _tiff_header_size(path: Path) -> tuple[int, int] | None:
    """(width, height) from a TIFF's first IFD (tags 256 ImageWidth, 257 ImageLength;
    TIFF 6.0 §2 and §8), or None if the file is not a well-formed classic TIFF."""
    with open(path, "rb") as fh:
        head = fh.read(8)
        if len(head) < 8 or head[:4] not in (b"II*\x00", b"MM\x00*"):
            return None
        order = "<" if head[:2] == b"II" else ">"
        fh.seek(struct.unpack(order + "I", head[4:])[0])
        count_bytes = fh.read(2)
        if len(count_bytes) < 2:
            return None
        count = struct.unpack(order + "H", count_bytes)[0]
        entries = fh.read(12 * count)
    found: dict[int, int] = {}
    for i in range(len(entries) // 12):
        tag, kind, _, value = struct.unpack(order + "HHI4s", entries[12 * i : 12 * i + 12])
        if tag in (256, 257) and kind in (3, 4):
            found[tag] = struct.unpack(order + ("H" if kind == 3 else "I"), value[: 2 if kind == 3 else 4])[0]
    if 256 in found and 257 in found:
        return found[256], found[257]
    return None


def _radiance_header_size(path: Path) -> tuple[int, int]:
    with open(path, "rb") as fh:
        head = fh.read(65536)
    if not head.startswith(b"#?"):
        raise InputError(f"{path}: not a Radiance HDR file (missing '#?' signature)")
    for line in head.split(b"\n")[1:64]:
        parts = line.split()
        if len(parts) == 4 and parts[0] in (b"-Y", b"+Y") and parts[2] in (b"+X", b"-X"):
            return int(parts[3]), int(parts[1])
    raise InputError(f"{path}: Radiance HDR header has no resolution line")
