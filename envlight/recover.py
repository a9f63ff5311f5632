"""Clipped-light recovery: estimate the energy an 8-bit photo clipped off its lights.

An LDR photo records every pixel above its clip level at the clip level, so a clipped sun,
window or lamp holds only a lower bound of its energy. This stage takes the clipped blobs
(connected areas at the clip level) and what survives around each one — its size, the
luminance just outside it and how fast that falls off, its elevation, the scene's level,
its ground against its sky and how much of its sky is blue (:mod:`envlight.blobs`) — and
predicts each blob's gain
``g = E_true / E_clipped`` from those cues with a model fitted on the 28 real scenes (its
error measured leave one scene out, ``benchmarks/clip_prior_fit.py``; constants and
provenance in :data:`PRIOR`). The estimated radiance map then goes through detection as
usual.

Pure functions on the analysis image ``(H, W, 3) float32`` (linear light, clip level 1 for an
8-bit photo) and its per-pixel clipped fraction ``(H, W)`` in [0, 1].
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from envlight.blobs import (
    BLOB_CLIPPED,
    FEATURES,
    MAX_BLOB_SR,
    MIN_MEASURED_SHARE,
    Blob,
    blue_sky_cue,
    clipped_blobs,
    is_blue_sky,
)
from envlight.errors import ParameterError, check_choice, check_range
from envlight.frame import (
    LUMA_REC709,
    area_downsample,
    cone_cosines,
    direction_to_pixel,
    nonzero_flat,
    row_solid_angles,
)
from envlight.solar import GROUND_ALBEDO, sky_horizontal_irradiance, sun_gains_from_sky


@dataclass(frozen=True)
class Prior:
    """A fitted model of a clipped blob's log gain ``log g``: the mean of linear models over
    :data:`FEATURES`, ``z = β₀ + Σ βᵢ cueᵢ``, one per ``members`` entry ``(target,
    coefficients)``, ``target`` in :data:`PRIOR_TARGETS`: "log-gain", ``z = log g``;
    "logit-share", ``z`` the logit of the blob's share of the scene's true energy, whence
    ``log g`` by :func:`share_to_log_gain`. The first is fitted weighted by the square root
    of the blob's energy share, the second every blob alike; the shipped :data:`PRIOR` is two log-gain models, one on every
    cue and one without ``log_ground_over_sky`` (its coefficient 0): chosen, when the ground
    cue came, as the best held out under the judged meterings; a single model on every cue
    is as good within the choice's noise (docs/accuracy.md "One photo").
    ``sigma``: the held-out RMS of the log-gain error (the uncertainty)."""

    members: tuple[tuple[str, tuple[float, ...]], ...]
    sigma: float
    provenance: str


#: Shipped prior. Provenance: ``benchmarks/clip_prior_fit.py`` on the 28 real scenes
#: (fixtures/corpus + ../shared/corpus-train) × the 8 captures of envlight.capture.CAPTURES:
#: least squares over the blobs holding ≥ :data:`MIN_MEASURED_SHARE` of their photo's
#: measured energy (those it is applied to), each weighted by the square root of its share
#: of the scene's true energy (``clip_prior_fit.WEIGHT_POWER``), the two members with and
#: without ``log_ground_over_sky`` (``--target log-gain-pair``); ``sigma``: the
#: leave-one-scene-out RMS log error of their mean on the blobs holding ≥ 1 % of it,
#: energy-weighted.
PRIOR = Prior(
    members=(("log-gain", (1.563, -0.4576, -0.6859, -0.1952, 0.4263, 1.568, -0.7031, 0.3907, 0.3546, 1.721)),
             ("log-gain", (2.965, -1.218, -0.9421, -0.1256, 0.4096, 2.19, -0.6459, 1.123, 0.0, 1.828))),
    sigma=1.47,
    provenance="benchmarks/clip_prior_fit.py --target log-gain-pair, 28 scenes x 8 captures, leave-one-scene-out sigma",
)

METHODS = ("prior", "none")
PRIOR_TARGETS = ("log-gain", "logit-share")


@dataclass(frozen=True)
class RecoverParams:
    """Parameters of :func:`recover_clipped`.

    method: one of :data:`METHODS` ("none" returns the image unchanged).
    prior: the gain model (:data:`PRIOR`). max_gain: upper bound of a blob's gain, ≥ 1.
    shrink: subtracted from the predicted log gain (≥ 0): an overestimated light costs the
        diffuse error more than an underestimated one, so the estimate leans low.
    range_sigmas: the estimate's range is ``[E_clip, E_clip · exp(log g + k σ)]`` with ``k``
        this many sigmas (the low end is always the measured, clipped value).
    sun_min_gain, sun_min_ring, sun_min_elevation_deg: a blob is a sun if its predicted gain
        is at least ``sun_min_gain``, the unclipped luminance just outside it at least
        ``sun_min_ring`` × the clip level (an aureole or a bright sky around it, not a blob
        in dark surroundings) and its core at or above this elevation; only the blob of
        largest estimated energy qualifies, and only if that energy is at least
        ``sun_min_share`` of the scene's estimated total.
    sun_min_blue_sky: and only if at least this share of the photo's upper sky is blue
        (:func:`envlight.blobs.blue_sky_share` at ``sun_min_sky_level``; 0 for a photo that shows no
        unclipped sky above 15°): a sun, not a lamp, a window or a skylight seen from inside.
    sun_min_sky_level: and a blue pixel counts for that test only if its luminance is at least
        this share of the photo's mean (``min_level`` of :func:`envlight.blobs.blue_sky_share`): a daylit sky is
        one of the scene's main sources, a dark room's bluish shadows are not a sky.
    sun_min_falloff: and only if the luminance outside it falls off (the log ratio of its
        first to its second ring, ``log_falloff``, at least this): an aureole, not the flat
        surroundings of a lit wall ...
    sun_flat_min_gain: ... or, where it does not, the prior's gain is at least this, the blob
        is compact (radius ≤ ``sun_flat_max_radius_deg``) and its ring bright (``log_ring1`` ≥
        log ``sun_flat_min_ring``): a phone's tone curve flattens a sun's aureole, but its
        small clipped core still holds a tiny share of its energy and the sky just outside it
        stays near the clip. The radius and ring bounds are the geometric means of the nearest
        true value (the corpus's two flat-ringed tone-mapped suns) and false one (NOT_SUNS of
        tests/test_recover.py), measured 2026-12-18; the gain's is a margin below the suns
        that those two leave unexercised (docs/detect.md "Clipped lights").
    sun_flat_max_radius_deg: see ``sun_flat_min_gain``.
    sun_flat_min_ring: see ``sun_flat_min_gain``.
    sun_small_min_share, sun_small_min_elevation_deg: when no blob of the prior's
        (:data:`envlight.blobs.MIN_MEASURED_SHARE` of the photo's energy and more) is a sun,
        the smaller blobs from ``sun_small_min_share`` on and at or above this elevation
        take the same tests, brightest measured first, and the first to pass is the sun: a
        phone's tone curve leaves a clear sun a clipped core of a few pixels (0.03–0.1 % of
        the photo's energy on tests/synthetic's skies, tone-mapped). Such a core's energy
        rests mostly on its sky's direct beam (:func:`_sun_gain`), and
        below about 8° the beam-to-sky ratio of the clear sky swings more than ninefold with
        a turbidity the photo does not show (Ineichen–Perez, TL 3 against 7), so lower
        ones keep their clipped measure — a hazy sun at the horizon is not taken for a
        clear one (docs/detect.md, "Clipped lights").
    sun_core_deg: a sun's added energy goes into a disc of this angular radius (at least
        one pixel) at :func:`sun_centre`, so that detection sees a compact, hard-shadow
        source.
    sun_sky_weight: a recognised sun's log gain is ``(1 − w) log g + w log g_sky``, ``w``
        this, ``g_sky`` its gain from the sky (:func:`sun_sky_gains`: the ground's, else the
        clear sky's; two estimates of one sun combined in log space); 0: the prior alone.
    sun_linke_turbidity: the Linke turbidity of that clear sky (2 very clear, 3 typical).
    sun_ground_albedo: the ground's albedo in the direct beam read from the ground
        (:func:`envlight.solar.ground_direct_ratio`; fitted,
        :data:`envlight.solar.GROUND_ALBEDO`); 0: the clear sky alone.
    sun_others_max_gain: with a sun recognised, every other blob's gain is at most this:
        a sunny photo's other clipped areas are its sky, clouds and sunlit surfaces, a few
        times the clip (true gains 1–4 on the 28 scenes' sunny photos) where the prior,
        fitted on lamps and windows too, gives them 6–20×; 1 keeps their clipped measure.
    sun_disc_radius_deg: the share of a sun's excess put into its disc is
        ``min(1, max((sun_disc_radius_deg / r)², (g_sky − 1) / (g − 1)))`` for a blob of
        radius ``r``: all of it for a compact blob, and at least its sky's direct beam.
    max_blobs: only this many blobs (the most energetic) are estimated.
    work_width: blobs and their cues are found at most this wide (the prior's fitting width).
    """
    method: str = "prior"
    prior: Prior = PRIOR
    shrink: float = 0.0
    max_gain: float = 1e4
    range_sigmas: float = 2.0
    sun_min_gain: float = 3.0
    sun_min_ring: float = 0.1
    sun_min_elevation_deg: float = -3.0
    sun_min_share: float = 0.15
    sun_min_falloff: float = 0.1
    sun_flat_min_gain: float = 73.0
    sun_flat_max_radius_deg: float = 4.2
    sun_flat_min_ring: float = 0.58
    sun_small_min_share: float = 1e-4
    sun_small_min_elevation_deg: float = 8.0
    sun_min_blue_sky: float = 0.4
    sun_min_sky_level: float = 0.2
    sun_sky_weight: float = 0.75
    sun_linke_turbidity: float = 3.0
    sun_ground_albedo: float = GROUND_ALBEDO
    sun_others_max_gain: float = 1.0
    sun_core_deg: float = 0.5
    sun_disc_radius_deg: float = 10.0
    max_blobs: int = 32
    work_width: int = 1024

    def __post_init__(self) -> None:
        check_choice("method", self.method, METHODS)
        check_range("max_gain", self.max_gain, 1.0, 1e8)
        check_range("shrink", self.shrink, 0.0, 10.0)
        check_range("range_sigmas", self.range_sigmas, 0.0, 10.0)
        check_range("sun_min_gain", self.sun_min_gain, 1.0)
        check_range("sun_min_ring", self.sun_min_ring, 0.0, 1.0)
        check_range("sun_min_elevation_deg", self.sun_min_elevation_deg, -90.0, 90.0)
        check_range("sun_min_share", self.sun_min_share, 0.0, 1.0)
        check_range("sun_disc_radius_deg", self.sun_disc_radius_deg, 0.0, 90.0, open_low=True)
        check_range("sun_min_falloff", self.sun_min_falloff, None, None)
        check_range("sun_flat_min_gain", self.sun_flat_min_gain, 1.0, None)
        check_range("sun_flat_max_radius_deg", self.sun_flat_max_radius_deg, 0.0, 180.0)
        check_range("sun_flat_min_ring", self.sun_flat_min_ring, 0.0, 1.0)
        check_range("sun_small_min_share", self.sun_small_min_share, 0.0, 1.0)
        check_range("sun_small_min_elevation_deg", self.sun_small_min_elevation_deg, -90.0, 90.0)
        check_range("sun_min_blue_sky", self.sun_min_blue_sky, 0.0, 1.0)
        check_range("sun_min_sky_level", self.sun_min_sky_level, 0.0, None)
        check_range("sun_sky_weight", self.sun_sky_weight, 0.0, 1.0)
        check_range("sun_linke_turbidity", self.sun_linke_turbidity, 1.0, 10.0)
        check_range("sun_ground_albedo", self.sun_ground_albedo, 0.0, 1.0)
        check_range("sun_others_max_gain", self.sun_others_max_gain, 1.0, 1e8)
        check_range("sun_core_deg", self.sun_core_deg, 0.0, 10.0, open_low=True)
        if not isinstance(self.work_width, int) or self.work_width < 16:
            raise ParameterError(f"work_width={self.work_width!r} must be an integer >= 16")
        for target, coefficients in self.prior.members:
            check_choice("prior target", target, PRIOR_TARGETS)
            if len(coefficients) != len(FEATURES) + 1:
                raise ParameterError(f"prior coefficients must have {len(FEATURES) + 1} values; got {len(coefficients)}")


@dataclass(frozen=True)
class Estimate:
    """One blob's estimate: ``kind`` "sun" or "clipped"; ``gain`` ``E / E_clip``;
    ``irradiance_range`` the luminance bounds ``[E_clip, E_high]`` at full resolution (the
    cues it used are ``blob.cues``); ``sky_gains``: for a sun whose gain combines its sky's,
    ``{"prior_gain": …, "clear_sky_gain": …[, "ground_gain": …]}`` (the prior's alone and
    :func:`sun_sky_gains`), which its light's ``cues`` carry; else empty."""

    blob: Blob
    kind: str
    gain: float
    irradiance_range: tuple[float, float]
    sky_gains: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class RecoverResult:
    """The estimated radiance ``image`` (``(H, W, 3) float32``), the ``estimates`` and a map
    ``(H, W) int32`` of which estimate (1-based; 0 = none) each pixel's energy came from."""

    image: np.ndarray
    estimates: tuple[Estimate, ...]
    owner: np.ndarray


def predicted_log_gain(blob: Blob, prior: Prior = PRIOR) -> float:
    """The prior's log gain of ``blob``: the mean over its members of ``z`` (a log-gain
    member) or of the gain implied by the predicted share (:func:`share_to_log_gain`);
    range: real."""
    x = blob.feature_vector()
    values = []
    for target, coefficients in prior.members:
        beta = np.asarray(coefficients, dtype=np.float64)
        z = float(beta[0] + x @ beta[1:])
        values.append(z if target == "log-gain" else float(share_to_log_gain(z, blob.cues["log_energy_share"])))
    return float(np.mean(values))


def share_to_log_gain(logit_share: float | np.ndarray, log_measured_share: float | np.ndarray) -> float | np.ndarray:
    """``log g`` that raises a blob of measured share ``m`` alone to share ``s``:
    ``g = s (1 − m) / (m (1 − s))``, ``s = 1 / (1 + e^−z)``, in logs
    ``log g = z − log m + log(1 − m)`` (exact: ``log(s / (1 − s)) = z``). Domain: real ``z``,
    ``log m`` < 0; range: real."""
    m = np.exp(np.minimum(log_measured_share, -1e-12))
    return logit_share - log_measured_share + np.log1p(-m)


def at_work_width(image: np.ndarray, clipped: np.ndarray, valid: np.ndarray | None, work_width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``image``, ``clipped`` and ``valid`` as :func:`recover_clipped` finds blobs on them:
    area-downsampled (:func:`envlight.frame.area_downsample`) to ``work_width`` columns if
    wider (``valid`` true where at least half its pixels are), else as they are."""
    if image.shape[1] <= work_width:
        return image, clipped, valid
    small_valid = None if valid is None else area_downsample(valid.astype(np.float32), work_width) >= 0.5
    return (np.ascontiguousarray(area_downsample(image, work_width), dtype=np.float32),
            np.ascontiguousarray(area_downsample(clipped, work_width), dtype=np.float32), small_valid)


def recover_clipped(image: np.ndarray, clipped: np.ndarray, params: RecoverParams = RecoverParams(), *,
                    valid: np.ndarray | None = None, sun_above_horizon: bool | None = None) -> RecoverResult:
    """Estimate the radiance an LDR photo clipped off: each clipped blob
    (:func:`clipped_blobs`, found on the image area-downsampled to at most ``work_width``
    columns, the resolution the prior was fitted at) gets the gain
    ``g = clip(exp(log g − shrink), 1, max_gain)`` of the prior (:func:`predicted_log_gain`).
    A blob's pixels (at full resolution) become ``L (1 + (g − 1) f)``, ``f`` their clipped
    fraction — except a recognised sun (see :class:`RecoverParams`; when no such blob is one,
    a smaller blob may be, ``sun_small_min_share``, and joins the estimates last), whose gain also takes
    its sky's value (:func:`_sun_gain`, :func:`sun_sky_gains`): the share
    ``s = min(1, max((sun_disc_radius_deg / r)², (g_sky − 1) / (g − 1)))`` of its excess
    energy ``(g − 1) E_clip`` (at least the sky's direct beam, ``(g_sky − 1) E_clip``) goes,
    in its colour (:func:`sun_colour`), into a disc of ``sun_core_deg`` at :func:`sun_centre`, the rest
    spread over the blob as above; the other blobs' gains are then at most
    ``sun_others_max_gain``. Energy: each blob's ``Σ L Ω`` becomes ``g E_clip`` (up to
    its partly clipped pixels). Domain: ``image`` ``(H, W, 3)`` finite ≥ 0 with clip level
    1, ``clipped`` ``(H, W)`` in [0, 1], ``valid`` an optional ``(H, W)`` bool map of known
    pixels (:func:`clipped_blobs`); an image with nothing clipped is returned as is.
    ``sun_above_horizon``: None when the photo's place and time are unknown; else whether
    they put the sun above the horizon. None or True: as above (with place and time the sun
    step, :func:`envlight.sun.apply_sun`, keeps this estimate and records its sky model's
    beside it, :func:`envlight.sun.cross_check`). False: no blob is the sun (a twilight
    glow, a lamp or the moon), each keeps the prior's gain.
    """
    h, w = clipped.shape
    owner = np.zeros((h, w), dtype=np.int32)
    nothing = RecoverResult(image=image, estimates=(), owner=owner)
    if params.method == "none" or not np.any(clipped >= BLOB_CLIPPED):
        return nothing
    small_image, small_clipped, small_valid = at_work_width(image, clipped, valid, params.work_width)
    floor = MIN_MEASURED_SHARE if sun_above_horizon is False else min(params.sun_small_min_share, MIN_MEASURED_SHARE)  # no small core then
    found = [b for b in clipped_blobs(small_image, small_clipped, max_blobs=params.max_blobs, valid=small_valid, min_share=floor)
             if b.solid_angle_sr <= MAX_BLOB_SR and b.surrounded]
    blobs = [b for b in found if b.cues["log_energy_share"] >= math.log(MIN_MEASURED_SHARE)]
    small = [b for b in found if b.cues["log_energy_share"] < math.log(MIN_MEASURED_SHARE) and b.elevation_deg >= params.sun_small_min_elevation_deg]
    if not blobs and not small:
        return nothing
    from envlight.detect import label_regions

    omega_rows = row_solid_angles(h, w)
    full_labels = None if clipped.shape == small_clipped.shape else label_regions(clipped >= BLOB_CLIPPED)  # labelled once
    members, measured_rgb, measured, gains = _measured_and_gains(blobs, image, clipped, small_clipped.shape, full_labels, omega_rows, params)
    sun_index = None

    @functools.cache
    def sky_is_blue() -> bool:  # the photo's verdict, worked out once and only if a blob gets that far
        return blue_sky_cue(small_image, small_clipped, small_valid, params.sun_min_sky_level,
                            math.exp(found[0].cues["log_scene_mean"])) >= params.sun_min_blue_sky

    total = found[0].scene_energy + sum((g - 1.0) * m for g, m in zip(gains, measured, strict=True))  # estimated
    if sun_above_horizon is not False and blobs:
        top = int(np.argmax([g * m for g, m in zip(gains, measured, strict=True)]))  # only the most energetic blob can be the sun
        sun_index = top if _is_sun(blobs[top], gains[top], gains[top] * measured[top], total, params, sky_is_blue) else None
    if sun_index is None:  # a sun's tone-mapped core, smaller than the prior's blobs (none below the horizon: the floor)
        for candidate in small:  # brightest measured first; measured at the blobs' resolution
            gain, measure = _prior_gain(candidate, params), float(np.dot(candidate.irradiance, LUMA_REC709))
            if _is_sun(candidate, gain, gain * measure, total + (gain - 1.0) * measure, params, sky_is_blue):
                tried = _measured_and_gains(blobs + [candidate], image, clipped, small_clipped.shape, full_labels, omega_rows, params)
                sun_index, blobs, (members, measured_rgb, measured, gains) = len(blobs), blobs + [candidate], tried  # pixels owned once
                break
    if not blobs:
        return nothing
    sun_gains: dict[str, float] = {}
    if sun_index is not None:  # the rest of a sunny photo's clipped areas: sky, clouds, sunlit surfaces
        gains = [g if i == sun_index else min(g, params.sun_others_max_gain) for i, g in enumerate(gains)]
        gains[sun_index], sun_gains = _sun_gain(small_image, blobs[sun_index], gains[sun_index], measured[sun_index], params, small_valid)
    out = np.array(image, dtype=np.float32, copy=True)
    estimates = []
    for i, (blob, gain, (rows, cols)) in enumerate(zip(blobs, gains, members, strict=True)):
        f = clipped[rows, cols][:, None]
        kind = "sun" if i == sun_index else "clipped"
        share = _disc_share(blob, gain, _sky_gain(sun_gains), params) if kind == "sun" else 0.0
        out[rows, cols] *= (1.0 + (gain - 1.0) * (1.0 - share) * f).astype(np.float32)
        owner[rows, cols] = i + 1
        if kind == "sun":
            core_rows, core_cols = _core_disc(sun_centre(blob), params.sun_core_deg, h, w)
            core_omega = float(np.sum(omega_rows[core_rows]))
            colour = sun_colour(image, rows, cols, omega_rows, measured_rgb[i])
            out[core_rows, core_cols] += (share * (gain - 1.0) * colour / max(core_omega, 1e-300)).astype(np.float32)
            owner[core_rows, core_cols] = i + 1
        high = measured[i] * min(math.exp(math.log(gain) + params.range_sigmas * params.prior.sigma), params.max_gain)
        estimates.append(Estimate(blob=blob, kind=kind, gain=gain, irradiance_range=(measured[i], max(high, measured[i] * gain)),
                                  sky_gains=sun_gains if i == sun_index else {}))
    return RecoverResult(image=out, estimates=tuple(estimates), owner=owner)


def _prior_gain(blob: Blob, params: RecoverParams) -> float:
    """The prior's gain of a blob as :func:`recover_clipped` applies it,
    ``clip(exp(log g − shrink), 1, max_gain)`` (:func:`predicted_log_gain`)."""
    return min(max(math.exp(min(predicted_log_gain(blob, params.prior) - params.shrink, 50.0)), 1.0), params.max_gain)


def _measured_and_gains(blobs: list[Blob], image: np.ndarray, clipped: np.ndarray, small_shape: tuple[int, int],
                        full_labels: tuple[np.ndarray, int] | None, omega_rows: np.ndarray,
                        params: RecoverParams) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[np.ndarray], list[float], list[float]]:
    """The blobs' full-resolution pixels (:func:`_full_resolution_members`), their measured
    RGB and luminance ``Σ L Ω`` and their :func:`_prior_gain`."""
    members = _full_resolution_members(blobs, small_shape, clipped, full_labels)
    measured_rgb = [np.sum(image[r, c].astype(np.float64) * omega_rows[r][:, None], axis=0) for r, c in members]
    return members, measured_rgb, [float(m @ LUMA_REC709) for m in measured_rgb], [_prior_gain(b, params) for b in blobs]


def _is_sun(b: Blob, gain: float, energy: float, total: float, params: RecoverParams, sky_is_blue: Callable[[], bool]) -> bool:
    """The sun test of :class:`RecoverParams` on blob ``b`` of prior ``gain`` and estimated
    ``energy``: its gain, ring, elevation, share of the scene's estimated ``total``, falloff
    (or :func:`_flat_sun`), and last the photo's blue sky (``sky_is_blue()``: the same for
    every blob of a photo)."""
    return (gain >= params.sun_min_gain and math.exp(b.cues["log_ring1"]) >= params.sun_min_ring
            and b.elevation_deg >= params.sun_min_elevation_deg and energy >= params.sun_min_share * total
            and (b.cues["log_falloff"] >= params.sun_min_falloff or _flat_sun(b, gain, params)) and sky_is_blue())


def sun_colour(image: np.ndarray, rows: np.ndarray, cols: np.ndarray, omega_rows: np.ndarray, measured_rgb: np.ndarray) -> np.ndarray:
    """The RGB in which a recognised sun's added energy goes into its disc, at the luminance
    of its blob's measured ``Σ L Ω`` (``measured_rgb``): ``q c + (1 − q) (1, 1, 1)``
    times that luminance, ``c`` the colour (at luminance 1) of the blob's pixels that are not
    blue sky (blue ≤ :data:`envlight.blobs.BLUE_OVER_RED` × red, the blue-sky test's
    criterion) and ``q`` their share of the blob's luminance. A sun's clipped core has lost
    its colour (white, the photo's own neutral); the blob's partly clipped rest is the sun's
    glare and, around a wide blob under a bright metering, clipped blue sky, whose colour is
    the sky's, not the sun's (docs/detect.md "Clipped lights"); a few warm pixels in a blob of
    blue sky weigh only their share. Domain: ``image`` ``(H, W, 3)`` linear ≥ 0 (negative
    values count as 0), ``rows``/``cols`` the blob's pixels, ``omega_rows`` the rows' solid
    angles; range: RGB ≥ 0, ``measured_rgb`` itself when its luminance is not a positive
    finite number."""
    target = float(np.asarray(measured_rgb, dtype=np.float64) @ LUMA_REC709)
    if not (math.isfinite(target) and target > 0.0):
        return np.asarray(measured_rgb, dtype=np.float64)
    pixels = np.maximum(image[rows, cols].astype(np.float64), 0.0)
    not_blue = ~is_blue_sky(pixels)
    rest = np.sum(pixels[not_blue] * omega_rows[rows[not_blue]][:, None], axis=0)
    luma = float(rest @ LUMA_REC709)
    if not (math.isfinite(luma) and luma > 0.0):
        return np.full(3, target)
    share = min(luma / target, 1.0)
    return (share * rest / luma + (1.0 - share)) * target


def _flat_sun(blob: Blob, gain: float, params: RecoverParams) -> bool:
    """The sun test's alternative to a falling-off ring (:class:`RecoverParams`,
    ``sun_flat_min_gain``): a large prior ``gain``, a compact blob, a bright ring."""
    return (gain >= params.sun_flat_min_gain and blob.radius_deg <= params.sun_flat_max_radius_deg
            and math.exp(blob.cues["log_ring1"]) >= params.sun_flat_min_ring)


def sun_sky_gains(image: np.ndarray, blob: Blob, measured: float, *, linke_turbidity: float = 3.0, ground_albedo: float = GROUND_ALBEDO,
                  valid: np.ndarray | None = None) -> dict[str, float]:
    """A clipped sun's gains from the sky (:func:`envlight.solar.sun_gains_from_sky`:
    "clear_sky_gain", and "ground_gain" with ``ground_albedo`` > 0 and a ground and sky to
    compare) at the elevation of the blob's :func:`sun_centre`, its clipped measure
    ``measured`` (luminance) against :func:`sky_over_clip`. Domain: ``image`` ``(H, W, 3)``
    linear ≥ 0 at the blob's resolution, ``measured`` ≥ 0; range: gains ≥ 1, none when the sky
    or the measure is not positive (nothing to scale)."""
    return sun_gains_from_sky(float(sun_centre(blob)[1]), blob.cues["log_ground_over_sky"], sky_over_clip(image, blob, measured, valid),
                              albedo=ground_albedo, linke_turbidity=linke_turbidity)


def sky_over_clip(image: np.ndarray, blob: Blob, measured: float, valid: np.ndarray | None = None) -> float:
    """The photo's sky diffuse horizontal luminance irradiance outside ``blob``
    (:func:`envlight.solar.sky_horizontal_irradiance`) over the blob's clipped measure
    ``measured``; NaN for a measure that is not positive."""
    exclude = np.zeros(image.shape[:2], dtype=bool)
    exclude[blob.rows, blob.cols] = True
    sky = float(np.dot(sky_horizontal_irradiance(image, exclude, valid), LUMA_REC709))
    return sky / measured if measured > 0.0 else math.nan


def _sun_gain(image: np.ndarray, blob: Blob, gain: float, measured: float, params: RecoverParams,
              valid: np.ndarray | None) -> tuple[float, dict[str, float]]:
    """A recognised sun's gain — the prior's ``gain`` and its sky's ``g_sky``
    (:func:`_sky_gain` of :func:`sun_sky_gains`) combined in log space with weight
    ``sun_sky_weight``, within ``[1, max_gain]`` — and the gains used, the prior's among them
    (none, and the prior's gain kept, when the weight is 0, the sky has nothing to scale or its
    ground reads no beam, :func:`_sky_gain`)."""
    if params.sun_sky_weight <= 0.0:
        return gain, {}
    gains = sun_sky_gains(image, blob, measured, linke_turbidity=params.sun_linke_turbidity, ground_albedo=params.sun_ground_albedo, valid=valid)
    sky = _sky_gain(gains)
    if sky is None:
        return gain, {}
    log_gain = (1.0 - params.sun_sky_weight) * math.log(gain) + params.sun_sky_weight * math.log(sky)
    return min(max(math.exp(log_gain), 1.0), params.max_gain), {"prior_gain": gain} | gains


def _sky_gain(gains: dict[str, float]) -> float | None:
    """A sun's gain from its sky, ``g_sky``: the ground's where it reads, else the clear sky's;
    None where :func:`sun_sky_gains` had nothing to scale, or where the ground reads no beam
    at all (gain 1: no brighter than the sky alone lights it — for a blob the sun test took
    for a sun, a ground in shade or darkened by a tone curve's toe, a reading outside the
    ground's model rather than a measured absence of the beam; the prior's gain then stands,
    docs/detect.md "Clipped lights")."""
    if "ground_gain" in gains:
        return gains["ground_gain"] if gains["ground_gain"] > 1.0 else None
    return gains.get("clear_sky_gain")


def _full_resolution_members(blobs: list[Blob], small_shape: tuple[int, int], clipped: np.ndarray,
                             full_labels: tuple[np.ndarray, int] | None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each blob's pixels in the full-resolution ``clipped`` map: the connected components of
    its clipped pixels that overlap the blob (found at ``small_shape``) most;
    ``full_labels``: :func:`envlight.detect.label_regions` of that map (None when it is at
    ``small_shape``: the blobs' own pixels)."""
    h, w = clipped.shape
    if full_labels is None:
        return [(b.rows, b.cols) for b in blobs]
    labels, count = full_labels
    small = np.zeros(small_shape, dtype=np.int64)
    for i, b in enumerate(blobs, start=1):
        small[b.rows, b.cols] = i
    pixels = nonzero_flat(labels)
    rows, cols = np.divmod(pixels, w)
    component = labels.ravel()[pixels]
    owner = small[rows * small_shape[0] // h, cols * small_shape[1] // w]
    votes = np.bincount(component * (len(blobs) + 1) + owner, minlength=(count + 1) * (len(blobs) + 1)).reshape(count + 1, len(blobs) + 1)
    votes[:, 0] = 0
    winner = np.where(votes.max(axis=1) > 0, votes.argmax(axis=1), 0)
    assigned = winner[component]
    order = np.argsort(assigned, kind="stable")
    bounds = np.searchsorted(assigned[order], np.arange(len(blobs) + 2))
    return [(rows[order[bounds[i]:bounds[i + 1]]], cols[order[bounds[i]:bounds[i + 1]]]) for i in range(1, len(blobs) + 1)]


def _disc_share(blob: Blob, gain: float, sky_gain: float | None, params: RecoverParams) -> float:
    """The share of a sun's added energy that goes into its disc (:func:`recover_clipped`)."""
    share = (params.sun_disc_radius_deg / max(blob.radius_deg, 1e-9)) ** 2
    if sky_gain is not None and gain > 1.0:  # the sky's direct beam is the disc's
        share = max(share, (sky_gain - 1.0) / (gain - 1.0))
    return min(share, 1.0)


def sun_centre(blob: Blob) -> tuple[float, float, float]:
    """Where a sun blob's sun is: the centre of the small circle through its bright edge (the
    aureole's iso-luminance contour; an occluder's dark edge — the horizon, a roof — is left
    out, so a disc cut by one keeps its centre), else, without enough edge, its core (the
    depth-weighted centroid)."""
    return blob.contour_direction if blob.contour_direction is not None else blob.direction


def _core_disc(direction: tuple[float, float, float], radius_deg: float, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixels whose centres lie within ``radius_deg`` of ``direction`` (at least the one
    pixel containing it)."""

    rows, cols, cosine = cone_cosines(np.asarray(direction), math.radians(radius_deg), height, width)
    inside = cosine >= math.cos(math.radians(radius_deg))
    if inside.any():
        r, c = np.nonzero(inside)
        return rows[r], cols[c]
    u, v = direction_to_pixel(np.asarray(direction), width, height)
    return np.array([min(int(v), height - 1)]), np.array([min(int(u), width - 1)])
