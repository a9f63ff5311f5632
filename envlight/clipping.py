"""LDR clipping: the pixels at the clip level, and what detection does about the lights it cut off.

An 8-bit photo records every pixel above its clip level at the clip level, so a clipped sun,
window or lamp holds only a lower bound of its energy (docs/detect.md). Here:

* :func:`at_clip_level` — the saturated pixels (within :data:`CLIP_TOLERANCE` of the level);
* :func:`analysis_image` — the panorama and its clipped map at the analysis width;
* :func:`estimates_clipped`, :func:`recover_for_detect` — when and how
  :func:`envlight.detect.detect` applies the clipped-light estimate of :mod:`envlight.recover`
  (``DetectParams.recover="prior"``);
* :func:`annotate_lights` — the lights that hold an estimate say so (source, range, cues,
  a sun's kind);
* :func:`expand_clipped_lights`, :func:`surround_luminance` — the ``recover="clip-gain"``
  lamp rule.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from envlight.frame import area_downsample, cone_cosines, nonzero_flat, row_solid_angles
from envlight.recover import RecoverParams, RecoverResult, recover_clipped

if TYPE_CHECKING:
    from envlight.detect import DetectParams, Light


#: A pixel is at the clip level when its brightest channel reaches this share of it (8-bit
#: decoding and float rounding leave clipped values a hair below the level itself).
CLIP_TOLERANCE = np.float32(0.999)


def at_clip_level(pixels: np.ndarray, clip_level: float) -> np.ndarray:
    """``(H, W) float32`` 1 where the brightest channel of ``pixels`` ``(H, W, 3)`` is at least
    ``CLIP_TOLERANCE × clip_level`` (a saturated pixel), else 0."""
    brightest = np.maximum(np.maximum(pixels[..., 0], pixels[..., 1]), pixels[..., 2])  # faster than max(axis=2)
    return (brightest >= np.float32(clip_level) * CLIP_TOLERANCE).astype(np.float32)


def analysis_image(
    pixels: np.ndarray, analysis_width: int | None, *, clip_level: float | None = None, clipped: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Area-downsample a panorama to ``analysis_width`` columns (keeping 2:1 rows) for analysis.

    Area averaging preserves each region's integral ``Σ L Ω`` (irradiance) and the mean,
    so detection at 2048 columns loses direction precision (0.18°/px) but not energy.
    Returns ``(image, clipped)``: ``clipped`` is the per-pixel fraction of source pixels at
    ``clip_level``, or the given ``clipped`` map (at the input's size, e.g. a merged
    bracket's pixels clipped in every frame) area-downsampled alike; None for an HDR without
    one. ``analysis_width=None`` or ≥ the input width keeps full size; a ``clipped`` map given with
    such an image is passed through.
    """
    h, w = pixels.shape[:2]
    if clipped is not None and (analysis_width is None or analysis_width >= w):
        return pixels, clipped  # already reduced by the loader (io.read_panorama analysis_width)
    if clipped is None and clip_level is not None:
        clipped = at_clip_level(pixels, clip_level)
    if analysis_width is None or analysis_width >= w:
        return pixels, clipped
    small = np.ascontiguousarray(area_downsample(pixels, analysis_width), dtype=np.float32)
    if small.ndim == 2:
        small = small[:, :, None]
    return small, None if clipped is None else area_downsample(clipped, analysis_width)


def estimates_clipped(params: DetectParams, clip_level: float | None) -> bool:
    """Whether :func:`envlight.detect.detect` estimates the energy of clipped lights: LDR input (a clip
    level), ``params.recover`` "prior", not ``params.thesis``."""
    return clip_level is not None and params.recover == "prior" and not params.thesis


