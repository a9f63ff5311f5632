"""Folding a light into the ambient SH and merging two lights into one, energy kept: the
edits :func:`envlight.effects.decide_effects` makes to a rig.

A light of irradiance ``E`` from direction ``d`` folded into the SH adds the projection of
a delta of radiance, ``E · Y_i(d)`` (:func:`fold_into_sh`); two lights merged become one
light with the summed irradiance and the irradiance-weighted direction
(:func:`merged_record`), the SH taking what the merged light cannot hold
(:func:`merge_into_sh`). Records are ``lights.json`` light records.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from envlight.ambient import sh_basis
from envlight.cct import correlated_colour_temperature
from envlight.detect import NOT_COMPUTED
from envlight.frame import LUMA_REC709, angular_distance_deg, direction_to_azimuth_elevation, direction_to_pixel
from envlight.rig import round_sig, round_vec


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


def merged_record(a: dict[str, Any], b: dict[str, Any], document: dict[str, Any], *, cct: bool = True) -> dict[str, Any]:
    """The contract record of lights ``a`` and ``b`` merged: summed irradiance and solid
    angle, irradiance-weighted direction, bounding-cone angular radius, colour = summed
    irradiance / summed solid angle (CCT recomputed; ``cct=False`` leaves it null, for a
    candidate that is only scored), brightest peak, the brighter light's eq 4.9 intensity,
    solid-angle-weighted clipped fraction."""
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

    record: dict[str, Any] = {
        "direction": round_vec(direction),
        "azimuth_deg": round_sig(float(np.degrees(azimuth))),
        "elevation_deg": round_sig(float(np.degrees(elevation))),
        "pixel": [round_sig(float(u), 6), round_sig(float(v), 6)],
        "color_rgb": round_vec(colour),
        "cct_kelvin": None if cct.kelvin is None else round_sig(cct.kelvin, 5),
        "duv": None if cct.duv is None else round_sig(cct.duv, 4),
        "irradiance": round_vec(irradiance),
        "intensity_thesis": brighter.get("intensity_thesis", 0.0),
        "solid_angle_sr": round_sig(area),
        "angular_radius_deg": round_sig(min(radius, 180.0)),
        "peak_radiance": round_vec(peak),
        "clipped_fraction": round_sig(float(np.clip(clipped, 0.0, 1.0)), 4),
    }
    if cct.reason is not None:
        record["cct_reason"] = cct.reason
    for sun in (a, b):  # the sun keeps its solar-position direction and labels (envlight.sun); the
        # effects step never merges it, benchmarks/effects_table.py scores such a merge
        if sun.get("kind") == "sun":
            for key in ("direction", "azimuth_deg", "elevation_deg", "pixel"):
                record[key] = sun[key]
            record.update({key: value for key, value in sun.items() if key not in record})
    return record
