"""The sentences of the ``effects`` block: every ``reason`` :func:`envlight.effects.decide_effects`
writes, composed here from the numbers its phases measured and the thresholds
(:class:`envlight.effects.EffectsParams`) they were compared with.

String formatting: each function is told the outcome. Only where the outcome does not say
which limit was missed — a key light without a shadow: too broad or too weak — does
:func:`shadows` compare its numbers with the thresholds again.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from envlight.scoring import penumbra_ratio

if TYPE_CHECKING:
    from envlight.effects import EffectsParams


def reflection(source: list[int], elevations: tuple[float, float], mirror: float, d_az: float, ratio: float,
               params: EffectsParams) -> str:
    """A light folded as the floor reflection of light ``source``: ``elevations`` (the
    reflection's, the source's) in degrees, their mirror error and azimuth difference, and
    the reflection's irradiance over the source's."""
    low, high = elevations
    return (f"below light {source} at mirrored elevation ({low:.1f}° vs {high:.1f}°, off by {mirror:.1f}° <= "
            f"{params.reflection_elevation_tol_deg}°), same azimuth within {d_az:.1f}° <= {params.reflection_azimuth_tol_deg}°, "
            f"dimmer ({ratio:.2f}×): a floor reflection, folded into the SH")


def fold(increase: float, removal: float, params: EffectsParams) -> str:
    """A minor light folded into the SH, raising the diffuse error by ``increase``; removing it
    outright would change the irradiance by the fraction ``removal``."""
    return (f"folding it into the SH raises the diffuse error by {increase:+.4f} <= {params.max_step_increase} "
            f"(removing it outright would change the irradiance by {100 * removal:.1f} %): "
            f"not worth a renderer light; its energy stays in the ambient")


def merge(separation: float, radii: tuple[float, float], increase: float, params: EffectsParams) -> str:
    """Two lights ``separation`` degrees apart, of angular ``radii``, merged."""
    return (f"{separation:.2f}° apart < {params.merge_factor} × ({radii[0]:.2f}° + {radii[1]:.2f}°): "
            f"near-duplicates cast one shadow and one highlight; merged (summed irradiance, "
            f"irradiance-weighted direction; the SH keeps the pair's order <= 2 irradiance), "
            f"diffuse error {increase:+.4f} <= {params.max_step_increase}")


def fit(made: tuple[int, int, float, float] | None, applied: bool, params: EffectsParams) -> str:
    """The fit's outcome; ``made``: (lights, normals, error before, error after) of a fit
    made, None for ``rig=full``; ``applied``: whether it was kept (it lowered the error)."""
    if made is None:
        return "rig=full: the lights as detected (thesis behaviour), not fitted"
    count, normals, before, after = made
    if not applied:
        return f"the fit would not lower the diffuse error ({after:.4f} >= {before:.4f})"
    return (f"least-squares fit of {count} light gain(s) (colour kept, each in {params.fit_gain_range}) and the SH to the "
            f"panorama's diffuse irradiance over {normals} normals at {params.fit_truth_width} columns: "
            f"error {before:.4f} -> {after:.4f}")


def direct_lights(rig: str, count: int, detected: int, steps: tuple[int, int, int], fitted: bool,
                  errors: tuple[float, float], params: EffectsParams) -> str:
    """``count`` of ``detected`` lights kept after ``steps`` (reflections, folds, merges) and
    the fit; ``errors``: the diffuse error of the rig and of every light."""
    if rig == "full":
        return f"rig=full: every one of the {detected} detected lights is kept (thesis behaviour)"
    (reflections, folds, merges), (error, error_full) = steps, errors
    return (f"{count} of {detected} detected lights are worth a renderer light: {reflections} floor reflection(s) "
            f"and {folds} minor light(s) folded into the SH, {merges} merge(s)" + (", gains and SH fitted" if fitted else "")
            + f"; diffuse error {error:.4f} vs {error_full:.4f} with every light (each step <= {params.max_step_increase}, "
            f"total <= {params.max_total_increase})")


def shadows(mode: str, radius: float | None, share: float, rig: str, params: EffectsParams) -> str:
    """The key light's shadow ``mode`` from its energy-weighted ``radius`` (None: no light)
    and its ``share`` of the irradiance facing it."""
    full = "; rig=full: every light casts a shadow (thesis)" if rig == "full" else ""
    if radius is None:
        return f"no direct light: nothing casts a shadow{full}"
    numbers = (f"energy-weighted radius {radius:.2f}° (penumbra {penumbra_ratio(radius):.3f} of a sphere's diameter), "
               f"share {share:.3f} of the irradiance facing it")
    if mode == "hard":
        reason = (f"compact key light: {numbers}; radius <= {params.hard_max_radius_deg}° "
                  f"and share >= {params.hard_min_share}: a sharp shadow edge is visible")
    elif mode == "soft":
        reason = (f"extended key light: {numbers}; radius <= {params.soft_max_radius_deg}° "
                  f"and share >= {params.soft_min_share}: a blurred shadow is visible")
    elif radius > params.soft_max_radius_deg:
        reason = f"key light too broad: {numbers}; radius > {params.soft_max_radius_deg}°: the penumbra swallows the shadow"
    else:
        limit = params.hard_min_share if radius <= params.hard_max_radius_deg else params.soft_min_share
        reason = f"key light too weak: {numbers}; share < {limit}: the shadow would be invisible"
    return reason + full


def ambient(mode: str, fraction: float, params: EffectsParams) -> str:
    """The ambient ``mode`` from the SH's directional ``fraction``."""
    return (f"the SH's directional bands carry {100 * fraction:.1f} % of the ambient irradiance (RMS over normals) "
            + (f">= {100 * params.ambient_min_directional:.0f} %: order-2 SH needed" if mode == "sh2"
               else f"< {100 * params.ambient_min_directional:.0f} %: a constant ambient is enough"))


def specular(highlights: bool, peak_stops: float, params: EffectsParams) -> str:
    """Whether the brightest peak, ``peak_stops`` over the mean luminance, makes highlights."""
    return (f"brightest light peak is {peak_stops:.1f} stops over the mean luminance "
            + (f">= {params.specular_min_peak_stops}: glossy surfaces show its highlight" if highlights
               else f"< {params.specular_min_peak_stops} (or no light): no distinct highlight"))


def cubemap(shipped: bool, contrast_stops: float, range_stops: float, params: EffectsParams) -> str:
    """Whether a cubemap is worth shipping, from the environment's log2-luminance spread."""
    return (f"environment log2-luminance spread {contrast_stops:.2f} stops (1–99 % range {range_stops:.1f} stops) "
            + (f">= {params.cubemap_min_contrast_stops}: mirror-like surfaces reflect visible detail, ship a cubemap"
               if shipped else f"< {params.cubemap_min_contrast_stops}: reflections are featureless, the SH suffices"))
