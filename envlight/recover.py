"""Clipped-light recovery: estimate the energy an 8-bit photo clipped off its lights.

An LDR photo records every pixel above its clip level at the clip level, so a clipped sun,
window or lamp holds only a lower bound of its energy. This stage finds the clipped blobs
(connected areas at the clip level), measures what survives around each one — its size,
the luminance just outside it and how fast that falls off, its elevation, the scene's level —
and predicts each blob's gain ``g = E_true / E_clipped`` from those cues with a model fitted
on real scenes held out (``benchmarks/clip_prior_fit.py``; constants and provenance in
:data:`PRIOR`). The estimated radiance map then goes through detection as usual.

Pure functions on the analysis image ``(H, W, 3) float32`` (linear light, clip level 1 for an
8-bit photo) and its per-pixel clipped fraction ``(H, W)`` in [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from envlight.errors import ParameterError, check_choice, check_range
from envlight.frame import direction_grid, direction_to_azimuth_elevation, row_solid_angles

if TYPE_CHECKING:
    from envlight.detect import Light

#: Cue names, in the order of the model's coefficients (after the intercept).
FEATURES = ("log_solid_angle", "log_ring1", "log_falloff", "sin_elevation", "log_scene_mean", "log_clipped_share", "log_energy_share")

#: Pixels at least this clipped belong to a blob.
BLOB_CLIPPED = 0.5
#: Ring widths: ring 1 reaches ``max(RING_MIN_DEG, RING_RADIUS × r)`` beyond the blob
#: (``r`` its equal-area angular radius), ring 2 from there to 3× that.
RING_MIN_DEG = 1.0
RING_RADIUS = 0.5
#: Luminance floor of the log cues (clip level 1).
LOG_FLOOR = 1e-4
#: Unclipped edge pixels at least this bright (clip level 1) trace an iso-luminance
#: contour of the blob (:func:`small_circle_centre`); darker ones are an occluding edge.
CONTOUR_LUMINANCE = 0.5
#: A blob wider than this (a hemisphere) is the scene itself, not a light: nothing to scale it against.
MAX_BLOB_SR = 2.0 * math.pi
#: The prior is fitted on, and applied to, blobs holding at least this share of the photo's
#: measured energy; smaller ones (specular glints, a few pixels) keep their clipped measure.
MIN_MEASURED_SHARE = 1e-3


@dataclass(frozen=True)
class Blob:
    """A connected clipped area and its cues.

    ``mask_rows``/``mask_cols``: its pixels. ``direction``: unit vector of its core centre
    (the inside-distance-weighted centroid: the point deepest inside it). ``solid_angle_sr``,
    ``radius_deg`` (equal-area cap), ``elevation_deg``; ``irradiance``: its measured RGB
    ``Σ L Ω`` (a lower bound); ``cues``: :data:`FEATURES` values.
    """

    label: int
    rows: np.ndarray
    cols: np.ndarray
    direction: tuple[float, float, float]
    solid_angle_sr: float
    radius_deg: float
    elevation_deg: float
    irradiance: tuple[float, float, float]
    cues: dict[str, float] = field(default_factory=dict)
    #: centre of the small circle fitted to its bright (iso-luminance) edge, or None.
    contour_direction: tuple[float, float, float] | None = None
    #: whether any unclipped pixel lies in its first ring (else its ring cues are floors).
    surrounded: bool = True

    def feature_vector(self) -> np.ndarray:
        return np.array([self.cues[name] for name in FEATURES], dtype=np.float64)


def small_circle_centre(points: np.ndarray, weights: np.ndarray, *, min_points: int = 8) -> np.ndarray | None:
    """Centre of the small circle through unit vectors ``points`` ``(N, 3)``: the plane
    ``n · p = 1`` fitted by weighted least squares (a small circle of angular radius ``ρ``
    about ``c`` is the plane ``c · p = cos ρ``), ``c = n / |n|``. Returns None for fewer than
    ``min_points`` points, a degenerate fit or a circle wider than a hemisphere (``c · p`` ≤ 0
    on average). Domain: unit vectors, weights ≥ 0; range: a unit vector or None."""
    if points.shape[0] < min_points:
        return None
    sw = np.sqrt(np.asarray(weights, dtype=np.float64))[:, None]
    normal, *_ = np.linalg.lstsq(points * sw, sw[:, 0], rcond=None)
    norm = float(np.linalg.norm(normal))
    if not np.isfinite(norm) or norm <= 1.0:  # |n| = 1 / cos ρ ≥ 1 for any circle smaller than a hemisphere
        return None
    return normal / norm


def clipped_blobs(image: np.ndarray, clipped: np.ndarray, *, max_blobs: int = 32) -> list[Blob]:
    """The ``max_blobs`` clipped blobs of largest measured energy, with their cues.

    Blobs: 8-connected areas (joined across the seam and the poles) of pixels with
    ``clipped ≥ BLOB_CLIPPED``. Ring luminances are the solid-angle means of the unclipped
    pixels at an angular distance from the blob in ``(0, d1]`` and ``(d1, 3 d1]``,
    ``d1 = max(1°, r/2)``; the distance is the pixel distance on the equirect grid times
    ``π / H`` (exact vertically, an overestimate of ``1 / cos(el)`` horizontally).
    Domain: finite ``image`` ≥ 0, ``clipped`` in [0, 1]; an image without clipped pixels has
    no blobs.
    """
    import cv2

    from envlight.detect import CLIP_TOLERANCE, LUMA_REC709, label_regions, luminance

    h, w = clipped.shape
    mask = clipped >= BLOB_CLIPPED
    if not mask.any():
        return []
    labels, count = label_regions(mask)
    omega_rows = row_solid_angles(h, w)
    omega = np.broadcast_to(omega_rows[:, None], (h, w))
    luma = luminance(image).astype(np.float64)
    rgb = image.astype(np.float64)
    flat = labels.ravel()
    area = np.bincount(flat, weights=omega.ravel(), minlength=count + 1)[1:]
    flux = np.stack([np.bincount(flat, weights=(rgb[..., c] * omega).ravel(), minlength=count + 1)[1:] for c in range(3)], axis=1)
    energy = flux @ LUMA_REC709
    total = float(np.sum(luma * omega))
    scene_mean = total / (4.0 * np.pi)
    clipped_share = float(np.sum(clipped * omega)) / (4.0 * np.pi)
    order = np.argsort(-energy)[:max_blobs]
    pixel_angle = math.pi / h
    grid = direction_grid(h, w, np.float64)
    unclipped = clipped < BLOB_CLIPPED
    white = np.min(image, axis=2) >= CLIP_TOLERANCE
    blobs = []
    for index in order:
        label = int(index) + 1
        rows, cols = np.nonzero(labels == label)
        radius = math.degrees(math.acos(min(max(1.0 - area[index] / (2.0 * math.pi), -1.0), 1.0)))
        d1 = max(RING_MIN_DEG, RING_RADIUS * radius)
        reach = int(math.ceil(math.radians(3.0 * d1) / pixel_angle)) + 1
        top, bottom = max(int(rows.min()) - reach, 0), min(int(rows.max()) + reach + 1, h)
        # roll the strip so that the blob sits mid-image: no distance wraps through the seam
        centre_col = int(np.round(np.angle(np.mean(np.exp(2j * np.pi * (cols + 0.5) / w))) / (2 * np.pi) * w)) % w
        shift = w // 2 - centre_col
        strip = np.roll(labels[top:bottom] == label, shift, axis=1)
        outside = cv2.distanceTransform((~strip).astype(np.uint8), cv2.DIST_L2, 5) * pixel_angle
        # the core: where every channel is clipped (a sun's whitest aureole; in a clipped sky
        # the blue channel clips first, far from the sun), else the whole blob
        core = strip & np.roll(white[top:bottom], shift, axis=1)
        inside = cv2.distanceTransform((core if core.any() else strip).astype(np.uint8), cv2.DIST_L2, 5)
        strip_rows = np.arange(top, bottom)
        ring_luma = np.roll(luma[top:bottom], shift, axis=1)
        ring_ok = np.roll(unclipped[top:bottom], shift, axis=1)
        ring_omega = omega_rows[strip_rows][:, None]
        rings = []
        for low, high in ((0.0, math.radians(d1)), (math.radians(d1), math.radians(3.0 * d1))):
            ring = (outside > low) & (outside <= high) & ring_ok
            weight = ring * ring_omega
            wsum = float(np.sum(weight))
            rings.append(float(np.sum(ring_luma * weight)) / wsum if wsum > 0.0 else math.nan)
        ring1, ring2 = rings
        # the aureole's iso-luminance contour: unclipped pixels next to the blob whose
        # luminance stays high (sky continuing outside it, not an occluding edge)
        edge = (outside > 0.0) & (outside <= 1.5 * pixel_angle) & ring_ok & (ring_luma >= CONTOUR_LUMINANCE)
        edge_rows, edge_cols = np.nonzero(edge)
        contour_centre = small_circle_centre(grid[edge_rows + top, (edge_cols - shift) % w], omega_rows[edge_rows + top])
        # core centre: the centroid weighted by depth inside the blob (squared) and solid angle
        depth = np.roll(inside, -shift, axis=1)[rows - top, cols]
        weights = (depth.astype(np.float64) ** 2 + 1e-12) * omega_rows[rows]
        vector = np.sum(grid[rows, cols] * weights[:, None], axis=0)
        direction = vector / max(float(np.linalg.norm(vector)), 1e-300)
        _, elevation = direction_to_azimuth_elevation(direction)
        ring1_value = ring1 if math.isfinite(ring1) else LOG_FLOOR
        ring2_value = ring2 if math.isfinite(ring2) else ring1_value
        cues = {
            "log_solid_angle": math.log(max(float(area[index]), 1e-12)),
            "log_ring1": math.log(max(ring1_value, LOG_FLOOR)),
            "log_falloff": math.log(max(ring1_value, LOG_FLOOR) / max(ring2_value, LOG_FLOOR)),
            "sin_elevation": math.sin(float(elevation)),
            "log_scene_mean": math.log(max(scene_mean, LOG_FLOOR)),
            "log_clipped_share": math.log(max(clipped_share, 1e-8)),
            "log_energy_share": math.log(max(float(energy[index]) / max(total, 1e-300), 1e-12)),
        }
        if contour_centre is not None and float(np.dot(contour_centre, direction)) < math.cos(math.radians(max(radius, 1.0))):
            contour_centre = None  # a centre farther from the core than the blob's radius: not a disc's contour
        blobs.append(Blob(label=label, rows=rows, cols=cols, direction=tuple(float(c) for c in direction),  # type: ignore[arg-type]
                          contour_direction=None if contour_centre is None else tuple(float(c) for c in contour_centre),  # type: ignore[arg-type]
                          surrounded=math.isfinite(ring1),
                          solid_angle_sr=float(area[index]), radius_deg=radius, elevation_deg=math.degrees(float(elevation)),
                          irradiance=tuple(float(c) for c in flux[index]), cues=cues))  # type: ignore[arg-type]
    return blobs


@dataclass(frozen=True)
class Prior:
    """A fitted model of a clipped blob's log gain: ``log g = β₀ + Σ βᵢ cueᵢ`` over
    :data:`FEATURES`, with the held-out RMS of its log error ``sigma`` (the uncertainty)."""

    coefficients: tuple[float, ...]
    sigma: float
    provenance: str


#: Shipped prior. Provenance: ``benchmarks/clip_prior_fit.py`` on the 28 real scenes
#: (fixtures/corpus + ../shared/corpus-train) × the 8 captures of envlight.capture.CAPTURES,
#: blobs holding ≥ 1 % of their scene's true energy, energy-weighted least squares;
#: ``sigma``: the leave-one-scene-out RMS log error of the same fit.
PRIOR = Prior(
    coefficients=(-2.687, 1.32, -0.191, 0.3738, 0.136, -0.2717, -0.8054, -1.439),
    sigma=1.36,
    provenance="benchmarks/clip_prior_fit.py, 28 scenes x 8 captures, leave-one-scene-out sigma",
)

METHODS = ("prior", "none")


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
        ``sun_min_ring`` × the clip level (an aureole or bright sky, not a lamp in a dark
        room or a gap in foliage) and its core at or above this elevation; only the blob of
        largest estimated energy qualifies, and only if that energy is at least
        ``sun_min_share`` of the scene's estimated total.
    sun_min_falloff: and only if the luminance outside it falls off (the log ratio of its
        first to its second ring, ``log_falloff``, at least this): an aureole, not the flat
        surroundings of a lit wall.
    sun_core_deg: a sun's added energy goes into a disc of this angular radius (at least
        one pixel) at :func:`sun_centre`, so that detection sees a compact, hard-shadow
        source.
    max_blobs: only this many blobs (the most energetic) are estimated.
    """

    method: str = "prior"
    prior: Prior = PRIOR
    shrink: float = 0.0
    max_gain: float = 1e4
    range_sigmas: float = 2.0
    sun_min_gain: float = 3.0
    sun_min_ring: float = 0.25
    sun_min_elevation_deg: float = -3.0
    sun_min_share: float = 0.15
    sun_min_falloff: float = 0.1
    sun_core_deg: float = 0.5
    sun_disc_radius_deg: float = 10.0
    max_blobs: int = 32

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
        check_range("sun_core_deg", self.sun_core_deg, 0.0, 10.0, open_low=True)
        if len(self.prior.coefficients) != len(FEATURES) + 1:
            raise ParameterError(f"prior.coefficients must have {len(FEATURES) + 1} values; got {len(self.prior.coefficients)}")


