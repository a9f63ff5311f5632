"""The lighting rig as a JSON document (output contract ``schema: 1``, docs/lights.schema.json).

Pure conversion from results to plain dicts; writing them is :mod:`envlight.io`'s job.
Numbers are rounded to a fixed number of significant digits so that the same input and
parameters always give a byte-identical file.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any, overload

import numpy as np

if TYPE_CHECKING:  # types only: importing envlight.rig loads neither detection nor the readers
    from envlight.detect import DetectResult, Light
    from envlight.io import Panorama

SCHEMA_VERSION = 1
SIGNIFICANT_DIGITS = 7


@overload
def round_sig(value: float, digits: int = SIGNIFICANT_DIGITS) -> float: ...
@overload
def round_sig(value: None, digits: int = SIGNIFICANT_DIGITS) -> None: ...


def round_sig(value: float | None, digits: int = SIGNIFICANT_DIGITS) -> float | None:
    """``value`` rounded to ``digits`` significant digits (the one rounding rule of every
    number envlight writes); None stays None (a value not known), non-finite values raise."""
    if value is None:
        return None
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"non-finite value {value!r} in a rig")
    if value == 0.0:
        return 0.0
    return float(f"{value:.{digits}g}")


def round_vec(values: Any) -> list[float]:
    """Every value of an array-like, flattened, rounded by :func:`round_sig` (7 digits)."""
    return [round_sig(v) for v in np.asarray(values, dtype=np.float64).ravel()]


def light_to_dict(light: Light, *, scale_u: float = 1.0, scale_v: float = 1.0) -> dict[str, Any]:
    """One light of the contract; ``scale_*`` map analysis-resolution pixels to the input's."""
    u, v = light.pixel
    record: dict[str, Any] = {
        "direction": round_vec(light.direction),
        "azimuth_deg": round_sig(light.azimuth_deg),
        "elevation_deg": round_sig(light.elevation_deg),
        "pixel": [round_sig((u + 0.5) * scale_u - 0.5, 6), round_sig((v + 0.5) * scale_v - 0.5, 6)],
        "color_rgb": round_vec(light.color_rgb),
        "cct_kelvin": None if light.cct.kelvin is None else round_sig(light.cct.kelvin, 5),
        "duv": None if light.cct.duv is None else round_sig(light.cct.duv, 4),
        "irradiance": round_vec(light.irradiance),
        "intensity_thesis": round_sig(light.intensity_thesis),
        "solid_angle_sr": round_sig(light.solid_angle_sr),
        "angular_radius_deg": round_sig(light.angular_radius_deg),
        "peak_radiance": round_vec(light.peak_radiance),
        "clipped_fraction": round_sig(light.clipped_fraction, 4),
        "irradiance_source": light.irradiance_source,
    }
    if light.kind is not None:
        record["kind"] = light.kind
    if light.irradiance_range is not None:
        record["irradiance_range"] = [None if v is None else round_sig(v) for v in light.irradiance_range]
    if light.direction_uncertainty_deg is not None:
        record["direction_uncertainty_deg"] = round_sig(light.direction_uncertainty_deg, 3)
    if light.cues is not None:
        record["cues"] = {name: round_sig(value, 4) for name, value in light.cues.items()}
    if light.cct.reason is not None:
        record["cct_reason"] = light.cct.reason
    return record


def params_to_dict(params: Any) -> dict[str, Any]:
    """A frozen parameters dataclass as a JSON-ready dict (floats rounded)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        out[f.name] = round_sig(value) if isinstance(value, float) else value
    return out


def rig_document(
    result: DetectResult,
    panorama: Panorama,
    *,
    extra_params: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``lights.json`` document for a detection on ``panorama``.

    ``result`` may come from an analysis image smaller than the panorama; pixel
    coordinates are reported in the input's resolution.
    """
    from envlight import __version__

    h, w = result.labels.shape
    scale_u, scale_v = panorama.source_width / w, panorama.source_height / h  # file pixels, even for a reduced decode
    params = params_to_dict(result.params)
    params.update(extra_params or {})
    return {
        "schema": SCHEMA_VERSION,
        "envlight_version": __version__,
        "input": panorama.input_record(),
        "frame": result.frame,
        "lights": [light_to_dict(light, scale_u=scale_u, scale_v=scale_v) for light in result.lights],
        "ambient": {
            "mean_luminance": round_sig(result.ambient.mean_luminance),
            "sh": [round_vec(row) for row in result.ambient.sh],
        },
        "params": params,
    }
