"""The adaptive rig's truth: the panorama's diffuse irradiance, a rig's error against it,
and the least-squares fit of a rig to it.

:class:`Scorer` holds the brute-force irradiance of a panorama over Fibonacci normals
(:mod:`envlight.evaluate`) and scores a rig against it: the scale-invariant relative RMSE
of the rig's diffuse irradiance (:func:`envlight.evaluate.relative_rmse`). :func:`fit_rig`
fits a rig's light gains and SH to that truth; :func:`sh_directional_fraction` measures how
much of an SH's irradiance varies over the normals. :mod:`envlight.effects` decides the
rig on these measures (its ``prepare_scoring`` builds a :class:`Scorer` ahead).

A rig here is a list of ``lights.json`` light records (``direction``, ``irradiance``) and
a ``(9, 3)`` radiance SH.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from envlight.ambient import SH_BAND_FACTORS, sh_basis, sh_irradiance
from envlight.errors import ParameterError
from envlight.evaluate import (
    brute_force_irradiance,
    downsample_truth,
    fibonacci_normals,
    irradiance_quadrature,
    relative_rmse,
    rig_irradiance,
)
from envlight.frame import LUMA_REC709, cone_cosines, row_solid_angles


class Scorer:
    """Diffuse-irradiance error of a rig against the panorama's brute-force irradiance.

    ``pixels``: the ``(H, W, 3)`` float32 radiance (:func:`envlight.frame.as_radiance`);
    ``normals``: how many Fibonacci normals; ``truth_width``: the width the panorama is
    area-downsampled to for the brute-force irradiance. The three are kept as attributes
    (``normal_count`` for the count), so a caller can tell which truth it holds.
    """

    def __init__(self, pixels: np.ndarray, normals: int, truth_width: int) -> None:
        self.pixels, self.normal_count, self.truth_width = pixels, normals, truth_width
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
        canonical = fibonacci_normals(normals)
        self.normals = _turn_about_y(canonical, self.turn)
        self.small = downsample_truth(np.roll(pixels, -shift, axis=1), truth_width)
        self.quadrature = irradiance_quadrature(self.small)
        self.truth = brute_force_irradiance(self.small, canonical, quadrature=self.quadrature)

    def error(self, records: Sequence[dict[str, Any]], sh: np.ndarray) -> float:
        """Scale-invariant relative RMSE of the rig (light ``records``, SH ``sh``) against the truth."""
        return relative_rmse(rig_irradiance(_rig(records, sh), self.normals), self.truth)

    def rms_luminance(self, records: Sequence[dict[str, Any]], sh: np.ndarray) -> float:
        """``sqrt(mean_n Y(E(n))²)``: RMS over the normals of the rig's luminance irradiance."""
        luma = rig_irradiance(_rig(records, sh), self.normals) @ LUMA_REC709
        return float(np.sqrt(np.mean(luma * luma)))

    def irradiance_at(self, direction: np.ndarray) -> float:
        """Luminance irradiance of the panorama on a surface facing ``direction``."""
        local = _turn_about_y(np.asarray(direction, dtype=np.float64)[None, :], -self.turn)
        return float((brute_force_irradiance(self.small, local, quadrature=self.quadrature) @ LUMA_REC709)[0])


def _rig(records: Sequence[dict[str, Any]], sh: np.ndarray) -> dict[str, Any]:
    return {"ambient": {"sh": sh}, "lights": list(records)}


def _turn_about_y(directions: np.ndarray, angle: float) -> np.ndarray:
    """Directions ``(N, 3)`` turned about the vertical by ``angle`` radians of azimuth
    (envlight-v1: azimuth φ -> φ + angle, i.e. ``x' = x cos a − z sin a``, ``z' = z cos a + x sin a``)."""
    c, s = math.cos(angle), math.sin(angle)
    x, y, z = directions[:, 0], directions[:, 1], directions[:, 2]
    return np.stack([x * c - z * s, y, z * c + x * s], axis=1)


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