@dataclass(frozen=True)
class Estimate:
    """One blob's estimate: ``kind`` "sun" or "clipped"; ``gain`` ``E / E_clip``;
    ``irradiance_range`` the luminance bounds ``[E_clip, E_high]``; ``cues`` what it used."""

    blob: Blob
    kind: str
    gain: float
    irradiance_range: tuple[float, float]
    cues: dict[str, float]


@dataclass(frozen=True)
class RecoverResult:
    """The estimated radiance ``image`` (``(H, W, 3) float32``), the ``estimates`` and a map
    ``(H, W) int32`` of which estimate (1-based; 0 = none) each pixel's energy came from."""

    image: np.ndarray
    estimates: tuple[Estimate, ...]
    owner: np.ndarray


def predicted_log_gain(blob: Blob, prior: Prior = PRIOR) -> float:
    """``log g = β₀ + Σ βᵢ cueᵢ`` (the prior's linear model of the log gain); range: real."""
    beta = np.asarray(prior.coefficients, dtype=np.float64)
    return float(beta[0] + blob.feature_vector() @ beta[1:])


def recover_clipped(image: np.ndarray, clipped: np.ndarray, params: RecoverParams = RecoverParams()) -> RecoverResult:
    """Estimate the radiance an LDR photo clipped off: each clipped blob
    (:func:`clipped_blobs`) gets the gain ``g = clip(exp(log g), 1, max_gain)`` of the prior
    (:func:`predicted_log_gain`). A blob's pixels become ``L (1 + (g − 1) f)``, ``f`` their
    clipped fraction — except a recognised sun (see :class:`RecoverParams`), whose excess
    energy ``(g − 1) E_clip`` goes, in the blob's colour, into a disc of ``sun_core_deg``
    at its core, its pixels kept. Energy: each blob's ``Σ L Ω`` becomes ``g E_clip`` (up to
    its partly clipped pixels). Domain: ``image`` ``(H, W, 3)`` finite ≥ 0 with clip level
    1, ``clipped`` ``(H, W)`` in [0, 1]; an image with nothing clipped is returned as is.
    """
    h, w = clipped.shape
    owner = np.zeros((h, w), dtype=np.int32)
    if params.method == "none":
        return RecoverResult(image=image, estimates=(), owner=owner)
    blobs = clipped_blobs(image, clipped, max_blobs=params.max_blobs)
    if not blobs:
        return RecoverResult(image=image, estimates=(), owner=owner)
    out = np.array(image, dtype=np.float32, copy=True)
    from envlight.detect import LUMA_REC709

    blobs = [b for b in blobs if math.exp(b.cues["log_energy_share"]) >= MIN_MEASURED_SHARE
             and b.solid_angle_sr <= MAX_BLOB_SR and b.surrounded]
    if not blobs:
        return RecoverResult(image=image, estimates=(), owner=owner)
    gains = [min(max(math.exp(min(predicted_log_gain(b, params.prior) - params.shrink, 50.0)), 1.0), params.max_gain) for b in blobs]
    measured = [float(np.dot(b.irradiance, LUMA_REC709)) for b in blobs]
    total = sum(m / math.exp(b.cues["log_energy_share"]) for m, b in zip(measured[:1], blobs[:1], strict=True))
    total += sum((g - 1.0) * m for g, m in zip(gains, measured, strict=True))
    energy = [g * m for g, m in zip(gains, measured, strict=True)]
    sun_index = None
    for i in np.argsort(energy)[::-1]:
        b = blobs[int(i)]
        ring = math.exp(b.cues["log_ring1"])
        if (gains[i] >= params.sun_min_gain and ring >= params.sun_min_ring and b.elevation_deg >= params.sun_min_elevation_deg
                and energy[i] >= params.sun_min_share * total and b.cues["log_falloff"] >= params.sun_min_falloff):
            sun_index = int(i)
        break  # only the most energetic blob can be the sun
    omega_rows = row_solid_angles(h, w)
    estimates = []
    for i, (blob, gain) in enumerate(zip(blobs, gains, strict=True)):
        measured = float(np.dot(blob.irradiance, LUMA_REC709))
        log_gain = math.log(gain)
        high = measured * min(math.exp(log_gain + params.range_sigmas * params.prior.sigma), params.max_gain)
        cues = dict(blob.cues)
        kind = "sun" if i == sun_index else "clipped"
        if kind == "sun":
            rows, cols = _core_disc(sun_centre(blob), params.sun_core_deg, h, w)
            core_omega = float(np.sum(omega_rows[rows]))
            share = min(1.0, (params.sun_disc_radius_deg / max(blob.radius_deg, 1e-9)) ** 2)
            excess = (gain - 1.0) * np.asarray(blob.irradiance, dtype=np.float64)
            f = clipped[blob.rows, blob.cols][:, None]
            out[blob.rows, blob.cols] *= (1.0 + (gain - 1.0) * (1.0 - share) * f).astype(np.float32)
            out[rows, cols] += (share * excess / max(core_omega, 1e-300)).astype(np.float32)
            owner[rows, cols] = i + 1
        else:
            f = clipped[blob.rows, blob.cols][:, None]
            out[blob.rows, blob.cols] *= (1.0 + (gain - 1.0) * f).astype(np.float32)
        owner[blob.rows, blob.cols] = np.where(owner[blob.rows, blob.cols] == 0, i + 1, owner[blob.rows, blob.cols])
        estimates.append(Estimate(blob=blob, kind=kind, gain=gain, irradiance_range=(measured, max(high, measured * gain)), cues=cues))
    return RecoverResult(image=out, estimates=tuple(estimates), owner=owner)


