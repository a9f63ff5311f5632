"""HDR radiance from 8-bit frames: the thesis's pseudo-HDR (§4.4) and real bracket merging.

Two entry points, each a pure function of arrays and a frozen params dataclass returning
an :class:`HDRResult`:

* :func:`merge_bracket` — a real exposure bracket (several 8-bit frames of one scene with
  their exposure times) merged into relative radiance by Debevec & Malik's weighted
  average (1997, "Recovering high dynamic range radiance maps from photographs", eq 6).
* :func:`pseudo_hdr` — thesis §4.4: synthetic exposures of ONE 8-bit image made by
  re-applying eq 4.2 (:func:`envlight.detect.contrast`) with the α/β schedule of
  :func:`exposure_schedule`, then merged the same way. Synthetic exposures of one image
  carry no information above its clip level: see docs/hdr.md for what this does and does
  not recover, with corpus numbers.

Units
-----
Output radiance is **relative radiance: linear sRGB-primaries value per second of
exposure** (``R(Z) / Δt``, radiance relative to exposure time 1 s), where ``R`` is the
camera's linear response with ``R(255) = 1`` for the sRGB curve. A calibrated response is
anchored to the sRGB curve at code 128, so both responses give the same units. With
``--ev`` instead of times, ``Δt = 2^EV`` (the EV 0 frame counts as 1 s).

Numerical contract
------------------
Every output is finite and ≥ 0 for any input (all-black, all-white, one frame, duplicate
times). A channel with no usable code in any frame (weight 0 everywhere) gets:

* pixel saturated (brightest channel ≥ ``saturation``) in the shortest exposure — clipped
  in every frame: ``R(255) / Δt_min`` for its saturated channels (the saturated value
  divided by the shortest exposure, a lower bound of the true radiance) and its reading
  ``R(Z) / Δt_min`` in that frame for the others; flagged in ``clipped`` (written as
  ``<out>_clipped.png``);
* otherwise (black in every usable frame): ``R(Z) / Δt`` of the longest exposure in which
  the pixel was not saturated (0 for a black sRGB code), flagged in ``underexposed``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from envlight import io
from envlight.align import align_frames
from envlight.capture import jpeg_round_trip
from envlight.errors import ImageShapeError, ParameterError, check_choice, check_range
from envlight.frame import LUMA_REC709
from envlight.io.merged import saturation_attributes
from envlight.limits import MAX_EXPOSURE_TIME, MIN_EXPOSURE_TIME
from envlight.transfer import linear_to_srgb

CODES = 256
#: Camera response curves (``response=``).
RESPONSES = ("srgb", "calibrate")
#: The merge's unit, stored in the EXR header.
UNITS = "relative radiance: linear sRGB-primaries value per second of exposure (radiance relative to exposure time 1 s)"
#: Code whose calibrated response is anchored to the sRGB curve's.
ANCHOR_CODE = 128
FLOAT32_MAX = float(np.finfo(np.float32).max)


@dataclass(frozen=True)
class MergeParams:
    """Parameters of :func:`merge_bracket`.

    response: "srgb" (IEC 61966-2-1 decoding curve) or "calibrate" (Debevec & Malik 1997
        least squares, ``cv2.createCalibrateDebevec``, from the frames themselves).
    method: a key of :data:`METHODS`: "debevec" (this module's numpy eq 6, zero weight at
        the ends) or "opencv" (``cv2.createMergeDebevec``, the thesis's tool).
    saturation: codes ≥ this are clipped. A pixel whose brightest channel reaches it gets
        weight 0 in that frame and in every longer exposure (a pixel saturated at Δt is
        saturated at any longer Δt; JPEG ringing around a clipped area would otherwise
        leak low values in). In [128, 255].
    align: shift frames onto the middle exposure (median threshold bitmaps, Ward 2003,
        ``cv2.createAlignMTB``), wrapping in azimuth; ``align_bits``: search up to
        ``2^align_bits`` pixels.
    samples, smoothness: ``cv2.createCalibrateDebevec`` sample count and λ.
    """
    response: str = "srgb"
    method: str = "debevec"
    saturation: int = 250
    align: bool = False
    align_bits: int = 6
    samples: int = 70
    smoothness: float = 10.0

    def __post_init__(self) -> None:
        check_choice("response", self.response, RESPONSES)
        check_choice("method", self.method, METHODS)
        if not isinstance(self.saturation, int) or not 128 <= self.saturation <= 255:
            raise ParameterError(f"saturation={self.saturation!r} must be an integer code in [128, 255]")
        if not isinstance(self.align_bits, int) or not 0 <= self.align_bits <= 10:
            raise ParameterError(f"align_bits={self.align_bits!r} must be an integer in [0, 10]")
        if not isinstance(self.samples, int) or self.samples < 1:
            raise ParameterError(f"samples={self.samples!r} must be an integer >= 1")
        check_range("smoothness", self.smoothness, 0.0)


@dataclass(frozen=True)
class PseudoHDRParams:
    """Parameters of :func:`pseudo_hdr` (thesis §4.4).

    exposures: number K of synthetic exposures (1–15), centred on the input (EV 0).
    stops: EV between neighbouring synthetic exposures, in (0, 8].
    gamma: encoding exponent used to turn an exposure change into eq 4.2's gain on the
        8-bit codes (``α = 2^(EV/γ)``; sRGB ≈ 2.2), in [1, 4].
    response, method, saturation: as :class:`MergeParams`; the defaults are the thesis's
        tools (calibrated response, ``cv2.createMergeDebevec``).
    """
    exposures: int = 5
    stops: float = 2.0
    gamma: float = 2.2
    response: str = "calibrate"
    method: str = "opencv"
    saturation: int = 250

    def __post_init__(self) -> None:
        if not isinstance(self.exposures, int) or not 1 <= self.exposures <= 15:
            raise ParameterError(f"exposures={self.exposures!r} must be an integer in [1, 15]")
        check_range("stops", self.stops, 0.0, 8.0, open_low=True)
        check_range("gamma", self.gamma, 1.0, 4.0)
        self.merge_params()  # validates response/method/saturation

    def merge_params(self) -> MergeParams:
        return MergeParams(response=self.response, method=self.method, saturation=self.saturation)


@dataclass(frozen=True)
class Exposure:
    """One synthetic exposure of the pseudo-HDR: eq 4.2's ``(α, β)`` and its nominal time."""

    ev: float
    alpha: float
    beta: float
    time: float


@dataclass(frozen=True)
class HDRResult:
    """A merged radiance map and what the merge did.

    radiance: ``(H, W, 3) float32``, finite, ≥ 0, in :data:`UNITS`.
    clipped: ``(H, W) bool`` — some channel saturated in every usable frame (its value is
        ``clipped_value``); for the pseudo-HDR, pixels clipped in the input image.
    underexposed: ``(H, W) bool`` — some channel black in every frame.
    exposure_times: seconds per frame, in input order; response: ``(256, 3)`` linear
        response ``R(Z)`` used; response_kind: "srgb" or "calibrate".
    replaced_nonfinite: values of the OpenCV merge that were NaN/inf and replaced.
    shifts: ``(dx, dy)`` pixels applied to each frame by ``align`` (zeros otherwise).
    known: ``(H, W) bool`` or None — the pixels the input saw (a partial photo sphere placed
        in its canvas, :func:`envlight.jobs.sphere.place_result`); the fractions count
        those only. None: every pixel.
    """
    radiance: np.ndarray
    clipped: np.ndarray
    underexposed: np.ndarray
    exposure_times: tuple[float, ...]
    response: np.ndarray
    response_kind: str
    method: str
    clipped_value: tuple[float, float, float]
    replaced_nonfinite: int = 0
    shifts: tuple[tuple[int, int], ...] = ()
    notes: tuple[str, ...] = ()
    mode: str = "bracket"
    params: MergeParams | PseudoHDRParams | None = None
    schedule: tuple[Exposure, ...] = field(default=())
    known: np.ndarray | None = None

    @property
    def clipped_fraction(self) -> float:
        return self._fraction(self.clipped)

    @property
    def underexposed_fraction(self) -> float:
        return self._fraction(self.underexposed)

    def _fraction(self, mask: np.ndarray) -> float:
        if self.known is None:
            return float(np.count_nonzero(mask)) / max(mask.size, 1)
        return float(np.count_nonzero(mask & self.known)) / max(int(np.count_nonzero(self.known)), 1)

    def summary(self) -> dict[str, Any]:
        """A JSON-ready record of the merge (no arrays)."""
        luma = self.radiance @ LUMA_REC709.astype(np.float32)
        positive = luma[luma > 0]
        record: dict[str, Any] = {
            "mode": self.mode,
            "method": self.method,
            "response": self.response_kind,
            "units": UNITS,
            "frames": len(self.exposure_times),
            "exposure_times_s": [float(f"{t:.7g}") for t in self.exposure_times],
            "clipped_value": [float(f"{v:.7g}") for v in self.clipped_value],
            "clipped_fraction": float(f"{self.clipped_fraction:.6g}"),
            "underexposed_fraction": float(f"{self.underexposed_fraction:.6g}"),
            "max_luminance": float(f"{float(luma.max()) if luma.size else 0.0:.7g}"),
            "min_positive_luminance": float(f"{float(positive.min()) if positive.size else 0.0:.7g}"),
            "replaced_nonfinite": self.replaced_nonfinite,
            "shifts": [list(s) for s in self.shifts],
            "notes": list(self.notes),
        }
        if self.schedule:
            record["schedule"] = [
                {"ev": e.ev, "alpha": float(f"{e.alpha:.7g}"), "beta": e.beta, "time": float(f"{e.time:.7g}")}
                for e in self.schedule
            ]
        return record

    def attributes(self) -> dict[str, str]:
        """String attributes for the EXR header: units, mode, method, response, times and the
        saturation attributes of :mod:`envlight.io.merged` (clipped value and fraction)."""
        return {
            "envlight:stage": "hdr",
            "envlight:units": UNITS,
            "envlight:merge_method": self.method,
            "envlight:response": self.response_kind,
            "envlight:exposure_times_s": ",".join(f"{t:.7g}" for t in self.exposure_times),
        } | saturation_attributes(self.mode, self.clipped_value, self.clipped_fraction)


# --------------------------------------------------------------------------- responses


def srgb_response() -> np.ndarray:
    """The sRGB decoding curve as a camera response: ``R(Z) = CCTF⁻¹(Z / 255)``, ``(256, 3)``.

    IEC 61966-2-1:1999: ``R = V / 12.92`` for ``V ≤ 0.04045``, else
    ``((V + 0.055) / 1.055)^2.4``, ``V = Z / 255``. Range [0, 1], ``R(255) = 1``, float64.
    """
    v = np.arange(CODES, dtype=np.float64) / (CODES - 1)
    r = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    return np.repeat(r[:, None], 3, axis=1)


def hat_weights(saturation: int = 255) -> np.ndarray:
    """Debevec & Malik (1997, §2.1) hat weights over codes ``[Z_min, Z_max] = [0, saturation]``.

    ``w(z) = z − Z_min`` for ``z ≤ (Z_min + Z_max)/2``, ``Z_max − z`` above, and 0 for
    ``z ≥ saturation``: zero at both ends, so black and clipped codes never count.
    Returns ``(256,)`` float64 ≥ 0.
    """
    rising, falling = hat_sides(saturation)
    return np.minimum(rising, falling)


def hat_sides(saturation: int = 255) -> tuple[np.ndarray, np.ndarray]:
    """The two sides of :func:`hat_weights`, each capped at the peak ``saturation / 2``:
    rising ``min(z, Z_mid)`` and falling ``clip(saturation − z, 0, Z_mid)``; the hat is
    their minimum. ``(256,)`` float64 each."""
    z = np.arange(CODES, dtype=np.float64)
    mid = saturation / 2.0
    return np.minimum(z, mid), np.clip(saturation - z, 0.0, mid)


def calibrate_response(frames: Sequence[np.ndarray], times: np.ndarray, *, samples: int = 70, smoothness: float = 10.0) -> tuple[np.ndarray, str | None]:
    """Recover the camera response from the frames (Debevec & Malik 1997, eq 3).

    Least squares on ``g(Z_ij) = ln E_i + ln Δt_j`` with smoothness ``λ Σ g''(z)²``, solved
    by ``cv2.createCalibrateDebevec`` (which fixes ``g(128) = 0``). The result is made
    finite and non-decreasing and anchored to the sRGB curve at code 128 (same units for
    both responses). If the frames cannot determine a curve (e.g. uniform frames give
    a span of 70 orders of magnitude), the sRGB curve is returned with a note.
    Returns ``(R (256, 3) float64 > 0, note or None)``.
    """
    import cv2

    h, w = frames[0].shape[:2]
    # cv2 samples a grid of about sqrt(samples·W/H) x (samples/that) points; it must fit.
    samples = int(max(1, min(samples, h * w)))
    while samples > 1 and not (0 < int(math.sqrt(samples * w / h)) <= w and 0 < samples // max(int(math.sqrt(samples * w / h)), 1) <= h):
        samples -= 1
    if not (0 < int(math.sqrt(samples * w / h)) <= w):
        return srgb_response(), "calibration impossible on a frame this small; sRGB response used"
    calibrate = cv2.createCalibrateDebevec(samples, float(smoothness), False)  # (samples, lambda, random)
    try:
        raw = calibrate.process([np.ascontiguousarray(f) for f in frames], np.asarray(times, dtype=np.float32))
    except cv2.error:  # its own grid rule refuses some shapes the test above lets through (1 x 20000)
        return srgb_response(), f"calibration impossible on {w}x{h} frames; sRGB response used"
    log_r = np.log(np.where(np.isfinite(raw) & (raw > 0), raw, np.nan).reshape(CODES, 3).astype(np.float64))
    srgb = srgb_response()
    for c in range(3):
        column = log_r[:, c]
        if not np.isfinite(column).any():
            return srgb, "calibration failed (no finite response); sRGB response used"
        column[~np.isfinite(column)] = np.nanmin(column)
        log_r[:, c] = np.maximum.accumulate(column)
    span = log_r[254] - log_r[1]
    if not np.all((span > math.log(4.0)) & (span < math.log(1e6))):
        return srgb, f"calibration degenerate (response span {float(np.max(span)):.3g} in ln units); sRGB response used"
    log_r += math.log(srgb[ANCHOR_CODE, 0]) - log_r[ANCHOR_CODE]
    return np.exp(log_r), None


# --------------------------------------------------------------------------- inputs


#: Physical range of an exposure time in seconds (:mod:`envlight.limits`): 100 ns to
#: 10000 s. Outside it a time is a typo or garbage (``1e-320`` put every merged pixel
#: near the float32 maximum), and the merge's radiance (code / time) could overflow.
#: EV offsets are held to the same range: 2^EV s, EV in [log2(1e-7), log2(1e4)].
EV_RANGE = (math.log2(MIN_EXPOSURE_TIME), math.log2(MAX_EXPOSURE_TIME))


def exposure_times(times: Sequence[float], count: int) -> np.ndarray:
    """Validate ``count`` exposure times in seconds: finite and within
    [``limits.MIN_EXPOSURE_TIME``, ``limits.MAX_EXPOSURE_TIME``] (float64 array)."""
    values = [float(t) for t in times]
    if len(values) != count:
        raise ParameterError(f"exposure times: {len(values)} value(s) for {count} frame(s); give one per frame, in order")
    for i, t in enumerate(values):
        if not (math.isfinite(t) and MIN_EXPOSURE_TIME <= t <= MAX_EXPOSURE_TIME):
            raise ParameterError(f"exposure time of frame {i + 1} is {t!r}; exposure times must be within "
                                 f"[{MIN_EXPOSURE_TIME:g}, {MAX_EXPOSURE_TIME:g}] seconds")
    return np.asarray(values, dtype=np.float64)


def ev_times(evs: Sequence[float]) -> np.ndarray:
    """Exposure times from EV offsets: ``Δt = 2^EV`` (EV 0 = 1 s), float64.

    Domain: finite EV in :data:`EV_RANGE` (≈ [-23.25, 13.29]: 2^EV within the physical
    exposure range of :func:`exposure_times`).
    """
    values = [float(e) for e in evs]
    low, high = EV_RANGE
    for i, e in enumerate(values):
        if not (math.isfinite(e) and low <= e <= high):
            raise ParameterError(f"EV of frame {i + 1} is {e!r}; EV offsets must be within [{low:.3f}, {high:.3f}] "
                                 f"(2^EV s within [{MIN_EXPOSURE_TIME:g}, {MAX_EXPOSURE_TIME:g}] s)")
    return np.exp2(np.asarray(values, dtype=np.float64))


def _check_frames(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
    if len(frames) == 0:
        raise ParameterError("no frames to merge")
    out = []
    for i, frame in enumerate(frames):
        a = np.asarray(frame)
        if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
            raise ParameterError(f"frame {i + 1}: expected an (H, W, 3) uint8 array, got {a.dtype} {a.shape}")
        out.append(np.ascontiguousarray(a))
    first = out[0].shape
    for i, a in enumerate(out[1:], start=2):
        if a.shape != first:
            raise ImageShapeError(f"frame {i} is {a.shape[1]}x{a.shape[0]} but frame 1 is {first[1]}x{first[0]}; all frames must share one size")
    return out


# --------------------------------------------------------------------------- merging


def _response_lut(response: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """``R / scale`` as a float32 ``cv2.LUT`` table ``(256, 1, 3)``."""
    return (response / scale).astype(np.float32).reshape(CODES, 1, 3)


def _brightest(codes: np.ndarray) -> np.ndarray:
    """Per-pixel maximum over the 3 channels (faster than ``max(axis=2)``)."""
    return np.maximum(np.maximum(codes[:, :, 0], codes[:, :, 1]), codes[:, :, 2])


def _shortest_saturated(frames: list[np.ndarray], times: np.ndarray, saturation: int) -> tuple[np.ndarray, np.ndarray]:
    """Codes of the shortest exposure (channel-wise max over frames sharing that time) and
    the pixels saturated there (brightest channel ≥ saturation): clipped in every frame."""
    t_min = float(times.min())
    shortest = [f for f, t in zip(frames, times) if t == t_min]
    codes = shortest[0] if len(shortest) == 1 else np.maximum.reduce(shortest)
    return codes, _brightest(codes) >= saturation


def _clipped_fill(short_codes: np.ndarray, response: np.ndarray, t_min: float, saturation: int) -> np.ndarray:
    """Radiance of a pixel clipped in every frame: its reading in the shortest exposure,
    ``R(Z_c) / Δt_min``, with saturated channels at ``R(255) / Δt_min``."""
    import cv2

    codes = np.where(short_codes >= saturation, np.uint8(CODES - 1), short_codes)
    return cv2.LUT(codes, _response_lut(response, t_min))


def _merge_numpy(frames: list[np.ndarray], times: np.ndarray, response: np.ndarray, params: MergeParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Debevec & Malik 1997 eq 6 with hat weights (:func:`hat_weights`), per channel:

    ``ln E_c = Σ_j w_jc (ln R_c(Z_jc) − ln Δt_j) / Σ_j w_jc``,
    ``w_jc = min(Z_jc, saturation − max_c' Z_jc')`` capped at the hat's peak — the
    rising side per channel (noise), the falling side on the pixel's brightest channel: in
    a JPEG, chroma subsampling and YCbCr gamut clipping leave a channel of a clipped pixel
    at any code, so once one channel saturates none is trusted. A pixel saturated in a
    frame is excluded from every strictly longer exposure too. Look-up tables
    (``cv2.LUT``), on the strip of rows :func:`_merge_in_strips` hands over. Channels of zero total weight: a pixel saturated in the
    shortest exposure gets :func:`_clipped_fill` (flagged ``clipped``); any other gets
    ``R(Z) / Δt`` of the longest exposure where the pixel was not saturated (flagged
    ``underexposed``; 0 for a black sRGB code).
    """
    import cv2

    h, w = frames[0].shape[:2]
    sat = params.saturation
    rising_side, falling_side = hat_sides(sat)
    rising = np.repeat(rising_side[:, None], 3, axis=1).astype(np.float32).reshape(CODES, 1, 3)
    falling = falling_side.astype(np.float32).reshape(CODES, 1)
    with np.errstate(divide="ignore"):
        log_r = np.log(response)
    log_r = np.where(np.isfinite(log_r), log_r, 0.0)  # only R(0) = 0, whose weight is 0
    log_luts = [(log_r - math.log(t)).astype(np.float32).reshape(CODES, 1, 3) for t in times]
    order = [int(j) for j in np.argsort(times, kind="stable")]
    groups: list[list[int]] = []
    for j in order:
        if groups and times[groups[-1][0]] == times[j]:
            groups[-1].append(j)
        else:
            groups.append([j])
    t_min = float(times.min())
    numerator = np.zeros((h, w, 3), dtype=np.float32)
    denominator = np.zeros((h, w, 3), dtype=np.float32)
    excluded = np.zeros((h, w), dtype=bool)  # saturated in a strictly shorter exposure
    longest_readable = np.full((h, w), -1, dtype=np.int16)  # frame of the longest unsaturated reading
    for group in groups:
        saturated_here = np.zeros((h, w), dtype=bool)
        for j in group:
            codes = frames[j]
            brightest = _brightest(codes)
            cap = cv2.LUT(brightest, falling)
            cap[excluded] = 0.0
            weight = cv2.LUT(codes, rising)
            np.minimum(weight, cv2.merge([cap, cap, cap]), out=weight)
            denominator += weight
            term = cv2.LUT(codes, log_luts[j])
            term *= weight
            numerator += term
            saturated = brightest >= sat
            longest_readable[~(saturated | excluded)] = j
            saturated_here |= saturated
        excluded |= saturated_here
    empty = denominator <= 0.0
    np.maximum(denominator, np.float32(1e-30), out=denominator)
    np.divide(numerator, denominator, out=numerator)
    np.minimum(numerator, np.float32(88.0), out=numerator)  # exp(88) < float32 max
    radiance = np.exp(numerator, out=numerator)
    short_codes, short_saturated = _shortest_saturated(frames, times, sat)
    empty_pixels = empty.any(axis=2)
    if empty_pixels.any():
        fill = np.zeros((h, w, 3), dtype=np.float32)
        for j in range(len(frames)):
            pick = empty_pixels & (longest_readable == j)
            if pick.any():
                fill[pick] = cv2.LUT(frames[j], _response_lut(response, float(times[j])))[pick]
        np.copyto(fill, _clipped_fill(short_codes, response, t_min, sat), where=short_saturated[:, :, None])
        np.copyto(radiance, fill, where=empty)
    return radiance, short_saturated, empty_pixels & ~short_saturated, 0


def _merge_opencv(frames: list[np.ndarray], times: np.ndarray, response: np.ndarray, params: MergeParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """``cv2.createMergeDebevec`` (Debevec & Malik 1997 eq 6 with OpenCV's weights), guarded.

    OpenCV's triangle weights are 1, not 0, at codes 0 and 255 (opencv/opencv#24966), so
    clipped and black codes still count; and ``ln R(0) = −inf`` for the sRGB curve would
    zero any pixel black in a single frame, so the response is floored at ``R(1) / 2``
    before the call. Afterwards non-finite or negative values (opencv/opencv#27392) are
    replaced and counted, and pixels saturated in the shortest exposure get the same
    :func:`_clipped_fill` as the numpy merge, so the clipped value is method-independent.
    """
    import cv2

    floor = 0.5 * response[1]
    safe = np.maximum(response, floor[None, :]).astype(np.float32).reshape(CODES, 1, 3)
    merged = cv2.createMergeDebevec().process(list(frames), times.astype(np.float32), safe)
    merged = np.asarray(merged, dtype=np.float32).reshape(frames[0].shape)
    t_min = float(times.min())
    bad = ~np.isfinite(merged) | (merged < 0)
    replaced = int(np.count_nonzero(bad))
    short_codes, short_saturated = _shortest_saturated(frames, times, params.saturation)
    black = np.logical_and.reduce([f == 0 for f in frames])
    merged[bad] = 0.0
    merged[black] = 0.0
    merged = np.where(short_saturated[:, :, None], _clipped_fill(short_codes, response, t_min, params.saturation), merged)
    return merged, short_saturated, black.any(axis=2) & ~short_saturated, replaced


#: Merge methods (``method=``): frames, times, response, params →
#: (radiance, clipped, underexposed, non-finite values replaced).
METHODS: dict[str, Callable[[list[np.ndarray], np.ndarray, np.ndarray, MergeParams], tuple[np.ndarray, np.ndarray, np.ndarray, int]]] = {
    "debevec": _merge_numpy,
    "opencv": _merge_opencv,
}


#: Rows merged at a time by :func:`merge_bracket`: the merge is per pixel, so strips give the
#: very values of one call while the methods' float temporaries (OpenCV's are K float32
#: copies of the frames) stay a strip's size, not the image's.
MERGE_ROWS = 256


def _merge_in_strips(frames: list[np.ndarray], times: np.ndarray, response: np.ndarray,
                     params: MergeParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """:data:`METHODS` ``[params.method]`` on strips of :data:`MERGE_ROWS` rows, assembled."""
    h, w = frames[0].shape[:2]
    radiance = np.empty((h, w, 3), dtype=np.float32)
    clipped = np.empty((h, w), dtype=bool)
    underexposed = np.empty((h, w), dtype=bool)
    replaced = 0
    for start in range(0, h, MERGE_ROWS):
        rows = slice(start, min(start + MERGE_ROWS, h))
        r, c, u, n = METHODS[params.method]([f[rows] for f in frames], times, response, params)
        radiance[rows], clipped[rows], underexposed[rows] = r, c, u
        replaced += n
    return radiance, clipped, underexposed, replaced


def merge_bracket(frames: Sequence[np.ndarray], times: Sequence[float], params: MergeParams = MergeParams()) -> HDRResult:
    """Merge an exposure bracket into relative radiance (Debevec & Malik 1997).

    ``frames``: K ≥ 1 arrays ``(H, W, 3) uint8`` (camera codes, RGB) of one scene, all the
    same size; ``times``: K exposure times in seconds, within [``MIN_EXPOSURE_TIME``,
    ``MAX_EXPOSURE_TIME``] (:func:`exposure_times`; duplicates allowed).
    Returns an :class:`HDRResult` whose radiance is finite and ≥ 0 in :data:`UNITS`.
    """
    checked = _check_frames(frames)
    t = exposure_times(times, len(checked))
    notes: list[str] = []
    shifts = [(0, 0)] * len(checked)
    if params.align and len(checked) > 1:
        try:  # align_frames refuses frames too small to align: then they stay as they are
            checked, shifts = align_frames(checked, t, max_bits=params.align_bits)
        except ImageShapeError as exc:
            notes.append(f"{exc}; not aligned")
    if params.response == "calibrate":
        response, note = calibrate_response(checked, t, samples=params.samples, smoothness=params.smoothness)
        kind = "calibrate" if note is None else "srgb"
        if note:
            notes.append(note)
    else:
        response, kind = srgb_response(), "srgb"
    radiance, clipped, underexposed, replaced = _merge_in_strips(checked, t, response, params)
    radiance = _sanitise(radiance)
    clipped_value = tuple(float(v) for v in np.minimum(response[CODES - 1] / float(t.min()), FLOAT32_MAX))
    return HDRResult(
        radiance=radiance,
        clipped=clipped,
        underexposed=underexposed,
        exposure_times=tuple(float(x) for x in t),
        response=response,
        response_kind=kind,
        method=params.method,
        clipped_value=clipped_value,  # type: ignore[arg-type]
        replaced_nonfinite=replaced,
        shifts=tuple(shifts),
        notes=tuple(notes),
        mode="bracket",
        params=params,
    )


def _sanitise(radiance: np.ndarray) -> np.ndarray:
    """Finite, non-negative float32 (NaN → 0, +inf → float32 max), in place."""
    if not np.isfinite(radiance).all():
        np.nan_to_num(radiance, copy=False, nan=0.0, posinf=FLOAT32_MAX, neginf=0.0)
    np.maximum(radiance, 0.0, out=radiance)
    return radiance


# --------------------------------------------------------------------------- pseudo-HDR


def exposure_schedule(params: PseudoHDRParams = PseudoHDRParams()) -> tuple[Exposure, ...]:
    """The pseudo-HDR's synthetic exposures: EV, eq 4.2's (α, β) and nominal time.

    ``EV_k = stops · (k − (K − 1)/2)`` for ``k = 0 … K−1`` (centred on the input, EV 0);
    ``α_k = 2^(EV_k / γ)``, ``β_k = 0`` — on γ-encoded codes, scaling the linear light by
    ``2^EV`` scales the code by ``2^(EV/γ)``; ``Δt_k = 2^EV_k`` (the input counts as 1 s).
    Default (K=5, 2 stops, γ=2.2): EV −4, −2, 0, 2, 4; α ≈ 0.284, 0.533, 1, 1.88, 3.53.
    """
    k = params.exposures
    out = []
    for i in range(k):
        ev = params.stops * (i - (k - 1) / 2.0)
        out.append(Exposure(ev=float(ev), alpha=float(2.0 ** (ev / params.gamma)), beta=0.0, time=float(2.0**ev)))
    return tuple(out)


def synthetic_exposures(codes: np.ndarray, schedule: Sequence[Exposure]) -> list[np.ndarray]:
    """Thesis §4.4: one 8-bit image re-exposed by eq 4.2, ``Z_k = sat₀²⁵⁵(round(α_k Z + β_k))``.

    ``codes``: ``(H, W, 3) uint8``; returns K ``uint8`` frames (OpenCV's ``convertTo`` with
    saturate_cast, as the thesis's implementation).
    """
    from envlight.detect import contrast  # here: importing envlight.hdr (the merge itself) loads no detection

    frames = []
    for e in schedule:
        g = contrast(codes, e.alpha, e.beta, saturate=255.0)
        frames.append(np.rint(g).astype(np.uint8))
    return frames


def pseudo_hdr(codes: np.ndarray, params: PseudoHDRParams = PseudoHDRParams()) -> HDRResult:
    """Thesis §4.4 pseudo-HDR of one 8-bit image: :func:`synthetic_exposures` on the
    :func:`exposure_schedule`, merged by :func:`merge_bracket` (Debevec & Malik 1997).

    ``codes``: ``(H, W, 3) uint8`` (sRGB codes). The result's ``clipped`` marks the pixels
    clipped in the input (code ≥ saturation in some channel): no synthetic exposure can
    recover them, their radiance stays about ``R(255)`` (the input's clip level).
    """
    (codes,) = _check_frames([codes])
    schedule = exposure_schedule(params)
    frames = synthetic_exposures(codes, schedule)
    merged = merge_bracket(frames, [e.time for e in schedule], params.merge_params())
    source_clipped = (codes >= params.saturation).any(axis=2)
    return replace(merged, clipped=source_clipped, mode="pseudo", params=params, schedule=schedule)


def panorama_codes(panorama: io.Panorama) -> np.ndarray:
    """The 8-bit sRGB codes of an LDR :class:`envlight.io.Panorama` (uint8 ``(H, W, 3)``).

    Linearised pixels are re-encoded (exact for 8-bit input); encoded (``--thesis``)
    pixels are scaled by 255; 16-bit input is rounded to 8 bits, as the thesis works on
    8-bit images.
    """
    pixels = np.asarray(panorama.pixels, dtype=np.float32)
    encoded = linear_to_srgb(pixels) if panorama.linearised else np.clip(pixels, 0.0, 1.0)
    return np.rint(encoded * np.float32(255.0)).astype(np.uint8)


def pseudo_hdr_panorama(panorama: io.Panorama, params: PseudoHDRParams = PseudoHDRParams()) -> io.Panorama:
    """An LDR :class:`envlight.io.Panorama` with its pixels replaced by its pseudo-HDR
    (thesis §4.4, radiance in :data:`UNITS`, no clip level); HDR panoramas are returned
    unchanged. ``kind``/``bit_depth`` keep describing the input file (``input`` record)."""
    if panorama.kind != "ldr":
        return panorama
    result = pseudo_hdr(panorama_codes(panorama), params)
    return replace(panorama, pixels=result.radiance, linearised=True, clip_level=None)


def bracket_panorama(result: HDRResult, path: str = "merged.exr") -> io.Panorama:
    """The :class:`envlight.io.Panorama` that the float EXR of ``result`` reads back as
    (:func:`envlight.io.merged.merged_panorama`: its saturation as the reader takes it)."""
    return io.merged_panorama(result.radiance, result.mode, result.clipped_value, path)


# --------------------------------------------------------------------------- simulation


def mid_grey_scale(radiance: np.ndarray, grey: float = 0.18) -> float:
    """The exposure that puts the median luminance of ``radiance`` at ``grey`` (a camera's
    auto-exposure target for EV 0); 1 for an image without positive luminance."""
    luma = np.asarray(radiance, dtype=np.float32) @ LUMA_REC709.astype(np.float32)
    median = float(np.median(luma))
    return grey / median if median > 0.0 and math.isfinite(median) else 1.0


def simulate_bracket(radiance: np.ndarray, evs: Sequence[float], *, scale: float = 1.0, jpeg_quality: int | None = None) -> tuple[list[np.ndarray], np.ndarray]:
    """8-bit frames a camera would record of an HDR scene, for validation.

    Frame j: ``Z = round(255 · CCTF_sRGB(clip(scale · 2^EV_j · L, 0, 1)))`` (IEC 61966-2-1
    encoding), optionally through an in-memory JPEG at ``jpeg_quality`` (``cv2.imencode``).
    Returns (frames ``(H, W, 3) uint8``, times ``2^EV_j`` s), so the merge of the frames
    estimates ``scale · L``.
    """
    base = np.asarray(radiance, dtype=np.float32) * np.float32(scale)
    frames = []
    for ev in evs:
        codes = np.rint(linear_to_srgb(base * np.float32(2.0**ev)) * np.float32(255.0)).astype(np.uint8)
        if jpeg_quality is not None:
            codes = jpeg_round_trip(codes, jpeg_quality)
        frames.append(codes)
    return frames, ev_times(evs)
