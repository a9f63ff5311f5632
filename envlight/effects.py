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
itself, over Fibonacci normals (:class:`envlight.scoring.Scorer`; the fit and the scene
measures are in :mod:`envlight.scoring` too, the fold and merge edits in
:mod:`envlight.merging`). Every decision carries a ``reason`` and its numbers (the
sentences are composed in :mod:`envlight.effects_reasons`, but the fit step's, which say
why a fit did not run, in :func:`_not_fittable` and :func:`_fit_step`); the thresholds were chosen on
the corpus in ``fixtures/corpus`` (docs/effects.md).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from envlight import effects_reasons as reasons
from envlight.errors import ParameterError, check_choice, check_range
from envlight.evaluate import TRUTH_WIDTH
from envlight.frame import (
    LUMA_REC709,
    angular_distance_deg,
    as_radiance,
    direction_to_azimuth_elevation,
    direction_to_pixel,
)
from envlight.merging import fold_into_sh, merge_direction, merge_into_sh, merged_record
from envlight.rig import params_to_dict, round_sig
from envlight.scoring import (
    Scorer,
    effective_radius_deg,
    fit_rig,
    log_luminance_stats,
    penumbra_ratio,
    sh_directional_fraction,
)

RIGS = ("adaptive", "full")
#: Significant digits of the measures in the ``effects`` block (:func:`envlight.rig.round_sig`).
DIGITS = 4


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


def _merged_rig(lights: list[_Light], i: int, j: int, document: dict[str, Any], *, cct: bool = True) -> tuple[_Light, list[_Light]]:
    """Lights ``i`` and ``j`` merged (:func:`envlight.merging.merged_record`), and the rig with the merged
    light in their place (last)."""
    a, b = lights[i], lights[j]
    merged = _Light(merged_record(a.record, b.record, document, cct=cct), tuple(sorted(a.sources + b.sources)))
    return merged, [light for k, light in enumerate(lights) if k not in (i, j)] + [merged]


def _shadow_mode(radius: float, share: float, params: EffectsParams) -> str:
    """``hard`` | ``soft`` | ``none`` for a key light of energy-weighted angular ``radius``
    (:func:`effective_radius_deg`) carrying ``share`` of the facing irradiance: hard when
    ``radius <= hard_max_radius_deg`` and ``share >= hard_min_share``, else soft when
    ``radius <= soft_max_radius_deg`` and ``share >= soft_min_share``."""
    if radius <= params.hard_max_radius_deg and share >= params.hard_min_share:
        return "hard"
    if radius <= params.soft_max_radius_deg and share >= params.soft_min_share:
        return "soft"
    return "none"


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


# --------------------------------------------------------------------------- the decision


def prepare_scoring(pixels: np.ndarray, params: EffectsParams = EffectsParams()) -> Scorer:
    """The adaptive step's truth for ``pixels`` (the ``params.normals`` brute-force irradiance
    at ``params.truth_width`` columns, :class:`envlight.scoring.Scorer`), to hand to
    :func:`decide_effects` as ``scoring`` when it can be computed ahead, e.g. beside detection
    (it needs no detection result)."""
    return Scorer(as_radiance(pixels), params.normals, params.truth_width)


@dataclass(frozen=True)
class _Key:
    """The key light of a rig: its index (None: no light), shadow mode (:func:`_shadow_mode`),
    share of the irradiance on a surface facing it, and energy-weighted radius (degrees)."""

    index: int | None
    mode: str
    share: float
    radius: float


@dataclass(frozen=True)
class _Scene:
    """What every phase of :func:`decide_effects` reads: the document, its radiance, the
    thresholds, the truth, and the full rig's error and RMS luminance irradiance."""

    document: dict[str, Any]
    pixels: np.ndarray
    params: EffectsParams
    scorer: Scorer
    error_full: float
    rms_full: float
    radii: dict[tuple[tuple[float, ...], float], float] = field(default_factory=dict)  # by (direction, radius)

    def error(self, lights: list[_Light], sh: np.ndarray) -> float:
        return self.scorer.error([light.record for light in lights], sh)

    def source_radius(self, light: _Light) -> float:
        """:func:`effective_radius_deg` of ``light`` (once per direction and region radius)."""
        cache_key = (tuple(light.record["direction"]), light.radius)
        if cache_key not in self.radii:
            self.radii[cache_key] = effective_radius_deg(self.pixels, light.direction, light.radius)
        return self.radii[cache_key]

    def key(self, lights: list[_Light]) -> _Key:
        """The brightest light by measured energy (before the fit's gains: the shadow
        thresholds were set on it, and the fit's gain is a diffuse compensation, not a
        brighter shadow caster), with its share of the irradiance facing it."""
        if not lights:
            return _Key(None, "none", 0.0, 0.0)
        k = max(range(len(lights)), key=lambda i: (lights[i].measured_luminance, -i))
        facing = self.scorer.irradiance_at(lights[k].direction)
        share = lights[k].measured_luminance / facing if facing > 0.0 else 0.0
        share = float(min(max(share, 0.0), 1.0))
        radius = self.source_radius(lights[k])
        return _Key(k, _shadow_mode(radius, share, self.params), share, radius)


