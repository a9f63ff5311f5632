"""The sun: where it is (solar position), which detected light it is, and how bright it was.

Pure functions; the pipeline hook is :func:`apply_sun` (called by :mod:`envlight.jobs`).

Solar position
--------------
Two closed-form algorithms, chosen with ``method=`` (:data:`METHODS`), both implemented here
so envlight needs no extra dependency (pvlib pulls in pandas and scipy; astral would add a
package for ~40 lines of arithmetic):

* ``"meeus1998"`` (default): J. Meeus, *Astronomical Algorithms*, 2nd ed. 1998, ch. 25
  "lower accuracy" solar coordinates + ch. 12 sidereal time + ch. 13 horizontal
  coordinates — the algorithm of NOAA's solar calculator. Stated accuracy 0.01° in the
  Sun's longitude, valid for centuries around J2000.
* ``"psa2001"``: Blanco-Muriel et al. 2001, "Computing the solar vector", Solar Energy 70(5)
  431–441 (the PSA algorithm), 0.0083° mean error over 1999–2015, degrading slowly after.

Both are checked against the NREL SPA paper's published example (Reda & Andreas 2008,
table A5.1) in ``tests/test_sun.py``, and against pvlib's SPA on many dates in
``benchmarks/sun_accuracy.py`` (figures in docs/sun.md). The apparent elevation adds
atmospheric refraction with SPA's formula (Reda & Andreas 2008, eq. 42).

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

import math
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any

import numpy as np

from envlight.errors import ParameterError, check_choice

#: Standard atmosphere used for refraction when nothing is known (SPA's defaults are
#: 1010 hPa / 10 °C as well).
DEFAULT_PRESSURE_HPA = 1010.0
DEFAULT_TEMPERATURE_C = 10.0
#: Sun's angular radius (°) and standard refraction at the horizon (°): the sun's upper limb
#: is visible while the true elevation exceeds -(0.26667 + 0.5667) (SPA, eq. 42's guard).
SUN_RADIUS_DEG = 0.26667
HORIZON_REFRACTION_DEG = 0.5667


@dataclass(frozen=True)
class SolarPosition:
    """The sun seen from a place at an instant.

    ``azimuth_deg``: compass azimuth (from north towards east) in [0, 360).
    ``elevation_deg``: apparent elevation (with refraction) in [-90, 90];
    ``true_elevation_deg`` without it. ``zenith_deg = 90 − elevation_deg``.
    """

    azimuth_deg: float
    elevation_deg: float
    true_elevation_deg: float
    method: str

    @property
    def zenith_deg(self) -> float:
        return 90.0 - self.elevation_deg

    @property
    def above_horizon(self) -> bool:
        """True while any of the sun's disc is above the (refracted) horizon."""
        return self.true_elevation_deg > -(SUN_RADIUS_DEG + HORIZON_REFRACTION_DEG)


def julian_day(when: datetime) -> float:
    """Julian Day (UT) of an aware datetime: ``JD = unix_seconds / 86400 + 2440587.5``.

    A naive datetime is refused (its time zone would be a guess); domain: any aware
    datetime; range: JD as float64 (≈ 1e-5 s resolution near the present).
    """
    if when.tzinfo is None or when.utcoffset() is None:
        raise ParameterError(f"time={when.isoformat()!r} has no UTC offset; give an aware datetime")
    return when.timestamp() / 86400.0 + 2440587.5