def recover_for_detect(image: np.ndarray, params: DetectParams, *, clip_level: float | None, clipped: np.ndarray | None,
                       recover: RecoverParams | None = None, valid: np.ndarray | None = None,
                       sun_above_horizon: bool | None = None) -> RecoverResult | None:
    """The clipped-light estimate :func:`envlight.detect.detect` applies (:func:`envlight.recover.recover_clipped`,
    in the image's units), or None where it does not apply: HDR input, ``params.thesis``,
    ``params.recover`` other than "prior". ``valid``: known pixels of a partial panorama;
    ``sun_above_horizon``: as :func:`envlight.recover.recover_clipped` takes it."""
    if not estimates_clipped(params, clip_level):
        return None
    if clipped is None:
        clipped = at_clip_level(image, clip_level)
    level = np.float32(clip_level)
    result = recover_clipped(image / level if level != 1.0 else image, clipped, recover or RecoverParams(), valid=valid,
                             sun_above_horizon=sun_above_horizon)
    return result if level == 1.0 else replace(result, image=result.image * level)


def expand_clipped_lights(
    lights: list[Light], luma: np.ndarray, labels: np.ndarray, *, clip_level: float, gain: float, surround: float
) -> list[Light]:
    """Restore some of the energy an LDR sensor clipped off isolated lamps (envlight prior).

    An 8-bit photo records a clipped light at the clip level, whatever its real radiance.
    When the light's surroundings — the ring from 2 to 4 angular radii (at least 0.5°)
    around its direction — average below ``surround × clip_level``, the light is a
    self-luminous source in a dark field (a lamp, a softbox), and on the corpus such
    lights were 7–190× brighter than recorded (median ≈ 20×, docs/detect.md); lights in
    bright surroundings (windows, sky, sunlit walls) were 1–2×. The irradiance of such a
    light becomes ``E · (1 + (gain − 1) · f_clip)``, with ``f_clip`` its clipped fraction,
    and ``irradiance_source`` "clip-prior". Domain: luminance ≥ 0; gain ≥ 1.
    """
    out = []
    for light in lights:
        if light.clipped_fraction <= 0.0:
            out.append(light)
            continue
        level = surround_luminance(luma, labels, light)
        if level is None or level >= surround * clip_level:
            out.append(light)
            continue
        factor = 1.0 + (gain - 1.0) * light.clipped_fraction
        out.append(replace(light, irradiance=tuple(float(c) * factor for c in light.irradiance), irradiance_source="clip-prior"))  # type: ignore[arg-type]
    return out


def surround_luminance(luma: np.ndarray, labels: np.ndarray, light: Light) -> float | None:
    """Solid-angle mean luminance of a light's surroundings: the ring from 2 to 4 angular
    radii (the radius at least 0.5°) around its direction, without its own region
    (``labels == light.label``); None when the ring holds no pixel. ``luma``, ``labels``:
    ``(H, W)`` at the resolution the light was detected at."""
    h, w = labels.shape
    radius = np.radians(max(light.angular_radius_deg, 0.5))
    outer = min(4.0 * radius, np.pi)
    rows, cols, cosine = cone_cosines(np.asarray(light.direction), outer, h, w)  # the pixels the outer ring can reach
    window = np.ix_(rows, cols)
    ring = (cosine < np.cos(2 * radius)) & (cosine > np.cos(outer)) & (labels[window] != light.label)
    if not ring.any():
        return None
    omega = row_solid_angles(h, w)[rows, None] * ring
    return float(np.sum(luma[window] * omega) / np.sum(omega))


def _main_label(added: np.ndarray, covered: np.ndarray) -> int:
    """The label (from 1) of the light holding most of an estimate's ``added`` energy per
    label, or, where it added none (gain 1), covering most of its pixels' solid angle."""
    return int(np.argmax(added if float(np.max(added)) > 0.0 else covered)) + 1