#: Steps of the adaptive phases, in the order applied: ``(op, entry)``.
_Steps = list[tuple[str, dict[str, Any]]]


@dataclass(frozen=True)
class _History:
    """What the adaptive phases did: every step ``(op, entry)`` in the order applied (``op``
    ``"reflection"``, ``"fold"`` or ``"merge"``) and the fit's block."""

    steps: tuple[tuple[str, dict[str, Any]], ...]
    fit: dict[str, Any]

    def entries(self, op: str) -> list[dict[str, Any]]:
        return [entry for kind, entry in self.steps if kind == op]

    def counts(self) -> tuple[int, int, int]:
        """How many reflections, folds and merges."""
        return len(self.entries("reflection")), len(self.entries("fold")), len(self.entries("merge"))


@dataclass(frozen=True)
class _Option:
    """A candidate step of :func:`_fold_and_merge`: fold ``lights[i]`` (``pair = (i,)``) or
    merge ``lights[i]`` and ``lights[j]``, with its rise of the diffuse error and the SH after it."""

    increase: float
    op: str
    pair: tuple[int, ...]
    sh: np.ndarray
    separation: float = 0.0


def decide_effects(
    document: dict[str, Any],
    pixels: np.ndarray,
    params: EffectsParams = EffectsParams(),
    *,
    rig: str = "adaptive",
    scoring: Scorer | None = None,
) -> Effects:
    """Decide the effects a scene calls for and, with ``rig="adaptive"``, simplify its rig.

    ``document``: a ``lights.json`` document (``lights`` with ``direction``, ``irradiance``,
    ``angular_radius_deg``…, ``ambient.sh``). ``pixels``: the ``(H, W, 3)`` linear panorama
    the document was detected from (any width; it is area-downsampled to
    ``params.truth_width``). ``rig="full"`` keeps every light (the thesis behaviour) and only
    decides shadows, ambient, specular and reflections. ``scoring``: :func:`prepare_scoring`
    computed ahead; it is then this call's truth and radiance (``pixels`` is not read): the
    caller guarantees it was prepared from the pixels the document was detected on. A
    ``scoring`` on another grid (``normals``, ``truth_width``) raises :class:`ParameterError`.

    The adaptive rig is decided in phases: floor reflections folded into the SH
    (:func:`_suppress_reflections`), near-duplicates merged and minor lights folded
    (:func:`_fold_and_merge`), the gains and SH fitted (:func:`_fit_step`); then the block
    (:func:`_block`). Lights of the result are ranked by irradiance;
    ``block["lights"][k]["from"]`` lists the indices (in ``document["lights"]``) each stands for.
    """
    check_choice("rig", rig, RIGS)
    scene = _scene(document, pixels, params, scoring)
    lights = [_Light(dict(record), (i,)) for i, record in enumerate(document.get("lights", []))]
    sh = np.asarray(document["ambient"]["sh"], dtype=np.float64)
    if rig == "adaptive":
        lights, sh, reflections = _suppress_reflections(scene, lights, sh)
        lights, sh, steps = _fold_and_merge(scene, lights, sh)
        fit, lights, sh = _fit_step(scene, lights, sh)
        history = _History(tuple(reflections + steps), fit)
    else:
        history = _History((), {"applied": False, "reason": reasons.fit(None, False, params)})
    return Effects(lights=tuple(light.record for light in lights), sh=sh, block=_block(scene, rig, lights, sh, history))


def _scene(document: dict[str, Any], pixels: np.ndarray, params: EffectsParams, scoring: Scorer | None) -> _Scene:
    """The state of one :func:`decide_effects` call, on ``scoring`` (checked to be on the
    call's grid) or on a truth prepared from ``pixels``."""
    if scoring is None:
        scoring = prepare_scoring(pixels, params)
    for name, held in (("normals", scoring.normal_count), ("truth_width", scoring.truth_width)):
        if held != getattr(params, name):
            raise ParameterError(f"scoring was prepared with {name}={held!r} but the call has {name}={getattr(params, name)!r}: "
                                 f"prepare it with the call's params")
    records = document.get("lights", [])
    sh = np.asarray(document["ambient"]["sh"], dtype=np.float64)
    return _Scene(document, scoring.pixels, params, scoring, scoring.error(records, sh), scoring.rms_luminance(records, sh))


