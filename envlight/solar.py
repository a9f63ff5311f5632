"""The sun from place and time alone: where it is (solar position) and how bright a clear
sky makes it (Ineichen–Perez); how much of that beam a lit ground shows
(:func:`ground_direct_ratio`); and the one image measure those ratios are scaled by, the
sky's diffuse horizontal irradiance (:func:`sky_horizontal_irradiance`). :mod:`envlight.sun`
matches the position to a detected light and takes the clear sky from
:func:`clear_sky_direct`; both it and :mod:`envlight.recover` (a recognised sun's own
elevation, without place and time) read the two ratios from :func:`sun_direct_ratios`.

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

Clear sky
---------
The relative air mass of Kasten & Young 1989 (:func:`kasten_young_airmass`) and the
clear-sky global, direct and diffuse irradiance of Ineichen & Perez 2002
(:func:`ineichen_perez`), as in pvlib's ``clearsky.ineichen``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime

import numpy as np

from envlight.errors import ParameterError, check_choice
from envlight.frame import row_elevations, row_solid_angles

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


def clear_sky_direct(zenith_deg: float, sky_y: float, *, altitude_m: float = 0.0, linke_turbidity: float = 3.0) -> tuple[float | None, float, float]:
    """The clear-sky sun's direct normal irradiance in the image's units,
    ``E_clear = (DNI/DHI)(z) · E_sky,h``: the Ineichen & Perez 2002 direct-normal over
    diffuse-horizontal ratio at zenith angle ``z`` (:func:`ineichen_perez`; haze and cloud
    only lower it) times the sky's measured diffuse horizontal luminance irradiance ``sky_y``
    (:func:`sky_horizontal_irradiance`). Domain: zenith in degrees, ``sky_y`` ≥ 0, altitude in
    m, TL ≥ 1. Returns ``(E_clear, DNI, DHI)``, ``E_clear`` None when DHI or ``sky_y`` is not
    positive (no ratio to scale)."""
    _, dni, dhi = ineichen_perez(zenith_deg, altitude_m=altitude_m, linke_turbidity=linke_turbidity)
    if not (dhi > 0.0 and sky_y > 0.0 and math.isfinite(sky_y)):
        return None, dni, dhi
    return dni / dhi * sky_y, dni, dhi


#: The ground's effective albedo in :func:`ground_direct_ratio` (shadows, dark surfaces and
#: the sky's non-uniformity folded in): fitted by ``benchmarks/clip_prior_fit.py`` on the 49
#: clipped suns of the 6 sun scenes among the 28 real scenes, under the 8 captures (RMS of
#: the log gain; held out by scene 0.085–0.096).
GROUND_ALBEDO = 0.0886


def ground_direct_ratio(ground_over_sky: float, sin_elevation: float, albedo: float) -> float:
    """The sun's direct normal over the sky's diffuse horizontal irradiance read from the
    ground: a Lambertian ground of albedo ``ρ`` under a sky of uniform radiance ``L_s``
    (``DHI = π L_s``) and the sun's beam at elevation ``e`` has radiance
    ``L_g = ρ (DNI sin e + DHI) / π``, so ``L_g / L_s = ρ (1 + (DNI/DHI) sin e)`` and
    ``DNI/DHI = (L_g / (ρ L_s) − 1) / sin e`` (the "1 + direct/diffuse · sin(elevation)"
    of a sunlit floor; the ground in a sun's shadow or under haze reads less). Domain:
    ``ground_over_sky`` = ``L_g / L_s`` ≥ 0, ``sin_elevation`` in (0, 1] (floored at
    sin 0.5°), ``albedo`` ≥ 0; range ≥ 0 (0 when the ground is no brighter than the sky
    alone would light it; inf for a lit ground of albedo 0, which nothing but the beam lights)."""
    if not albedo > 0.0:
        return math.inf if ground_over_sky > 0.0 else 0.0
    return max(ground_over_sky / albedo - 1.0, 0.0) / max(sin_elevation, math.sin(math.radians(0.5)))


def sun_direct_ratios(sin_elevation: float, log_ground_over_sky: float, *, albedo: float = GROUND_ALBEDO, altitude_m: float = 0.0,
                      linke_turbidity: float = 3.0) -> tuple[float, float | None]:
    """A sun's direct normal over diffuse horizontal irradiance at elevation ``e``: the clear
    sky's (:func:`ineichen_perez`, TL ``linke_turbidity``; 0 without a diffuse sky) and the
    ground's reading (:func:`ground_direct_ratio`, ``albedo``), at most the clear sky's — haze
    only lowers the beam — or None with ``albedo`` 0 or no ground and sky to compare
    (``log_ground_over_sky`` 0, as ``envlight.blobs.ground_over_sky`` says so). Domain:
    ``sin_elevation`` (floored at sin 0.5°), the cue a log ratio; range: ratios ≥ 0 — a
    non-finite elevation or cue reads nothing, ``(0, None)``."""
    if not (math.isfinite(sin_elevation) and math.isfinite(log_ground_over_sky)):
        return 0.0, None
    sin_e = min(max(sin_elevation, math.sin(math.radians(0.5))), 1.0)
    _, dni, dhi = ineichen_perez(90.0 - math.degrees(math.asin(sin_e)), altitude_m=altitude_m, linke_turbidity=linke_turbidity)
    clear = dni / dhi if dhi > 0.0 else 0.0
    if not albedo > 0.0 or log_ground_over_sky == 0.0:
        return clear, None
    return clear, min(ground_direct_ratio(math.exp(log_ground_over_sky), sin_e, albedo), clear)


def sun_gains_from_sky(sin_elevation: float, log_ground_over_sky: float, sky_over_clip: float, *, albedo: float = GROUND_ALBEDO,
                       linke_turbidity: float = 3.0) -> dict[str, float]:
    """A clipped sun's gains from the sky, ``g = 1 + (DNI/DHI) · E_sky,h / E_clip``: its blob
    holds its clipped measure ``E_clip`` plus the direct beam, ``sky_over_clip`` =
    ``E_sky,h / E_clip`` (the sky's diffuse horizontal irradiance over that measure), the
    ratios :func:`sun_direct_ratios`'s at elevation ``e``: "clear_sky_gain" with the clear
    sky's (an upper estimate: haze and cloud only lower the beam), "ground_gain" with the
    ground's reading where there is one. Domain: as :func:`sun_direct_ratios`,
    ``sky_over_clip`` ≥ 0; range: gains ≥ 1, none when ``sky_over_clip`` is not positive and
    finite or there is no clear-sky ratio (nothing to scale)."""
    clear, ground = sun_direct_ratios(sin_elevation, log_ground_over_sky, albedo=albedo, linke_turbidity=linke_turbidity)
    if not (sky_over_clip > 0.0 and math.isfinite(sky_over_clip) and clear > 0.0):
        return {}
    gains = {"clear_sky_gain": 1.0 + clear * sky_over_clip}
    if ground is not None:
        gains["ground_gain"] = 1.0 + ground * sky_over_clip
    return gains
