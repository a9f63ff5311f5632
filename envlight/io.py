"""All file input and output of envlight: panoramas in, artefacts out (atomically).

Nothing else in the package opens a file. Readers return the array convention of
:mod:`envlight.frame`; writers never leave a partial file behind (temp file + rename).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io as _io
import json
import math
import os
import sys
import tempfile
import threading
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from envlight import DEFAULT_MAX_PIXELS
from envlight.errors import ImageShapeError, InputError, OutputError, ParameterError, check_choice

LDR_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff")
HDR_SUFFIXES = (".exr", ".hdr", ".pic")
SUPPORTED_SUFFIXES = LDR_SUFFIXES + HDR_SUFFIXES
HALF_MAX = 65504.0
#: JPEG DCT-domain decode reductions accepted by :func:`read_panorama`.
REDUCE_FACTORS = (1, 2, 4, 8)
#: Finite HDR samples above this are treated like inf (set to 0, counted as non-finite):
#: no scene radiance comes near it, and sums over a 16K-wide row of such values (SH
#: projection, eq 4.2 on the 0–255 scale) would overflow float32 to inf.
FLOAT_CEILING = 1e30
#: Finite HDR samples of smaller magnitude (subnormal floats, 1e-45) are read as 0: an
#: image of them made eq 4.3's scale 2 / (min + max) overflow float32.
FLOAT_FLOOR = 1e-30


@dataclass(frozen=True)
class Panorama:
    """A decoded panorama and what the loader did to it.

    ``pixels`` is ``(H, W, 3) float32``: linear light when ``linearised`` (LDR decoded from
    sRGB, or HDR as stored), else the encoded LDR values scaled to [0, 1] (``--thesis``).
    ``clip_level`` is the value an LDR sensor clips at (1.0), ``None`` for HDR.
    """

    pixels: np.ndarray
    path: str
    kind: str  # "ldr" | "hdr"
    linearised: bool
    bit_depth: int  # 8, 16 for LDR; 16 (half) or 32 for HDR
    clip_level: float | None
    nonfinite_pixels: int
    negative_pixels: int
    #: JPEG DCT-domain decode reduction (1, 2, 4, 8; see :func:`read_panorama`) and the
    #: file's own (width, height) when ``reduce > 1``.
    reduce: int = 1
    source_size: tuple[int, int] | None = None
    #: For an LDR image area-downsampled by the loader (``max_width``): the fraction of
    #: each pixel's source pixels that were clipped (any channel at the top code), (H, W).
    #: For a merged bracket (an EXR from ``envlight hdr``): 1 where the pixel was clipped
    #: in every frame (:func:`with_merge_saturation`), its radiance only a lower bound.
    clipped: np.ndarray | None = None
    #: A merged bracket's value of pixels clipped in every frame (largest channel), else None.
    clipped_value: float | None = None
    #: For an EXR written by ``envlight hdr``: "bracket" or "pseudo-hdr" (its
    #: ``envlight:hdr_mode``); None for any other input.
    made_by: str | None = None

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def source_width(self) -> int:
        """Width of the file (differs from :attr:`width` for a reduced decode)."""
        return self.width if self.source_size is None else int(self.source_size[0])

    @property
    def source_height(self) -> int:
        return self.height if self.source_size is None else int(self.source_size[1])

    def input_record(self) -> dict[str, Any]:
        """The ``input`` block of the output contract (the file's size, not the decoded one)."""
        record = {
            "path": self.path,
            "width": self.source_width,
            "height": self.source_height,
            "kind": self.kind,
            "linearised": self.linearised,
            "bit_depth": self.bit_depth,
            "nonfinite_pixels": self.nonfinite_pixels,
            "negative_pixels": self.negative_pixels,
        }
        if self.reduce > 1:
            record["decode_reduce"] = self.reduce
        if self.made_by is not None:  # an EXR of envlight hdr (with_merge_saturation)
            record["made_by"] = self.made_by
        if self.clipped_value is not None:  # a merged bracket's saturation
            record["clipped_value"] = float(f"{self.clipped_value:.7g}")
        return record


def _cv2() -> Any:
    os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")
    import cv2

    # Decoder failures are reported by envlight in one line; OpenCV's own log lines
    # ("[ERROR:0@0.02] global loadsave.cpp ...") would only add noise on stderr.
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    return cv2


#: Pillow's own decompression-bomb limit is replaced by ``max_pixels`` while envlight reads
#: a header (one thread at a time, since Pillow keeps the limit in a module global).
_PIL_LOCK = threading.RLock()


@contextlib.contextmanager
def _pillow_unguarded() -> Iterator[Any]:
    """``PIL.Image`` with its decompression-bomb limit off and its warnings silenced.

    envlight applies ``max_pixels`` itself (from the header); Pillow's own check would warn
    (an error under ``-W error``) or raise on a valid large panorama, and a cut TIFF's
    "Corrupt EXIF data" UserWarning would add lines to the one-line error report.
    """
    from PIL import Image

    with _PIL_LOCK, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        limit = Image.MAX_IMAGE_PIXELS
        Image.MAX_IMAGE_PIXELS = None
        try:
            yield Image
        finally:
            Image.MAX_IMAGE_PIXELS = limit


@contextlib.contextmanager
def _native_stderr() -> Iterator[list[str]]:
    """Capture what C libraries print on file descriptors 1 and 2 meanwhile.

    libjpeg and OpenEXR write complaints straight to the process's stderr (OpenEXR's
    Python binding even to stdout, which would corrupt ``--json -``). Yields a list that
    receives the captured lines on exit, so a decoder's complaint can be folded into
    envlight's one-line message instead of spilling onto the terminal.
    """
    lines: list[str] = []
    saved: list[tuple[int, int]] = []
    if threading.current_thread() is not threading.main_thread():
        yield lines  # fds are process-wide: only the main thread may swap them
        return
    with tempfile.TemporaryFile() as sink:
        try:
            for stream, fd in ((sys.stdout, 1), (sys.stderr, 2)):
                if stream is not None:
                    stream.flush()
                saved.append((fd, os.dup(fd)))
                os.dup2(sink.fileno(), fd)
        except (OSError, ValueError):  # no usable fd (embedded interpreter): capture less
            pass
        python_level = _io.StringIO()  # bindings that print through sys.stdout (pybind11)
        try:
            with contextlib.redirect_stdout(python_level), contextlib.redirect_stderr(python_level):
                yield lines
        finally:
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)
            sink.seek(0)
            text = sink.read(65536).decode("utf-8", "replace") + python_level.getvalue()
            lines.extend(line.strip() for line in text.splitlines() if line.strip())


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
    import struct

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
    import struct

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