def _suppress_reflections(scene: _Scene, lights: list[_Light], sh: np.ndarray) -> tuple[list[_Light], np.ndarray, _Steps]:
    """Phase 1, floor reflections (thesis §7.2): each light, dimmest first, that is a
    reflection of a brighter one (:func:`_is_reflection`; the best mirrored of several) is
    folded into the SH (:func:`fold_into_sh`), whatever the error. Returns the rig and the steps."""
    steps: _Steps = []
    for low in sorted(lights, key=lambda light: light.luminance):
        candidates = [(high, *_is_reflection(low, high, scene.params, scene.pixels)) for high in lights if high is not low]
        matches = [(high, d_az, mirror) for high, verdict, d_az, mirror in candidates if verdict]
        if not matches:
            continue
        high, d_az, mirror = min(matches, key=lambda m: (m[2], m[1]))
        before = scene.error(lights, sh)
        lights = [light for light in lights if light is not low]
        sh = fold_into_sh(sh, low.direction, low.irradiance)
        ratio = low.luminance / high.luminance if high.luminance > 0 else 0.0
        steps.append(("reflection", {
            "from": list(low.sources), "source": list(high.sources),
            "azimuth_difference_deg": round_sig(d_az, DIGITS), "mirror_elevation_error_deg": round_sig(mirror, DIGITS),
            "irradiance_ratio": round_sig(ratio, DIGITS),
            "error_increase": round_sig(scene.error(lights, sh) - before, DIGITS),
            "reason": reasons.reflection(list(high.sources), (_elevation_deg(low), _elevation_deg(high)), mirror, d_az,
                                         ratio, scene.params),
        }))
    return lights, sh, steps


def _fold_and_merge(scene: _Scene, lights: list[_Light], sh: np.ndarray) -> tuple[list[_Light], np.ndarray, _Steps]:
    """Phase 2: the cheapest step (:func:`_options`) while it raises the diffuse error by at
    most ``max_step_increase`` and the total rise over the full rig stays within
    ``max_total_increase``; near-duplicates merge before any light is folded (the cheapest
    merge first). Returns the rig, ranked by irradiance, and the steps."""
    params = scene.params
    steps: _Steps = []
    error = scene.error(lights, sh)
    while lights:
        options = _options(scene, lights, sh, error)
        if not options:
            break
        merges = [o for o in options if o.op == "merge" and o.increase <= params.max_step_increase]
        best = min(merges or options, key=lambda o: (o.increase, o.op))
        if best.increase > params.max_step_increase or error + best.increase - scene.error_full > params.max_total_increase:
            break
        lights, entry = (_fold if best.op == "fold" else _merge)(scene, lights, best)
        sh = best.sh
        steps.append((best.op, entry))
        error += best.increase
        lights.sort(key=lambda light: (-light.luminance, light.sources))
    return lights, sh, steps


def _options(scene: _Scene, lights: list[_Light], sh: np.ndarray, error: float) -> list[_Option]:
    """Every fold and merge open to phase 2, scored: a light folded into the SH
    (:func:`fold_into_sh`) unless it casts the key shadow or is the sun (:mod:`envlight.sun`:
    it stays a light); two lights closer than ``merge_factor · (r_a + r_b)`` merged
    (:func:`merge_into_sh`), never the sun."""
    params = scene.params
    key = scene.key(lights)
    options: list[_Option] = []
    for i, light in enumerate(lights):
        if i == key.index and key.mode != "none" or light.record.get("kind") == "sun":
            continue
        new_sh = fold_into_sh(sh, light.direction, light.irradiance)
        options.append(_Option(scene.error(lights[:i] + lights[i + 1:], new_sh) - error, "fold", (i,), new_sh))
    for i, j in itertools.combinations(range(len(lights)), 2):
        a, b = lights[i], lights[j]
        separation = float(angular_distance_deg(a.direction, b.direction))
        if separation >= params.merge_factor * (a.radius + b.radius) or "sun" in (a.record.get("kind"), b.record.get("kind")):
            continue
        merged, rest = _merged_rig(lights, i, j, scene.document, cct=False)  # scored only: no CCT
        new_sh = merge_into_sh(sh, [a, b], merged)
        options.append(_Option(scene.error(rest, new_sh) - error, "merge", (i, j), new_sh, separation))
    return options