def _meeus1998(jd: float, latitude: float, longitude: float) -> tuple[float, float, float]:
    """Sun's (declination δ°, hour angle H°, distance R au), Meeus 1998 ch. 25 (low accuracy).

    ``T = (JD − 2451545)/36525``; ``L0 = 280.46646 + 36000.76983 T + 0.0003032 T²``;
    ``M = 357.52911 + 35999.05029 T − 0.0001537 T²``; equation of centre
    ``C = (1.914602 − 0.004817 T − 0.000014 T²) sin M + (0.019993 − 0.000101 T) sin 2M +
    0.000289 sin 3M``; apparent longitude ``λ = L0 + C − 0.00569 − 0.00478 sin Ω`` with
    ``Ω = 125.04 − 1934.136 T``; obliquity ``ε = ε0(T) + 0.00256 cos Ω`` (eq. 22.2);
    ``α = atan2(cos ε sin λ, cos λ)``, ``δ = asin(sin ε sin λ)``; apparent sidereal time
    ``θ = 280.46061837 + 360.98564736629 (JD − 2451545) + 0.000387933 T² − T³/38710000
    + Δψ cos ε`` (eq. 12.4); local hour angle ``H = θ + longitude − α``.
    """
    t = (jd - 2451545.0) / 36525.0
    l0 = 280.46646 + 36000.76983 * t + 0.0003032 * t * t
    m = math.radians(357.52911 + 35999.05029 * t - 0.0001537 * t * t)
    e = 0.016708634 - 0.000042037 * t - 0.0000001267 * t * t
    c = (
        (1.914602 - 0.004817 * t - 0.000014 * t * t) * math.sin(m)
        + (0.019993 - 0.000101 * t) * math.sin(2.0 * m)
        + 0.000289 * math.sin(3.0 * m)
    )
    true_longitude = l0 + c
    anomaly = m + math.radians(c)
    distance = 1.000001018 * (1.0 - e * e) / (1.0 + e * math.cos(anomaly))
    omega = math.radians(125.04 - 1934.136 * t)
    lam = math.radians(true_longitude - 0.00569 - 0.00478 * math.sin(omega))
    eps0 = 23.0 + (26.0 + (21.448 - t * (46.8150 + t * (0.00059 - t * 0.001813))) / 60.0) / 60.0
    eps = math.radians(eps0 + 0.00256 * math.cos(omega))
    alpha = math.degrees(math.atan2(math.cos(eps) * math.sin(lam), math.cos(lam)))
    delta = math.degrees(math.asin(math.sin(eps) * math.sin(lam)))
    nutation_longitude = -0.00478 * math.sin(omega)  # Δψ (°), the term already in λ
    theta = (
        280.46061837 + 360.98564736629 * (jd - 2451545.0) + 0.000387933 * t * t - t**3 / 38710000.0
        + nutation_longitude * math.cos(eps)
    )
    return delta, theta + longitude - alpha, distance


def _psa2001(jd: float, latitude: float, longitude: float) -> tuple[float, float, float]:
    """Sun's (declination δ°, hour angle H°, distance R au), PSA (Blanco-Muriel et al. 2001).

    ``n = JD − 2451545``; ``Ω = 2.1429 − 0.0010394594 n``; ``L = 4.8950630 +
    0.017202791698 n``; ``g = 6.2400600 + 0.0172019699 n``; ``λ = L + 0.03341607 sin g +
    0.00034894 sin 2g − 0.0001134 − 0.0000203 sin Ω``; ``ε = 0.4090928 − 6.2140e-9 n +
    0.0000396 cos Ω`` (radians); ``GMST = 6.6974243242 + 0.0657098283 n + UT hours`` (h);
    ``H = 15 GMST + longitude − α``. PSA takes R = 1 au (its parallax uses the mean distance).
    """
    n = jd - 2451545.0
    hours = ((jd + 0.5) % 1.0) * 24.0
    omega = 2.1429 - 0.0010394594 * n
    mean_longitude = 4.8950630 + 0.017202791698 * n
    g = 6.2400600 + 0.0172019699 * n
    lam = mean_longitude + 0.03341607 * math.sin(g) + 0.00034894 * math.sin(2.0 * g) - 0.0001134 - 0.0000203 * math.sin(omega)
    eps = 0.4090928 - 6.2140e-9 * n + 0.0000396 * math.cos(omega)
    alpha = math.degrees(math.atan2(math.cos(eps) * math.sin(lam), math.cos(lam)))
    delta = math.degrees(math.asin(math.sin(eps) * math.sin(lam)))
    gmst = 6.6974243242 + 0.0657098283 * n + hours
    return delta, 15.0 * gmst + longitude - alpha, 1.0