def sun_centre(blob: Blob) -> tuple[float, float, float]:
    """Where a sun blob's sun is: the centre of the small circle through its bright edge (the
    aureole's iso-luminance contour; an occluder's dark edge — the horizon, a roof — is left
    out, so a disc cut by one keeps its centre), else, without enough edge, its core (the
    depth-weighted centroid)."""
    return blob.contour_direction if blob.contour_direction is not None else blob.direction


def _core_disc(direction: tuple[float, float, float], radius_deg: float, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixels whose centres lie within ``radius_deg`` of ``direction`` (at least the one
    pixel containing it)."""
    from envlight.frame import cone_cosines, direction_to_pixel

    rows, cols, cosine = cone_cosines(np.asarray(direction), math.radians(radius_deg), height, width)
    inside = cosine >= math.cos(math.radians(radius_deg))
    if inside.any():
        r, c = np.nonzero(inside)
        return rows[r], cols[c]
    u, v = direction_to_pixel(np.asarray(direction), width, height)
    return np.array([min(int(v), height - 1)]), np.array([min(int(u), width - 1)])


def annotate_lights(lights: list[Light], labels: np.ndarray, recovered: RecoverResult, measured_luma: np.ndarray) -> list[Light]:
    """Mark the lights (regions ``labels``, detected on ``recovered.image``) that hold
    estimated energy: ``irradiance_source`` "estimated", ``irradiance_range`` ``(low, high)``
    in luminance (low: ``Σ Y Ω`` of the photo's own pixels, the clipped measure — for a sun's
    light, its whole blob's, at most the estimate; high: low plus the added energy scaled to
    the estimate's upper bound), the dominant estimate's
    ``cues`` (its gain among them) and ``kind`` "sun" for a recognised sun's light.
    ``measured_luma``: ``(H, W)`` luminance of the image before recovery."""
    from dataclasses import replace

    from envlight.detect import luminance

    h, w = labels.shape
    omega = row_solid_angles(h, w)[:, None]
    added = (luminance(recovered.image).astype(np.float64) - measured_luma) * omega
    flat = labels.ravel()
    count = len(lights) and int(labels.max())
    low = np.bincount(flat, weights=(measured_luma * omega).ravel(), minlength=count + 1)
    owners = len(recovered.estimates) + 1
    share = np.bincount(flat * owners + recovered.owner.ravel(), weights=added.ravel(), minlength=(count + 1) * owners).reshape(count + 1, owners)
    out = []
    for light in lights:
        by_owner = share[light.label, 1:]
        if not by_owner.size or not float(np.max(by_owner)) > 0.0:
            out.append(light)
            continue
        estimate = recovered.estimates[int(np.argmax(by_owner))]
        value = light.irradiance_luminance
        measured = float(low[light.label])
        if estimate.kind == "sun":  # the sun's light stands for its whole blob: the blob's clipped measure
            measured = min(max(measured, estimate.irradiance_range[0]), value)
        low_e, high_e = estimate.irradiance_range
        spread = (high_e - low_e) / max(estimate.gain * low_e - low_e, 1e-300) if estimate.gain > 1.0 else 1.0
        high = measured + (value - measured) * max(spread, 1.0)
        cues = {name: round(value, 4) for name, value in estimate.cues.items()}
        cues["gain"] = round(estimate.gain, 4)
        out.append(replace(light, irradiance_source="estimated", kind="sun" if estimate.kind == "sun" else light.kind,
                           irradiance_range=(measured, high), cues=cues))
    return out
