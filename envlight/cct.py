"""Correlated colour temperature of a light's mean linear RGB colour.

Two methods, chosen with ``method=`` (:data:`METHODS`):

* ``"ohno2013"`` (default): linear sRGB → CIE XYZ (IEC 61966-2-1 primaries, D65) →
  CIE 1960 UCS (u, v) → Ohno (2013) combined triangular/parabolic solution, with Duv.
* ``"thesis"``: the thesis's eqs 4.7–4.8 verbatim: a colour-sensor RGB→XYZ matrix
  (TAOS TCS3414 application note) then McCamy (1992)'s cubic. It is meant for a raw
  colour-sensor reading, not linear sRGB: for sRGB white (1, 1, 1) it gives ≈ 8890 K
  instead of 6504 K (see docs/detect.md, "Colour temperature"), and it yields negative or infinite "temperatures"
  for saturated colours. Those become ``None`` with a reason.

A CCT is undefined — ``kelvin=None`` and a ``reason`` — for black or non-finite colours,
colours with a negative tristimulus value, a zero McCamy denominator, or a result outside
the method's range.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from envlight.errors import check_choice
from envlight.io import read_data_table

#: Ohno (2013) is tabulated here over 1000–100000 K and is meaningful near the Planckian
#: locus; ANSI C78.377 and Ohno (2014) use |Duv| ≤ 0.05 as the limit of "a colour temperature".
OHNO_RANGE_K = (1000.0, 100000.0)
OHNO_SPACING = 1.001
DUV_LIMIT = 0.05
#: McCamy (1992) stated accuracy range of the cubic.
MCCAMY_RANGE_K = (1000.0, 25000.0)
#: Thesis eq 4.7: RGB → XYZ of the TAOS TCS3414 colour sensor (TAOS app note DN25).
THESIS_SENSOR_MATRIX = np.array(
    [
        [-0.14282, 1.54924, -0.95641],
        [-0.32466, 1.57837, -0.73191],
        [-0.68202, 0.77073, 0.56332],
    ]
)
#: IEC 61966-2-1 linear sRGB → XYZ (D65), as colour-science's RGB_COLOURSPACE_sRGB.
SRGB_TO_XYZ = np.array(
    [
        [0.4124, 0.3576, 0.1805],
        [0.2126, 0.7152, 0.0722],
        [0.0193, 0.1192, 0.9505],
    ]
)


@dataclass(frozen=True)
class CCTResult:
    """A colour temperature (K) and Duv, or ``None`` for both with the reason why."""

    kelvin: float | None
    duv: float | None
    reason: str | None = None


def _undefined(reason: str) -> CCTResult:
    return CCTResult(None, None, reason)


def _check_rgb(rgb: np.ndarray) -> CCTResult | None:
    if rgb.shape != (3,) or not np.all(np.isfinite(rgb)):
        return _undefined("colour is not a finite RGB triple")
    if np.max(rgb) <= 0.0:
        return _undefined("colour is black")
    return None


#: Second radiation constant c2 (m·K), CODATA as used by CIE 15:2004 for Planck's law.
PLANCK_C2 = 1.4388e-2


@lru_cache(maxsize=1)
def planckian_table() -> np.ndarray:
    """Planckian locus table ``(T, u, v)`` for Ohno (2013), ``(n, 3)`` float64.

    Temperatures from 1000 to 100000 K with Ohno's geometric spacing 1.001, widened
    towards high CCT exactly as colour-science's ``planckian_table``; (u, v) of Planck's
    law ``M(λ, T) ∝ λ⁻⁵ / (exp(c2 / λT) − 1)`` integrated against the CIE 1931 2° colour
    matching functions (360–780 nm, 1 nm; ``envlight/data/cie1931_2deg_cmf.csv``), then
    CIE 1960 UCS ``u = 4X / (X + 15Y + 3Z)``, ``v = 6Y / (X + 15Y + 3Z)``.
    """
    cmf = read_data_table("cie1931_2deg_cmf.csv")
    temps = [OHNO_RANGE_K[0], OHNO_RANGE_K[0] + 1.0]
    t, spacing = temps[-1], OHNO_SPACING
    while (t := t * spacing) < OHNO_RANGE_K[1]:
        temps.append(t)
        d = min(max((t - OHNO_RANGE_K[0]) / (OHNO_RANGE_K[1] - OHNO_RANGE_K[0]), 0.0), 1.0)
        spacing = OHNO_SPACING * (1 - d) + (1 + (OHNO_SPACING - 1) / 10) * d
    kelvin = np.array(temps + [OHNO_RANGE_K[1] - 1.0, OHNO_RANGE_K[1]])
    wavelength = cmf[:, 0] * 1e-9
    radiance = wavelength[None, :] ** -5 / np.expm1(PLANCK_C2 / (wavelength[None, :] * kelvin[:, None]))
    x, y, z = (radiance @ cmf[:, 1:]).T
    denominator = x + 15.0 * y + 3.0 * z
    return np.stack([kelvin, 4.0 * x / denominator, 6.0 * y / denominator], axis=1)


def uv_to_cct_ohno2013(uv: np.ndarray) -> tuple[float, float]:
    """CCT and Duv from CIE 1960 (u, v) by Ohno (2013).

    Ohno, Y. (2014). Practical use and calculation of CCT and Duv. LEUKOS 10(1), 47–55.
    Nearest table entry ``m``; triangular solution ``x = (d₋² − d₊² + l²) / 2l``,
    ``T = T₋ + (T₊ − T₋) x / l``, ``Duv = sign(v − v_x) √(d₋² − x²)``; where
    ``|Duv| ≥ 0.002`` the parabolic solution ``T = −b / 2a`` through the three distances
    instead (eqs. 11–17 of the paper; the same arithmetic as colour-science's
    ``uv_to_CCT_Ohno2013``). Domain: finite (u, v); range: T in the table's 1000–100000 K.
    """
    table = planckian_table()
    dists = np.hypot(table[:, 1] - uv[0], table[:, 2] - uv[1])
    i = int(np.clip(np.argmin(dists), 1, len(table) - 2))
    (tp, up, vp), (ti, _, _), (tn, un, vn) = table[i - 1], table[i], table[i + 1]
    dp, di, dn = dists[i - 1], dists[i], dists[i + 1]
    length = math.hypot(un - up, vn - vp)
    x = (dp**2 - dn**2 + length**2) / (2.0 * length)
    t_tri = tp + (tn - tp) * (x / length)
    sign = float(np.sign(uv[1] - (vp + (vn - vp) * (x / length))))
    duv_tri = math.sqrt(max(dp**2 - x**2, 0.0)) * sign
    if abs(duv_tri) < 0.002:
        return float(t_tri), float(duv_tri)
    big_x = (tn - ti) * (tp - tn) * (ti - tp)
    a = (tp * (dn - di) + ti * (dp - dn) + tn * (di - dp)) / big_x
    b = -(tp**2 * (dn - di) + ti**2 * (dp - dn) + tn**2 * (di - dp)) / big_x
    c = -(dp * (tn - ti) * ti * tn + di * (tp - tn) * tp * tn + dn * (ti - tp) * tp * ti) / big_x
    t_par = -b / (2.0 * a)
    return float(t_par), float((a * t_par**2 + b * t_par + c) * sign)


def cct_ohno2013(rgb: np.ndarray) -> CCTResult:
    """CCT and Duv of a linear sRGB colour by Ohno (2013).

    ``XYZ = M_sRGB · RGB`` (IEC 61966-2-1), ``(u, v) = (4X, 6Y) / (X + 15Y + 3Z)`` (CIE 1960
    UCS), then :func:`uv_to_cct_ohno2013`. Implemented here (checked against
    colour-science in the tests) so that detection does not pay colour-science's slow
    import. Domain: linear sRGB ``(3,)``, any real; range: kelvin in [1000, 100000],
    |Duv| ≤ 0.05, else ``None`` with a reason.
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    bad = _check_rgb(rgb)
    if bad:
        return bad
    xyz = SRGB_TO_XYZ @ rgb
    if np.min(xyz) < 0.0:
        return _undefined("colour is outside the visible gamut (negative XYZ)")
    denominator = xyz[0] + 15.0 * xyz[1] + 3.0 * xyz[2]
    if not denominator > 0.0:  # e.g. a denormal RGB whose XYZ underflows to 0
        return _undefined("too dark for a chromaticity (X + 15Y + 3Z underflows to 0)")
    uv = np.array([4.0 * xyz[0], 6.0 * xyz[1]]) / denominator
    kelvin, duv = uv_to_cct_ohno2013(uv)
    if not (math.isfinite(kelvin) and math.isfinite(duv)):
        return _undefined("Ohno 2013 gave a non-finite result")
    if abs(duv) > DUV_LIMIT:
        return _undefined(f"too far from the Planckian locus for a colour temperature (|Duv| = {abs(duv):.3f} > {DUV_LIMIT})")
    if not OHNO_RANGE_K[0] <= kelvin <= OHNO_RANGE_K[1]:
        return _undefined(f"outside the method's range {OHNO_RANGE_K[0]:.0f}-{OHNO_RANGE_K[1]:.0f} K")
    return CCTResult(kelvin, duv)