def _fold(scene: _Scene, lights: list[_Light], option: _Option) -> tuple[list[_Light], dict[str, Any]]:
    """Apply a fold :class:`_Option`: the rig without the light, and the step's entry; its
    ``removal_change`` is the light's RMS luminance irradiance over the full rig's (what
    removing it outright would change)."""
    (i,) = option.pair
    light = lights[i]
    removal = scene.scorer.rms_luminance([light.record], np.zeros((9, 3))) / scene.rms_full if scene.rms_full > 0 else 0.0
    entry = {
        "from": list(light.sources), "direction": light.record["direction"], "irradiance": light.record["irradiance"],
        "removal_change": round_sig(removal, DIGITS), "error_increase": round_sig(option.increase, DIGITS),
        "reason": reasons.fold(option.increase, removal, scene.params),
    }
    return lights[:i] + lights[i + 1:], entry


def _merge(scene: _Scene, lights: list[_Light], option: _Option) -> tuple[list[_Light], dict[str, Any]]:
    """Apply a merge :class:`_Option` (:func:`_merged_rig`, CCT computed): the rig and the step's entry."""
    i, j = option.pair
    a, b = lights[i], lights[j]
    merged, rest = _merged_rig(lights, i, j, scene.document)
    entry = {
        "from": [list(a.sources), list(b.sources)], "into": list(merged.sources),
        "separation_deg": round_sig(option.separation, DIGITS), "radii_deg": [round_sig(a.radius, DIGITS), round_sig(b.radius, DIGITS)],
        "error_increase": round_sig(option.increase, DIGITS),
        "reason": reasons.merge(option.separation, (a.radius, b.radius), option.increase, scene.params),
    }
    return rest, entry


def _not_fittable(document: dict[str, Any], lights: list[_Light]) -> str | None:
    """Why the panorama's irradiance is not the scene's (so fitting the rig to it would not
    help), or None when it is."""
    record = document.get("input", {})
    if record.get("kind") != "hdr":
        return "LDR input: clipped and tone-curved pixels are not the scene's irradiance"
    if record.get("made_by") == "pseudo-hdr":
        return "a pseudo-HDR of one LDR photo (thesis 4.4): its clipped pixels are not the scene's"
    if record.get("clipped_value") is not None:
        return "a merged bracket with pixels clipped in every frame: their radiance is a lower bound"
    if (document.get("metadata") or {}).get("crop") is not None:
        return "a partial panorama: its unknown area is not the scene's irradiance"
    estimated = [light for light in lights if light.record.get("irradiance_source", "measured") != "measured"]
    if estimated:
        return f"{len(estimated)} light(s) carry an estimated irradiance the pixels do not hold (sky model, clip prior)"
    if any(float(light.record.get("clipped_fraction", 0.0)) > 0.0 for light in lights):
        return "a light is clipped: its pixels are a lower bound"
    return None


def _fit_step(scene: _Scene, lights: list[_Light], sh: np.ndarray) -> tuple[dict[str, Any], list[_Light], np.ndarray]:
    """Phase 3: :func:`fit_rig` on the scorer's (turned) normals against a truth at
    ``params.fit_truth_width`` columns, kept only if it lowers the diffuse error there.
    Fitted lights keep ``irradiance_measured``. Returns the fit's block and the rig."""
    params = scene.params
    if not params.fit:
        return {"applied": False, "reason": "fit=False"}, lights, sh
    why_not = _not_fittable(scene.document, lights)
    if why_not is not None:
        return {"applied": False, "reason": f"not fitted: {why_not}"}, lights, sh
    scorer = scene.scorer
    if params.fit_truth_width != scorer.truth_width:  # the fit's own, finer truth (same turned normals)
        scorer = Scorer(scorer.pixels, params.normals, params.fit_truth_width)
    before = scorer.error([light.record for light in lights], sh)
    directions = np.array([light.direction for light in lights]).reshape(-1, 3)
    irradiance = np.array([light.irradiance for light in lights]).reshape(-1, 3)
    gains, fitted_sh = fit_rig(directions, irradiance, scorer.normals, scorer.truth, params.fit_gain_range)
    fitted = [_Light(light.record | {"irradiance_measured": light.record["irradiance"],
                                     "irradiance": [round_sig(float(c)) for c in light.irradiance * gain],
                                     "irradiance_source": "fitted"}, light.sources)
              for light, gain in zip(lights, gains)]
    after = scorer.error([light.record for light in fitted], fitted_sh)
    block: dict[str, Any] = {
        "error_before": round_sig(before, DIGITS), "error_after": round_sig(after, DIGITS),
        "gains": [round_sig(float(g), DIGITS) for g in gains], "gain_range": list(params.fit_gain_range),
    }
    applied = after < before
    block |= {"applied": applied, "reason": reasons.fit((len(lights), len(scorer.normals), before, after), applied, params)}
    return (block, fitted, fitted_sh) if applied else (block, lights, sh)