def _short(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:160]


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


def read_panorama(
    path: str | os.PathLike[str],
    *,
    linearise: bool = True,
    allow_aspect: bool = False,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    reduce: int = 1,
    max_width: int | None = None,
) -> Panorama:
    """Read a panorama file into the envlight array convention.

    JPEG/PNG/TIFF (8- or 16-bit, grey/RGB/RGBA) are decoded from sRGB to linear light
    (``linearise=False`` keeps encoded values scaled to [0, 1], for ``--thesis``); EXR
    (half/float; RGB, RGBA or Y) and Radiance ``.hdr`` are read as linear light. Alpha is
    dropped, grey expanded to RGB; non-finite and negative HDR pixels are set to 0 and
    counted. The aspect ratio must be 2:1 unless ``allow_aspect``; images with more than
    ``max_pixels`` pixels are refused before decoding.

    ``reduce`` (1, 2, 4 or 8; JPEG only) decodes at 1/reduce of the size in the DCT domain
    (libjpeg scaled IDCT, ``cv2.IMREAD_REDUCED_COLOR_<n>``), several times faster than a
    full decode. Each output pixel is then an average of *encoded* (sRGB) values, linearised
    afterwards: by Jensen's inequality (the decoding curve is convex) this is at most the
    mean of the linearised pixels, so textured areas come out slightly darker than an area
    downsample of the full decode (measured in docs/accuracy.md). ``Panorama.source_size``
    keeps the file's size.

    ``max_width``: area-downsample to at most this many columns while decoding (linear
    light is averaged, so each region's irradiance is kept); 8-bit images are linearised
    and reduced in strips of rows, so the full-size float image never exists (a quarter
    of the memory and time of decode-then-resize at 8K), and ``Panorama.clipped`` holds
    the clipped fraction of each output pixel.
    """
    path = Path(path)
    if reduce not in REDUCE_FACTORS:
        raise ParameterError(f"{path}: reduce={reduce!r} is not one of {', '.join(map(str, REDUCE_FACTORS))}")
    if reduce > 1 and path.suffix.lower() not in (".jpg", ".jpeg"):
        raise ParameterError(f"{path}: reduce={reduce} applies to JPEG input only (got {path.suffix!r})")
    width, height = _checked_size(path, allow_aspect=allow_aspect, max_pixels=max_pixels)
    # an image that will be downsampled keeps OpenCV's BGR order until it is small
    exr = path.suffix.lower() == ".exr"
    bgr = not exr and max_width is not None and -(-width // reduce) > max_width
    if exr:  # read in strips of scanlines, area-downsampled as it is read (max_width)
        panorama = _read_exr(path, max_width)
        return dataclasses.replace(panorama, source_size=(width, height)) if panorama.width < width else panorama
    if path.suffix.lower() in (".hdr", ".pic") and max_width is not None and width > max_width:
        small_hdr = _read_radiance_small(path, max_width)  # None: decoded whole below
        if small_hdr is not None:
            return dataclasses.replace(small_hdr, source_size=(width, height))
    raw = _read_with_cv2(path, reduce=reduce, bgr=bgr)
    expected = (-(-height // reduce), -(-width // reduce))  # libjpeg rounds scaled sizes up
    if raw.shape[:2] != expected:
        raise InputError(f"{path}: decoded size {raw.shape[1]}x{raw.shape[0]} differs from header {width}x{height}")
    small = max_width is not None and raw.shape[1] > max_width
    if small and raw.dtype in (np.uint8, np.uint16):
        panorama = _to_small_panorama(raw, str(path), linearise=linearise, width=max_width, bgr=bgr)
    else:
        panorama = _to_panorama(raw, str(path), linearise=linearise)
        del raw
        if small:
            panorama = _area_downsampled(panorama, max_width)
        if bgr:  # a float Radiance HDR decoded for downsampling: its channels reversed once small
            panorama = dataclasses.replace(panorama, pixels=np.ascontiguousarray(panorama.pixels[:, :, ::-1]))
    if small or reduce > 1:
        panorama = dataclasses.replace(panorama, reduce=reduce, source_size=(width, height))
    return panorama


def _area_downsampled(panorama: Panorama, width: int) -> Panorama:
    """``panorama`` area-downsampled to ``width`` columns (2:1 rows kept), its saturation
    map with it (each pixel's clipped fraction)."""
    from envlight.frame import area_downsample

    clipped = None if panorama.clipped is None else area_downsample(panorama.clipped, width)
    return dataclasses.replace(panorama, pixels=area_downsample(panorama.pixels, width), clipped=clipped)


#: Rows of the decoded image linearised at a time by :func:`_to_small_panorama` (rounded
#: down to a multiple of the downsampling factor). Strips this small stay in cache: with two
#: threads, 64-row strips took an 8K JPEG's linearise + downsample from 137 ms to 63 ms.
STRIP_ROWS = 64


def _to_small_panorama(raw: np.ndarray, path: str, *, linearise: bool, width: int, bgr: bool = False) -> Panorama:
    """Decode 8/16-bit codes to linear light and area-downsample to ``width`` columns.

    Strip by strip, the strips shared among one thread per CPU (OpenCV releases the GIL), so
    the full-size float image never exists: for 8-bit input whose size is an integer
    multiple of the target each strip is reduced to its output rows (INTER_AREA with an
    integer factor is a box mean of factor × factor blocks, so strips give the same result
    as the whole image); otherwise each strip is reduced across (rows are independent) and
    the result then down (area weights are separable; a 7680-px JPEG decoded at 1/2 took
    96 MB and a whole-image pass before). The clipped fraction
    is the box mean of "any channel at code 255" (or 65535), skipped for strips with no
    such code (one max per strip: 5 ms for an 8K JPEG against 43 ms for the per-pixel
    test). ``bgr``: ``raw`` is in OpenCV's channel order (or grey), reversed only once small
    (an 8K BGR→RGB pass cost 0.18 s).
    """
    from envlight.frame import area_size
    from envlight.transfer import srgb_decode_table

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
        from concurrent.futures import ThreadPoolExecutor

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
    return Panorama(
        pixels=pixels,
        path=path,
        kind="ldr",
        linearised=linearise,
        bit_depth=8 if raw.dtype == np.uint8 else 16,
        clip_level=1.0,
        nonfinite_pixels=0,
        negative_pixels=0,
        clipped=clipped,
    )


def _exr_colour_channels(path: Path, channels: dict[str, Any]) -> list[str]:
    """The names of an EXR's R, G, B channels (layer prefixes accepted), or of its Y three
    times; ImageShapeError if it has neither."""
    names = {name.split(".")[-1]: name for name in channels}
    if all(c in names for c in "RGB"):
        return [names[c] for c in "RGB"]
    if "Y" in names:
        return [names["Y"]] * 3
    found = ", ".join(sorted(channels)) or "none"
    raise ImageShapeError(f"{path}: EXR has no R,G,B or Y channels (found: {found})")


def _exr_error(path: Path, exc: BaseException, complaints: list[str]) -> InputError:
    detail = (complaints[0] if complaints else _short(exc)).replace(f"{path}: ", "").replace(str(path), "the file")
    return InputError(f"{path}: not a readable EXR image, corrupt or truncated ({detail[:100]})")


#: OpenEXR pixel types (``Imath.PixelType`` names) -> numpy.
_EXR_TYPES = {"HALF": np.float16, "FLOAT": np.float32, "UINT": np.uint32}


def _read_exr(path: Path, width: int | None = None) -> Panorama:
    """An EXR's colour (half/float; RGB, RGBA or Y) as a Panorama, read in strips of
    scanlines: at full size into one float32 array, or with ``width`` area-downsampled to
    that many columns as it is read, so the full-size image never exists (an 8K float EXR:
    a 6 MB strip at a time instead of three 384 MB copies).

    Strips as :func:`_hdr_in_strips` makes them; a merged bracket's saturation
    (:func:`with_merge_saturation`) is taken at full size, per strip, and area-reduced with
    the pixels.
    """
    import OpenEXR

    try:
        with _native_stderr() as complaints:
            header = dict(OpenEXR.File(str(path), header_only=True).header())
            exr = OpenEXR.InputFile(str(path))
            channels = dict(exr.header()["channels"])
    except Exception as exc:
        raise _exr_error(path, exc, complaints) from None
    names = _exr_colour_channels(path, channels)
    if any((channels[n].xSampling, channels[n].ySampling) != (1, 1) for n in names):
        raise ImageShapeError(f"{path}: EXR colour channels are subsampled; subsampled channels are not supported")
    types = [_EXR_TYPES[str(channels[n].type)] for n in names]
    half = all(t == np.float16 for t in types)
    values = _merge_values(header, half=half)
    (x0, y0), (x1, y1) = header["dataWindow"]
    w, h = int(x1 - x0 + 1), int(y1 - y0 + 1)
    unique = list(dict.fromkeys(names))  # Y is read once for its three planes

    def fill(start: int, block: np.ndarray) -> None:
        try:
            with _native_stderr() as complaints:
                rows = exr.channels(unique, scanLine1=int(y0) + start, scanLine2=int(y0) + start + block.shape[0] - 1)
        except Exception as exc:
            raise _exr_error(path, exc, complaints) from None
        data = dict(zip(unique, rows))
        for i, (name, kind) in enumerate(zip(names, types)):
            block[:, :, i] = np.frombuffer(data[name], dtype=kind).reshape(block.shape[0], w)

    panorama, clipped = _hdr_in_strips(fill, str(path), h, w, width, values)
    exr.close()
    return with_merge_saturation(panorama, header, half=half, at=clipped)


def _hdr_in_strips(fill: Callable[[int, np.ndarray], None], path: str, h: int, w: int, width: int | None,
                   values: list[float] | None) -> tuple[Panorama, np.ndarray | None]:
    """An ``h × w`` HDR image assembled from strips of rows, at full size or, with ``width``,
    area-downsampled to that many columns as the strips come, so the full-size image never
    exists. ``fill(start, block)`` writes rows ``start …`` into ``block`` (``(rows, w, 3)
    float32``, RGB), called for consecutive strips from the top. Each strip is sanitised
    (:func:`_sanitise_hdr`) and, with a merged bracket's clipped ``values``, its saturation
    taken at full size (:func:`_at_levels`). With an integer factor each strip is
    box-averaged to its output rows (INTER_AREA: the same as the whole image at once);
    otherwise each strip is reduced across (rows are independent), then the result down
    (area weights are separable). Returns the Panorama and the saturation map (or None).
    """
    from envlight.frame import area_size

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
        at = None if values is None else _at_levels(block, values)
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
    from envlight.transfer import srgb_decode_table

    if raw.dtype == np.uint8 or raw.dtype == np.uint16:
        bit_depth = 8 if raw.dtype == np.uint8 else 16
        table = srgb_decode_table(bit_depth, linearise=linearise)
        if bit_depth == 8:
            pixels = _cv2().LUT(raw, table)
        else:
            pixels = table[raw]
        return Panorama(
            pixels=np.ascontiguousarray(pixels, dtype=np.float32),
            path=path,
            kind="ldr",
            linearised=linearise,
            bit_depth=bit_depth,
            clip_level=1.0,
            nonfinite_pixels=0,
            negative_pixels=0,
        )
    pixels = np.ascontiguousarray(raw, dtype=np.float32)
    return _hdr_panorama(pixels, path, *_sanitise_hdr(pixels))


def _hdr_panorama(pixels: np.ndarray, path: str, nonfinite: int, negative: int) -> Panorama:
    """A linear HDR Panorama of sanitised ``pixels`` (:func:`_sanitise_hdr`'s counts)."""
    return Panorama(
        pixels=pixels,
        path=path,
        kind="hdr",
        linearised=True,
        bit_depth=32,
        clip_level=None,
        nonfinite_pixels=nonfinite,
        negative_pixels=negative,
    )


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


#: EXR header attribute written by ``envlight hdr`` (:meth:`envlight.hdr.HDRResult.attributes`):
#: the value, per channel, given to pixels clipped in every frame of a merged bracket.
CLIPPED_VALUE_ATTRIBUTE = "envlight:clipped_value"


def _merge_values(header: dict[str, Any], *, half: bool = False) -> list[float] | None:
    """A merged bracket's per-channel value of pixels clipped in every frame, from its EXR
    header (``envlight hdr``'s :data:`CLIPPED_VALUE_ATTRIBUTE`; clamped to the largest half
    float for ``half`` files), or None (no bracket, or no valid value)."""
    text = header.get(CLIPPED_VALUE_ATTRIBUTE)
    if text is None or header.get("envlight:hdr_mode") != "bracket":
        return None
    try:
        values = [float(v) for v in str(text).split(",")]
    except ValueError:
        return None
    if len(values) != 3 or not all(math.isfinite(v) and v > 0.0 for v in values):
        return None
    return [min(v, HALF_MAX) for v in values] if half else values


def _at_levels(pixels: np.ndarray, values: list[float]) -> np.ndarray:
    """``(H, W) float32`` 1 where some channel of ``pixels`` is at ≥ 0.999 × its ``values``."""
    levels = np.float32(0.999) * np.asarray(values, dtype=np.float32)
    at = (pixels[..., 0] >= levels[0]) | (pixels[..., 1] >= levels[1]) | (pixels[..., 2] >= levels[2])
    return at.astype(np.float32)


def with_merge_saturation(panorama: Panorama, header: dict[str, Any], *, half: bool = False, at: np.ndarray | None = None) -> Panorama:
    """A merged bracket's saturation, from its EXR header (``envlight hdr``'s attributes).

    ``envlight hdr`` gives a pixel clipped in every frame the value ``clipped_value`` (per
    channel; every merged value is at most it) and records it in the header; such a pixel's
    radiance is only a lower bound. Marks ``Panorama.clipped`` (1 where some channel is at
    ≥ 0.999 × its clipped value, or at the half-float maximum it was clamped to) and
    ``Panorama.clipped_value`` (the largest channel's value) when any pixel is, and
    ``made_by``. A pseudo-HDR (whose clipped pixels are not at one value) only gets
    ``made_by``; other EXRs are returned as they are. ``half``: the file stores half floats.
    ``at``: that map already taken at full size and area-reduced with the pixels (the strip
    reader's), instead of from ``panorama.pixels``.
    """
    mode = header.get("envlight:hdr_mode")
    if mode in ("bracket", "pseudo"):
        panorama = dataclasses.replace(panorama, made_by="bracket" if mode == "bracket" else "pseudo-hdr")
    values = _merge_values(header, half=half)
    if values is None:
        return panorama
    if at is None:
        at = _at_levels(panorama.pixels, values)
    if not at.any():  # nothing clipped in every frame: the merge is the scene's radiance throughout
        return panorama
    return dataclasses.replace(panorama, clipped=at, clipped_value=max(values))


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


def read_ldr_frame(
    path: str | os.PathLike[str], *, allow_aspect: bool = False, max_pixels: int = DEFAULT_MAX_PIXELS
) -> np.ndarray:
    """Read one 8-bit LDR frame (JPEG/PNG/TIFF) as its raw codes: ``(H, W, 3) uint8`` RGB.

    For exposure-bracket merging and the pseudo-HDR (:mod:`envlight.hdr`), which need the
    camera's code values, not linear light: decoded straight to codes (no float copy of the
    image). Same checks as :func:`read_panorama` (2:1 unless ``allow_aspect``,
    ``max_pixels``); 16-bit and HDR files are refused (ImageShapeError).
    """
    path = Path(path)
    if path.suffix.lower() in HDR_SUFFIXES:
        raise ImageShapeError(f"{path}: is an HDR file; bracket frames must be 8-bit LDR images (JPEG/PNG/TIFF)")
    width, height = _checked_size(path, allow_aspect=allow_aspect, max_pixels=max_pixels)
    raw = _read_with_cv2(path)
    if raw.shape[:2] != (height, width):
        raise InputError(f"{path}: decoded size {raw.shape[1]}x{raw.shape[0]} differs from header {width}x{height}")
    if raw.dtype != np.uint8:
        bits = 16 if raw.dtype == np.uint16 else 32
        raise ImageShapeError(f"{path}: is {bits}-bit; bracket frames must be 8-bit (JPEG/PNG/TIFF)")
    return np.ascontiguousarray(raw)


#: EXIF tag numbers of ExposureTime (seconds, a rational) and of the Exif sub-IFD.
EXIF_EXPOSURE_TIME = 0x829A
EXIF_IFD = 0x8769


def read_exposure_time(path: str | os.PathLike[str]) -> float | None:
    """The EXIF ``ExposureTime`` of an image file in seconds, or None if it has none.

    Read with Pillow from the Exif sub-IFD (or IFD0, where some writers put it). The value
    is returned as stored (it may be 0 or negative in a broken file: callers validate);
    a missing, unreadable or 0/0 rational gives None.
    """
    import math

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


# --------------------------------------------------------------------------- writing


def _creation_mode() -> int:
    """The mode ``open()`` gives a new file: 0o666 less the process's umask.

    Read from ``/proc/self/status`` where Linux shows it (race-free); elsewhere set and
    restored, the brief value being the private 0o077, so a file another thread creates
    meanwhile is never more open than its caller asked.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o077)
    os.umask(mask)
    return 0o666 & ~mask


def _atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> None:
    """Run ``write(tmp_path)`` then rename onto ``path``; no partial file on any failure.

    The file gets the mode a plain ``open()`` would give it (the caller's umask applied),
    not the temporary file's private 0600.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=directory)
        os.close(fd)
    except OSError as exc:
        blocker = next((p for p in (directory, *directory.parents) if p.exists() and not p.is_dir()), None)
        if blocker is not None:
            raise OutputError(f"{path}: cannot create its folder ({blocker} is a file, not a folder)") from None
        raise OutputError(f"{path}: cannot write here ({exc.strerror or _short(exc)})") from None
    try:
        write(tmp)
        os.chmod(tmp, _creation_mode())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OutputError):
            raise
        if isinstance(exc, Exception):
            raise OutputError(f"{path}: could not be written ({_short(exc)})") from None
        raise


def check_output_dir(directory: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str]] = ()) -> None:
    """Raise :class:`OutputError` unless ``directory`` is, or can be created as, a writable
    folder that is neither one of the ``inputs`` nor inside one (``-o pano.jpg/sub``).

    Writability is probed for real (a temporary file, or creating and removing the first
    missing folder), so it also holds for root, for whom permission bits do not apply
    (``/proc``, read-only mounts, a parent that is a regular file). Nothing is left behind.
    """
    directory = Path(directory)
    target = directory.resolve()
    for item in inputs:
        source = Path(item)
        if source.exists() and not source.is_dir():
            resolved = source.resolve()
            if target == resolved or resolved in target.parents:
                raise OutputError(f"{directory}: output folder would be inside the input file {item}")
    probe, missing = directory, []
    while not probe.exists() and probe != probe.parent:
        missing.append(probe)
        probe = probe.parent
    if not probe.is_dir():
        where = "is an existing file" if probe == directory else f"cannot be created ({probe} is a file, not a folder)"
        raise OutputError(f"{directory}: output folder {where}")
    try:
        if missing:
            missing[-1].mkdir()
            missing[-1].rmdir()
        else:
            fd, tmp = tempfile.mkstemp(prefix=".envlight-probe.", dir=directory)
            os.close(fd)
            os.unlink(tmp)
    except OSError as exc:
        raise OutputError(f"{directory}: output folder is not writable ({exc.strerror or _short(exc)})") from None


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)

    _atomic_write(path, write)


