"""EXR and Radiance HDR files: header attributes, and the (atomic) writers."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from envlight.errors import InputError, OutputError, ParameterError, check_choice
from envlight.io.files import _atomic_write, write_bytes
from envlight.io.headers import _check_exists
from envlight.io.libs import _cv2, _short

HALF_MAX = 65504.0

#: ``write_exr(compression=...)`` names → OpenEXR constants (lossless ones only).
EXR_COMPRESSIONS = {
    "none": "NO_COMPRESSION",
    "rle": "RLE_COMPRESSION",
    "zips": "ZIPS_COMPRESSION",
    "zip": "ZIP_COMPRESSION",
    "piz": "PIZ_COMPRESSION",
}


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


def read_exr_attributes(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The header attributes of an EXR file."""
    import OpenEXR

    path = Path(path)
    _check_exists(path)
    try:
        return dict(OpenEXR.File(str(path), header_only=True).header())
    except Exception as exc:
        raise InputError(f"{path}: not a readable EXR image ({_short(exc)})") from None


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
