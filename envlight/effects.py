"""Adaptive rig: simulate only the effects a scene calls for.

The thesis always emits up to 8 shadow-casting lights (§4.4) and notes (§7.2) that 8 lights
already slow the renderer and that glossy floor reflections of lamps come out as false
lights. :func:`decide_effects` takes a detection's ``lights.json`` document and the panorama
it came from and decides, from measured quantities, what a renderer must simulate:

* ``suppressed_reflections`` — a light directly below a brighter one (same azimuth within
  ``reflection_azimuth_tol_deg``, mirrored elevation within ``reflection_elevation_tol_deg``,
  not touching it) is a floor reflection (thesis §7.2): it is folded into the ambient SH.
* ``merges`` — two lights closer than their angular size (separation
  ``< merge_factor · (r_a + r_b)``) become one light with the summed irradiance and the
  irradiance-weighted direction.
* ``direct_lights`` — a light whose folding into the SH raises the diffuse-irradiance error
  by less than ``max_step_increase`` is folded (energy kept: ``c_i += E · Y_i(d)``), never
  dropped. Merges obey the same limit, and the total rise is capped by
  ``max_total_increase``. The shadow-casting key light is never folded.
* ``fit`` — once the lights are chosen, the kept lights' intensities (one gain each, colour
  kept) and the SH are fitted by least squares to the panorama's diffuse irradiance
  (:func:`fit_rig`), when that irradiance is the scene's: HDR input with no saturated pixel
  and only measured lights.
* ``shadows`` — ``hard`` | ``soft`` | ``none`` from the key light's share of the irradiance
  on a surface facing it and the penumbra a sphere would cast (from its energy-weighted
  radius, :func:`effective_radius_deg`).
* ``ambient`` — ``constant`` | ``sh2``: whether the SH's directional bands matter.
* ``specular`` / ``reflections`` — whether the lights make visible glossy highlights, and
  whether a cubemap is worth shipping (dynamic range and contrast of the environment).

The diffuse-irradiance error is the one of :mod:`envlight.evaluate`: scale-invariant
relative RMSE of the rig's irradiance against the brute-force irradiance of the panorama
itself, over Fibonacci normals. Every decision carries a ``reason`` and its numbers; the
thresholds were chosen on the corpus in ``fixtures/corpus`` (docs/effects.md).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from envlight.ambient import SH_BAND_FACTORS, sh_basis, sh_irradiance
from envlight.detect import NOT_COMPUTED
from envlight.errors import ParameterError, check_choice, check_range
from envlight.evaluate import (
    TRUTH_WIDTH,
    brute_force_irradiance,
    downsample_truth,
    fibonacci_normals,
    irradiance_quadrature,
    relative_rmse,
    rig_irradiance,
)
from envlight.frame import (
    LUMA_REC709,
    angular_distance_deg,
    as_radiance,
    cone_cosines,
    direction_to_azimuth_elevation,
    direction_to_pixel,
    row_solid_angles,
)

RIGS = ("adaptive", "full")


@dataclass(frozen=True)
class EffectsParams:
    """Thresholds of :func:`decide_effects` (recorded in ``effects.params``).

    normals, truth_width: the evaluation grid — Fibonacci normals and the width the
        panorama is area-downsampled to for brute-force irradiance.
    max_step_increase: a fold or merge is applied only if it raises the diffuse error
        (scale-invariant relative RMSE, :func:`envlight.evaluate.relative_rmse`) by at most
        this much (absolute, 0.006 = 0.6 percentage points).
    max_total_increase: cap on the summed rise over all folds and merges of one scene.
    merge_factor: lights merge when closer than ``merge_factor · (r_a + r_b)`` (angular radii).
    reflection_azimuth_tol_deg, reflection_elevation_tol_deg: a light below the horizon is a
        floor reflection of a brighter light above it when their azimuths differ by at most
        the first and its elevation mirrors the other's within the second.
    reflection_min_elevation_deg: the source must be at least this far above the horizon
        (and the reflection this far below it).
    reflection_max_ratio: a reflection carries at most this fraction of its source's
        irradiance (a glossy floor reflects well below 100 % except at grazing angles).
    reflection_gap: between a source and its reflection the panorama must be darker than
        this fraction of the reflection's mean radiance (the floor edge), else the two are
        parts of one source crossing the horizon.
    hard_max_radius_deg, hard_min_share: a key light at most this large (energy-weighted
        angular radius, :func:`effective_radius_deg`) carrying at least this share of the
        irradiance on a surface facing it casts hard shadows.
    soft_max_radius_deg, soft_min_share: otherwise, up to this size and from this share on,
        soft shadows; beyond it the penumbra swallows the shadow (none).
    ambient_min_directional: below this directional fraction of the SH irradiance the
        ambient is a constant.
    cubemap_min_contrast_stops: a cubemap is worth shipping when the environment's log2
        luminance varies (solid-angle weighted std) by at least this many stops.
    specular_min_peak_stops: a light makes a visible glossy highlight when its peak
        radiance exceeds the environment's mean luminance by at least this many stops.
    fit: fit the adaptive rig's light gains and SH to the panorama's diffuse irradiance
        (:func:`fit_rig`) where it is the scene's (HDR, nothing saturated, measured lights).
    fit_truth_width: the width of the brute-force truth the fit uses (its own, finer than
        ``truth_width``: at 256 columns a sun of a few pixels is spread, and the fitted
        gain with it; 512 measured as good as 1024 on the corpus, docs/effects.md).
    fit_gain_range: bounds of each light's gain in the fit: a light more than ``4×`` off
        its region's measured energy would no longer be that light (the corpus fits give
        0.82–2.14).
    """

    normals: int = 400
    truth_width: int = TRUTH_WIDTH
    max_step_increase: float = 0.006
    max_total_increase: float = 0.008
    merge_factor: float = 1.5
    reflection_azimuth_tol_deg: float = 5.0
    reflection_elevation_tol_deg: float = 10.0
    reflection_min_elevation_deg: float = 2.0
    reflection_max_ratio: float = 0.8
    reflection_gap: float = 0.5
    hard_max_radius_deg: float = 2.0
    hard_min_share: float = 0.03
    soft_max_radius_deg: float = 8.0
    soft_min_share: float = 0.4
    ambient_min_directional: float = 0.05
    cubemap_min_contrast_stops: float = 0.5
    specular_min_peak_stops: float = 3.0
    fit: bool = True
    fit_gain_range: tuple[float, float] = (0.25, 4.0)
    fit_truth_width: int = 512

    def __post_init__(self) -> None:
        if not isinstance(self.normals, int) or self.normals < 16:
            raise ParameterError(f"normals={self.normals!r} must be an integer >= 16")
        for name in ("truth_width", "fit_truth_width"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 8:
                raise ParameterError(f"{name}={value!r} must be an integer >= 8")
        for name in ("max_step_increase", "max_total_increase", "merge_factor", "reflection_azimuth_tol_deg",
                     "reflection_elevation_tol_deg", "reflection_min_elevation_deg", "reflection_max_ratio", "reflection_gap", "ambient_min_directional",
                     "cubemap_min_contrast_stops", "specular_min_peak_stops"):
            check_range(name, getattr(self, name), 0.0)
        for name in ("hard_max_radius_deg", "soft_max_radius_deg"):
            check_range(name, getattr(self, name), 0.0, 180.0)
        for name in ("hard_min_share", "soft_min_share"):
            check_range(name, getattr(self, name), 0.0, 1.0)
        low, high = self.fit_gain_range
        if not (0.0 < low <= 1.0 <= high < math.inf):
            raise ParameterError(f"fit_gain_range={self.fit_gain_range!r} must be (low, high) with 0 < low <= 1 <= high < inf")


@dataclass(frozen=True)
class Effects:
    """What :func:`decide_effects` decided: the rig's lights and SH, and the ``effects`` block."""

    lights: tuple[dict[str, Any], ...]
    sh: np.ndarray  # (9, 3) radiance SH with the folded lights added
    block: dict[str, Any]