#: Solar-position algorithms: name -> function (JD, lat°, lon°) -> (δ°, H°, R au).
METHODS: dict[str, Callable[[float, float, float], tuple[float, float, float]]] = {
    "meeus1998": _meeus1998,
    "psa2001": _psa2001,
}


def refraction_deg(true_elevation_deg: float, pressure_hpa: float = DEFAULT_PRESSURE_HPA, temperature_c: float = DEFAULT_TEMPERATURE_C) -> float:
    """Atmospheric refraction (°) to add to the true elevation ``e0`` (SPA, Reda & Andreas
    2008, eq. 42): ``Δe = (P/1010)(283/(273 + T)) · 1.02 / (60 tan(e0 + 10.3/(e0 + 5.11)))``.

    Applied only while ``e0 ≥ −(0.26667 + 0.5667)°`` (the sun's disc can be seen), else 0.
    Domain: e0 in [-90, 90]°, P > 0 hPa, T > −273 °C; range: ≈ [0, 0.6]°.
    """
    if true_elevation_deg < -(SUN_RADIUS_DEG + HORIZON_REFRACTION_DEG):
        return 0.0
    e0 = true_elevation_deg
    return (pressure_hpa / 1010.0) * (283.0 / (273.0 + temperature_c)) * 1.02 / (
        60.0 * math.tan(math.radians(e0 + 10.3 / (e0 + 5.11)))
    )


def solar_position(
    when: datetime,
    latitude: float,
    longitude: float,
    *,
    altitude_m: float = 0.0,
    pressure_hpa: float | None = None,
    temperature_c: float = DEFAULT_TEMPERATURE_C,
    method: str = "meeus1998",
) -> SolarPosition:
    """Apparent position of the sun at ``when`` (aware datetime) seen from (latitude,
    longitude) in degrees (north, east positive).

    Horizontal coordinates (Meeus 1998, eqs. 13.5–13.6): ``sin e0 = sin φ sin δ +
    cos φ cos δ cos H``; azimuth from north ``A = atan2(sin H, cos H sin φ − tan δ cos φ)
    + 180°``; the topocentric parallax ``ξ = 8.794″ / R`` lowers the elevation by
    ``ξ cos e0`` (Meeus ch. 40, to first order); refraction by :func:`refraction_deg`, with
    the pressure from the altitude (``P = 1013.25 (1 − 2.25577e-5 h)^5.25588`` hPa, ISO 2533)
    unless given. Domain: latitude in [-90, 90], longitude any (wrapped); range: see
    :class:`SolarPosition`.
    """
    check_choice("method", method, METHODS)
    if not (math.isfinite(latitude) and -90.0 <= latitude <= 90.0):
        raise ParameterError(f"latitude={latitude!r} must be in [-90, 90] degrees")
    if not math.isfinite(longitude):
        raise ParameterError(f"longitude={longitude!r} must be a finite number of degrees")
    jd = julian_day(when)
    delta, hour_angle, distance = METHODS[method](jd, latitude, longitude)
    phi, d, h = math.radians(latitude), math.radians(delta), math.radians(hour_angle)
    sin_e = math.sin(phi) * math.sin(d) + math.cos(phi) * math.cos(d) * math.cos(h)
    e_geo = math.degrees(math.asin(max(-1.0, min(1.0, sin_e))))
    azimuth = math.degrees(math.atan2(math.sin(h), math.cos(h) * math.sin(phi) - math.tan(d) * math.cos(phi))) + 180.0
    parallax = (8.794 / 3600.0) / distance
    e_true = e_geo - parallax * math.cos(math.radians(e_geo))
    if pressure_hpa is None:
        pressure_hpa = 1013.25 * max(1.0 - 2.25577e-5 * altitude_m, 0.05) ** 5.25588
    e_apparent = e_true + refraction_deg(e_true, pressure_hpa, temperature_c)
    return SolarPosition(
        azimuth_deg=float(azimuth % 360.0),
        elevation_deg=float(min(e_apparent, 90.0)),
        true_elevation_deg=float(e_true),
        method=method,
    )