def dumps_json(document: Any, *, compact: bool = False) -> str:
    """Deterministic JSON text, no NaN allowed, trailing newline; 2-space indent, or one
    line with ``compact`` (JSON Lines)."""
    if compact:
        return json.dumps(document, separators=(",", ":"), allow_nan=False, ensure_ascii=False) + "\n"
    return json.dumps(document, indent=2, allow_nan=False, ensure_ascii=False) + "\n"


def write_json(path: str | os.PathLike[str], document: Any) -> None:
    """Write ``document`` as deterministic JSON, atomically."""
    write_bytes(path, dumps_json(document).encode("utf-8"))


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON artefact (e.g. a ``lights.json``); errors name the file."""
    path = Path(path)
    _check_exists(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not valid JSON ({_short(exc)})") from None
    except RecursionError:
        raise InputError(f"{path}: not valid JSON (nested too deeply)") from None


def _check_exists(path: Path) -> None:
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, not a file")


def write_exr(
    path: str | os.PathLike[str],
    pixels: np.ndarray,
    *,
    dtype: str = "float",
    attributes: dict[str, str] | None = None,
    channels: str = "RGB",
    compression: str = "zip",
) -> None:
    """Write an ``(H, W, C)`` array as an EXR (``dtype`` 'half' or 'float'), atomically.

    Half output clamps to the largest finite half (65504) so no value becomes inf; a
    ``float16`` array is taken as already clamped and written as is (no extra copies).
    ``attributes`` are stored as string attributes in the header. ``compression`` is one
    of :data:`EXR_COMPRESSIONS` (all lossless and readable by any OpenEXR >= 2); OpenEXR
    compresses with one thread per CPU.
    """
    import OpenEXR

    if dtype not in ("half", "float"):
        raise ParameterError(f"dtype={dtype!r} is not one of 'float', 'half'")
    check_choice("compression", compression, EXR_COMPRESSIONS)
    array = np.asarray(pixels)
    if array.ndim == 2:
        array = array[:, :, None]
    if array.shape[2] != len(channels):
        raise ParameterError(f"channels={channels!r} does not match an array with {array.shape[2]} channels")
    if dtype == "half" and array.dtype == np.float16:
        data = array
    elif dtype == "half":
        data = np.clip(np.nan_to_num(array, nan=0.0, posinf=HALF_MAX, neginf=-HALF_MAX), -HALF_MAX, HALF_MAX)
        data = data.astype(np.float16)
    else:
        data = np.ascontiguousarray(array, dtype=np.float32)
    header = {"compression": getattr(OpenEXR, EXR_COMPRESSIONS[compression]), "type": OpenEXR.scanlineimage}
    for key, value in (attributes or {}).items():
        header[key] = str(value)
    if OpenEXR.global_thread_count() < 1:
        OpenEXR.set_global_thread_count(os.cpu_count() or 1)
    if channels == "RGB":  # interleaved: the binding splits it into R, G, B without copies
        planes = {"RGB": np.ascontiguousarray(data)}
    else:
        planes = {name: np.ascontiguousarray(data[:, :, i]) for i, name in enumerate(channels)}

    def write(tmp: str) -> None:
        with OpenEXR.File(header, planes) as exr:
            exr.write(tmp)

    _atomic_write(path, write)


#: ``write_exr(compression=...)`` names → OpenEXR constants (lossless ones only).
EXR_COMPRESSIONS = {
    "none": "NO_COMPRESSION",
    "rle": "RLE_COMPRESSION",
    "zips": "ZIPS_COMPRESSION",
    "zip": "ZIP_COMPRESSION",
    "piz": "PIZ_COMPRESSION",
}


def write_hdr(path: str | os.PathLike[str], pixels: np.ndarray) -> None:
    """Write an ``(H, W, 3)`` linear RGB array as a Radiance ``.hdr`` (RGBE, RLE), atomically.

    RGBE shares one exponent per pixel: about 1 % precision relative to the pixel's brightest
    channel (dimmer channels lose more); negative and non-finite values become 0.
    """
    cv2 = _cv2()
    path = Path(path)
    rgb = np.nan_to_num(np.asarray(pixels, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    bgr = cv2.cvtColor(np.maximum(rgb, 0.0), cv2.COLOR_RGB2BGR)
    ok, encoded = cv2.imencode(".hdr", bgr)
    if not ok:
        raise OutputError(f"{path}: could not encode as Radiance HDR")
    write_bytes(path, encoded.tobytes())


def read_exr_attributes(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The header attributes of an EXR file."""
    import OpenEXR

    path = Path(path)
    _check_exists(path)
    try:
        return dict(OpenEXR.File(str(path), header_only=True).header())
    except Exception as exc:
        raise InputError(f"{path}: not a readable EXR image ({_short(exc)})") from None