@dataclass
class _Light:
    """A light being simplified: its contract record and the full-rig lights it stands for."""

    record: dict[str, Any]
    sources: tuple[int, ...]

    @property
    def direction(self) -> np.ndarray:
        return np.asarray(self.record["direction"], dtype=np.float64)

    @property
    def irradiance(self) -> np.ndarray:
        return np.asarray(self.record["irradiance"], dtype=np.float64)

    @property
    def luminance(self) -> float:
        return float(self.irradiance @ LUMA_REC709)

    @property
    def measured_luminance(self) -> float:
        """Luminance of the irradiance the region measured (``irradiance_measured`` of a
        fitted light, else ``irradiance``)."""
        if self.record.get("irradiance_source") == "fitted":
            return float(np.asarray(self.record["irradiance_measured"], dtype=np.float64) @ LUMA_REC709)
        return self.luminance

    @property
    def radius(self) -> float:
        return float(self.record.get("angular_radius_deg", 0.0))


# --------------------------------------------------------------------------- measures


def fold_into_sh(sh: np.ndarray, direction: np.ndarray, irradiance: np.ndarray) -> np.ndarray:
    """SH of the ambient with a directional light folded in: ``c_i += E · Y_i(d)``.

    A light of irradiance ``E`` (radiance integrated over its small solid angle) from unit
    direction ``d`` is a delta of radiance, whose projection ``c_i = ∫ L Y_i dω`` is
    ``E · Y_i(d)`` (Ramamoorthi & Hanrahan 2001, eq. 7 with a delta ``L``). Energy kept:
    ``c_0`` grows by ``E · Y_0`` exactly. ``sh`` ``(9, 3)``, returns a new ``(9, 3)``.
    """
    return np.asarray(sh, dtype=np.float64) + np.outer(sh_basis(np.asarray(direction, dtype=np.float64)), irradiance)


def merge_into_sh(sh: np.ndarray, pair: list[Any], merged: Any) -> np.ndarray:
    """SH of the ambient when the lights ``pair`` become the one light ``merged``:
    ``c_i += Σ_pair E_k Y_i(d_k) − E_m Y_i(d_m)`` (:func:`fold_into_sh` of the pair, minus
    the merged light; each term the projection of a delta of radiance, Ramamoorthi & Hanrahan
    2001 eq. 7). The rig's irradiance then keeps the pair's bands l ≤ 2 exactly — the
    merged light only moves the energy the order-2 SH cannot hold — and ``c_0`` is unchanged
    (``E_m = Σ E_k`` to the records' rounding). ``pair``, ``merged``: objects with ``direction``
    and ``irradiance``."""
    for light in pair:
        sh = fold_into_sh(sh, light.direction, light.irradiance)
    return fold_into_sh(sh, merged.direction, -np.asarray(merged.irradiance, dtype=np.float64))