def utc(when: datetime) -> datetime:
    """``when`` converted to UTC (aware datetimes only)."""
    julian_day(when)  # validates awareness
    return when.astimezone(timezone.utc)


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
    from envlight.frame import azimuth_elevation_to_direction

    phi = (position.azimuth_deg - heading_deg + 180.0) % 360.0 - 180.0
    return azimuth_elevation_to_direction(math.radians(phi), math.radians(position.elevation_deg))


# --------------------------------------------------------------------------- clear sky


def kasten_young_airmass(zenith_deg: float) -> float:
    """Relative optical air mass (Kasten & Young 1989, "Revised optical air mass tables and
    approximation formula", Applied Optics 28(22)):
    ``m = 1 / (cos z + 0.50572 (96.07995 − z)^−1.6364)``, z the apparent zenith in degrees.
    Domain z in [0, 90]° (clamped); range [1, ≈38]."""
    z = min(max(zenith_deg, 0.0), 90.0)
    return 1.0 / (math.cos(math.radians(z)) + 0.50572 * (96.07995 - z) ** -1.6364)


def ineichen_perez(zenith_deg: float, *, altitude_m: float = 0.0, linke_turbidity: float = 3.0, dni_extra: float = 1366.1) -> tuple[float, float, float]:
    """Clear-sky (GHI, DNI, DHI) in W/m² (Ineichen & Perez 2002, "A new airmass independent
    formulation for the Linke turbidity coefficient", Solar Energy 73(3); as in pvlib's
    ``clearsky.ineichen``):

    ``GHI = cg1 I0 cos z exp(−cg2 AM (fh1 + fh2 (TL − 1)))``,
    ``DNI = min(b I0 exp(−0.09 AM (TL − 1)), GHI (1 − (0.1 − 0.2 e^−TL)/(0.1 + 0.882/fh1))/cos z)``,
    ``DHI = GHI − DNI cos z``, with ``fh1 = e^(−h/8000)``, ``fh2 = e^(−h/1250)``,
    ``cg1 = 5.09e-5 h + 0.868``, ``cg2 = 3.92e-5 h + 0.0387``, ``b = 0.664 + 0.163/fh1`` and
    the absolute air mass ``AM`` = Kasten–Young × ``P/P0``. Domain: apparent zenith in degrees
    (≥ 90 gives zeros), altitude h in m, TL ≥ 1; range: W/m² ≥ 0.
    """
    if zenith_deg >= 90.0:
        return 0.0, 0.0, 0.0
    h = altitude_m
    pressure_ratio = max(1.0 - 2.25577e-5 * h, 0.05) ** 5.25588
    am = kasten_young_airmass(zenith_deg) * pressure_ratio
    cos_z = math.cos(math.radians(zenith_deg))
    fh1, fh2 = math.exp(-h / 8000.0), math.exp(-h / 1250.0)
    cg1, cg2 = 5.09e-5 * h + 0.868, 3.92e-5 * h + 0.0387
    tl = linke_turbidity
    ghi = cg1 * dni_extra * cos_z * max(math.exp(-cg2 * am * (fh1 + fh2 * (tl - 1.0))), 0.0)
    b = 0.664 + 0.163 / fh1
    bnci = dni_extra * max(b * math.exp(-0.09 * am * (tl - 1.0)), 0.0)
    bnci_2 = ghi * min(max((1.0 - (0.1 - 0.2 * math.exp(-tl)) / (0.1 + 0.882 / fh1)) / cos_z, 0.0), 1e20)
    dni = min(bnci, bnci_2)
    return ghi, dni, max(ghi - dni * cos_z, 0.0)


