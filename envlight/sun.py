"""The sun: which detected light it is, how bright it was, and the panorama's orientation.

Pure functions; the pipeline hook is :func:`apply_sun` (called by :mod:`envlight.jobs`).
Where the sun is and how bright a clear sky makes it, from place and time alone, is
:mod:`envlight.solar`'s (:func:`~envlight.solar.solar_position`, :func:`~envlight.solar.ineichen_perez`).

Frames and headings
-------------------
Compass azimuth ``A`` is measured from true north towards east, in [0, 360). A panorama's
heading ``H`` (GPano ``PoseHeadingDegrees``) is the compass azimuth of its centre column.
In envlight-v1 the image's right is +X and azimuth grows to the right, which is clockwise
seen from above — the same sense as the compass — so a light at panorama azimuth ``φ`` has
compass azimuth ``A = (H + φ) mod 360``, and the world direction (east, north, up) is
``(cos θ sin A, cos θ cos A, sin θ)``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from envlight.clipping import at_clip_level
from envlight.detect import light_properties, luminance
from envlight.errors import check_choice, check_range
from envlight.frame import (
    LUMA_REC709,
    angular_distance_deg,
    azimuth_elevation_to_direction,
    direction_grid,
    direction_to_azimuth_elevation,
    direction_to_pixel,
)
from envlight.rig import light_to_dict, round_sig
from envlight.solar import (
    GROUND_ALBEDO,
    METHODS,
    SolarPosition,
    clear_sky_direct,
    sky_horizontal_irradiance,
    solar_position,
    sun_direct_ratios,
)

# --------------------------------------------------------------------------- orientation


def compass_azimuth_deg(azimuth_deg: float, heading_deg: float) -> float:
    """Compass azimuth of a panorama azimuth: ``A = (H + φ) mod 360`` (module docstring),
    in [0, 360) (a float remainder of a tiny negative sum, 360.0, is mapped to 0)."""
    value = float((heading_deg + azimuth_deg) % 360.0)
    return 0.0 if value >= 360.0 else value


def world_direction(azimuth_deg: float, elevation_deg: float, heading_deg: float) -> tuple[float, float, float]:
    """(east, north, up) unit vector of a panorama direction given the heading:
    ``(cos θ sin A, cos θ cos A, sin θ)`` with ``A`` from :func:`compass_azimuth_deg`."""
    a = math.radians(compass_azimuth_deg(azimuth_deg, heading_deg))
    t = math.radians(elevation_deg)
    return (math.cos(t) * math.sin(a), math.cos(t) * math.cos(a), math.sin(t))


def panorama_direction(position: SolarPosition, heading_deg: float) -> np.ndarray:
    """The sun's direction in the panorama's envlight-v1 frame: azimuth ``φ = A − H``
    (wrapped to [-180, 180)), elevation the apparent elevation."""
    phi = (position.azimuth_deg - heading_deg + 180.0) % 360.0 - 180.0
    return azimuth_elevation_to_direction(math.radians(phi), math.radians(position.elevation_deg))


def sky_model_irradiance(lower: float, zenith_deg: float, sky_y: float, *, altitude_m: float = 0.0,
                         linke_turbidity: float = 3.0, estimate: str = "geometric-mean",
                         ground_ratio: float | None = None) -> tuple[float | None, float | None, float, float]:
    """A clipped sun's irradiance from its two bounds (step 3 of :func:`apply_sun`): the
    clipped measurement ``lower`` and the upper bound ``E_up`` — the clear-sky value
    ``E_clear = (DNI/DHI)(z) · E_sky,h`` (:func:`envlight.solar.clear_sky_direct`: Ineichen &
    Perez 2002 times the sky's measured diffuse horizontal luminance irradiance ``sky_y``),
    or, given ``ground_ratio`` (the DNI/DHI the ground reads,
    :func:`envlight.solar.ground_direct_ratio`), the lesser of that and ``ground_ratio ·
    E_sky,h`` (haze lowers the beam), at least ``lower`` (the clipped sun holds at least what
    was measured). ``estimate`` "geometric-mean": ``sqrt(lower · E_up)``; "clear-sky":
    ``E_up``. Domain: ``lower``, ``sky_y`` ≥ 0 in the panorama's units, zenith in degrees,
    ``ground_ratio`` ≥ 0. Returns ``(estimate, E_up, DNI, DHI)``; the first two None when
    DHI or ``sky_y`` is 0 (no clear-sky ratio to scale)."""
    upper, dni, dhi = clear_sky_direct(zenith_deg, sky_y, altitude_m=altitude_m, linke_turbidity=linke_turbidity)
    if upper is None:
        return None, None, dni, dhi
    if ground_ratio is not None:
        upper = max(min(upper, ground_ratio * sky_y), lower)
    return (math.sqrt(max(lower, 0.0) * upper) if estimate == "geometric-mean" else upper), upper, dni, dhi


# --------------------------------------------------------------------------- the sun step

DIRECTION_CHOICES = ("predicted", "detected")
#: How the clipped sun's energy is estimated from its two bounds (see :func:`apply_sun`).
ESTIMATES = ("geometric-mean", "clear-sky")


@dataclass(frozen=True)
class SunParams:
    """Parameters of :func:`apply_sun` (recorded in the JSON ``sun`` block).

    method: solar-position algorithm (:data:`METHODS`).
    tolerance_deg: a light is the sun when its direction is within this angle of the
        predicted one (with a heading), or its elevation within it (without). 10° covers
        the centroid bias of a clipped sun's region in an LDR photo (3–7° measured on the
        corpus, docs/sun.md) plus a phone compass's typical error.
    direction: "predicted" — the sun light's direction is set to the solar position (with
        a heading; its elevation only, without), "detected" — keep the region's centroid.
    linke_turbidity: TL of the Ineichen–Perez clear sky (2 very clear, 3 typical, 5+ hazy).
    min_clipped_fraction: the sky-model energy replaces the measured one only when at least
        this share of the sun region is clipped (LDR), and only if it is larger. A light
        whose energy the clipped-light estimate already gave (``irradiance_source:
        "estimated"``, envlight.recover) keeps it, the sky model's value (its range's lower
        bound as ``E_clip``) recorded beside it (:func:`cross_check`). In a merged
        bracket (``apply_sun(merged=True)``) any pixel clipped in every frame counts: the
        region is grown far beyond the clipped core there (HDR growth), so its clipped share
        is small (1–17 % for the corpus suns at −8 EV) while the core, 21–53 % of the
        measured energy, is only a lower bound.
    estimate: "geometric-mean" (default) — ``sqrt(E_clipped · E_up)``, the log-space
        midpoint of the two bounds; "clear-sky" — the upper bound ``E_up`` itself (the
        record's ``upper_irradiance``: the clear-sky value, or less where the ground reads).
    ground_albedo: for a sun whose estimate carries the ground-against-sky cue (envlight.recover),
        ``E_up`` is at most what the ground reads at the true elevation
        (:func:`envlight.solar.ground_direct_ratio` with this albedo; fitted,
        :data:`envlight.solar.GROUND_ALBEDO`); 0: the clear sky alone. Such a sun keeps its
        estimate, so for it this, ``estimate`` and ``linke_turbidity`` set only the value
        recorded beside it (:func:`cross_check`).
    """

    method: str = "meeus1998"
    tolerance_deg: float = 10.0
    direction: str = "predicted"
    linke_turbidity: float = 3.0
    min_clipped_fraction: float = 0.5
    estimate: str = "geometric-mean"
    ground_albedo: float = GROUND_ALBEDO

    def __post_init__(self) -> None:
        check_choice("method", self.method, METHODS)
        check_choice("direction", self.direction, DIRECTION_CHOICES)
        check_choice("estimate", self.estimate, ESTIMATES)
        check_range("tolerance_deg", self.tolerance_deg, 0.0, 180.0, open_low=True)
        check_range("linke_turbidity", self.linke_turbidity, 1.0, 10.0)
        check_range("min_clipped_fraction", self.min_clipped_fraction, 0.0, 1.0)
        check_range("ground_albedo", self.ground_albedo, 0.0, 1.0)


@dataclass(frozen=True)
class SunResult:
    """What :func:`apply_sun` decided. ``lights`` are the detected lights, in order, with
    the sun's direction/irradiance updated; ``sun_index`` points at the sun (or None)."""

    lights: tuple[Any, ...]
    sun_index: int | None
    status: str
    position: SolarPosition | None
    heading_deg: float | None
    heading_source: str | None
    record: dict[str, Any]


def _light_at(lights: list[Any], labels: np.ndarray, direction: np.ndarray) -> int | None:
    """Index of the light whose region (``labels``) holds the pixel of ``direction``, or None."""
    h, w = labels.shape
    u, v = direction_to_pixel(direction, w, h)
    label = int(labels[min(max(int(round(float(v))), 0), h - 1), int(round(float(u))) % w])
    for i, light in enumerate(lights):
        if label > 0 and light.label == label:
            return i
    return None


#: Radius (°) of the disc around a predicted sun that stands in for an unkept clipped sun.
CLIPPED_SUN_RADIUS_DEG = 2.0


def _clipped_sun_light(image: np.ndarray, labels: np.ndarray, direction: np.ndarray, clip_level: float,
                       valid: np.ndarray | None, *, cct_method: str | None = "ohno2013") -> Any:
    """A light made of the clipped pixels within :data:`CLIPPED_SUN_RADIUS_DEG` of a predicted
    sun whose pixel is clipped but belongs to no kept light (e.g. beyond ``max_lights``), or None.
    Its properties are those of :func:`envlight.detect.light_properties` on that disc."""
    h, w = labels.shape
    u, v = direction_to_pixel(direction, w, h)
    row, col = min(max(int(round(float(v))), 0), h - 1), int(round(float(u))) % w
    at_clip = at_clip_level(image, clip_level) > 0.0
    if not at_clip[row, col] or labels[row, col] != 0 or (valid is not None and not valid[row, col]):
        return None
    near = direction_grid(h, w) @ np.asarray(direction, dtype=np.float32) >= np.float32(math.cos(math.radians(CLIPPED_SUN_RADIUS_DEG)))
    mask = near & at_clip & (labels == 0)
    if valid is not None:
        mask &= valid
    (light,) = light_properties(image, luminance(image), mask.astype(np.int32), 1, clipped=at_clip.astype(np.float32),
                                cct_method=cct_method or "ohno2013")
    return replace(light, label=int(labels.max()) + 1)


#: The ``status`` the sun record states for each outcome of :func:`apply_sun`.
STATUS_TEXT = {
    "no place and time": "no place and time",
    "below horizon": "below horizon",
    "not found": "not found near the prediction (hidden or overcast)",
    "found": "found",
}


def apply_sun(
    lights: tuple[Any, ...] | list[Any],
    labels: np.ndarray,
    image: np.ndarray,
    metadata: Any,
    params: SunParams = SunParams(),
    *,
    clip_level: float | None = None,
    valid: np.ndarray | None = None,
    cct_method: str = "ohno2013",
    merged: bool = False,
) -> SunResult:
    """Find the sun among detected ``lights`` (:class:`envlight.detect.Light`) from the
    photo's place, time and heading (:class:`envlight.metadata.PhotoMetadata`).

    1. Solar position at ``metadata.time_utc`` and (latitude, longitude, altitude)
       (:func:`_predict`).
    2. With a heading: predicted direction (:func:`panorama_direction`); the light whose
       region contains the predicted direction (centroid within 2 × ``tolerance_deg``), else
       the nearest light within ``tolerance_deg``, is the sun (:func:`_match_direction`). If
       none is, but the predicted pixel is clipped and in no kept light (an LDR sun whose
       region fell beyond ``max_lights``), the clipped pixels within 2° of it become the sun
       light (appended, :func:`_clipped_sun_light`). Without: the most irradiant light whose
       elevation is within ``tolerance_deg`` of the sun's (:func:`_match_elevation`); the
       heading is then estimated from it (``heading_source: "sun"``). A sun below the
       horizon, or no light near it (overcast, hidden), gives no sun. Any other light
       recognised as the sun in the image is given up (:func:`_label`); with
       ``direction="predicted"`` the sun light takes the solar position (:func:`_predicted_direction`).
    3. Clipped sun (LDR: ``clipped_fraction ≥ min_clipped_fraction``; ``merged``: any pixel
       clipped in every frame): its true irradiance
       lies between two bounds. Lower: the clipped measurement ``E_clip`` (clipping only
       removes energy). Upper: the clear-sky value ``E_clear = (DNI/DHI)_clear(z) · E_sky,h``
       — the Ineichen–Perez direct/diffuse ratio at the sun's zenith (haze and cloud only
       lower it) times the sky's measured diffuse horizontal irradiance
       (:func:`sky_horizontal_irradiance`, luminance) — at most what the ground reads
       (``ground_albedo``; the record's ``upper_irradiance``). The estimate is their geometric mean
       ``sqrt(E_clip · E_up)`` (``estimate="geometric-mean"``: the value whose worst-case
       factor error over the interval is smallest, ``sqrt(E_up/E_clip)``) or ``E_up``
       (``"clear-sky"``), in the sun region's chromaticity, used only if above ``E_clip``
       (``irradiance_source: "sky-model"``; :func:`sky_model_irradiance`, :func:`_sun_energy`).
       A sun the clipped-light estimate already gave energy to (``irradiance_source:
       "estimated"``, its sky's direct beam in its disc) keeps that energy; the sky model's
       value is recorded beside it (:func:`cross_check`).

    ``labels``/``image``: the analysis-resolution label map and image the lights came from.
    ``clip_level``: where the image saturates (an LDR photo's clip level, or with ``merged``
    a merged bracket's value of pixels clipped in every frame); None: nothing is clipped.
    The record (``SunResult.record``) gathers each phase's findings in that order, and the
    outcome's :data:`STATUS_TEXT`.
    """
    lights = list(lights)
    heading = getattr(metadata, "heading_deg", None)
    heading_source = "metadata" if heading is not None else None
    record: dict[str, Any] = {"params": dataclasses.asdict(params)}

    def outcome(index: int | None, status: str, position: SolarPosition | None) -> SunResult:
        record["status"] = STATUS_TEXT[status]
        return SunResult(tuple(lights), index, status, position, heading, heading_source, record)

    if metadata is None or not metadata.has_place_and_time:
        return outcome(None, "no place and time", None)
    position, predicted, found = _predict(metadata, heading, params)
    record |= found
    if not position.above_horizon:
        return outcome(None, "below horizon", position)
    if predicted is not None:
        index, found = _match_direction(lights, labels, predicted, params)
        if index is None and clip_level is not None:
            clipped_sun = _clipped_sun_light(image, labels, predicted, clip_level, valid, cct_method=cct_method)
            if clipped_sun is not None:  # the sun is there, clipped, but its region was not kept as a light
                lights.append(clipped_sun)
                index, found = len(lights) - 1, found | {"match": "clipped at the prediction"}
    else:
        index, found = _match_elevation(lights, position, params)
        if index is not None:
            heading, heading_source = (position.azimuth_deg - lights[index].azimuth_deg) % 360.0, "sun"
    record |= found
    if index is None:
        return outcome(None, "not found", position)
    sun = lights[index]
    record |= _label(lights, index)
    changes = _predicted_direction(sun, position, heading, record["match"]) if params.direction == "predicted" else {}
    record |= {"direction_source": params.direction, "irradiance_source": str(getattr(sun, "irradiance_source", "measured"))}
    energy, found = _sun_energy(sun, image, labels, valid, position, params, altitude_m=metadata.altitude_m or 0.0,
                                clip_level=clip_level, merged=merged)
    record |= found
    lights[index] = replace(sun, **(changes | energy))
    return outcome(index, "found", position)


def photo_solar_position(metadata: Any, params: SunParams) -> SolarPosition:
    """The sun's position at a photo's place and time (:func:`solar_position` with
    ``params.method``); ``metadata`` must have them (``has_place_and_time``)."""
    return solar_position(metadata.time_utc, metadata.latitude, metadata.longitude, altitude_m=metadata.altitude_m or 0.0,
                          method=params.method)


def _predict(metadata: Any, heading: float | None, params: SunParams) -> tuple[SolarPosition, np.ndarray | None, dict[str, Any]]:
    """Phase 1: the solar position (:func:`photo_solar_position`), the sun's direction in the
    panorama (:func:`panorama_direction`; None without a heading), and their record."""
    position = photo_solar_position(metadata, params)
    block: dict[str, Any] = {
        "compass_azimuth_deg": round_sig(position.azimuth_deg), "elevation_deg": round_sig(position.elevation_deg),
        "time_utc": metadata.time_utc.isoformat(),
    }
    predicted = None if heading is None else panorama_direction(position, heading)
    if predicted is not None:
        block["direction"] = [round_sig(float(c)) for c in predicted]
    return position, predicted, {"predicted": block}


def _match_direction(lights: list[Any], labels: np.ndarray, predicted: np.ndarray, params: SunParams) -> tuple[int | None, dict[str, Any]]:
    """Phase 2 with a heading: the light whose region holds the ``predicted`` direction (within
    2 × ``tolerance_deg`` of its centroid), else the nearest within ``tolerance_deg``, or None;
    and the record (the matched light's angle, or the nearest's, and how it matched)."""
    if not lights:
        return None, {}
    angles = [float(angular_distance_deg(np.asarray(light.direction), predicted)) for light in lights]
    best = int(np.argmin(angles))
    containing = _light_at(lights, labels, predicted)
    if containing is not None and angles[containing] <= 2.0 * params.tolerance_deg:
        return containing, {"nearest_light_angle_deg": round_sig(angles[containing], 4), "match": "region"}
    if angles[best] <= params.tolerance_deg:
        return best, {"nearest_light_angle_deg": round_sig(angles[best], 4), "match": "direction"}
    return None, {"nearest_light_angle_deg": round_sig(angles[best], 4)}


def _match_elevation(lights: list[Any], position: SolarPosition, params: SunParams) -> tuple[int | None, dict[str, Any]]:
    """Phase 2 without a heading: the most irradiant light whose elevation is within
    ``tolerance_deg`` of the sun's, or None; and the record (the nearest elevation offset)."""
    if not lights:
        return None, {}
    offsets = [abs(light.elevation_deg - position.elevation_deg) for light in lights]
    near = [i for i, off in enumerate(offsets) if off <= params.tolerance_deg]
    found: dict[str, Any] = {"nearest_light_elevation_offset_deg": round_sig(min(offsets), 4)}
    if not near:
        return None, found
    return max(near, key=lambda i: (lights[i].irradiance_luminance, -i)), found | {"match": "elevation"}


def _label(lights: list[Any], index: int) -> dict[str, Any]:
    """One sun: any other light recognised as the sun in the image (``kind == "sun"``) is
    given up for ``lights[index]`` (its ``kind`` and ``direction_uncertainty_deg`` cleared in
    ``lights``, in place), the
    disagreement kept in the record (``image_sun``: the last such light, its angle to the sun)."""
    sun = lights[index]
    found: dict[str, Any] = {"light_index": index, "detected_direction": [round_sig(c) for c in sun.direction]}
    for j, other in enumerate(lights):
        if j != index and getattr(other, "kind", None) == "sun":
            lights[j] = replace(other, kind=None, direction_uncertainty_deg=None)  # no longer a sun
            angle = float(angular_distance_deg(np.asarray(other.direction), np.asarray(sun.direction)))
            found["image_sun"] = {"light_index": j, "angle_deg": round_sig(angle, 4)}
    return found


def _predicted_direction(sun: Any, position: SolarPosition, heading: float | None, match: str) -> dict[str, Any]:
    """The sun light's direction set to the solar position: its apparent elevation, and the
    azimuth ``φ = A − H`` (wrapped to [-180, 180)) — the light's own azimuth when it was
    matched by elevation (the heading was estimated from it; the image's placement
    uncertainty, ``direction_uncertainty_deg``, kept: it bounds that azimuth), else the
    solar position's, the image's uncertainty dropped."""
    if match == "elevation" or heading is None:  # the azimuth, and so the heading, stay the image's
        direction = azimuth_elevation_to_direction(math.radians(sun.azimuth_deg), math.radians(position.elevation_deg))
        uncertainty = getattr(sun, "direction_uncertainty_deg", None)
    else:
        direction = panorama_direction(position, heading)
        uncertainty = None  # the solar position: the image's placement no longer holds
    a, e = direction_to_azimuth_elevation(direction)
    return {"direction": tuple(float(c) for c in direction), "azimuth_deg": float(np.degrees(a)), "elevation_deg": float(np.degrees(e)),
            "direction_uncertainty_deg": uncertainty}


def _sun_energy(sun: Any, image: np.ndarray, labels: np.ndarray, valid: np.ndarray | None, position: SolarPosition,
                params: SunParams, *, altitude_m: float, clip_level: float | None, merged: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """Phase 3: a clipped sun's irradiance from the sky model (:func:`sky_model_irradiance`);
    a light that carries :mod:`envlight.recover`'s estimate keeps it, the sky model's value
    recorded beside it (:func:`cross_check`). Returns the changes to the sun light and the record."""
    lower_bound = sun.clipped_fraction > 0.0 if merged else sun.clipped_fraction >= params.min_clipped_fraction
    lower_bound = lower_bound or sun.irradiance_source == "estimated"  # its energy was estimated from clipped pixels
    if clip_level is None or not lower_bound:
        return {}, {}
    sky = sky_horizontal_irradiance(image, labels == sun.label, valid)
    prior = sun.irradiance_luminance if sun.irradiance_source == "estimated" else None  # envlight.recover's estimate
    lower = sun.irradiance_range[0] if prior is not None and sun.irradiance_range is not None else sun.irradiance_luminance
    sky_y = float(np.dot(sky, LUMA_REC709))
    _, ground = sun_direct_ratios(math.cos(math.radians(position.zenith_deg)), (sun.cues or {}).get("log_ground_over_sky", 0.0),  # recover's cue
                                  albedo=params.ground_albedo, altitude_m=altitude_m, linke_turbidity=params.linke_turbidity)
    energy, upper, dni, dhi = sky_model_irradiance(lower, position.zenith_deg, sky_y, altitude_m=altitude_m,
                                                   linke_turbidity=params.linke_turbidity, estimate=params.estimate, ground_ratio=ground)
    colour = np.asarray(sun.color_rgb, dtype=np.float64)
    colour_y = float(np.dot(colour, LUMA_REC709))
    model: dict[str, Any] = {"model": "ineichen-perez-2002", "dni_w_m2": round_sig(dni, 5), "dhi_w_m2": round_sig(dhi, 5),
                             "sky_horizontal_irradiance": [round_sig(float(c)) for c in sky]}
    if ground is not None:  # at most the clear sky's: what could bound the beam
        model["ground_dni_over_dhi"] = round_sig(ground, 5)
    found: dict[str, Any] = {"sky_model": model}
    if energy is None or upper is None or not colour_y > 0.0:
        return {}, found
    model.update(dni_over_dhi=round_sig(dni / dhi, 5), clear_sky_irradiance=round_sig(dni / dhi * sky_y),
                 upper_irradiance=round_sig(upper), clipped_irradiance=round_sig(lower))
    if prior is not None:  # two estimates of one sun: the image's is kept, the disagreement recorded
        return {}, found | {"cross_check": cross_check(prior, sun.irradiance_range, energy)}
    if not energy > sun.irradiance_luminance:
        return {}, found
    changes = {"irradiance": tuple(float(c) for c in colour / colour_y * energy), "irradiance_source": "sky-model"}
    return changes, found | {"irradiance_source": "sky-model", "irradiance_measured": [round_sig(c) for c in sun.irradiance]}


def cross_check(prior: float, prior_range: tuple[float, float] | None, sky_model: float) -> dict[str, Any]:
    """The record comparing a sun's two energy estimates: ``prior`` (luminance irradiance from
    the image's cues, :mod:`envlight.recover`, with its ``[low, high]`` range) and
    ``sky_model`` (from place and time, :func:`sky_model_irradiance`): their ratio, whether
    the sky model falls inside the prior's range, and the value used — the image's, which
    already holds its sky's direct beam (:func:`envlight.recover.recover_clipped`).
    Combining the two, ``sqrt(prior · sky_model)``, pulled the estimate towards the clipped
    measure (``sky_model`` is ``sqrt(E_clip · E_up)`` under the default ``estimate``): on the 8 sun scenes × 13
    captures, held out, tagged photos scored 0.250 against 0.179 without their metadata
    (docs/accuracy.md "Sun and metadata"). Domain: both > 0."""
    low, high = prior_range if prior_range is not None else (prior, prior)
    return {
        "prior_irradiance": round_sig(prior), "prior_range": [round_sig(low), round_sig(high)], "sky_model_irradiance": round_sig(sky_model),
        "sky_model_over_prior": round_sig(sky_model / prior, 4) if prior > 0.0 else None,
        "agree": bool(low <= sky_model <= high), "used": "the image's estimate", "irradiance": round_sig(prior),
    }


def annotate_document(document: dict[str, Any], sun: SunResult, metadata: Any, *, width: int, height: int, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Add the sun and orientation to a ``lights.json`` document (a new dict is returned).

    The sun light gets ``kind: "sun"``, its updated direction /
    ``pixel`` (in a ``width`` × ``height`` canvas) / irradiance, ``irradiance_source`` and
    ``sun_match_deg``. Blocks: ``metadata`` (what was found and used), ``orientation``
    (heading and its source, or that directions are camera-frame only) and ``sun``.
    ``extra`` goes into the ``metadata`` block (e.g. the applied ``--yaw``). Each light's
    compass direction is added by :func:`orient_lights`, once the rig is final.
    """
    out = dict(document)
    lights = [dict(light) for light in document.get("lights", [])]
    lights += [light_to_dict(light) for light in sun.lights[len(lights):]]  # a sun made by apply_sun
    heading = sun.heading_deg
    for i, (record, light) in enumerate(zip(lights, sun.lights, strict=True)):
        if getattr(light, "direction_uncertainty_deg", None) is None:  # the sun step gave the sun up, or set its direction
            record.pop("direction_uncertainty_deg", None)
        if i != sun.sun_index and getattr(light, "kind", None) is None:
            record.pop("kind", None)  # the sun step gave the image's sun up for the predicted one
        if i == sun.sun_index:
            record["kind"] = "sun"
            record["direction"] = [round_sig(c) for c in light.direction]
            record["azimuth_deg"] = round_sig(light.azimuth_deg)
            record["elevation_deg"] = round_sig(light.elevation_deg)
            u, v = direction_to_pixel(np.asarray(light.direction), width, height)
            record["pixel"] = [round_sig(float(u), 6), round_sig(float(v), 6)]
            record["irradiance"] = [round_sig(c) for c in light.irradiance]
            record["irradiance_source"] = sun.record.get("irradiance_source", "measured")
            if "irradiance_measured" in sun.record:
                record["irradiance_measured"] = sun.record["irradiance_measured"]
            if "nearest_light_angle_deg" in sun.record:
                record["sun_match_deg"] = sun.record["nearest_light_angle_deg"]
    out["lights"] = lights
    block = metadata.record() if metadata is not None else {"found": False}
    block.update(extra or {})
    out["metadata"] = block
    if not block.get("found") and not extra:  # nothing found: one block says so, nothing else changes
        block["orientation"] = "no heading: directions are in the camera (panorama) frame only"
        block["sun"] = sun.record.get("status")
        return out
    if heading is not None:
        out["orientation"] = {
            "heading_deg": round_sig(heading), "heading_source": sun.heading_source,
            "world_frame": "east-north-up", "compass_azimuth": "heading_deg + azimuth_deg (mod 360)",
        }
    else:
        out["orientation"] = {"heading_deg": None, "heading_source": None, "world_frame": None,
                              "note": "no heading: directions are in the camera (panorama) frame only"}
    out["sun"] = sun.record
    return out


def orient_lights(document: dict[str, Any]) -> dict[str, Any]:
    """Every light's ``compass_azimuth_deg`` and ``world_direction_enu`` (east, north, up),
    from its azimuth and elevation and the document's ``orientation.heading_deg``: the one
    place they are computed, run on the final rig (after the adaptive step merged or
    replaced light records); a document without a heading is returned unchanged."""
    heading = (document.get("orientation") or {}).get("heading_deg")
    if heading is None:
        return document
    out = dict(document)
    lights = []
    for light in document.get("lights", []):
        record = dict(light)
        record["compass_azimuth_deg"] = round_sig(compass_azimuth_deg(float(record["azimuth_deg"]), float(heading)))
        record["world_direction_enu"] = [
            round_sig(c) for c in world_direction(float(record["azimuth_deg"]), float(record["elevation_deg"]), float(heading))
        ]
        lights.append(record)
    out["lights"] = lights
    return out
