"""Transfer functions between encoded and linear light."""

from __future__ import annotations

import functools

import numpy as np

from envlight.errors import check_choice


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """sRGB-encoded values → linear light (IEC 61966-2-1:1999, eq. for the decoding CCTF).

    ``L = V / 12.92`` for ``V <= 0.04045``, else ``((V + 0.055) / 1.055) ** 2.4``.
    Domain: ``V`` in [0, 1] (values outside are clipped); range: [0, 1]. NaN stays NaN.
    """
    v = np.clip(np.asarray(encoded, dtype=np.float32), 0.0, 1.0)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """Linear light → sRGB-encoded values (IEC 61966-2-1:1999, encoding CCTF).

    ``V = 12.92 L`` for ``L <= 0.0031308``, else ``1.055 L ** (1/2.4) - 0.055``.
    Domain: any real (clipped to [0, 1], NaN → 0); range: [0, 1].
    """
    lin = np.clip(np.nan_to_num(np.asarray(linear, dtype=np.float32), nan=0.0), 0.0, 1.0)
    return np.where(lin <= 0.0031308, lin * 12.92, 1.055 * lin ** (1.0 / 2.4) - 0.055).astype(np.float32)


#: Index steps of :func:`linear_to_srgb_8bit`'s tables over [0, 1].
ENCODE_TABLE_STEPS = 65535


def _clip_curve(x: np.ndarray) -> np.ndarray:
    return x


def _reinhard2_curve(x: np.ndarray) -> np.ndarray:
    return 2.0 * x / (1.0 + x)


#: Tone curves ``t(x)`` of :func:`linear_to_srgb_8bit` on ``x`` in [0, 1] (both reach 1 at 1).
TONE_CURVES = {"clip": _clip_curve, "reinhard2": _reinhard2_curve}


def linear_to_srgb_8bit(linear: np.ndarray, *, exposure: float = 1.0, curve: str = "clip") -> np.ndarray:
    """Linear light → 8-bit sRGB codes ``round(255 · linear_to_srgb(t(x)))``, ``x = clip(exposure · L, 0, 1)``.

    ``curve`` (:data:`TONE_CURVES`): ``"clip"``, ``t(x) = x``; ``"reinhard2"``, Reinhard's
    global operator ``x / (1 + x)`` (Reinhard et al. 2002, eq. 3) times 2, so that ``x ≥ 1``
    is white. For display: one 65536-entry table per curve, indexed by ``round(65535 · x)``,
    the index computed in one OpenCV pass (``cv2.multiply`` to uint16 rounds and saturates,
    an order of magnitude faster than numpy's clip-scale-cast). Indexing moves ``x`` by at most half a step, i.e. the code by at most
    ``max t' · 12.92 · 255 · 0.5 / 65535`` ≈ 0.05 before rounding, so rare codes at a
    rounding edge differ by 1. Domain: any real (NaN → 0); range: uint8 of the same shape.
    """
    import cv2


    check_choice("curve", curve, TONE_CURVES)
    lin = np.ascontiguousarray(linear, dtype=np.float32)
    if lin.size == 0:
        return np.zeros(lin.shape, dtype=np.uint8)
    column = lin.reshape(-1, 1)  # one channel: OpenCV applies a scalar to the first channel only
    if np.isnan(column).any():
        column = np.nan_to_num(column, nan=0.0)
    if column.shape[0] <= 4:  # OpenCV would read an array of up to 4 elements as a scalar
        column = np.concatenate([column, np.zeros((5, 1), np.float32)])
    index = cv2.multiply(column, float(exposure) * ENCODE_TABLE_STEPS, dtype=cv2.CV_16U)[: lin.size]
    return _encode_table(curve)[index].reshape(lin.shape)


@functools.cache
def _encode_table(curve: str) -> np.ndarray:
    steps = np.arange(ENCODE_TABLE_STEPS + 1, dtype=np.float64) / ENCODE_TABLE_STEPS
    toned = TONE_CURVES[curve](steps).astype(np.float32)
    table = (linear_to_srgb(toned) * np.float32(255.0) + np.float32(0.5)).astype(np.uint8)
    table.flags.writeable = False
    return table


def srgb_decode_table(bit_depth: int, *, linearise: bool = True) -> np.ndarray:
    """Look-up table code value → float32 (linear if ``linearise``, else code / max).

    ``bit_depth`` 8 or 16; the table has ``2 ** bit_depth`` entries in [0, 1].
    """
    codes = np.arange(2**bit_depth, dtype=np.float32) / np.float32(2**bit_depth - 1)
    return srgb_to_linear(codes) if linearise else codes