def sky_horizontal_irradiance(image: np.ndarray, exclude: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Diffuse horizontal irradiance of the sky in a panorama, RGB:
    ``E_h = Σ_{θ>0} L Ω max(0, sin θ)`` over upper-hemisphere pixels not in ``exclude``
    (the sun's region) and known (``valid``); unknown upper-hemisphere pixels count at the
    solid-angle mean radiance of the known sky pixels (a partial panorama's missing sky is
    neither dark nor bright). ``image`` (H, W, 3) linear; returns (3,) float64."""
    from envlight.frame import row_elevations, row_solid_angles

    h, w = image.shape[:2]
    sin_el = np.maximum(np.sin(row_elevations(h)), 0.0)
    omega = row_solid_angles(h, w)
    known = ~np.asarray(exclude, dtype=bool) if valid is None else (~np.asarray(exclude, dtype=bool)) & np.asarray(valid, dtype=bool)
    cosine = (omega * sin_el)[:, None] * known
    total = np.einsum("hwc,hw->c", image.astype(np.float64), cosine)
    if valid is not None:
        unknown = (omega * sin_el)[:, None] * ~np.asarray(valid, dtype=bool)
        area = float(np.sum((omega * (sin_el > 0))[:, None] * known))
        if area > 0.0 and unknown.any():
            mean = np.einsum("hwc,hw->c", image.astype(np.float64), (omega * (sin_el > 0))[:, None] * known) / area
            total = total + mean * float(np.sum(unknown))
    return total


def sky_model_irradiance(lower: float, zenith_deg: float, sky_y: float, *, altitude_m: float = 0.0,
                         linke_turbidity: float = 3.0, estimate: str = "geometric-mean") -> tuple[float | None, float | None, float, float]:
    """A clipped sun's irradiance from its two bounds (step 3 of :func:`apply_sun`): the
    clipped measurement ``lower`` and the clear-sky value ``E_clear = (DNI/DHI)(z) · E_sky,h``
    (Ineichen & Perez 2002, :func:`ineichen_perez`, times the sky's measured diffuse
    horizontal luminance irradiance ``sky_y``). ``estimate`` "geometric-mean":
    ``sqrt(lower · E_clear)``; "clear-sky": ``E_clear``. Domain: ``lower``, ``sky_y`` ≥ 0 in
    the panorama's units, zenith in degrees. Returns ``(estimate, E_clear, DNI, DHI)``; the
    first two None when DHI or ``sky_y`` is 0 (no clear-sky ratio to scale)."""
    _, dni, dhi = ineichen_perez(zenith_deg, altitude_m=altitude_m, linke_turbidity=linke_turbidity)
    if not (dhi > 0.0 and sky_y > 0.0):
        return None, None, dni, dhi
    upper = dni / dhi * sky_y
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
        this share of the sun region is clipped (LDR), and only if it is larger. In a merged
        bracket (``apply_sun(merged=True)``) any pixel clipped in every frame counts: the
        region is grown far beyond the clipped core there (HDR growth), so its clipped share
        is small (1–17 % for the corpus suns at −8 EV) while the core, 21–53 % of the
        measured energy, is only a lower bound.
    estimate: "geometric-mean" (default) — ``sqrt(E_clipped · E_clear)``, the log-space
        midpoint of the two bounds; "clear-sky" — the clear-sky value itself.
    """

    method: str = "meeus1998"
    tolerance_deg: float = 10.0
    direction: str = "predicted"
    linke_turbidity: float = 3.0
    min_clipped_fraction: float = 0.5
    estimate: str = "geometric-mean"

    def __post_init__(self) -> None:
        from envlight.errors import check_range

        check_choice("method", self.method, METHODS)
        check_choice("direction", self.direction, DIRECTION_CHOICES)
        check_choice("estimate", self.estimate, ESTIMATES)
        check_range("tolerance_deg", self.tolerance_deg, 0.0, 180.0, open_low=True)
        check_range("linke_turbidity", self.linke_turbidity, 1.0, 10.0)
        check_range("min_clipped_fraction", self.min_clipped_fraction, 0.0, 1.0)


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


def _round(value: float | None, digits: int = 7) -> float | None:
    from envlight.rig import round_sig

    return None if value is None else round_sig(value, digits)


def _light_at(lights: list[Any], labels: np.ndarray, direction: np.ndarray) -> int | None:
    """Index of the light whose region (``labels``) holds the pixel of ``direction``, or None."""
    from envlight.frame import direction_to_pixel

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
    from envlight.detect import at_clip_level, light_properties, luminance
    from envlight.frame import direction_grid, direction_to_pixel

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
    from dataclasses import replace

    return replace(light, label=int(labels.max()) + 1)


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

    1. Solar position at ``metadata.time_utc`` and (latitude, longitude, altitude).
    2. With a heading: predicted direction (:func:`panorama_direction`); the light whose
       region contains the predicted direction (centroid within 2 × ``tolerance_deg``), else
       the nearest light within ``tolerance_deg``, is the sun. If none is, but the predicted
       pixel is clipped and in no kept light (an LDR sun whose region fell beyond
       ``max_lights``), the clipped pixels within 2° of it become the sun light (appended). Without: the most irradiant light whose
       elevation is within ``tolerance_deg`` of the sun's; the heading is then estimated
       from it (``heading_source: "sun"``). A sun below the horizon, or no light near it
       (overcast, hidden), gives no sun.
    3. Clipped sun (LDR: ``clipped_fraction ≥ min_clipped_fraction``; ``merged``: any pixel
       clipped in every frame): its true irradiance
       lies between two bounds. Lower: the clipped measurement ``E_clip`` (clipping only
       removes energy). Upper: the clear-sky value ``E_clear = (DNI/DHI)_clear(z) · E_sky,h``
       — the Ineichen–Perez direct/diffuse ratio at the sun's zenith (haze and cloud only
       lower it) times the sky's measured diffuse horizontal irradiance
       (:func:`sky_horizontal_irradiance`, luminance). The estimate is their geometric mean
       ``sqrt(E_clip · E_clear)`` (``estimate="geometric-mean"``: the value whose worst-case
       factor error over the interval is smallest, ``sqrt(E_clear/E_clip)``) or ``E_clear``
       (``"clear-sky"``), in the sun region's chromaticity, used only if above ``E_clip``
       (``irradiance_source: "sky-model"``; :func:`sky_model_irradiance`).

    ``labels``/``image``: the analysis-resolution label map and image the lights came from.
    ``clip_level``: where the image saturates (an LDR photo's clip level, or with ``merged``
    a merged bracket's value of pixels clipped in every frame); None: nothing is clipped.
    """
    from dataclasses import replace

    from envlight.frame import LUMA_REC709, angular_distance_deg, direction_to_azimuth_elevation

    lights = list(lights)
    heading = getattr(metadata, "heading_deg", None)
    heading_source = "metadata" if heading is not None else None
    record: dict[str, Any] = {"params": {
        "method": params.method, "tolerance_deg": params.tolerance_deg, "direction": params.direction,
        "linke_turbidity": params.linke_turbidity, "min_clipped_fraction": params.min_clipped_fraction,
        "estimate": params.estimate,
    }}
    if metadata is None or not metadata.has_place_and_time:
        record["status"] = "no place and time"
        return SunResult(tuple(lights), None, "no place and time", None, heading, heading_source, record)
    position = solar_position(metadata.time_utc, metadata.latitude, metadata.longitude,
                              altitude_m=metadata.altitude_m or 0.0, method=params.method)
    record["predicted"] = {
        "compass_azimuth_deg": _round(position.azimuth_deg), "elevation_deg": _round(position.elevation_deg),
        "time_utc": metadata.time_utc.isoformat(),
    }
    if heading is not None:
        predicted = panorama_direction(position, heading)
        record["predicted"]["direction"] = [_round(float(c)) for c in predicted]
    if not position.above_horizon:
        record["status"] = "below horizon"
        return SunResult(tuple(lights), None, "below horizon", position, heading, heading_source, record)
    index: int | None = None
    if heading is not None and lights:
        angles = [float(angular_distance_deg(np.asarray(light.direction), predicted)) for light in lights]
        best = int(np.argmin(angles))
        record["nearest_light_angle_deg"] = _round(angles[best], 4)
        containing = _light_at(lights, labels, predicted)
        if containing is not None and angles[containing] <= 2.0 * params.tolerance_deg:
            index = containing  # the predicted sun lies inside this light's region
            record["match"] = "region"
            record["nearest_light_angle_deg"] = _round(angles[containing], 4)
        elif angles[best] <= params.tolerance_deg:
            index = best
            record["match"] = "direction"
    elif lights:
        offsets = [abs(light.elevation_deg - position.elevation_deg) for light in lights]
        near = [i for i, off in enumerate(offsets) if off <= params.tolerance_deg]
        record["nearest_light_elevation_offset_deg"] = _round(min(offsets), 4)
        if near:
            index = max(near, key=lambda i: (lights[i].irradiance_luminance, -i))
            record["match"] = "elevation"
            heading = (position.azimuth_deg - lights[index].azimuth_deg) % 360.0
            heading_source = "sun"
    if index is None and heading is not None and clip_level is not None:
        clipped_sun = _clipped_sun_light(image, labels, predicted, clip_level, valid, cct_method=cct_method)
        if clipped_sun is not None:  # the sun is there, clipped, but its region was not kept as a light
            lights.append(clipped_sun)
            index = len(lights) - 1
            record["match"] = "clipped at the prediction"
    if index is None:
        record["status"] = "not found near the prediction (hidden or overcast)"
        return SunResult(tuple(lights), None, "not found", position, heading, heading_source, record)
    sun = lights[index]
    record["light_index"] = index
    record["detected_direction"] = [_round(c) for c in sun.direction]
    for j, other in enumerate(lights):  # a sun recognised in the image elsewhere: one sun, the disagreement kept
        if j != index and getattr(other, "kind", None) == "sun":
            lights[j] = replace(other, kind=None)
            record["image_sun"] = {"light_index": j, "angle_deg": _round(float(angular_distance_deg(np.asarray(other.direction), np.asarray(sun.direction))), 4)}
    changes: dict[str, Any] = {}
    if params.direction == "predicted":
        from envlight.frame import azimuth_elevation_to_direction

        az = math.radians(sun.azimuth_deg) if record["match"] == "elevation" else math.radians(
            (position.azimuth_deg - heading + 180.0) % 360.0 - 180.0)  # type: ignore[operator]
        direction = azimuth_elevation_to_direction(az, math.radians(position.elevation_deg))
        a, e = direction_to_azimuth_elevation(direction)
        changes.update(direction=tuple(float(c) for c in direction), azimuth_deg=float(np.degrees(a)), elevation_deg=float(np.degrees(e)))
    record["direction_source"] = "predicted" if params.direction == "predicted" else "detected"
    record["irradiance_source"] = str(getattr(sun, "irradiance_source", "measured"))  # "clip-prior" from detect
    lower_bound = sun.clipped_fraction > 0.0 if merged else sun.clipped_fraction >= params.min_clipped_fraction
    lower_bound = lower_bound or sun.irradiance_source == "estimated"  # its energy was estimated from clipped pixels
    if clip_level is not None and lower_bound:
        sky = sky_horizontal_irradiance(image, labels == sun.label, valid)
        prior = sun.irradiance_luminance if sun.irradiance_source == "estimated" else None  # envlight.recover's estimate
        lower = sun.irradiance_range[0] if prior is not None and sun.irradiance_range is not None else sun.irradiance_luminance
        energy, upper, dni, dhi = sky_model_irradiance(lower, position.zenith_deg, float(np.dot(sky, LUMA_REC709)),
                                                       altitude_m=metadata.altitude_m or 0.0, linke_turbidity=params.linke_turbidity,
                                                       estimate=params.estimate)
        colour = np.asarray(sun.color_rgb, dtype=np.float64)
        colour_y = float(np.dot(colour, LUMA_REC709))
        record["sky_model"] = {
            "model": "ineichen-perez-2002", "dni_w_m2": _round(dni, 5), "dhi_w_m2": _round(dhi, 5),
            "sky_horizontal_irradiance": [_round(float(c)) for c in sky],
        }
        if energy is not None and upper is not None and colour_y > 0.0:
            record["sky_model"].update(dni_over_dhi=_round(dni / dhi, 5), clear_sky_irradiance=_round(upper), clipped_irradiance=_round(lower))
            if prior is not None:  # two estimates of one sun: cross-checked, combined in log space
                record["cross_check"] = cross_check(prior, sun.irradiance_range, energy)
                energy = math.sqrt(prior * energy)
            if energy > sun.irradiance_luminance or prior is not None:
                changes["irradiance"] = tuple(float(c) for c in colour / colour_y * energy)
                changes["irradiance_source"] = "sky-model"
                record["irradiance_source"] = "sky-model"
                record["irradiance_measured"] = [_round(c) for c in sun.irradiance]
    lights[index] = replace(sun, **changes)
    record["status"] = "found"
    return SunResult(tuple(lights), index, "found", position, heading, heading_source, record)


def cross_check(prior: float, prior_range: tuple[float, float] | None, sky_model: float) -> dict[str, Any]:
    """The record comparing a sun's two energy estimates: ``prior`` (luminance irradiance from
    the image's cues, :mod:`envlight.recover`, with its ``[low, high]`` range) and
    ``sky_model`` (from place and time, :func:`sky_model_irradiance`). Their ratio, whether
    the sky model falls inside the prior's range, and the combined value used, the geometric
    mean ``sqrt(prior · sky_model)`` (equal weights in log space). Domain: both > 0."""
    low, high = prior_range if prior_range is not None else (prior, prior)
    return {
        "prior_irradiance": _round(prior), "prior_range": [_round(low), _round(high)], "sky_model_irradiance": _round(sky_model),
        "sky_model_over_prior": _round(sky_model / prior, 4) if prior > 0.0 else None,
        "agree": bool(low <= sky_model <= high), "used": "geometric mean of the two", "irradiance": _round(math.sqrt(prior * sky_model)),
    }


def annotate_document(document: dict[str, Any], sun: SunResult, metadata: Any, *, width: int, height: int, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Add the sun and orientation to a ``lights.json`` document (a new dict is returned).

    Per light, with a heading: ``compass_azimuth_deg`` and ``world_direction_enu``
    (east, north, up). The sun light also gets ``kind: "sun"``, its updated direction /
    ``pixel`` (in a ``width`` × ``height`` canvas) / irradiance, ``irradiance_source`` and
    ``sun_match_deg``. Blocks: ``metadata`` (what was found and used), ``orientation``
    (heading and its source, or that directions are camera-frame only) and ``sun``.
    ``extra`` goes into the ``metadata`` block (e.g. the applied ``--yaw``).
    """
    from envlight.frame import direction_to_pixel
    from envlight.rig import light_to_dict, round_sig

    out = dict(document)
    lights = [dict(light) for light in document.get("lights", [])]
    lights += [light_to_dict(light) for light in sun.lights[len(lights):]]  # a sun made by apply_sun
    heading = sun.heading_deg
    for i, (record, light) in enumerate(zip(lights, sun.lights, strict=True)):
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
        if heading is not None:
            record["compass_azimuth_deg"] = round_sig(compass_azimuth_deg(light.azimuth_deg, heading))
            record["world_direction_enu"] = [round_sig(c) for c in world_direction(light.azimuth_deg, light.elevation_deg, heading)]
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
    """(Re)compute every light's ``compass_azimuth_deg`` and ``world_direction_enu`` from
    the document's ``orientation.heading_deg`` (after later steps merged or replaced light
    records); a document without a heading is returned unchanged."""
    from envlight.rig import round_sig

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