def cct_thesis(rgb: np.ndarray) -> CCTResult:
    """CCT by the thesis's eqs 4.7–4.8, verbatim.

    Eq 4.7: ``XYZ = M_sensor · RGB`` (TAOS TCS3414 matrix, :data:`THESIS_SENSOR_MATRIX`),
    ``x = X / (X + Y + Z)``, ``y = Y / (X + Y + Z)``.
    Eq 4.8 (McCamy 1992): ``n = (x − 0.3320) / (0.1858 − y)``,
    ``CCT = 449 n³ + 3525 n² + 6823.3 n + 5520.33``.
    Domain: RGB ``(3,)``, any real; range: kelvin in [1000, 25000] (McCamy's range) or
    ``None`` with a reason (black, zero sum or denominator, result out of range). No Duv.
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    bad = _check_rgb(rgb)
    if bad:
        return bad
    xyz = THESIS_SENSOR_MATRIX @ rgb
    total = float(np.sum(xyz))
    if abs(total) < 1e-12:
        return _undefined("X + Y + Z is zero in eq 4.7")
    x, y = xyz[0] / total, xyz[1] / total
    denominator = 0.1858 - y
    if abs(denominator) < 1e-12:
        return _undefined("McCamy denominator 0.1858 - y is zero in eq 4.8")
    n = (x - 0.3320) / denominator
    kelvin = 449.0 * n**3 + 3525.0 * n**2 + 6823.3 * n + 5520.33
    if not math.isfinite(kelvin):
        return _undefined("eq 4.8 gave a non-finite result")
    if not MCCAMY_RANGE_K[0] <= kelvin <= MCCAMY_RANGE_K[1]:
        return _undefined(f"eq 4.8 gave {kelvin:.0f} K, outside McCamy's range {MCCAMY_RANGE_K[0]:.0f}-{MCCAMY_RANGE_K[1]:.0f} K")
    return CCTResult(float(kelvin), None)


METHODS: dict[str, Callable[[np.ndarray], CCTResult]] = {
    "ohno2013": cct_ohno2013,
    "thesis": cct_thesis,
}


def correlated_colour_temperature(rgb: np.ndarray, *, method: str = "ohno2013") -> CCTResult:
    """CCT of a linear RGB colour by ``method`` (one of :data:`METHODS`)."""
    check_choice("method", method, METHODS)
    return METHODS[method](rgb)
