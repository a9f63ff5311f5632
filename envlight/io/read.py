"""The readers' entry points: :func:`read_panorama` (any supported file to a
:class:`~envlight.io.panorama.Panorama`, EXR read in strips of scanlines),
:func:`read_codes` (an LDR image's codes as the decoder gives them, 8- or 16-bit: the
pseudo-HDR's input) and :func:`read_ldr_frame` (a bracket frame's 8-bit codes)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from envlight import DEFAULT_MAX_PIXELS
from envlight.errors import ImageShapeError, InputError, ParameterError
from envlight.io.decode import (
    _area_downsampled,
    _hdr_in_strips,
    _read_radiance_small,
    _read_with_cv2,
    _to_panorama,
    _to_small_panorama,
)
from envlight.io.headers import HDR_SUFFIXES, _checked_size
from envlight.io.libs import _native_stderr, _short
from envlight.io.merged import clipped_values, with_merge_saturation
from envlight.io.panorama import Panorama

#: JPEG DCT-domain decode reductions accepted by :func:`read_panorama`.
REDUCE_FACTORS = (1, 2, 4, 8)


def read_panorama(
    path: str | os.PathLike[str],
    *,
    linearise: bool = True,
    allow_aspect: bool = False,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    reduce: int = 1,
    analysis_width: int | None = None,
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

    ``analysis_width``: area-downsample to at most this many columns while decoding (linear
    light is averaged, so each region's irradiance is kept); 8- and 16-bit images are
    linearised and reduced in strips of rows, EXR and Radiance files read in strips of
    scanlines, so the full-size float image never exists (docs/performance.md), and
    ``Panorama.clipped`` holds the clipped fraction of each output pixel.
    """
    path = Path(path)
    if reduce not in REDUCE_FACTORS:
        raise ParameterError(f"{path}: reduce={reduce!r} is not one of {', '.join(map(str, REDUCE_FACTORS))}")
    if reduce > 1 and path.suffix.lower() not in (".jpg", ".jpeg"):
        raise ParameterError(f"{path}: reduce={reduce} applies to JPEG input only (got {path.suffix!r})")
    width, height = _checked_size(path, allow_aspect=allow_aspect, max_pixels=max_pixels)
    # an image that will be downsampled keeps OpenCV's BGR order until it is small
    exr = path.suffix.lower() == ".exr"
    bgr = not exr and analysis_width is not None and -(-width // reduce) > analysis_width
    if exr:  # read in strips of scanlines, area-downsampled as it is read (analysis_width)
        panorama = _read_exr(path, analysis_width)
        return dataclasses.replace(panorama, source_size=(width, height)) if panorama.width < width else panorama
    if path.suffix.lower() in (".hdr", ".pic") and analysis_width is not None and width > analysis_width:
        small_hdr = _read_radiance_small(path, analysis_width)  # None: decoded whole below
        if small_hdr is not None:
            return dataclasses.replace(small_hdr, source_size=(width, height))
    raw = _read_with_cv2(path, reduce=reduce, bgr=bgr)
    expected = (-(-height // reduce), -(-width // reduce))  # libjpeg rounds scaled sizes up
    if raw.shape[:2] != expected:
        raise InputError(f"{path}: decoded size {raw.shape[1]}x{raw.shape[0]} differs from header {width}x{height}")
    small = analysis_width is not None and raw.shape[1] > analysis_width
    if small and raw.dtype in (np.uint8, np.uint16):
        panorama = _to_small_panorama(raw, str(path), linearise=linearise, width=analysis_width, bgr=bgr)
    else:
        panorama = _to_panorama(raw, str(path), linearise=linearise)
        del raw
        if small:
            panorama = _area_downsampled(panorama, analysis_width)
        if bgr:  # a float Radiance HDR decoded for downsampling: its channels reversed once small
            panorama = dataclasses.replace(panorama, pixels=np.ascontiguousarray(panorama.pixels[:, :, ::-1]))
    if small or reduce > 1:
        panorama = dataclasses.replace(panorama, reduce=reduce, source_size=(width, height))
    return panorama


def read_codes(
    path: str | os.PathLike[str], *, allow_aspect: bool = False, max_pixels: int = DEFAULT_MAX_PIXELS
) -> np.ndarray:
    """Read a JPEG/PNG/TIFF as the decoder gives it: ``(H, W, 3)`` RGB in its own type
    (uint8, uint16, or float for a float TIFF), no float copy. Same checks as
    :func:`read_panorama` (2:1 unless ``allow_aspect``, ``max_pixels``); HDR files are
    refused (ImageShapeError)."""
    path = Path(path)
    if path.suffix.lower() in HDR_SUFFIXES:
        raise ImageShapeError(f"{path}: is an HDR file; bracket frames and a pseudo-HDR's input are LDR images (JPEG/PNG/TIFF)")
    width, height = _checked_size(path, allow_aspect=allow_aspect, max_pixels=max_pixels)
    raw = _read_with_cv2(path)
    if raw.shape[:2] != (height, width):
        raise InputError(f"{path}: decoded size {raw.shape[1]}x{raw.shape[0]} differs from header {width}x{height}")
    return raw


def read_ldr_frame(
    path: str | os.PathLike[str], *, allow_aspect: bool = False, max_pixels: int = DEFAULT_MAX_PIXELS
) -> np.ndarray:
    """Read one 8-bit LDR frame (JPEG/PNG/TIFF) as its raw codes: ``(H, W, 3) uint8`` RGB.

    For exposure-bracket merging (:mod:`envlight.hdr`), which needs the camera's code
    values, not linear light (:func:`read_codes`; the pseudo-HDR reads those directly);
    16-bit and HDR files are refused (ImageShapeError).
    """
    raw = read_codes(path, allow_aspect=allow_aspect, max_pixels=max_pixels)
    if raw.dtype != np.uint8:
        bits = 16 if raw.dtype == np.uint16 else 32
        raise ImageShapeError(f"{path}: is {bits}-bit; bracket frames must be 8-bit (JPEG/PNG/TIFF)")
    return np.ascontiguousarray(raw)


#: OpenEXR pixel types (``Imath.PixelType`` names) -> numpy.
_EXR_TYPES = {"HALF": np.float16, "FLOAT": np.float32, "UINT": np.uint32}


def _read_exr(path: Path, width: int | None = None) -> Panorama:
    """An EXR's colour (half/float; RGB, RGBA or Y) as a Panorama, read in strips of
    scanlines: at full size into one float32 array, or with ``width`` area-downsampled to
    that many columns as it is read, so the full-size image never exists (a strip at a time
    instead of full-size copies).

    Strips as :func:`~envlight.io.decode._hdr_in_strips` makes them; a merged bracket's
    saturation (:mod:`envlight.io.merged`) is taken at full size, per strip, and
    area-reduced with the pixels.
    """
    import OpenEXR

    try:
        with _native_stderr() as complaints:
            header = dict(OpenEXR.File(str(path), header_only=True).header())
            exr = OpenEXR.InputFile(str(path))
            channels = dict(exr.header()["channels"])
    except Exception as exc:
        raise _exr_error(path, exc, complaints) from None
    try:
        return _read_exr_open(path, exr, header, channels, width)
    finally:
        exr.close()


def _read_exr_open(path: Path, exr: Any, header: dict[str, Any], channels: dict[str, Any], width: int | None) -> Panorama:
    """:func:`_read_exr` on the open ``exr`` (its caller closes it, also on an error)."""
    names = _exr_colour_channels(path, channels)
    if any((channels[n].xSampling, channels[n].ySampling) != (1, 1) for n in names):
        raise ImageShapeError(f"{path}: EXR colour channels are subsampled; subsampled channels are not supported")
    types = [_EXR_TYPES[str(channels[n].type)] for n in names]
    half = all(t == np.float16 for t in types)
    values = clipped_values(header, half=half)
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
    return with_merge_saturation(panorama, header, half=half, at=clipped)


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
