"""Capture simulation: what a phone records of an HDR scene as one 8-bit photo sphere.

The one model of a phone capture that envlight's benchmarks and tests use (docs/accuracy.md,
"One photo"). A capture is

1. **auto-exposure**: the scene's luminance ``Y`` (Rec. 709) is metered over the image's
   pixels — by the arithmetic mean or the geometric mean ``exp(mean(log(Y + ε)))`` (or,
   outside the fitted family, the median) — and
   the radiance scaled so that the metered value becomes ``key`` (0.18, mid-grey), then by
   ``2^ev`` (exposure compensation);
2. **tone curve** (optional): Reinhard's extended global operator with a white point
   ``white`` (Reinhard et al. 2002, eq. 4), applied per channel, so that radiances up to
   ``white`` × the clip point survive, compressed, as phones' HDR modes do; or a filmic
   S-curve (Narkowicz's fit of the ACES curve), a different look that nothing fitted in
   envlight has seen (:data:`UNSEEN_CAPTURES`);
3. **clip** at 1, sRGB encoding (IEC 61966-2-1), 8-bit rounding;
4. **JPEG** at ``jpeg_quality`` (in memory, OpenCV's libjpeg), or none.

No metadata is written: a capture is pixels only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from envlight.errors import ParameterError, check_choice, check_range
from envlight.frame import LUMA_REC709
from envlight.transfer import linear_to_srgb_8bit

METERINGS = ("mean", "geometric", "median")
TONES = ("none", "reinhard", "aces")

#: ε of the geometric mean (relative to the image's arithmetic mean luminance): keeps black
#: pixels from sending the log mean to −∞.
GEOMETRIC_EPSILON = 1e-6


@dataclass(frozen=True)
class CaptureParams:
    """One capture of the family (see the module docstring).

    metering: one of :data:`METERINGS`. ev: exposure compensation in stops, finite.
    key: the metered luminance's target, > 0. tone: one of :data:`TONES`.
    white: the Reinhard curve's white point, ≥ 1 (the linear input that maps to code 255;
    the ACES curve's is its own, :data:`ACES_WHITE`).
    jpeg_quality: 1–100, or None for no JPEG step.
    """
    metering: str = "mean"
    ev: float = 0.0
    key: float = 0.18
    tone: str = "none"
    white: float = 4.0
    jpeg_quality: int | None = 90

    def __post_init__(self) -> None:
        check_choice("metering", self.metering, METERINGS)
        check_range("ev", self.ev, -20.0, 20.0)
        check_range("key", self.key, 0.0, 1.0, open_low=True)
        check_choice("tone", self.tone, TONES)
        check_range("white", self.white, 1.0, 1e6)
        if self.jpeg_quality is not None and (not isinstance(self.jpeg_quality, int) or not 1 <= self.jpeg_quality <= 100):
            raise ParameterError(f"jpeg_quality={self.jpeg_quality!r} must be an integer in [1, 100] or None")


#: The captures every single-photo benchmark reports: both meterings at −1, 0, +1 EV, and
#: each metering through the tone curve.
CAPTURES: dict[str, CaptureParams] = {
    "mean": CaptureParams("mean"),
    "mean-1EV": CaptureParams("mean", ev=-1.0),
    "mean+1EV": CaptureParams("mean", ev=1.0),
    "geometric": CaptureParams("geometric"),
    "geometric-1EV": CaptureParams("geometric", ev=-1.0),
    "geometric+1EV": CaptureParams("geometric", ev=1.0),
    "mean-tonemapped": CaptureParams("mean", tone="reinhard"),
    "geometric-tonemapped": CaptureParams("geometric", tone="reinhard"),
}

#: Captures outside the family everything fitted in envlight was fitted on (the prior, the
#: sun test's bounds, the albedo): the same meterings through another tone curve, the ACES
#: filmic S-curve, or through a coarser JPEG (quality 75), and a third metering, the
#: median — for checking how the estimate carries over to a capture it never saw.
UNSEEN_CAPTURES: dict[str, CaptureParams] = {
    "mean-filmic": CaptureParams("mean", tone="aces"),
    "geometric-filmic": CaptureParams("geometric", tone="aces"),
    "median": CaptureParams("median"),
    "mean-q75": CaptureParams("mean", jpeg_quality=75),
    "geometric-q75": CaptureParams("geometric", jpeg_quality=75),
}

#: Every named capture, fitted-on and unseen (the benchmarks' ``--captures`` names).
ALL_CAPTURES: dict[str, CaptureParams] = CAPTURES | UNSEEN_CAPTURES


def exposure_scale(radiance: np.ndarray, params: CaptureParams = CaptureParams()) -> float:
    """The factor ``k`` by which a capture scales linear radiance before its tone curve:
    ``k = 2^ev · key / M(Y)``, ``M`` the arithmetic or geometric pixel mean or the pixel
    median of the Rec. 709 luminance (the median, where it is below ``GEOMETRIC_EPSILON`` ×
    the mean — more than half the pixels black —, the arithmetic mean). Domain: ``(H, W, 3)`` finite radiance ≥ 0; range: ``k`` >
    0, finite (1 for a black image)."""

    luma = (np.asarray(radiance, dtype=np.float32) @ LUMA_REC709.astype(np.float32)).astype(np.float64)
    mean = float(np.mean(luma)) if luma.size else 0.0
    if not (np.isfinite(mean) and mean > 0.0):
        return 1.0
    if params.metering == "geometric":
        metered = float(np.exp(np.mean(np.log(luma + GEOMETRIC_EPSILON * mean))))
    elif params.metering == "median" and (median := float(np.median(luma))) >= GEOMETRIC_EPSILON * mean:
        metered = median
    else:
        metered = mean
    return float(2.0**params.ev * params.key / metered)


def reinhard_extended(x: np.ndarray, white: float) -> np.ndarray:
    """Reinhard's extended global operator (Reinhard et al. 2002, eq. 4):
    ``t(x) = x (1 + x / w²) / (1 + x)``, with ``t(w) = 1`` at the white point ``w``.
    Domain: ``x`` ≥ 0 (NaN and negatives → 0); range: [0, 1] for ``x`` ≤ ``w``, above 1
    beyond (the sRGB encoding clips)."""
    x = np.clip(np.nan_to_num(np.asarray(x, dtype=np.float32), nan=0.0), 0.0, 1e18)  # beyond 1e18: white, no overflow
    w2 = np.float32(white) ** 2
    return x * (1.0 + x / w2) / (1.0 + x)


#: The linear input :func:`aces_filmic` maps to 1: the root of ``0.08 x² − 0.56 x − 0.14``.
ACES_WHITE = float((0.56 + np.sqrt(0.56**2 + 4 * 0.08 * 0.14)) / 0.16)


def aces_filmic(x: np.ndarray) -> np.ndarray:
    """Narkowicz's fit of the ACES filmic tone curve (K. Narkowicz 2016, "ACES Filmic Tone
    Mapping Curve"): ``t(x) = x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14)``, a toe and
    a shoulder, ``t(0.18) ≈ 0.27``, ``t(`` :data:`ACES_WHITE` ``≈ 7.24) = 1``. Domain:
    ``x`` ≥ 0 (NaN and negatives → 0); range: [0, 1.033), above 1 beyond the white point
    (the sRGB encoding clips)."""
    x = np.clip(np.nan_to_num(np.asarray(x, dtype=np.float32), nan=0.0), 0.0, 1e18)
    return x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14)


def photograph(radiance: np.ndarray, params: CaptureParams = CaptureParams()) -> np.ndarray:
    """The 8-bit sRGB photo sphere a phone records of ``radiance`` under ``params``.

    Domain: ``(H, W, 3)`` float32 linear radiance (non-finite and negative values count as
    0); range: ``(H, W, 3) uint8`` sRGB codes (RGB order). See the module docstring for the
    steps; the linear value reaching code 255 is ``1 / k`` (``white / k`` with the Reinhard
    curve, ``ACES_WHITE / k`` with the ACES one), ``k`` from :func:`exposure_scale`.
    """
    pixels = np.asarray(radiance, dtype=np.float32)
    if pixels.ndim != 3 or pixels.shape[2] != 3:
        raise ParameterError(f"radiance must have shape (H, W, 3); got {pixels.shape}")
    pixels = np.maximum(np.nan_to_num(pixels, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
    scale = exposure_scale(pixels, params)
    exposed = pixels * np.float32(scale)
    if params.tone == "reinhard":
        exposed = reinhard_extended(exposed, params.white)
    elif params.tone == "aces":
        exposed = aces_filmic(exposed)
    codes = linear_to_srgb_8bit(exposed)
    if params.jpeg_quality is not None:
        codes = jpeg_round_trip(codes, params.jpeg_quality)
    return codes


def jpeg_round_trip(codes: np.ndarray, quality: int) -> np.ndarray:
    """``(H, W, 3) uint8`` RGB codes through an in-memory baseline JPEG at ``quality``
    (1–100, OpenCV's libjpeg, 4:2:0 chroma) and back."""
    import cv2

    ok, data = cv2.imencode(".jpg", np.ascontiguousarray(codes[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - libjpeg refuses only impossible sizes
        raise ParameterError(f"JPEG encoding failed for an image of shape {codes.shape}")
    return np.ascontiguousarray(cv2.imdecode(data, cv2.IMREAD_COLOR)[:, :, ::-1])
