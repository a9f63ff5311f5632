"""Scoring a lighting rig against a ground-truth HDR panorama of the same scene.

Three things an AR user sees, each computed from the truth by brute-force quadrature over
its (area-downsampled) pixels and from the rig (``lights.json``: directional lights with
``irradiance`` + order-2 radiance SH) in closed form or on the same quadrature grid:

* **diffuse shading** — irradiance ``E(n) = ∫ L(ω) max(0, n·ω) dω`` over
  :data:`EvalParams.normals` Fibonacci normals, compared by relative RMSE, scale-invariant
  (best single scale factor, as an LDR photo has no absolute exposure) and plain;
* **shadow** — the shadow matte ``M(p) = E_visible(p) / E_unoccluded(p)`` on floor points
  ``p`` around a unit sphere resting on the floor (:func:`floor_points`), compared by mean
  absolute error (a ratio, hence scale-free);
* **key light** — the angle between the rig's strongest light and the truth's dominant
  compact source (:func:`dominant_source`), when the truth has one.

:func:`prepare_truth` does the truth's share once (the benchmark scores many rigs against
one truth); :func:`score_rig` scores one rig; :func:`evaluate_rig` does both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from envlight.ambient import sh_basis, sh_irradiance
from envlight.errors import ImageShapeError, InputError, ParameterError, check_range
from envlight.frame import FRAME, LUMA_REC709, angular_distance_deg, area_downsample, direction_grid, row_solid_angles
from envlight.limits import MAX_LIGHTS, RIG_VALUE_CEILING
from envlight.rig import params_to_dict, round_sig

#: Width the truth is area-downsampled to for brute-force integration (1.4°/px); the
#: diffuse irradiance changes by < 1e-3 relative against full 1024-px integration.
TRUTH_WIDTH = 256
#: Significant digits of the numbers in ``envlight eval``'s JSON (:func:`envlight.rig.round_sig`).
DIGITS = 6


def fibonacci_normals(count: int) -> np.ndarray:
    """``count`` near-uniform unit normals on the sphere (Fibonacci lattice), ``(count, 3)``.

    Point ``i``: ``y = 1 − (2i + 1)/count``, azimuth ``i · π (3 − √5)`` (González 2010,
    "Measurement of areas on a sphere using Fibonacci and latitude–longitude lattices").
    """
    if count < 1:
        raise ValueError(f"count={count!r} must be >= 1")
    i = np.arange(count, dtype=np.float64)
    y = 1.0 - (2.0 * i + 1.0) / count
    radius = np.sqrt(np.maximum(0.0, 1.0 - y * y))
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    return np.stack([radius * np.sin(phi), y, -radius * np.cos(phi)], axis=1)


def downsample_truth(truth: np.ndarray, width: int = TRUTH_WIDTH) -> np.ndarray:
    """Area-downsample an ``(H, W, 3)`` panorama to ``width`` columns (energy preserved)."""

    truth = np.asarray(truth, dtype=np.float32)
    return truth if truth.shape[1] <= width else area_downsample(truth, width)


#: Pixels summed in float32 at a time by :func:`brute_force_irradiance` (block sums are
#: added in float64, so the rounding error stays near 1e-6 of the result whatever the map size).
QUADRATURE_BLOCK = 32768


def irradiance_quadrature(radiance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The quadrature of :func:`brute_force_irradiance` for one map: pixel directions
    ``ω_p`` ``(P, 3)`` and ``L_p Ω_p`` ``(P, 3)``, float32 — compute once, reuse for many normals."""
    h, w = radiance.shape[:2]
    dirs = direction_grid(h, w, dtype=np.float64).reshape(-1, 3).astype(np.float32)
    weighted = (np.asarray(radiance, dtype=np.float64) * row_solid_angles(h, w)[:, None, None]).reshape(-1, 3)
    return dirs, weighted.astype(np.float32)


