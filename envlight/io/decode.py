"""Decoding to the array convention of :mod:`envlight.frame`: LDR codes linearised
(optionally area-downsampled in strips of rows, so the full-size float image never
exists), HDR samples sanitised, and the strip readers for wide HDR files."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from envlight.errors import ImageShapeError, InputError
from envlight.frame import area_downsample, area_size
from envlight.io.headers import HDR_SUFFIXES
from envlight.io.libs import _cv2, _native_stderr
from envlight.io.merged import at_clipped_value
from envlight.io.panorama import Panorama
from envlight.transfer import srgb_decode_table

#: Finite HDR samples above this are treated like inf (set to 0, counted as non-finite):
#: no scene radiance comes near it, and sums over a 16K-wide row of such values (SH
#: projection, eq 4.2 on the 0–255 scale) would overflow float32 to inf.
FLOAT_CEILING = 1e30

#: Finite HDR samples of smaller magnitude (subnormal floats, 1e-45) are read as 0: an
#: image of them made eq 4.3's scale 2 / (min + max) overflow float32.
FLOAT_FLOOR = 1e-30

#: Rows of the decoded image linearised at a time by :func:`_to_small_panorama` (rounded
#: down to a multiple of the downsampling factor). Strips this small stay in cache, which
#: halves the linearise + downsample of a large JPEG (docs/performance.md).
STRIP_ROWS = 64


def _read_with_cv2(path: Path, *, reduce: int = 1, bgr: bool = False) -> np.ndarray:
    """Decode an LDR/TIFF file to ``(H, W, 3)``: RGB, or OpenCV's BGR with ``bgr`` (grey is
    expanded either way, alpha dropped)."""
    cv2 = _cv2()
    flags = {1: cv2.IMREAD_UNCHANGED, 2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4, 8: cv2.IMREAD_REDUCED_COLOR_8}
    if path.suffix.lower() in HDR_SUFFIXES:  # Radiance: decoded from the file, its bytes never all in memory
        is_jpeg = False
        with _native_stderr() as complaints:
            image = cv2.imread(str(path), flags[reduce])
    else:
        data = np.fromfile(path, dtype=np.uint8)
        is_jpeg = data.size >= 2 and data[0] == 0xFF and data[1] == 0xD8
        if is_jpeg and not _jpeg_complete(data):
            raise InputError(f"{path}: truncated JPEG (the file ends before its end-of-image marker)")
        with _native_stderr() as complaints:  # libjpeg's "Corrupt JPEG data: ..." goes to fd 2
            image = cv2.imdecode(data, flags[reduce])
        del data
    if is_jpeg and any("premature end" in line for line in complaints):
        raise InputError(f"{path}: truncated JPEG (libjpeg: {complaints[0][:120]})")
    if image is None:
        detail = f" ({complaints[-1][:120]})" if complaints else ""
        raise InputError(f"{path}: cannot decode as {path.suffix[1:].upper()} (corrupt, truncated or mislabelled file){detail}")
    if image.dtype in (np.float64, np.float16):  # a float64/half TIFF: HDR like float32 (overflow to inf, zeroed later)
        with np.errstate(over="ignore"):
            image = image.astype(np.float32)
    if image.dtype not in (np.uint8, np.uint16, np.float32):  # before OpenCV's colour conversion, which refuses them
        raise ImageShapeError(f"{path}: unsupported sample type {image.dtype} (expected 8/16-bit or float)")
    if image.ndim == 2:
        image = image[:, :, None]
    channels = image.shape[2]
    if channels == 1:
        image = np.repeat(image, 3, axis=2)
    elif channels == 2:  # grey + alpha
        image = np.repeat(image[:, :, :1], 3, axis=2)
    elif channels in (3, 4):
        image = image[:, :, :3] if bgr else cv2.cvtColor(image[:, :, :3], cv2.COLOR_BGR2RGB)
    else:
        raise ImageShapeError(f"{path}: {channels} channels; expected 1 (grey), 3 (RGB) or 4 (RGBA)")
    return image


def _jpeg_complete(data: np.ndarray) -> bool:
    """True if a JPEG stream's marker structure runs from SOI to its own EOI.

    Walks the segments (skipping each by its length, so an EXIF thumbnail's EOI inside
    APP1 does not count) and jumps over entropy-coded data to the next real marker (``FF``
    followed by anything but ``00``, ``FF`` or ``D0``–``D7``, ITU-T T.81 §B.1.1.2). A file
    cut anywhere before the final EOI is incomplete; bytes after EOI (motion photos,
    vendor blocks) are allowed.
    """
    size = int(data.size)
    if size < 4 or data[0] != 0xFF or data[1] != 0xD8:
        return False
    ff = np.flatnonzero(data[:-1] == 0xFF)
    after = data[ff + 1]
    markers = ff[(after != 0x00) & (after != 0xFF) & ((after < 0xD0) | (after > 0xD7))]
    pos = 2
    while True:
        while pos < size and data[pos] == 0xFF and pos + 1 < size and data[pos + 1] == 0xFF:
            pos += 1  # fill bytes before a marker
        if pos + 1 >= size or data[pos] != 0xFF:
            return False
        marker = int(data[pos + 1])
        if marker == 0xD9:
            return True
        if marker == 0x01 or 0xD0 <= marker <= 0xD7:
            pos += 2
            continue
        if pos + 3 >= size:
            return False
        end = pos + 2 + (int(data[pos + 2]) << 8 | int(data[pos + 3]))
        if end > size:
            return False
        if marker == 0xDA:  # start of scan: entropy-coded data up to the next marker
            index = int(np.searchsorted(markers, end))
            if index >= markers.size:
                return False
            end = int(markers[index])
        pos = end


def _to_panorama(raw: np.ndarray, path: str, *, linearise: bool) -> Panorama:
    if raw.dtype == np.uint8 or raw.dtype == np.uint16:
        bit_depth = 8 if raw.dtype == np.uint8 else 16
        table = srgb_decode_table(bit_depth, linearise=linearise)
        if bit_depth == 8:
            pixels = _cv2().LUT(raw, table)
        else:
            pixels = table[raw]
        return Panorama.from_array(np.ascontiguousarray(pixels, dtype=np.float32), kind="ldr", path=path,
                                   linearised=linearise, bit_depth=bit_depth)
    pixels = np.ascontiguousarray(raw, dtype=np.float32)
    return _hdr_panorama(pixels, path, *_sanitise_hdr(pixels))


def _to_small_panorama(raw: np.ndarray, path: str, *, linearise: bool, width: int, bgr: bool = False) -> Panorama:
    """Decode 8/16-bit codes to linear light and area-downsample to ``width`` columns.

    Strip by strip, the strips shared among one thread per CPU (OpenCV releases the GIL), so
    the full-size float image never exists: for 8-bit input whose size is an integer
    multiple of the target each strip is reduced to its output rows (INTER_AREA with an
    integer factor is a box mean of factor × factor blocks, so strips give the same result
    as the whole image); otherwise each strip is reduced across (rows are independent) and
    the result then down (area weights are separable; no whole-image float copy). The clipped fraction
    is the box mean of "any channel at code 255" (or 65535), skipped for strips with no
    such code (one max per strip, far cheaper than the per-pixel test). ``bgr``: ``raw`` is in
    OpenCV's channel order (or grey), reversed only once small (no full-size BGR→RGB pass).
    """
    cv2 = _cv2()
    h, w = raw.shape[:2]
    target = area_size(h, w, width)

    top = np.iinfo(raw.dtype).max
    table = srgb_decode_table(8 if raw.dtype == np.uint8 else 16, linearise=linearise)
    factor = w // width
    exact = w == factor * width and h == factor * target[1] and raw.dtype == np.uint8
    step = factor * max(1, STRIP_ROWS // factor) if exact else STRIP_ROWS
    out_rows = target[1] if exact else h  # not exact: reduced across only, then down at the end
    pixels = np.empty((out_rows, target[0], 3), np.float32)
    clipped = np.empty((out_rows, target[0]), np.float32)

    def strip(start: int) -> None:
        block = raw[start : start + step]
        rows = block.shape[0] // factor if exact else block.shape[0]
        lo = start // factor if exact else start
        linear = cv2.LUT(block, table) if raw.dtype == np.uint8 else table[block]
        pixels[lo : lo + rows] = cv2.resize(linear, (target[0], rows), interpolation=cv2.INTER_AREA)
        if cv2.minMaxLoc(block.reshape(block.shape[0], -1))[1] < top:  # no code at the top: nothing clipped
            clipped[lo : lo + rows] = 255.0
        else:
            below = cv2.inRange(block, (0, 0, 0), (top - 1,) * 3)  # 255 where no channel is at the top code
            clipped[lo : lo + rows] = cv2.resize(below.astype(np.float32), (target[0], rows), interpolation=cv2.INTER_AREA)

    starts = range(0, h, step)
    if len(starts) > 1:
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            list(pool.map(strip, starts))  # list(): re-raises a strip's exception here
    else:
        strip(0)
    if not exact:
        pixels = cv2.resize(pixels, target, interpolation=cv2.INTER_AREA).reshape(target[1], target[0], 3)
        clipped = cv2.resize(clipped, target, interpolation=cv2.INTER_AREA).reshape(target[1], target[0])
    clipped = 1.0 - clipped * np.float32(1.0 / 255.0)
    if bgr:
        pixels = cv2.cvtColor(pixels, cv2.COLOR_BGR2RGB)
    return Panorama.from_array(pixels, kind="ldr", path=path, linearised=linearise,
                               bit_depth=8 if raw.dtype == np.uint8 else 16, clipped=clipped)


def _area_downsampled(panorama: Panorama, width: int) -> Panorama:
    """``panorama`` area-downsampled to ``width`` columns (2:1 rows kept), its saturation
    map with it (each pixel's clipped fraction)."""
    clipped = None if panorama.clipped is None else area_downsample(panorama.clipped, width)
    return dataclasses.replace(panorama, pixels=area_downsample(panorama.pixels, width), clipped=clipped)


def _hdr_panorama(pixels: np.ndarray, path: str, nonfinite: int, negative: int) -> Panorama:
    """A linear HDR Panorama of sanitised ``pixels`` (:func:`_sanitise_hdr`'s counts)."""
    return Panorama.from_array(pixels, kind="hdr", path=path, nonfinite_pixels=nonfinite, negative_pixels=negative)


def _sanitise_hdr(pixels: np.ndarray) -> tuple[int, int]:
    """Set the non-finite pixels (any channel NaN, ±inf or beyond :data:`FLOAT_CEILING`) of an
    ``(H, W, 3) float32`` array to 0, and its samples of magnitude below :data:`FLOAT_FLOOR`,
    then its negative samples, in place and in strips of
    rows (no full-size temporaries); returns the counts of non-finite and of negative pixels."""
    nonfinite = negative = 0
    for start in range(0, pixels.shape[0], STRIP_ROWS):
        block = pixels[start : start + STRIP_ROWS]
        with np.errstate(invalid="ignore"):  # NaN compares False: counted as non-finite
            magnitude = np.abs(block)
            finite = (magnitude <= np.float32(FLOAT_CEILING)).all(axis=2)
            np.copyto(block, np.float32(0.0), where=magnitude < np.float32(FLOAT_FLOOR))  # subnormals: 0
        bad = block.shape[0] * block.shape[1] - int(np.count_nonzero(finite))
        if bad:
            block[~finite] = 0.0
            nonfinite += bad
        below = int(np.count_nonzero((block < 0).any(axis=2)))
        if below:
            np.maximum(block, 0.0, out=block)
            negative += below
    return nonfinite, negative


def _hdr_in_strips(fill: Callable[[int, np.ndarray], None], path: str, h: int, w: int, width: int | None,
                   values: list[float] | None) -> tuple[Panorama, np.ndarray | None]:
    """An ``h × w`` HDR image assembled from strips of rows, at full size or, with ``width``,
    area-downsampled to that many columns as the strips come, so the full-size image never
    exists. ``fill(start, block)`` writes rows ``start …`` into ``block`` (``(rows, w, 3)
    float32``, RGB), called for consecutive strips from the top. Each strip is sanitised
    (:func:`_sanitise_hdr`) and, with a merged bracket's clipped ``values``, its saturation
    taken at full size (:func:`at_clipped_value`). With an integer factor each strip is
    box-averaged to its output rows (INTER_AREA: the same as the whole image at once);
    otherwise each strip is reduced across (rows are independent), then the result down
    (area weights are separable). Returns the Panorama and the saturation map (or None).
    """
    cv2 = _cv2()
    reduced = width is not None and width < w
    size = area_size(h, w, width) if reduced else (w, h)
    factor = w // size[0]
    exact = not reduced or (w == factor * size[0] and h == factor * size[1])
    step = factor * max(1, STRIP_ROWS // factor) if exact else STRIP_ROWS
    out_rows = size[1] if exact else h  # not exact: reduced across only, then down at the end
    pixels = np.empty((out_rows, size[0], 3), np.float32)
    clipped = None if values is None else np.empty((out_rows, size[0]), np.float32)
    nonfinite = negative = 0
    strip = np.empty((min(step, h), w, 3), np.float32)
    for start in range(0, h, step):
        rows = min(step, h - start)
        block = strip[:rows]
        fill(start, block)
        bad, below = _sanitise_hdr(block)
        nonfinite, negative = nonfinite + bad, negative + below
        at = None if values is None else at_clipped_value(block, values)
        lo, count = (start // factor, rows // factor) if exact else (start, rows)
        if not reduced:
            pixels[lo : lo + count] = block
        else:
            pixels[lo : lo + count] = cv2.resize(block, (size[0], count), interpolation=cv2.INTER_AREA).reshape(count, size[0], 3)
        if at is not None:
            clipped[lo : lo + count] = at if not reduced else cv2.resize(at, (size[0], count), interpolation=cv2.INTER_AREA).reshape(count, size[0])
    if not exact:
        pixels = cv2.resize(pixels, size, interpolation=cv2.INTER_AREA).reshape(size[1], size[0], 3)
        clipped = None if clipped is None else cv2.resize(clipped, size, interpolation=cv2.INTER_AREA).reshape(size[1], size[0])
    return _hdr_panorama(pixels, path, nonfinite, negative), clipped


def _read_radiance_small(path: Path, width: int) -> Panorama | None:
    """A Radiance ``.hdr`` area-downsampled to ``width`` columns in strips of scanlines, or
    None where that cannot be done (then the caller decodes it whole).

    OpenCV's RGBE decoder holds two float copies of the whole image; here OpenCV decodes one
    strip at a time, each given to it as a small Radiance file of its own (the header, a
    ``-Y rows +X W`` line and the strip's bytes). Run-length-encoded scanlines (what every
    writer produces for widths 8–32767) start with ``02 02`` and the width; a scanline's
    data may contain that pattern too, so a strip ends at the first such mark after at least
    ``rows`` of them with which it decodes (a cut short strip does not). Files of flat or
    old-style scanlines, other orientations or no clean split give None.
    """
    cv2 = _cv2()
    data = path.read_bytes()
    blank = data.find(b"\n\n")
    if blank < 0:
        return None
    line_end = data.find(b"\n", blank + 2)
    parts = data[blank + 2 : line_end].split()
    if line_end < 0 or len(parts) != 4 or parts[0] != b"-Y" or parts[2] != b"+X":
        return None
    h, w = int(parts[1]), int(parts[3])
    if not 8 <= w < 32768:
        return None
    mark = bytes((2, 2, w >> 8, w & 255))
    starts = []
    pos = line_end + 1
    while (pos := data.find(mark, pos)) >= 0:
        starts.append(pos)
        pos += 4
    if len(starts) < h or starts[0] != line_end + 1:
        return None
    starts.append(len(data))
    header = data[: blank + 2]
    state = {"index": 0}

    def fill(start: int, block: np.ndarray) -> None:
        rows = block.shape[0]
        first = state["index"]
        for last in range(first + rows, min(first + rows + 16, len(starts))):
            piece = header + f"-Y {rows} +X {w}\n".encode("ascii") + data[starts[first] : starts[last]]
            with _native_stderr():
                decoded = cv2.imdecode(np.frombuffer(piece, np.uint8), cv2.IMREAD_UNCHANGED)
            if decoded is not None and decoded.shape == (rows, w, 3):
                state["index"] = last
                cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB, dst=block)
                return
        raise _NoSplit

    try:
        return _hdr_in_strips(fill, str(path), h, w, width, None)[0]
    except _NoSplit:
        return None


class _NoSplit(Exception):
    """A Radiance file's scanlines could not be split into strips (see :func:`_read_radiance_small`)."""