def write_image(path: str | os.PathLike[str], rgb: np.ndarray, *, quality: int = 92) -> None:
    """Write an ``(H, W, 3)`` uint8/uint16 RGB (or ``(H, W)`` grey) image as PNG/JPEG, atomically."""
    cv2 = _cv2()
    path = Path(path)
    suffix = path.suffix.lower()
    array = np.asarray(rgb)
    bgr = cv2.cvtColor(array, cv2.COLOR_RGB2BGR) if array.ndim == 3 else array
    params = [cv2.IMWRITE_JPEG_QUALITY, quality] if suffix in (".jpg", ".jpeg") else []
    ok, encoded = cv2.imencode(suffix, bgr, params)
    if not ok:
        raise OutputError(f"{path}: could not encode as {suffix[1:].upper()}")
    write_bytes(path, encoded.tobytes())


def file_sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes (for manifests and caching)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# --------------------------------------------------------------------------- photo metadata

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


# --------------------------------------------------------------------------- batches


def list_images(directory: str | os.PathLike[str], pattern: str | None = None, *, recursive: bool = False) -> list[Path]:
    """Image files in ``directory`` (sorted by path, so every run sees the same order).

    ``pattern``: a glob on the file name (``'*.jpg'``; matched case-insensitively), default
    every :data:`SUPPORTED_SUFFIXES` file; ``recursive`` descends into sub-folders. Hidden
    files and folders (``.name``) are skipped (temp files of atomic writes are hidden).
    """
    import fnmatch

    root = Path(directory)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder")
    found: list[Path] = []
    for folder, subdirs, files in os.walk(root):
        subdirs[:] = sorted(d for d in subdirs if not d.startswith(".")) if recursive else []
        for name in files:
            if name.startswith("."):
                continue
            lower = name.lower()
            if fnmatch.fnmatchcase(lower, pattern.lower()) if pattern else lower.endswith(SUPPORTED_SUFFIXES):
                found.append(Path(folder) / name)
    return sorted(found)


class JsonLinesWriter:
    """Append JSON Lines records to a file, flushed per line (a summary that survives an
    interrupted run). Opening truncates the file; errors raise :class:`OutputError`."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot write here ({exc.strerror or _short(exc)})") from None

    def write(self, record: Any) -> None:
        try:
            self._fh.write(dumps_json(record, compact=True))
            self._fh.flush()
        except OSError as exc:
            raise OutputError(f"{self.path}: could not be written ({_short(exc)})") from None

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> JsonLinesWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_data_table(name: str) -> np.ndarray:
    """A numeric CSV table bundled in ``envlight/data/`` (``#`` lines are comments)."""
    from importlib.resources import files

    text = files("envlight").joinpath("data", name).read_text(encoding="utf-8")
    rows = [line.split(",") for line in text.splitlines() if line.strip() and not line.startswith("#")]
    return np.array(rows, dtype=np.float64)
