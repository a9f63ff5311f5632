"""Ambient light: the thesis's scalar (§4.5.2) and order-2 spherical harmonics of radiance.

SH basis: real, order 2 (9 functions), in three.js ``SphericalHarmonics3`` order and
constants, evaluated on envlight-v1 directions ``(x, y, z)``::

    Y0 = 0.282095            Y1 = 0.488603 y        Y2 = 0.488603 z
    Y3 = 0.488603 x          Y4 = 1.092548 x y      Y5 = 1.092548 y z
    Y6 = 0.315392 (3 z^2 - 1)  Y7 = 1.092548 x z    Y8 = 0.546274 (x^2 - y^2)

Coefficients are of radiance, ``c_i = ∫ L(ω) Y_i(ω) dω``; irradiance on a surface of normal
``n`` is ``E(n) = Σ_l A_l Σ_m c_lm Y_lm(n)`` with ``A = (π, 2π/3, π/4)``
(Ramamoorthi & Hanrahan 2001, "An efficient representation for irradiance environment maps",
eqs. 7–8).
"""

from __future__ import annotations

import numpy as np

from envlight.frame import column_azimuths, row_elevations, row_solid_angles

SH_CONSTANTS = (0.282095, 0.488603, 1.092548, 0.315392, 0.546274)
#: Cosine-lobe convolution factor per coefficient (A_0, A_1 x3, A_2 x5).
SH_BAND_FACTORS = np.array([np.pi] + [2.0 * np.pi / 3.0] * 3 + [np.pi / 4.0] * 5)


def sh_basis(directions: np.ndarray) -> np.ndarray:
    """The 9 real SH basis functions at unit ``directions`` ``(..., 3)`` → ``(..., 9)``.

    Order and constants as three.js ``SphericalHarmonics3`` (see module docstring); input
    directions are assumed unit length (envlight-v1 frame); output float64.
    """
    d = np.asarray(directions, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    c0, c1, c2, c3, c4 = SH_CONSTANTS
    return np.stack(
        [
            np.full_like(x, c0),
            c1 * y,
            c1 * z,
            c1 * x,
            c2 * x * y,
            c2 * y * z,
            c3 * (3.0 * z * z - 1.0),
            c2 * x * z,
            c4 * (x * x - y * y),
        ],
        axis=-1,
    )


def sh_project(radiance: np.ndarray, weight: np.ndarray | None = None) -> np.ndarray:
    """Order-2 SH coefficients of an equirect radiance map: ``c_i = Σ L(ω) Y_i(ω) Δω``.

    ``radiance``: ``(H, W, 3)`` linear, finite. ``weight``: optional ``(H, W)`` multiplier
    (0 removes a pixel, e.g. a light region or unknown area). Returns ``(9, 3)`` float64 in
    units of radiance × sr.

    Exact quadrature over pixel centres, computed separably: every basis function is a sum
    of products of a function of elevation and one of {1, sin φ, cos φ, sin 2φ, cos 2φ}, so
    one ``(H, W) @ (W, 5)`` product per channel replaces building the direction grid.
    """
    radiance = np.asarray(radiance)
    if radiance.dtype not in (np.float32, np.float64):
        radiance = radiance.astype(np.float64)
    h, w = radiance.shape[:2]
    az = column_azimuths(w)
    harmonics = np.stack([np.ones(w), np.sin(az), np.cos(az), np.sin(2 * az), np.cos(2 * az)], axis=1)
    harmonics = harmonics.astype(radiance.dtype)
    # (H, 3, W) @ (W, 5) -> (H, 3, 5): per row, per channel, sums against each harmonic.
    sums = np.matmul(np.transpose(radiance, (0, 2, 1)), harmonics).astype(np.float64)
    if weight is not None:  # only the rows the weight changes are weighted and summed again
        weight = np.asarray(weight, dtype=radiance.dtype)
        changed = np.flatnonzero(np.any(weight != 1.0, axis=1))
        data = radiance[changed] * weight[changed][:, :, None]
        sums[changed] = np.matmul(np.transpose(data, (0, 2, 1)), harmonics).astype(np.float64)
    el = row_elevations(h)
    s, c = np.sin(el), np.cos(el)
    omega = row_solid_angles(h, w)
    k0, k1, k2, k3, k4 = SH_CONSTANTS
    one, sin1, cos1, sin2, cos2 = (sums[:, :, i] for i in range(5))
    # z = -cos(el) cos(az), x = cos(el) sin(az), y = sin(el)
    rows = [
        k0 * one,
        k1 * s[:, None] * one,
        -k1 * c[:, None] * cos1,
        k1 * c[:, None] * sin1,
        k2 * (c * s)[:, None] * sin1,
        -k2 * (s * c)[:, None] * cos1,
        k3 * ((1.5 * c * c - 1.0)[:, None] * one + (1.5 * c * c)[:, None] * cos2),
        -0.5 * k2 * (c * c)[:, None] * sin2,
        k4 * ((0.5 * c * c - s * s)[:, None] * one - (0.5 * c * c)[:, None] * cos2),
    ]
    return np.stack([np.sum(r * omega[:, None], axis=0) for r in rows], axis=0)


def sh_irradiance(coefficients: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Irradiance ``E(n) = Σ A_l c_i Y_i(n)`` (Ramamoorthi & Hanrahan 2001, eq. 8).

    ``coefficients``: ``(9, 3)`` radiance SH; ``normals``: unit ``(..., 3)``. Returns
    ``(..., 3)`` irradiance (radiance units × sr); may be slightly negative where the
    order-2 approximation rings, as in every renderer that uses it.
    """
    basis = sh_basis(normals) * SH_BAND_FACTORS
    return basis @ np.asarray(coefficients, dtype=np.float64)


def mean_luminance(luma: np.ndarray, *, solid_angle: bool = True) -> float:
    """The thesis ambient scalar (§4.5.2): the mean of the luminance panorama.

    ``solid_angle=True`` (envlight) weights each row by its solid angle, i.e.
    ``∫ Y dω / 4π``; ``False`` is the thesis's plain pixel mean. Domain ``(H, W)`` finite.
    """
    h, w = luma.shape
    if not solid_angle:
        return float(np.mean(luma, dtype=np.float64))
    omega = row_solid_angles(h, w)
    return float(np.sum(np.sum(luma, axis=1, dtype=np.float64) * omega) / (4.0 * np.pi))