def annotate_lights(lights: list[Light], labels: np.ndarray, recovered: RecoverResult, measured_luma: np.ndarray, luma: np.ndarray) -> list[Light]:
    """Mark the lights (regions ``labels``, detected on ``recovered.image``) that hold
    estimated energy: ``irradiance_source`` "estimated", ``irradiance_range`` ``(low, high)``
    in luminance (low: ``Σ Y Ω`` of the photo's own pixels, the clipped measure — for a sun's
    light, its whole blob's, at most the estimate; high: low plus the added energy scaled to
    the estimate's upper bound; for an estimate that kept the clipped measure, gain 1, the
    light's energy times its range's factor), the dominant estimate's ``cues`` (its gain among them, and
    a sun's ``prior_gain``, ``clear_sky_gain`` and ``ground_gain`` when they were combined) and
    ``kind`` "sun" for a recognised sun's light — the one light that holds most of the sun's
    added energy (its disc; the rest of its blob, where detection cut it into other lights,
    is estimated light, not more suns; each keeps its own measure as its low bound, while the
    sun's low bound is its whole blob's measure, so theirs is counted twice) — with
    ``direction_uncertainty_deg`` its
    blob's equivalent angular radius (the sun is inside the clipped region it was placed in);
    a light with clipped pixels that no estimate
    reached gets ``irradiance_range`` ``(E, None)``, a lower bound only. ``measured_luma``,
    ``luma``: ``(H, W)`` luminance of the image before and after the estimate."""

    h, w = labels.shape
    omega_rows = row_solid_angles(h, w)
    count = int(labels.max()) if lights and labels.size else 0
    lit = nonzero_flat(labels)  # sums over the lights' and the estimates' own pixels only
    low = np.bincount(labels.ravel()[lit], weights=measured_luma.ravel()[lit] * omega_rows[lit // w], minlength=count + 1)
    changed = nonzero_flat(recovered.owner)
    added = (luma.ravel()[changed].astype(np.float64) - measured_luma.ravel()[changed]) * omega_rows[changed // w]
    owners = len(recovered.estimates) + 1
    pairs = labels.ravel()[changed] * owners + recovered.owner.ravel()[changed]
    share = np.bincount(pairs, weights=added, minlength=(count + 1) * owners).reshape(count + 1, owners)
    cover = np.bincount(pairs, weights=omega_rows[changed // w], minlength=(count + 1) * owners).reshape(count + 1, owners)
    sun_labels = {_main_label(share[1:, i + 1], cover[1:, i + 1]) for i, e in enumerate(recovered.estimates) if e.kind == "sun" and count}
    out = []
    for light in lights:
        by_owner = share[light.label, 1:]
        if by_owner.size and not float(np.max(by_owner)) > 0.0 and float(np.max(cover[light.label, 1:])) > 0.0:
            by_owner = cover[light.label, 1:]  # an estimate that kept the clipped measure (gain 1)
        if not by_owner.size or not float(np.max(by_owner)) > 0.0:
            # clipped, but no cue said anything (too small, no surroundings): a lower bound only
            out.append(replace(light, irradiance_range=(light.irradiance_luminance, None)) if light.clipped_fraction > 0.0 else light)
            continue
        estimate = recovered.estimates[int(np.argmax(by_owner))]
        value = light.irradiance_luminance
        measured = float(low[light.label])
        sun = estimate.kind == "sun" and light.label in sun_labels
        if sun:  # the sun's light stands for its whole blob: the blob's clipped measure
            measured = min(max(measured, estimate.irradiance_range[0]), value)
        low_e, high_e = estimate.irradiance_range
        if estimate.gain > 1.0:
            high = measured + (value - measured) * max((high_e - low_e) / max(estimate.gain * low_e - low_e, 1e-300), 1.0)
        else:  # kept at its clipped measure: the estimate's own factor of uncertainty
            high = value * high_e / max(low_e, 1e-300)
        out.append(replace(light, irradiance_source="estimated", kind="sun" if sun else light.kind,
                           irradiance_range=(measured, high), cues=estimate.blob.cues | {"gain": estimate.gain} | estimate.sky_gains,
                           direction_uncertainty_deg=estimate.blob.radius_deg if sun else None))
    return out