def brute_force_irradiance(radiance: np.ndarray, normals: np.ndarray, *, chunk: int = 32,
                           quadrature: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Diffuse irradiance of an equirect radiance map, by direct quadrature.

    ``E(n) = Σ_p L_p Ω_p max(0, n · ω_p)`` over every pixel ``p`` (exact per-row solid
    angles ``Ω_p``). ``radiance``: ``(H, W, 3)`` finite; ``normals``: unit ``(N, 3)``;
    ``quadrature``: :func:`irradiance_quadrature` of ``radiance``, if already computed;
    ``chunk`` normals at a time (32 keeps the (chunk, H·W) float32 temporaries near 4 MB for
    a 256-column map, faster than larger chunks). Products and sums are float32 within
    blocks of :data:`QUADRATURE_BLOCK` pixels, the block sums float64: faster than float64
    throughout, and within 4e-7 of it for 400 normals on a 256 × 128 map.
    Returns ``(N, 3)`` float64 (radiance units × sr). Cost ``O(N H W)``; downsample large
    maps first (:func:`downsample_truth`).
    """
    dirs, weighted = quadrature if quadrature is not None else irradiance_quadrature(radiance)
    normals = np.asarray(normals, dtype=np.float32)
    out = np.zeros((normals.shape[0], 3))
    for start in range(0, normals.shape[0], chunk):
        for block in range(0, dirs.shape[0], QUADRATURE_BLOCK):
            cosines = normals[start : start + chunk] @ dirs[block : block + QUADRATURE_BLOCK].T
            np.maximum(cosines, 0.0, out=cosines)
            out[start : start + chunk] += cosines @ weighted[block : block + QUADRATURE_BLOCK]
    return out


def rig_irradiance(rig: dict[str, Any], normals: np.ndarray) -> np.ndarray:
    """Diffuse irradiance of a rig document (``lights.json``) at unit ``normals`` ``(N, 3)``.

    Each light is directional: ``E_l(n) = irradiance_l · max(0, n · d_l)``; the ambient is
    ``E_SH(n) = Σ A_l c_i Y_i(n)`` (:func:`envlight.ambient.sh_irradiance`). Returns
    ``(N, 3)`` float64.
    """
    normals = np.asarray(normals, dtype=np.float64)
    total = sh_irradiance(np.asarray(rig["ambient"]["sh"], dtype=np.float64), normals)
    for light in rig.get("lights", []):
        direction = np.asarray(light["direction"], dtype=np.float64)
        cosine = np.maximum(normals @ direction, 0.0)
        total = total + cosine[:, None] * np.asarray(light["irradiance"], dtype=np.float64)[None, :]
    return total


def relative_rmse(estimate: np.ndarray, truth: np.ndarray, *, scale_invariant: bool = True) -> float:
    """Relative RMSE ``sqrt(mean((s·est − truth)²)) / sqrt(mean(truth²))``.

    With ``scale_invariant`` the single best scale ``s = Σ est·truth / Σ est²`` is applied
    first (an LDR photo has no absolute exposure); otherwise ``s = 1``. Over all normals
    and channels. Returns 0 when both are zero, 1 when only the estimate is zero.
    """
    est = np.asarray(estimate, dtype=np.float64).ravel()
    tru = np.asarray(truth, dtype=np.float64).ravel()
    norm = float(np.sqrt(np.mean(tru * tru)))
    if scale_invariant:
        denominator = float(np.dot(est, est))
        scale = float(np.dot(est, tru)) / denominator if denominator > 0.0 else 0.0
    else:
        scale = 1.0
    error = float(np.sqrt(np.mean((scale * est - tru) ** 2)))
    if norm == 0.0:
        return 0.0 if error == 0.0 else float("inf")
    return error / norm


# --------------------------------------------------------------------------- full evaluation

#: The unit sphere of the shadow test rests on the floor ``y = 0``: centre (0, 1, 0).
SPHERE_CENTRE = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class EvalParams:
    """Parameters of :func:`evaluate_rig` (all recorded in its JSON ``params``).

    normals: number of Fibonacci normals for the diffuse comparison (≥ 1; ≥ 400 for the
        score the checks use, default 1000).
    truth_width: the truth is area-downsampled to this many columns before brute-force
        integration (diffuse and shadow); 256 columns = 1.4°/px.
    floor_rings, floor_azimuths, floor_radius: the shadow test's floor points — rings at
        horizontal distances ``r_k = floor_radius (k + 1) / floor_rings`` from the sphere's
        contact point, ``floor_azimuths`` points per ring (default 12 × 24 = 288 points,
        r = 0.25 … 3 sphere radii).
    key_width: width at which :func:`envlight.detect.detect` looks for the truth's
        dominant compact source.
    key_share: a source is *dominant* if it delivers at least this fraction of the total
        irradiance on a surface facing it (see :func:`dominant_source`).
    """
    normals: int = 1000
    truth_width: int = TRUTH_WIDTH
    floor_rings: int = 12
    floor_azimuths: int = 24
    floor_radius: float = 3.0
    key_width: int = 1024
    key_share: float = 0.25

    def __post_init__(self) -> None:
        for name in ("normals", "truth_width", "floor_rings", "floor_azimuths", "key_width"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ParameterError(f"{name}={value!r} must be an integer >= 1")
        check_range("floor_radius", self.floor_radius, 0.0, open_low=True)
        check_range("key_share", self.key_share, 0.0, 1.0)


@dataclass(frozen=True)
class TruthReference:
    """Everything :func:`score_rig` needs from the truth, computed once by :func:`prepare_truth`."""

    params: EvalParams
    normals: np.ndarray  # (N, 3)
    irradiance: np.ndarray  # (N, 3) brute-force E(n)
    points: np.ndarray  # (P, 3) floor points
    sky_dirs: np.ndarray  # (D, 3) upper-hemisphere pixel directions of the quadrature grid
    sky_weights: np.ndarray  # (D,) solid angle × cos(floor normal, ω)
    occluded: np.ndarray  # (P, D) bool: the sphere blocks direction d from point p
    matte: np.ndarray | None  # (P,) truth shadow matte, None if the sky is black
    key_direction: np.ndarray | None  # (3,) dominant compact source, or None
    key_share: float | None  # its share of the irradiance facing it
    key_reason: str | None  # why there is no key light
    record: dict[str, Any] = field(default_factory=dict)  # truth size, sanitised pixels


@dataclass(frozen=True)
class EvalResult:
    """Scores of one rig against one truth. A metric is ``None`` when undefined, with the
    reason in ``reasons`` (e.g. a truth with no dominant source has no key-light angle)."""

    irradiance_rmse_si: float | None
    irradiance_rmse: float | None
    irradiance_scale: float | None
    shadow_mae: float | None
    key_light_angle_deg: float | None
    key_light: dict[str, Any]
    truth: dict[str, Any]
    params: EvalParams
    reasons: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON document of ``envlight eval`` (numbers to :data:`DIGITS` significant digits)."""
        return {
            "schema": 1,
            "frame": FRAME,
            "irradiance": {
                "rmse_scale_invariant": round_sig(self.irradiance_rmse_si, DIGITS),
                "rmse": round_sig(self.irradiance_rmse, DIGITS),
                "best_scale": round_sig(self.irradiance_scale, DIGITS),
                "normals": self.params.normals,
                "reason": self.reasons.get("irradiance"),
            },
            "shadow": {
                "matte_mae": round_sig(self.shadow_mae, DIGITS),
                "floor_points": self.params.floor_rings * self.params.floor_azimuths,
                "reason": self.reasons.get("shadow"),
            },
            "key_light": {"angle_deg": round_sig(self.key_light_angle_deg, DIGITS)} | self.key_light | {"reason": self.reasons.get("key_light")},
            "truth": self.truth,
            "params": params_to_dict(self.params),
        }

    def summary(self) -> str:
        """One human-readable line."""

        def fmt(value: float | None, spec: str, unit: str = "") -> str:
            return "n/a" if value is None else f"{value:{spec}}{unit}"

        return (
            f"irradiance rel. RMSE {fmt(self.irradiance_rmse_si, '.4f')} scale-invariant "
            f"({fmt(self.irradiance_rmse, '.4f')} plain, best scale {fmt(self.irradiance_scale, '.3g')}); "
            f"shadow matte MAE {fmt(self.shadow_mae, '.4f')}; "
            f"key light {fmt(self.key_light_angle_deg, '.2f', '°')}"
            + (f" ({self.reasons['key_light']})" if "key_light" in self.reasons else "")
        )


def floor_points(params: EvalParams = EvalParams()) -> np.ndarray:
    """Floor points ``(P, 3)`` of the shadow test, on the plane ``y = 0`` around the contact
    point (origin) of a unit sphere centred at (0, 1, 0): ring ``k`` at horizontal distance
    ``r_k = floor_radius (k + 1) / floor_rings``, azimuths ``2π (j + ½) / floor_azimuths``."""
    radii = params.floor_radius * (np.arange(params.floor_rings) + 1.0) / params.floor_rings
    psi = 2.0 * np.pi * (np.arange(params.floor_azimuths) + 0.5) / params.floor_azimuths
    r, a = np.meshgrid(radii, psi, indexing="ij")
    return np.stack([r * np.cos(a), np.zeros_like(r), r * np.sin(a)], axis=-1).reshape(-1, 3)


def sphere_occludes(points: np.ndarray, directions: np.ndarray, centre: np.ndarray = SPHERE_CENTRE, radius: float = 1.0) -> np.ndarray:
    """``(P, D)`` bool: does the ray ``p + t ω`` (t > 0) hit the sphere? Ray–sphere test:
    with ``o = p − c``, ``b = o·ω``, ``q = |o|² − R²``, a point outside the sphere (q ≥ 0)
    sees it along ω iff ``b < 0`` and ``b² > q`` (tangent rays do not hit)."""
    offset = np.asarray(points, dtype=np.float64) - centre
    b = offset @ np.asarray(directions, dtype=np.float64).T
    q = np.sum(offset * offset, axis=1)[:, None] - radius * radius
    return (b < 0.0) & (b * b > q)


def constant_environment_matte(distance: np.ndarray) -> np.ndarray:
    """Exact shadow matte under a constant environment, ``M(r) = 1 − (1 + r²)^(−3/2)``.

    The sphere (radius 1, centre at height 1) seen from a floor point at horizontal
    distance ``r`` lies wholly above the horizon, so its cosine-weighted share of the
    hemisphere is the point-to-sphere form factor ``F = cos β (R/d)²`` with
    ``d = √(1 + r²)``, ``cos β = 1/d`` (Howell, "A catalog of radiation heat transfer
    configuration factors", factor B-1); ``M = 1 − F``. Domain ``r ≥ 0``; range [0, 1).
    """
    r = np.asarray(distance, dtype=np.float64)
    return 1.0 - (1.0 + r * r) ** -1.5


def sanitise_truth(truth: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
    """Check an ``(H, W, 3)`` truth panorama; non-finite and negative values become 0 and
    are counted (as :func:`envlight.io.read_panorama` does). Returns (float32 copy, record)."""
    array = np.asarray(truth)
    if array.ndim != 3 or array.shape[2] != 3 or array.shape[0] < 2 or array.shape[1] < 2:
        raise ImageShapeError(f"truth must have shape (H, W, 3) with H, W >= 2; got {array.shape}")
    pixels = np.array(array, dtype=np.float32)
    finite = np.isfinite(pixels).all(axis=2)
    pixels[~finite] = 0.0
    negative = (pixels < 0.0).any(axis=2)
    np.maximum(pixels, 0.0, out=pixels)
    record = {
        "width": int(pixels.shape[1]),
        "height": int(pixels.shape[0]),
        "nonfinite_pixels": int(np.count_nonzero(~finite)),
        "negative_pixels": int(np.count_nonzero(negative)),
    }
    return pixels, record


def _sky_grid(height: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directions, solid angle × cosine to the floor normal (+y), and the row mask of the
    upper hemisphere of an equirect grid."""
    dirs = direction_grid(height, width, dtype=np.float64)
    upper = dirs[:, 0, 1] > 0.0
    sky = dirs[upper].reshape(-1, 3)
    weights = (row_solid_angles(height, width)[upper][:, None] * np.ones(width)).reshape(-1) * sky[:, 1]
    return sky, weights, upper


def dominant_source(truth: np.ndarray, params: EvalParams = EvalParams(), *, coarse: np.ndarray | None = None) -> tuple[np.ndarray | None, float | None, str | None]:
    """The truth's dominant compact source: ``(direction, share, reason)``.

    Definition: run :func:`envlight.detect.detect` (default parameters, HDR, one light) on
    the truth area-downsampled to ``key_width``; its top light is compact by eq 4.5 (at
    most ``size_k`` = 0.4 % of the sphere). It is *dominant* if its irradiance is at least
    ``key_share`` of the truth's whole irradiance on a surface facing it,
    ``share = Y(E_light) / Y(E_truth(d))`` (Rec.709 luminance; ``E_truth`` by brute force on
    ``coarse``, the ``truth_width`` map). Otherwise ``direction`` is None and ``reason``
    says why.
    """
    from envlight.detect import DetectParams, detect  # here: envlight export loads this module, not detection

    image = downsample_truth(truth, params.key_width)
    lights = detect(image, DetectParams(max_lights=1)).lights
    if not lights:
        return None, None, "truth has no compact source"
    light = lights[0]
    direction = np.asarray(light.direction, dtype=np.float64)
    coarse = downsample_truth(truth, params.truth_width) if coarse is None else coarse
    total = float(brute_force_irradiance(coarse, direction[None, :])[0] @ LUMA_REC709)
    own = float(np.asarray(light.irradiance) @ LUMA_REC709)
    share = own / total if total > 0.0 else 0.0
    if share < params.key_share:
        return None, share, f"truth's brightest compact source gives {share:.0%} < key_share={params.key_share:g} of the irradiance facing it"
    return direction, share, None


def prepare_truth(truth: np.ndarray, params: EvalParams = EvalParams()) -> TruthReference:
    """The truth side of :func:`evaluate_rig`: brute-force irradiance at the normals, the
    shadow matte on the floor points and the dominant source. ``truth``: ``(H, W, 3)``
    linear radiance (non-finite / negative values are zeroed and counted)."""
    pixels, record = sanitise_truth(truth)
    coarse = downsample_truth(pixels, params.truth_width)
    normals = fibonacci_normals(params.normals)
    irradiance = brute_force_irradiance(coarse, normals)
    points = floor_points(params)
    sky, weights, upper = _sky_grid(*coarse.shape[:2])
    occluded = sphere_occludes(points, sky)
    sky_luma = (coarse[upper].reshape(-1, 3).astype(np.float64) @ LUMA_REC709) * weights
    matte = _matte(sky_luma, occluded)
    key_direction, key_share, key_reason = dominant_source(pixels, params, coarse=coarse)
    record |= {"analysis_width": int(coarse.shape[1]), "analysis_height": int(coarse.shape[0])}
    return TruthReference(
        params=params, normals=normals, irradiance=irradiance, points=points, sky_dirs=sky,
        sky_weights=weights, occluded=occluded, matte=matte, key_direction=key_direction,
        key_share=key_share, key_reason=key_reason, record=record,
    )


def _matte(sky_luma: np.ndarray, occluded: np.ndarray, lights: np.ndarray | None = None, light_occluded: np.ndarray | None = None) -> np.ndarray | None:
    """``M(p) = E_visible(p) / E_unoccluded`` from per-direction luminance × Ω × cos on the
    sky grid plus optional directional lights (``(L,)`` luminance × cos, ``(P, L)`` bool)."""
    unoccluded = float(np.sum(sky_luma))
    blocked = occluded.astype(np.float64) @ sky_luma
    if lights is not None and lights.size:
        unoccluded += float(np.sum(lights))
        blocked = blocked + light_occluded.astype(np.float64) @ lights
    if not unoccluded > 0.0 or not math.isfinite(unoccluded):
        return None
    return np.clip(1.0 - blocked / unoccluded, 0.0, 1.0)


def _rig_numbers(value: Any, field: str, count: int) -> list[float]:
    """``value`` as ``count`` finite numbers of magnitude at most ``RIG_VALUE_CEILING``, or
    an InputError naming ``field`` (``lights[2].irradiance``)."""
    if not isinstance(value, (list, tuple)) or len(value) != count:
        raise InputError(f"rig: {field} must be a list of {count} numbers, got {_shown(value)}")
    numbers = []
    for index, item in enumerate(value):
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            raise InputError(f"rig: {field}[{index}] must be a number, got {_shown(item)}")
        number = float(item)  # a huge JSON integer raises OverflowError
        if not (math.isfinite(number) and abs(number) <= RIG_VALUE_CEILING):
            raise InputError(f"rig: {field}[{index}]={item!r} is not a finite number within ±{RIG_VALUE_CEILING:g}")
        numbers.append(number)
    return numbers


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def rig_arrays(rig: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate a rig document; return (light directions ``(L, 3)`` unit, irradiances
    ``(L, 3)``, SH ``(9, 3)``). Raises :class:`InputError` naming the bad field.

    Every number read (``lights[].direction``, ``lights[].irradiance``,
    ``lights[].angular_radius_deg`` if present, ``ambient.sh``) must be a finite JSON number
    within ±``RIG_VALUE_CEILING`` (1e30): finite but huge values (1e300) would overflow
    the arithmetic of eval, preview and export, and no scene comes near 1e30. A rig has
    at most ``MAX_LIGHTS`` (256) lights, as ``detect --max-lights`` allows.
    """
    if not isinstance(rig, dict):
        raise InputError("rig: not a JSON object")
    if rig.get("frame", FRAME) != FRAME:
        raise InputError(f"rig: frame {rig.get('frame')!r} is not {FRAME!r}")
    ambient = rig.get("ambient")
    if not isinstance(ambient, dict) or "sh" not in ambient:
        raise InputError("rig: missing field ambient.sh (expected lights[].direction, lights[].irradiance, ambient.sh)")
    rows = ambient["sh"]
    if not isinstance(rows, (list, tuple)) or len(rows) != 9:
        raise InputError(f"rig: ambient.sh must be 9 × [r, g, b]; got {_shown(rows)}")
    try:
        sh = np.asarray([_rig_numbers(row, f"ambient.sh[{i}]", 3) for i, row in enumerate(rows)], dtype=np.float64)
        lights = rig.get("lights", [])
        if not isinstance(lights, (list, tuple)):
            raise InputError(f"rig: lights must be a list, got {_shown(lights)}")
        if len(lights) > MAX_LIGHTS:
            raise InputError(f"rig: {len(lights)} lights; a rig has at most {MAX_LIGHTS} (detect --max-lights)")
        dirs, irr = [], []
        for index, light in enumerate(lights):
            if not isinstance(light, dict):
                raise InputError(f"rig: lights[{index}] must be an object, got {_shown(light)}")
            for name in ("direction", "irradiance"):
                if name not in light:
                    raise InputError(f"rig: missing field lights[{index}].{name}")
            dirs.append(_rig_numbers(light["direction"], f"lights[{index}].direction", 3))
            irr.append(_rig_numbers(light["irradiance"], f"lights[{index}].irradiance", 3))
            if "angular_radius_deg" in light:
                (radius,) = _rig_numbers([light["angular_radius_deg"]], f"lights[{index}].angular_radius_deg", 1)
                if not 0.0 <= radius <= 180.0:
                    raise InputError(f"rig: lights[{index}].angular_radius_deg={radius!r} is not in [0, 180]")
    except OverflowError:
        raise InputError("rig: a number is too large for a float") from None
    directions = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    norms = np.linalg.norm(directions, axis=1)
    if np.any(norms == 0.0):
        index = int(np.flatnonzero(norms == 0.0)[0])
        raise InputError(f"rig: lights[{index}].direction is a zero vector")
    return directions / norms[:, None], np.asarray(irr, dtype=np.float64).reshape(-1, 3), sh


def score_rig(rig: dict[str, Any], reference: TruthReference) -> EvalResult:
    """Score a rig document against a prepared truth (see the module docstring).

    Rig shadow matte: each light is a directional source, occluded or not by the sphere
    (binary, as a shadow map renders it); the SH ambient is treated as what it is, a
    radiance distribution ``L(ω) = max(0, Σ c_i Y_i(ω))`` (clamped where the order-2 series
    rings negative), integrated over the same sky grid with the same sphere occlusion as the
    truth — so the ambient casts the soft contact shadow an AO-aware renderer would show.
    """
    dirs, irr, sh = rig_arrays(rig)
    params = reference.params
    reasons: dict[str, str] = {}
    estimate = rig_irradiance(rig, reference.normals)
    rmse_si = rmse = scale = None
    if not np.any(reference.irradiance):
        reasons["irradiance"] = "truth irradiance is zero everywhere"
    elif not np.isfinite(estimate).all():
        reasons["irradiance"] = "rig irradiance overflows"
    else:
        rmse_si = relative_rmse(estimate, reference.irradiance, scale_invariant=True)
        rmse = relative_rmse(estimate, reference.irradiance, scale_invariant=False)
        denominator = float(np.sum(estimate * estimate))
        scale = float(np.sum(estimate * reference.irradiance)) / denominator if denominator > 0.0 else None
    shadow = None
    sh_luma = np.maximum(sh_basis(reference.sky_dirs) @ (sh @ LUMA_REC709), 0.0) * reference.sky_weights
    light_luma = (irr @ LUMA_REC709) * np.maximum(dirs[:, 1], 0.0)
    rig_matte = _matte(sh_luma, reference.occluded, light_luma, sphere_occludes(reference.points, dirs))
    if reference.matte is None:
        reasons["shadow"] = "truth sky (upper hemisphere) is black"
    elif rig_matte is None:
        reasons["shadow"] = "rig sends no light onto the floor"
        shadow = float(np.mean(np.abs(1.0 - reference.matte)))  # an unlit floor shows no shadow
    else:
        shadow = float(np.mean(np.abs(rig_matte - reference.matte)))
    key: dict[str, Any] = {
        "truth_direction": None if reference.key_direction is None else [round_sig(v, DIGITS) for v in reference.key_direction],
        "truth_share": round_sig(reference.key_share, DIGITS),
        "rig_direction": None,
    }
    angle = None
    if irr.shape[0]:
        strongest = int(np.argmax(irr @ LUMA_REC709))
        key["rig_direction"] = [round_sig(v, DIGITS) for v in dirs[strongest]]
        if reference.key_direction is not None:
            angle = float(angular_distance_deg(dirs[strongest], reference.key_direction))
    if reference.key_direction is None:
        reasons["key_light"] = reference.key_reason or "truth has no dominant compact source"
    elif angle is None:
        reasons["key_light"] = "rig has no lights"
    return EvalResult(
        irradiance_rmse_si=rmse_si, irradiance_rmse=rmse, irradiance_scale=scale, shadow_mae=shadow,
        key_light_angle_deg=angle, key_light=key, truth=dict(reference.record), params=params, reasons=reasons,
    )


def evaluate_rig(rig: dict[str, Any], truth: np.ndarray, params: EvalParams = EvalParams()) -> EvalResult:
    """Score a lighting rig (``lights.json`` document) against a ground-truth HDR panorama
    ``(H, W, 3)`` of the same scene: diffuse irradiance RMSE (scale-invariant and plain),
    shadow-matte MAE and key-light angle. See :func:`prepare_truth`, :func:`score_rig`."""
    return score_rig(rig, prepare_truth(truth, params))


def score_environment(directions: np.ndarray, radiance: np.ndarray, solid_angles: np.ndarray, reference: TruthReference) -> EvalResult:
    """Score a *sampled* radiance environment (e.g. the texels of a cube map) against a
    prepared truth: diffuse irradiance ``E(n) = Σ_s L_s Ω_s max(0, n·ω_s)`` over the
    samples, and the shadow matte with each sample occluded or not by the sphere — the same
    quadrature the truth gets. ``directions``: unit ``(M, 3)`` (envlight-v1); ``radiance``
    ``(M, 3)``; ``solid_angles`` ``(M,)`` sr. No key light (an environment has no light list).
    """
    dirs = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    weighted = np.asarray(radiance, dtype=np.float64).reshape(-1, 3) * np.asarray(solid_angles, dtype=np.float64).reshape(-1, 1)
    estimate = np.maximum(reference.normals @ dirs.T, 0.0) @ weighted
    reasons: dict[str, str] = {"key_light": "an environment map has no light list"}
    rmse_si = rmse = scale = None
    if np.any(reference.irradiance):
        rmse_si = relative_rmse(estimate, reference.irradiance, scale_invariant=True)
        rmse = relative_rmse(estimate, reference.irradiance, scale_invariant=False)
        denominator = float(np.sum(estimate * estimate))
        scale = float(np.sum(estimate * reference.irradiance)) / denominator if denominator > 0.0 else None
    else:
        reasons["irradiance"] = "truth irradiance is zero everywhere"
    upper = dirs[:, 1] > 0.0
    sky_luma = (weighted[upper] @ LUMA_REC709) * dirs[upper, 1]
    matte = _matte(sky_luma, sphere_occludes(reference.points, dirs[upper]))
    shadow = None
    if reference.matte is None:
        reasons["shadow"] = "truth sky (upper hemisphere) is black"
    elif matte is None:
        reasons["shadow"] = "environment sends no light onto the floor"
        shadow = float(np.mean(np.abs(1.0 - reference.matte)))
    else:
        shadow = float(np.mean(np.abs(matte - reference.matte)))
    key = {"truth_direction": None if reference.key_direction is None else [round_sig(v, DIGITS) for v in reference.key_direction],
           "truth_share": round_sig(reference.key_share, DIGITS), "rig_direction": None}
    return EvalResult(
        irradiance_rmse_si=rmse_si, irradiance_rmse=rmse, irradiance_scale=scale, shadow_mae=shadow,
        key_light_angle_deg=None, key_light=key, truth=dict(reference.record), params=reference.params, reasons=reasons,
    )