def merge_direction(directions: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Irradiance-weighted mean direction ``Σ w_i d_i / |Σ w_i d_i|`` of unit ``directions``.

    ``directions`` ``(n, 3)``, ``weights`` ``(n,)`` ≥ 0 (luminance of each irradiance); if
    the weighted sum vanishes (opposite lights) the heaviest light's direction is kept.
    """
    directions = np.asarray(directions, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    vector = (weights[:, None] * directions).sum(axis=0)
    norm = float(np.linalg.norm(vector))
    if not norm > 1e-12:
        return directions[int(np.argmax(weights))]
    return vector / norm


def penumbra_ratio(angular_radius_deg: float) -> float:
    """Penumbra width a sphere casts, as a fraction of the sphere's diameter, one diameter
    behind it: ``p = 2 tan r`` for a source of angular radius ``r`` (similar triangles: a
    source of angular diameter ``2r`` blurs every shadow edge over ``2 D tan r`` at distance
    ``D``). ``r`` in [0, 90) degrees; ``p`` ≥ 0 (0 = a point source's sharp edge)."""
    return 2.0 * math.tan(math.radians(min(max(angular_radius_deg, 0.0), 89.9)))


def effective_radius_deg(pixels: np.ndarray, direction: np.ndarray, radius_deg: float) -> float:
    """Energy-weighted angular radius of the source around unit ``direction``, in degrees.

    ``r_eff = √2 · a_50``, where ``a_50`` is the angle from ``direction`` within which half of
    the background-subtracted energy ``Σ max(Y − Y_bg, 0) Ω`` inside the light's cone
    (``radius_deg``, at least 1.5 pixels) lies; ``Y_bg`` is the median luminance of the ring
    out to ``1.5 · radius_deg + 1°``. A uniform disc of radius ``r`` gives ``r`` (its energy
    grows as ``a²``, half at ``r/√2``); a sun with a faint aureole gives its core's radius,
    which is what sets its penumbra. ``pixels`` ``(H, W, 3)`` linear equirect. Falls back to
    ``radius_deg`` when the cone holds no energy above the background.
    """
    pixels = np.asarray(pixels)
    h, w = pixels.shape[:2]
    direction = np.asarray(direction, dtype=np.float64)
    pixel_deg = 180.0 / h
    radius = max(float(radius_deg), 1.5 * pixel_deg)
    outer = 1.5 * radius + 1.0
    rows, cols, cosine = cone_cosines(direction, math.radians(outer), h, w)
    if rows.size == 0:
        return float(radius_deg)
    # angles compared and ordered through their cosines (arccos is decreasing): one arccos
    luma = (np.asarray(pixels[np.ix_(rows, cols)], dtype=np.float32) @ LUMA_REC709.astype(np.float32)).astype(np.float64)
    cos_inner, cos_outer = math.cos(math.radians(radius)), math.cos(math.radians(outer))
    inside = cosine >= cos_inner
    ring = (cosine < cos_inner) & (cosine >= cos_outer)
    background = float(np.median(luma[ring])) if ring.any() else 0.0
    omega = np.broadcast_to(row_solid_angles(h, w)[rows][:, None], cosine.shape)
    energy = np.maximum(luma[inside] - background, 0.0) * omega[inside]
    if not energy.size or not float(np.sum(energy)) > 0.0:
        return float(radius_deg)
    closest_first = np.argsort(-cosine[inside], kind="stable")
    cumulative = np.cumsum(energy[closest_first])
    nearest = cosine[inside][closest_first][min(int(np.searchsorted(cumulative, 0.5 * cumulative[-1])), closest_first.size - 1)]
    half = math.degrees(math.acos(min(max(float(nearest), -1.0), 1.0)))
    return float(min(math.sqrt(2.0) * half, radius_deg if radius_deg > 0 else math.sqrt(2.0) * half))


def sh_directional_fraction(sh: np.ndarray, normals: np.ndarray) -> float:
    """How much of the SH irradiance varies with direction: ``RMS(E − E_0) / RMS(E)``.

    ``E(n)`` is the order-2 SH irradiance (Ramamoorthi & Hanrahan 2001, eq. 8) in
    luminance over ``normals`` and ``E_0 = A_0 c_0 Y_0`` its constant band. Range [0, ∞);
    0 for a constant environment; 0 if the SH irradiance is zero everywhere.
    """
    sh = np.asarray(sh, dtype=np.float64)
    full = sh_irradiance(sh, normals) @ LUMA_REC709
    constant = float(SH_BAND_FACTORS[0] * sh_basis(np.array([0.0, 1.0, 0.0]))[0] * (sh[0] @ LUMA_REC709))
    norm = float(np.sqrt(np.mean(full * full)))
    if norm == 0.0:
        return 0.0
    return float(np.sqrt(np.mean((full - constant) ** 2))) / norm


def log_luminance_stats(pixels: np.ndarray) -> tuple[float, float]:
    """Solid-angle-weighted statistics of ``log2`` luminance of an equirect ``(H, W, 3)`` map.

    Returns ``(contrast_stops, dynamic_range_stops)``: the weighted standard deviation of
    ``log2 Y`` and ``log2(Y_99 / Y_1)`` between the weighted 1st and 99th percentiles.
    Luminance is floored at 1e-6 of the mean (an all-black map gives (0, 0)).
    """
    luma = np.asarray(pixels, dtype=np.float64) @ LUMA_REC709
    h, w = luma.shape
    omega = np.broadcast_to(row_solid_angles(h, w)[:, None], (h, w)).ravel()
    values = luma.ravel()
    mean = float(np.sum(values * omega) / np.sum(omega))
    if not mean > 0.0:
        return 0.0, 0.0
    logs = np.log2(np.maximum(values, mean * 1e-6))
    weights = omega / np.sum(omega)
    mu = float(np.sum(weights * logs))
    contrast_stops = float(np.sqrt(np.sum(weights * (logs - mu) ** 2)))
    order = np.argsort(logs)
    cumulative = np.cumsum(weights[order])
    low = logs[order][min(int(np.searchsorted(cumulative, 0.01)), logs.size - 1)]
    high = logs[order][min(int(np.searchsorted(cumulative, 0.99)), logs.size - 1)]
    return contrast_stops, float(high - low)


# --------------------------------------------------------------------------- decisions


def fit_rig(
    directions: np.ndarray,
    irradiance: np.ndarray,
    normals: np.ndarray,
    truth: np.ndarray,
    gain_range: tuple[float, float] = (0.25, 4.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares light gains and SH for a rig's diffuse irradiance to match ``truth``.

    Model (Ramamoorthi & Hanrahan 2001, eq. 8 for the SH term):
    ``E(n) = Σ_k g_k E_k max(0, n · d_k) + Σ_i A_l(i) c_i Y_i(n)``, linear in the gains
    ``g_k`` (one per light, shared by the three channels, so each light keeps its colour)
    and the 27 SH coefficients ``c``. Minimises ``Σ_n Σ_rgb (E(n) − truth(n))²`` with every
    ``g_k`` in ``gain_range``: unconstrained least squares, then the worst gain outside the
    range is fixed at its bound and the rest solved again (an active set; at most one pass
    per light).

    ``directions`` ``(K, 3)`` unit, ``irradiance`` ``(K, 3)`` (finite, ≥ 0; K may be 0),
    ``normals`` ``(N, 3)`` unit, ``truth`` ``(N, 3)`` finite irradiance at them (N ≥ 9 + K
    for a determined fit). Returns ``(gains (K,), sh (9, 3))`` float64.
    """
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    irradiance = np.asarray(irradiance, dtype=np.float64).reshape(-1, 3)
    normals = np.asarray(normals, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    if not (np.all(np.isfinite(irradiance)) and np.all(np.isfinite(truth))):
        raise ParameterError("fit_rig needs finite irradiance and truth")
    count, n = directions.shape[0], normals.shape[0]
    basis = sh_basis(normals) * SH_BAND_FACTORS  # (N, 9)
    lobes = np.maximum(normals @ directions.T, 0.0)  # (N, K)
    low, high = gain_range
    gains = np.ones(count)
    fixed = np.zeros(count, dtype=bool)
    for _ in range(count + 1):
        free = np.flatnonzero(~fixed)
        rows, rhs = [], []
        for c in range(3):
            sh_block = np.zeros((n, 27))
            sh_block[:, 9 * c : 9 * c + 9] = basis
            rows.append(np.hstack([sh_block, lobes[:, free] * irradiance[free, c]]))
            rhs.append(truth[:, c] - lobes[:, fixed] @ (gains[fixed] * irradiance[fixed, c]))
        solution = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
        sh = solution[:27].reshape(3, 9).T
        gains[free] = solution[27:]
        outside = np.maximum(low - gains[free], gains[free] - high)
        if free.size == 0 or outside.max() <= 0.0:
            break
        worst = free[int(np.argmax(outside))]
        gains[worst] = min(max(gains[worst], low), high)
        fixed[worst] = True
    return gains, sh


def _fit_eligible(document: dict[str, Any], lights: list[_Light]) -> tuple[bool, str]:
    """Whether the panorama's irradiance is the scene's, so that fitting the rig to it helps."""
    record = document.get("input", {})
    if record.get("kind") != "hdr":
        return False, "LDR input: clipped and tone-curved pixels are not the scene's irradiance"
    if record.get("made_by") == "pseudo-hdr":
        return False, "a pseudo-HDR of one LDR photo (thesis 4.4): its clipped pixels are not the scene's"
    if record.get("clipped_value") is not None:
        return False, "a merged bracket with pixels clipped in every frame: their radiance is a lower bound"
    if (document.get("metadata") or {}).get("crop") is not None:
        return False, "a partial panorama: its unknown area is not the scene's irradiance"
    estimated = [light for light in lights if light.record.get("irradiance_source", "measured") != "measured"]
    if estimated:
        return False, f"{len(estimated)} light(s) carry an estimated irradiance the pixels do not hold (sky model, clip prior)"
    if any(float(light.record.get("clipped_fraction", 0.0)) > 0.0 for light in lights):
        return False, "a light is clipped: its pixels are a lower bound"
    return True, ""


def _round(value: float, digits: int = 4) -> float:
    from envlight.rig import round_sig

    return round_sig(value, digits)


def _rig(lights: list[_Light], sh: np.ndarray) -> dict[str, Any]:
    return {"ambient": {"sh": sh}, "lights": [light.record for light in lights]}


def prepare_scoring(pixels: np.ndarray, params: EffectsParams = EffectsParams()) -> Scorer:
    """The adaptive step's truth for ``pixels`` (the 400-normal brute-force irradiance at
    ``params.truth_width`` columns), to hand to :func:`decide_effects` as ``scoring`` when it
    can be computed ahead, e.g. beside detection (it needs no detection result). It is used
    only for this very array object and these ``params``."""
    return Scorer(as_radiance(pixels), params, source=pixels)


class Scorer:
    """Diffuse-irradiance error of a rig against the panorama's brute-force irradiance."""

    def __init__(self, pixels: np.ndarray, params: EffectsParams, *, source: Any = None) -> None:
        self.pixels, self.params, self.source = pixels, params, source
        # The evaluation grid turns with the content: the panorama is rolled so that its
        # brightest column (largest column sum of luminance; rolling permutes the sums
        # exactly) comes first, and the Fibonacci normals are turned by the same angle. So
        # rolling the input by k columns gives the very same truth and the same error for
        # every rig turned with it: the adaptive rig's decisions do not depend on where the
        # seam is (the rotation property of tests/test_properties.py), where a fixed grid flipped folds and merges.
        pixels = np.asarray(pixels, dtype=np.float32)
        width = pixels.shape[1]
        columns = np.sum(pixels @ LUMA_REC709.astype(np.float32), axis=0, dtype=np.float64)
        shift = int(np.argmax(columns)) if columns.size and np.all(np.isfinite(columns)) else 0
        self.turn = 2.0 * math.pi * shift / width
        canonical = fibonacci_normals(params.normals)
        self.normals = _turn_about_y(canonical, self.turn)
        self.small = downsample_truth(np.roll(pixels, -shift, axis=1), params.truth_width)
        self.quadrature = irradiance_quadrature(self.small)
        self.truth = brute_force_irradiance(self.small, canonical, quadrature=self.quadrature)

    def error(self, lights: list[_Light], sh: np.ndarray) -> float:
        return relative_rmse(rig_irradiance(_rig(lights, sh), self.normals), self.truth)

    def irradiance_at(self, direction: np.ndarray) -> float:
        """Luminance irradiance of the panorama on a surface facing ``direction``."""
        local = _turn_about_y(np.asarray(direction, dtype=np.float64)[None, :], -self.turn)
        return float((brute_force_irradiance(self.small, local, quadrature=self.quadrature) @ LUMA_REC709)[0])


def _turn_about_y(directions: np.ndarray, angle: float) -> np.ndarray:
    """Directions ``(N, 3)`` turned about the vertical by ``angle`` radians of azimuth
    (envlight-v1: azimuth φ -> φ + angle, i.e. ``x' = x cos a − z sin a``, ``z' = z cos a + x sin a``)."""
    c, s = math.cos(angle), math.sin(angle)
    x, y, z = directions[:, 0], directions[:, 1], directions[:, 2]
    return np.stack([x * c - z * s, y, z * c + x * s], axis=1)


def _merged_record(a: dict[str, Any], b: dict[str, Any], document: dict[str, Any], *, cct: bool = True) -> dict[str, Any]:
    """The contract record of lights ``a`` and ``b`` merged: summed irradiance and solid
    angle, irradiance-weighted direction, bounding-cone angular radius, colour = summed
    irradiance / summed solid angle (CCT recomputed; ``cct=False`` leaves it null, for a
    candidate that is only scored), brightest peak, the brighter light's eq 4.9 intensity,
    solid-angle-weighted clipped fraction."""
    from envlight.cct import correlated_colour_temperature
    from envlight.rig import round_sig

    da, db = np.asarray(a["direction"], dtype=np.float64), np.asarray(b["direction"], dtype=np.float64)
    ea, eb = np.asarray(a["irradiance"], dtype=np.float64), np.asarray(b["irradiance"], dtype=np.float64)
    wa, wb = max(float(ea @ LUMA_REC709), 0.0), max(float(eb @ LUMA_REC709), 0.0)
    direction = merge_direction(np.stack([da, db]), np.array([wa, wb]))
    azimuth, elevation = direction_to_azimuth_elevation(direction)
    width = int(document.get("input", {}).get("width", 2))
    height = int(document.get("input", {}).get("height", 1))
    u, v = direction_to_pixel(direction, width, height)
    irradiance = ea + eb
    area = float(a.get("solid_angle_sr", 0.0)) + float(b.get("solid_angle_sr", 0.0))
    colour = irradiance / area if area > 0.0 else irradiance
    radius = max(float(angular_distance_deg(direction, da)) + float(a.get("angular_radius_deg", 0.0)),
                 float(angular_distance_deg(direction, db)) + float(b.get("angular_radius_deg", 0.0)))
    peak_a, peak_b = (np.asarray(x.get("peak_radiance", [0, 0, 0]), dtype=np.float64) for x in (a, b))
    peak = peak_a if peak_a @ LUMA_REC709 >= peak_b @ LUMA_REC709 else peak_b
    brighter = a if wa >= wb else b
    method = str(document.get("params", {}).get("cct_method", "ohno2013"))
    cct = correlated_colour_temperature(colour, method=method) if cct else NOT_COMPUTED
    sa, sb = float(a.get("solid_angle_sr", 0.0)), float(b.get("solid_angle_sr", 0.0))
    clipped = (sa * float(a.get("clipped_fraction", 0.0)) + sb * float(b.get("clipped_fraction", 0.0))) / area if area > 0 else 0.0

    def vec(x: np.ndarray) -> list[float]:
        return [round_sig(float(c)) for c in x]

    record: dict[str, Any] = {
        "direction": vec(direction),
        "azimuth_deg": round_sig(float(np.degrees(azimuth))),
        "elevation_deg": round_sig(float(np.degrees(elevation))),
        "pixel": [round_sig(float(u), 6), round_sig(float(v), 6)],
        "color_rgb": vec(colour),
        "cct_kelvin": None if cct.kelvin is None else round_sig(cct.kelvin, 5),
        "duv": None if cct.duv is None else round_sig(cct.duv, 4),
        "irradiance": vec(irradiance),
        "intensity_thesis": brighter.get("intensity_thesis", 0.0),
        "solid_angle_sr": round_sig(area),
        "angular_radius_deg": round_sig(min(radius, 180.0)),
        "peak_radiance": vec(peak),
        "clipped_fraction": round_sig(float(np.clip(clipped, 0.0, 1.0)), 4),
    }
    if cct.reason is not None:
        record["cct_reason"] = cct.reason
    for sun in (a, b):  # the sun keeps its solar-position direction and labels (envlight.sun)
        if sun.get("kind") == "sun":
            for key in ("direction", "azimuth_deg", "elevation_deg", "pixel"):
                record[key] = sun[key]
            record.update({key: value for key, value in sun.items() if key not in record})
    return record


def _merged_rig(lights: list[_Light], i: int, j: int, document: dict[str, Any], *, cct: bool = True) -> tuple[_Light, list[_Light]]:
    """Lights ``i`` and ``j`` merged (:func:`_merged_record`), and the rig with the merged
    light in their place (last)."""
    a, b = lights[i], lights[j]
    merged = _Light(_merged_record(a.record, b.record, document, cct=cct), tuple(sorted(a.sources + b.sources)))
    return merged, [light for k, light in enumerate(lights) if k not in (i, j)] + [merged]


def _shadow_mode(radius: float, share: float, params: EffectsParams) -> tuple[str, str]:
    """(mode, reason) for a key light of energy-weighted angular ``radius``
    (:func:`effective_radius_deg`) carrying ``share`` of the facing irradiance."""
    p = penumbra_ratio(radius)
    numbers = (f"energy-weighted radius {radius:.2f}° (penumbra {p:.3f} of a sphere's diameter), "
               f"share {share:.3f} of the irradiance facing it")
    if radius <= params.hard_max_radius_deg and share >= params.hard_min_share:
        return "hard", (f"compact key light: {numbers}; radius <= {params.hard_max_radius_deg}° "
                        f"and share >= {params.hard_min_share}: a sharp shadow edge is visible")
    if radius <= params.soft_max_radius_deg and share >= params.soft_min_share:
        return "soft", (f"extended key light: {numbers}; radius <= {params.soft_max_radius_deg}° "
                        f"and share >= {params.soft_min_share}: a blurred shadow is visible")
    if radius > params.soft_max_radius_deg:
        return "none", f"key light too broad: {numbers}; radius > {params.soft_max_radius_deg}°: the penumbra swallows the shadow"
    limit = params.hard_min_share if radius <= params.hard_max_radius_deg else params.soft_min_share
    return "none", f"key light too weak: {numbers}; share < {limit}: the shadow would be invisible"


def _elevation_deg(light: _Light) -> float:
    return math.degrees(float(direction_to_azimuth_elevation(light.direction)[1]))


def _is_reflection(low: _Light, high: _Light, params: EffectsParams, pixels: np.ndarray) -> tuple[bool, float, float]:
    """Whether ``low`` is a floor reflection of ``high``: apart (farther than the sum of their
    angular radii), same azimuth, mirrored elevation, dimmer (≤ ``reflection_max_ratio``),
    and a dark gap between them (the panorama at the midpoint below ``reflection_gap`` × the
    reflection's mean radiance). Returns (verdict, Δazimuth, mirror error)."""
    (az_low, el_low), (az_high, el_high) = (
        (math.degrees(float(a)), math.degrees(float(e))) for a, e in (direction_to_azimuth_elevation(x.direction) for x in (low, high))
    )
    d_az = abs((az_low - az_high + 180.0) % 360.0 - 180.0)
    mirror = abs(el_low + el_high)
    # Near a pole azimuth is undefined: there "same azimuth" means the mirror image of
    # ``high`` lies within the azimuth tolerance of ``low`` on the sphere.
    mirrored = np.asarray(high.direction, dtype=np.float64) * np.array([1.0, -1.0, 1.0])
    if float(angular_distance_deg(mirrored, low.direction)) <= params.reflection_azimuth_tol_deg:
        d_az = 0.0
    apart = float(angular_distance_deg(low.direction, high.direction)) > low.radius + high.radius
    verdict = (
        apart  # two pieces of one region straddling the horizon touch: no reflection
        and el_high >= params.reflection_min_elevation_deg
        and el_low <= -params.reflection_min_elevation_deg
        and d_az <= params.reflection_azimuth_tol_deg
        and mirror <= params.reflection_elevation_tol_deg
        and low.luminance <= params.reflection_max_ratio * high.luminance
    )
    if verdict:  # the floor edge between them must be dark: else one source crosses the horizon
        middle = merge_direction(np.stack([low.direction, high.direction]), np.ones(2))
        h, w = pixels.shape[:2]
        u, v = direction_to_pixel(middle, w, h)
        between = float(pixels[int(np.clip(np.rint(v), 0, h - 1)), int(np.rint(u)) % w].astype(np.float64) @ LUMA_REC709)
        area = float(low.record.get("solid_angle_sr", 0.0))
        radiance = low.luminance / area if area > 0.0 else float(np.asarray(low.record.get("peak_radiance", [0, 0, 0]), dtype=np.float64) @ LUMA_REC709)
        verdict = between < params.reflection_gap * radiance
    return verdict, d_az, mirror


def decide_effects(
    document: dict[str, Any],
    pixels: np.ndarray,
    params: EffectsParams = EffectsParams(),
    *,
    rig: str = "adaptive",
    scoring: Scorer | None = None,
) -> Effects:
    """Decide the effects a scene calls for and, with ``rig="adaptive"``, simplify its rig.

    ``document``: a ``lights.json`` document (issue-2 contract: ``lights`` with
    ``direction``, ``irradiance``, ``angular_radius_deg``…, ``ambient.sh``). ``pixels``: the
    ``(H, W, 3)`` linear panorama the document was detected from (any width; it is
    area-downsampled to ``params.truth_width``). ``rig="full"`` keeps every light (the thesis
    behaviour) and only decides shadows, ambient, specular and reflections. ``scoring``:
    :func:`prepare_scoring` of ``pixels`` computed ahead (ignored if it was prepared from
    another array or with other ``params``).

    Lights of the result are ranked by irradiance; ``block["lights"][k]["from"]`` lists the
    indices (in ``document["lights"]``) each stands for.
    """
    check_choice("rig", rig, RIGS)
    if scoring is not None and scoring.source is pixels and scoring.params == params:
        scorer, pixels = scoring, scoring.pixels
    else:
        pixels = as_radiance(pixels)
        scorer = Scorer(pixels, params)
    lights = [_Light(dict(record), (i,)) for i, record in enumerate(document.get("lights", []))]
    sh = np.asarray(document["ambient"]["sh"], dtype=np.float64)
    error_full = scorer.error(lights, sh)
    steps: list[dict[str, Any]] = []
    folded: list[dict[str, Any]] = []
    reflections: list[dict[str, Any]] = []
    merges: list[dict[str, Any]] = []

    def rms_luma(ls: list[_Light]) -> float:
        e = rig_irradiance(_rig(ls, np.zeros((9, 3))), scorer.normals) @ LUMA_REC709
        return float(np.sqrt(np.mean(e * e)))

    full_rms = float(np.sqrt(np.mean((rig_irradiance(_rig(lights, sh), scorer.normals) @ LUMA_REC709) ** 2)))

    radii: dict[tuple[tuple[float, ...], float], float] = {}

    def source_radius(light: _Light) -> float:
        cache_key = (tuple(light.record["direction"]), light.radius)
        if cache_key not in radii:
            radii[cache_key] = effective_radius_deg(pixels, light.direction, light.radius)
        return radii[cache_key]

    def key_shadow(ls: list[_Light]) -> tuple[int | None, str, str, float]:
        if not ls:
            return None, "none", "no direct light: nothing casts a shadow", 0.0
        # measured energy (before the fit's gains): the shadow thresholds were set on it, and
        # the fit's gain is a diffuse compensation, not a brighter shadow caster
        k = max(range(len(ls)), key=lambda i: (ls[i].measured_luminance, -i))
        facing = scorer.irradiance_at(ls[k].direction)
        share = ls[k].measured_luminance / facing if facing > 0.0 else 0.0
        share = float(min(max(share, 0.0), 1.0))
        mode, reason = _shadow_mode(source_radius(ls[k]), share, params)
        return k, mode, reason, share

    if rig == "adaptive":
        # 1. floor reflections (thesis §7.2): a light mirrored below a brighter one.
        for low in sorted(lights, key=lambda light: light.luminance):
            candidates = [(high, *_is_reflection(low, high, params, pixels)) for high in lights if high is not low]
            matches = [c for c in candidates if c[1]]
            if not matches:
                continue
            high, _, d_az, mirror = min(matches, key=lambda c: (c[3], c[2]))
            before = scorer.error(lights, sh)
            rest = [light for light in lights if light is not low]
            sh = fold_into_sh(sh, low.direction, low.irradiance)
            after = scorer.error(rest, sh)
            entry = {
                "from": list(low.sources), "source": list(high.sources),
                "azimuth_difference_deg": _round(d_az), "mirror_elevation_error_deg": _round(mirror),
                "irradiance_ratio": _round(low.luminance / high.luminance if high.luminance > 0 else 0.0),
                "error_increase": _round(after - before),
                "reason": (f"below light {list(high.sources)} at mirrored elevation ({_elevation_deg(low):.1f}° vs "
                           f"{_elevation_deg(high):.1f}°, off by {mirror:.1f}° <= {params.reflection_elevation_tol_deg}°), "
                           f"same azimuth within {d_az:.1f}° <= {params.reflection_azimuth_tol_deg}°, dimmer "
                           f"({low.luminance / max(high.luminance, 1e-300):.2f}×): a floor reflection, folded into the SH"),
            }
            reflections.append(entry)
            steps.append({"op": "reflection", **entry})
            lights = rest

        # 2. merges of near-duplicates, then folds of minor lights, cheapest first.
        error = scorer.error(lights, sh)
        while lights:
            key, mode, _, _ = key_shadow(lights)
            options: list[tuple[float, str, Any]] = []
            for i, light in enumerate(lights):
                if i == key and mode != "none" or light.record.get("kind") == "sun":
                    continue  # the shadow caster, and the sun (envlight.sun) stays a light
                rest = lights[:i] + lights[i + 1:]
                new_sh = fold_into_sh(sh, light.direction, light.irradiance)
                options.append((scorer.error(rest, new_sh) - error, "fold", (i, rest, new_sh)))
            for i, j in itertools.combinations(range(len(lights)), 2):
                a, b = lights[i], lights[j]
                separation = float(angular_distance_deg(a.direction, b.direction))
                if separation >= params.merge_factor * (a.radius + b.radius) or "sun" in (a.record.get("kind"), b.record.get("kind")):
                    continue  # the sun keeps its solar-position direction and its own energy
                merged, rest = _merged_rig(lights, i, j, document, cct=False)  # scored only: no CCT
                new_sh = merge_into_sh(sh, [a, b], merged)
                options.append((scorer.error(rest, new_sh) - error, "merge", (i, j, separation, new_sh)))
            if not options:
                break
            # near-duplicates merge before any light is folded (cheapest merge first)
            merge_options = [o for o in options if o[1] == "merge" and o[0] <= params.max_step_increase]
            increase, op, payload = min(merge_options or options, key=lambda o: (o[0], o[1]))
            total = error + increase - error_full
            if increase > params.max_step_increase or total > params.max_total_increase:
                break
            if op == "fold":
                i, rest, new_sh = payload
                light = lights[i]
                removal = rms_luma([light]) / full_rms if full_rms > 0 else 0.0
                entry = {
                    "from": list(light.sources), "direction": light.record["direction"], "irradiance": light.record["irradiance"],
                    "removal_change": _round(removal), "error_increase": _round(increase),
                    "reason": (f"folding it into the SH raises the diffuse error by {increase:+.4f} <= {params.max_step_increase} "
                               f"(removing it outright would change the irradiance by {100 * removal:.1f} %): "
                               f"not worth a renderer light; its energy stays in the ambient"),
                }
                folded.append(entry)
                lights, sh = rest, new_sh
            else:
                i, j, separation, new_sh = payload
                a, b = lights[i], lights[j]
                merged, rest = _merged_rig(lights, i, j, document)
                entry = {
                    "from": [list(a.sources), list(b.sources)], "into": list(merged.sources),
                    "separation_deg": _round(separation), "radii_deg": [_round(a.radius), _round(b.radius)],
                    "error_increase": _round(increase),
                    "reason": (f"{separation:.2f}° apart < {params.merge_factor} × ({a.radius:.2f}° + {b.radius:.2f}°): "
                               f"near-duplicates cast one shadow and one highlight; merged (summed irradiance, "
                               f"irradiance-weighted direction; the SH keeps the pair's order <= 2 irradiance), "
                               f"diffuse error {increase:+.4f} <= {params.max_step_increase}"),
                }
                merges.append(entry)
                lights, sh = rest, new_sh
            steps.append({"op": op, **entry})
            error += increase
            lights.sort(key=lambda light: (-light.luminance, light.sources))

    fit_block: dict[str, Any] = {"applied": False, "reason": "rig=full: the lights as detected (thesis behaviour), not fitted"}
    if rig == "adaptive":
        fit_block, lights, sh = _fit_step(document, lights, sh, scorer, params)
    error = scorer.error(lights, sh)
    key, mode, shadow_reason, share = key_shadow(lights)
    count = len(lights)
    detected = len(document.get("lights", []))
    if rig == "full":
        direct_reason = f"rig=full: every one of the {detected} detected lights is kept (thesis behaviour)"
    else:
        direct_reason = (
            f"{count} of {detected} detected lights are worth a renderer light: {len(reflections)} floor reflection(s) "
            f"and {len(folded)} minor light(s) folded into the SH, {len(merges)} merge(s)"
            + (", gains and SH fitted" if fit_block["applied"] else "")
            + f"; diffuse error {error:.4f} vs {error_full:.4f} with every light (each step <= {params.max_step_increase}, "
            f"total <= {params.max_total_increase})"
        )
    fraction = sh_directional_fraction(sh, scorer.normals)
    ambient_mode = "sh2" if fraction >= params.ambient_min_directional else "constant"
    ambient_reason = (
        f"the SH's directional bands carry {100 * fraction:.1f} % of the ambient irradiance (RMS over normals) "
        + (f">= {100 * params.ambient_min_directional:.0f} %: order-2 SH needed" if ambient_mode == "sh2"
           else f"< {100 * params.ambient_min_directional:.0f} %: a constant ambient is enough")
    )
    contrast_stops, range_stops = log_luminance_stats(scorer.small)
    cubemap = contrast_stops >= params.cubemap_min_contrast_stops
    mean_luma = float(document.get("ambient", {}).get("mean_luminance", 0.0))
    peaks = [float(np.asarray(light.record.get("peak_radiance", [0, 0, 0]), dtype=np.float64) @ LUMA_REC709) for light in lights]
    peak_stops = math.log2(max(peaks) / mean_luma) if peaks and max(peaks) > 0 and mean_luma > 0 else 0.0
    highlights = bool(peaks) and peak_stops >= params.specular_min_peak_stops
    if rig == "full":  # thesis behaviour: every light casts a (hard) shadow
        shadow_of = ["hard"] * len(lights)
    else:
        shadow_of = [mode if i == key else "none" for i in range(len(lights))]
    light_roles = [
        {"from": list(light.sources), "role": "key" if i == key else "fill", "shadow": shadow_of[i]}
        for i, light in enumerate(lights)
    ]
    block: dict[str, Any] = {
        "rig": rig,
        "direct_lights": {
            "count": count, "detected": detected, "error": _round(error), "error_all_lights": _round(error_full),
            "reason": direct_reason,
        },
        "lights": light_roles,
        "folded": folded,
        "merges": merges,
        "fit": fit_block,
        "suppressed_reflections": reflections,
        "steps": steps,
        "shadows": {
            "mode": mode, "key_light": key,
            "casters": [i for i, shadow in enumerate(shadow_of) if shadow != "none"],
            "key_share": _round(share),
            "angular_radius_deg": None if key is None else _round(lights[key].radius),
            "effective_radius_deg": None if key is None else _round(source_radius(lights[key])),
            "penumbra_ratio": None if key is None else _round(penumbra_ratio(source_radius(lights[key]))),
            "reason": shadow_reason if rig == "adaptive" else f"{shadow_reason}; rig=full: every light casts a shadow (thesis)",
        },
        "ambient": {"mode": ambient_mode, "directional_fraction": _round(fraction), "reason": ambient_reason},
        "specular": {
            "highlights": highlights, "peak_over_mean_stops": _round(peak_stops),
            "reason": (f"brightest light peak is {peak_stops:.1f} stops over the mean luminance "
                       + (f">= {params.specular_min_peak_stops}: glossy surfaces show its highlight" if highlights
                          else f"< {params.specular_min_peak_stops} (or no light): no distinct highlight")),
        },
        "reflections": {
            "cubemap": cubemap, "contrast_stops": _round(contrast_stops), "dynamic_range_stops": _round(range_stops),
            "reason": (f"environment log2-luminance spread {contrast_stops:.2f} stops (1–99 % range {range_stops:.1f} stops) "
                       + (f">= {params.cubemap_min_contrast_stops}: mirror-like surfaces reflect visible detail, ship a cubemap"
                          if cubemap else f"< {params.cubemap_min_contrast_stops}: reflections are featureless, the SH suffices")),
        },
        "params": _params(params),
    }
    return Effects(lights=tuple(light.record for light in lights), sh=sh, block=block)


def _fit_step(document: dict[str, Any], lights: list[_Light], sh: np.ndarray, scorer: Scorer,
              params: EffectsParams) -> tuple[dict[str, Any], list[_Light], np.ndarray]:
    """The adaptive rig's last step: :func:`fit_rig` on the scorer's (turned) normals against
    a truth at ``params.fit_truth_width`` columns, kept only if it lowers the diffuse error
    there. Fitted lights keep ``irradiance_measured``."""
    from envlight.rig import round_sig

    if not params.fit:
        return {"applied": False, "reason": "fit=False"}, lights, sh
    eligible, why = _fit_eligible(document, lights)
    if not eligible:
        return {"applied": False, "reason": f"not fitted: {why}"}, lights, sh
    if params.fit_truth_width != params.truth_width:  # the fit's own, finer truth (same turned normals)
        scorer = Scorer(scorer.pixels, dataclasses.replace(params, truth_width=params.fit_truth_width))
    before = scorer.error(lights, sh)
    directions = np.array([light.direction for light in lights]).reshape(-1, 3)
    irradiance = np.array([light.irradiance for light in lights]).reshape(-1, 3)
    gains, fitted_sh = fit_rig(directions, irradiance, scorer.normals, scorer.truth, params.fit_gain_range)
    fitted = []
    for light, gain in zip(lights, gains):
        record = dict(light.record)
        record["irradiance_measured"] = record["irradiance"]
        record["irradiance"] = [round_sig(float(c)) for c in light.irradiance * gain]
        record["irradiance_source"] = "fitted"
        fitted.append(_Light(record, light.sources))
    after = scorer.error(fitted, fitted_sh)
    block: dict[str, Any] = {
        "error_before": _round(before), "error_after": _round(after),
        "gains": [_round(float(g)) for g in gains], "gain_range": list(params.fit_gain_range),
    }
    if not after < before:
        return block | {"applied": False, "reason": f"the fit would not lower the diffuse error ({after:.4f} >= {before:.4f})"}, lights, sh
    reason = (f"least-squares fit of {len(lights)} light gain(s) (colour kept, each in {params.fit_gain_range}) and the SH to the "
              f"panorama's diffuse irradiance over {len(scorer.normals)} normals at {params.fit_truth_width} columns: "
              f"error {before:.4f} -> {after:.4f}")
    return block | {"applied": True, "reason": reason}, fitted, fitted_sh


def _params(params: EffectsParams) -> dict[str, Any]:
    from envlight.rig import params_to_dict

    return params_to_dict(params)


def apply_effects(
    document: dict[str, Any],
    pixels: np.ndarray,
    params: EffectsParams = EffectsParams(),
    *,
    rig: str = "adaptive",
    scoring: Scorer | None = None,
) -> dict[str, Any]:
    """A new ``lights.json`` document with the ``effects`` block (and, for the adaptive rig,
    only the lights worth a renderer light; folded ones are in ``ambient.sh``). The input
    document is not modified. See :func:`decide_effects`."""
    from envlight.rig import round_sig

    effects = decide_effects(document, pixels, params, rig=rig, scoring=scoring)
    out = dict(document)
    out["lights"] = [dict(record) for record in effects.lights]
    ambient = dict(document.get("ambient", {}))
    ambient["sh"] = [[round_sig(float(c)) for c in row] for row in effects.sh]
    out["ambient"] = ambient
    out["effects"] = effects.block
    return out


def replace_params(params: EffectsParams, **changes: Any) -> EffectsParams:
    """A copy of ``params`` with some thresholds changed (validated)."""
    return dataclasses.replace(params, **changes)