def _block(scene: _Scene, rig: str, lights: list[_Light], sh: np.ndarray, history: _History) -> dict[str, Any]:
    """The ``effects`` block of the decided rig (key order is the contract's, docs/effects.md)."""
    params = scene.params
    error = scene.error(lights, sh)
    key = scene.key(lights)
    detected = len(scene.document.get("lights", []))
    shadow_of = ["hard"] * len(lights) if rig == "full" else [key.mode if i == key.index else "none" for i in range(len(lights))]
    fraction = sh_directional_fraction(sh, scene.scorer.normals)
    ambient = "sh2" if fraction >= params.ambient_min_directional else "constant"
    return {
        "rig": rig,
        "direct_lights": {
            "count": len(lights), "detected": detected, "error": round_sig(error, DIGITS),
            "error_all_lights": round_sig(scene.error_full, DIGITS),
            "reason": reasons.direct_lights(rig, len(lights), detected, history.counts(), history.fit["applied"],
                                            (error, scene.error_full), params),
        },
        "lights": [{"from": list(light.sources), "role": "key" if i == key.index else "fill", "shadow": shadow_of[i]}
                   for i, light in enumerate(lights)],
        "folded": history.entries("fold"),
        "merges": history.entries("merge"),
        "fit": history.fit,
        "suppressed_reflections": history.entries("reflection"),
        "steps": [{"op": op, **entry} for op, entry in history.steps],
        "shadows": {
            "mode": key.mode, "key_light": key.index,
            "casters": [i for i, shadow in enumerate(shadow_of) if shadow != "none"],
            "key_share": round_sig(key.share, DIGITS),
            "angular_radius_deg": None if key.index is None else round_sig(lights[key.index].radius, DIGITS),
            "effective_radius_deg": None if key.index is None else round_sig(key.radius, DIGITS),
            "penumbra_ratio": None if key.index is None else round_sig(penumbra_ratio(key.radius), DIGITS),
            "reason": reasons.shadows(key.mode, None if key.index is None else key.radius, key.share, rig, params),
        },
        "ambient": {"mode": ambient, "directional_fraction": round_sig(fraction, DIGITS), "reason": reasons.ambient(ambient, fraction, params)},
        "specular": _specular(scene, lights),
        "reflections": _cubemap(scene),
        "params": params_to_dict(params),
    }


def _specular(scene: _Scene, lights: list[_Light]) -> dict[str, Any]:
    """Whether the brightest light peak stands ``specular_min_peak_stops`` over the mean luminance."""
    mean_luma = float(scene.document.get("ambient", {}).get("mean_luminance", 0.0))
    peaks = [float(np.asarray(light.record.get("peak_radiance", [0, 0, 0]), dtype=np.float64) @ LUMA_REC709) for light in lights]
    peak_stops = math.log2(max(peaks) / mean_luma) if peaks and max(peaks) > 0 and mean_luma > 0 else 0.0
    highlights = bool(peaks) and peak_stops >= scene.params.specular_min_peak_stops
    return {"highlights": highlights, "peak_over_mean_stops": round_sig(peak_stops, DIGITS),
            "reason": reasons.specular(highlights, peak_stops, scene.params)}


def _cubemap(scene: _Scene) -> dict[str, Any]:
    """Whether the environment's log2-luminance spread (:func:`log_luminance_stats` of the
    truth's downsampled panorama) is worth a cubemap."""
    contrast_stops, range_stops = log_luminance_stats(scene.scorer.small)
    cubemap = contrast_stops >= scene.params.cubemap_min_contrast_stops
    return {"cubemap": cubemap, "contrast_stops": round_sig(contrast_stops, DIGITS), "dynamic_range_stops": round_sig(range_stops, DIGITS),
            "reason": reasons.cubemap(cubemap, contrast_stops, range_stops, scene.params)}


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
    effects = decide_effects(document, pixels, params, rig=rig, scoring=scoring)
    out = dict(document)
    out["lights"] = [dict(record) for record in effects.lights]
    ambient = dict(document.get("ambient", {}))
    ambient["sh"] = [[round_sig(float(c)) for c in row] for row in effects.sh]
    out["ambient"] = ambient
    out["effects"] = effects.block
    return out
