"""Clipped blobs and their cues: where an 8-bit photo clipped, and what survives around it.

A blob is a connected area of pixels at the clip level (a sun, a window, a lamp, a patch of
bright sky). :func:`clipped_blobs` finds them and measures, for each, what the unclipped
pixels still say — its size, the luminance just outside it and how fast that falls off,
its elevation and centre — and, for the photo, its level, its ground against its sky and
how much of its sky is blue: the cues (:data:`FEATURES`) from which
:mod:`envlight.recover` predicts each blob's energy. Its inputs are recover's: the analysis
image at clip level 1 and its clipped fraction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from envlight.frame import (
    LUMA_REC709,
    direction_to_azimuth_elevation,
    nonzero_flat,
    pixel_to_direction,
    row_elevations,
    row_solid_angles,
    small_circle_centre,
)

#: Cue names, in the order of the model's coefficients (after the intercept).
FEATURES = ("log_solid_angle", "log_ring1", "log_falloff", "sin_elevation", "log_scene_mean", "log_clipped_share", "log_energy_share",
            "log_ground_over_sky", "blue_sky_share")

#: Pixels at least this clipped belong to a blob.
BLOB_CLIPPED = 0.5
#: Ring widths: ring 1 reaches ``max(RING_MIN_DEG, RING_RADIUS × r, 1.5 pixels)`` beyond the
#: blob (``r`` its equal-area angular radius), ring 2 from there to 3× that.
RING_MIN_DEG = 1.0
RING_RADIUS = 0.5
#: Luminance floor of the log cues (clip level 1).
LOG_FLOOR = 1e-4
#: Unclipped edge pixels at least this bright (clip level 1) trace an iso-luminance
#: contour of the blob (:func:`envlight.frame.small_circle_centre`); darker ones are an occluding edge.
CONTOUR_LUMINANCE = 0.5
#: A blob wider than this (a hemisphere) is the scene itself, not a light: nothing to scale it against.
MAX_BLOB_SR = 2.0 * math.pi
#: The prior is fitted on, and applied to, blobs holding at least this share of the photo's
#: measured energy; smaller ones (specular glints, a few pixels) keep their clipped measure.
MIN_MEASURED_SHARE = 1e-3


@dataclass(frozen=True)
class Blob:
    """A connected clipped area and its cues, at the resolution it was found at.

    ``label``: its label there; ``rows``/``cols``: its pixels. ``direction``: unit vector of
    its core centre (the centroid weighted by the squared depth inside the part where every
    channel is clipped, else inside the whole blob). ``solid_angle_sr``, ``radius_deg``
    (equal-area cap), ``elevation_deg`` (of the core centre); ``irradiance``: its measured
    RGB ``Σ L Ω`` (a lower bound); ``cues``: :data:`FEATURES` values.
    """
    label: int
    rows: np.ndarray
    cols: np.ndarray
    direction: tuple[float, float, float]
    solid_angle_sr: float
    radius_deg: float
    elevation_deg: float
    irradiance: tuple[float, float, float]
    cues: dict[str, float] = field(default_factory=dict)
    #: centre of the small circle fitted to its bright (iso-luminance) edge, or None.
    contour_direction: tuple[float, float, float] | None = None
    #: whether any unclipped pixel lies in its first ring (else its ring cues are floors).
    surrounded: bool = True
    #: the photo's measured luminance energy ``Σ Y Ω`` (over its known pixels).
    scene_energy: float = 0.0

    def feature_vector(self) -> np.ndarray:
        return np.array([self.cues[name] for name in FEATURES], dtype=np.float64)


def clipped_blobs(image: np.ndarray, clipped: np.ndarray, *, max_blobs: int = 32, min_share: float = MIN_MEASURED_SHARE,
                  valid: np.ndarray | None = None) -> list[Blob]:
    """The ``max_blobs`` clipped blobs of largest measured energy holding at least
    ``min_share`` of the image's measured energy, with their cues.

    Blobs: 8-connected areas (joined across the seam and the poles) of pixels with
    ``clipped ≥ BLOB_CLIPPED``. Ring luminances are the solid-angle means of the unclipped
    pixels at an angular distance from the blob in ``(0, d1]`` and ``(d1, 3 d1]``,
    ``d1 = max(1°, r/2, 1.5 pixels)``; the distance is the pixel distance on the equirect grid times
    ``π / H`` (exact vertically, an overestimate of ``1 / cos(el)`` horizontally), measured
    in a window around the blob (across the seam where it wraps). ``valid``: optional
    ``(H, W)`` bool map of known pixels (a partial photo sphere in its canvas): the rings and
    the scene's level and clipped share count only those. Domain: finite ``image`` ≥ 0,
    ``clipped`` in [0, 1]; an image without clipped pixels has no blobs.
    """
    from envlight.detect import label_regions, luminance

    h, w = clipped.shape
    mask = clipped >= BLOB_CLIPPED
    if not mask.any():
        return []
    labels, count = label_regions(mask)
    omega_rows = row_solid_angles(h, w)
    pixels = nonzero_flat(mask)  # every per-blob sum runs over the blobs' own pixels only
    ids = labels.ravel()[pixels] - 1
    omega = omega_rows[pixels // w]
    area = np.bincount(ids, weights=omega, minlength=count)
    rgb = image.reshape(-1, 3)[pixels].astype(np.float64)
    flux = np.stack([np.bincount(ids, weights=rgb[:, c] * omega, minlength=count) for c in range(3)], axis=1)
    energy = flux @ LUMA_REC709
    luma = luminance(image)
    if valid is None:
        known_sr = 4.0 * np.pi
        total = float(np.sum(luma.sum(axis=1, dtype=np.float64) * omega_rows))
        clipped_share = float(np.sum(clipped.sum(axis=1, dtype=np.float64) * omega_rows)) / known_sr
    else:
        known_sr = max(float(np.sum(valid.sum(axis=1, dtype=np.float64) * omega_rows)), 1e-300)
        total = float(np.sum(np.where(valid, luma, 0.0).sum(axis=1, dtype=np.float64) * omega_rows))
        clipped_share = float(np.sum(np.where(valid, clipped, 0.0).sum(axis=1, dtype=np.float64) * omega_rows)) / known_sr
    order = [int(i) for i in np.argsort(-energy)[:max_blobs] if energy[i] >= min_share * total]
    if not order:
        return []
    by_blob = np.argsort(ids, kind="stable")
    bounds = np.searchsorted(ids[by_blob], np.arange(count + 1))
    scene = {"total": total, "log_scene_mean": math.log(max(total / known_sr, LOG_FLOOR)), "log_clipped_share": math.log(max(clipped_share, 1e-8)),
             "log_ground_over_sky": ground_over_sky(luma, clipped, valid), "blue_sky_share": blue_sky_cue(image, clipped, valid)}
    blobs = []
    ring_clipped = clipped if valid is None else np.where(valid, clipped, 1.0)  # unknown pixels are no ring
    for index in order:
        rows, cols = np.divmod(pixels[by_blob[bounds[index]:bounds[index + 1]]], w)
        blobs.append(_blob(image, luma, ring_clipped, labels, index + 1, rows, cols,
                           float(area[index]), flux[index],
                           scene | {"log_energy_share": math.log(max(float(energy[index]) / max(total, 1e-300), 1e-12))}))
    return blobs


#: Rows within this elevation (degrees) of the horizon count as neither ground nor sky in
#: :func:`ground_over_sky`.
HORIZON_BAND_DEG = 10.0


def ground_over_sky(luma: np.ndarray, clipped: np.ndarray, valid: np.ndarray | None = None) -> float:
    """The scene's ground against its sky: ``log(median Y below −10° / median Y above
    +10°)`` over the unclipped, finite (and known, ``valid``) pixels of a luminance map
    ``luma`` ``(H, W)`` ≥ 0; 0 when either side has fewer than 16 such pixels.

    A clear sun lights the ground far above the sky's level, a hazy sun or an overcast sky
    little (outdoors the ground's share of the irradiance grows with the direct beam, the
    contrast between sunlit and shadowed ground reads): it correlates with what the other
    cues leave unexplained on each photo's top blob (``clip_prior_fit.py`` prints the
    correlation, held out; docs/accuracy.md "One photo"). Range: log of a ratio, floored at
    :data:`LOG_FLOOR` on each side.
    """
    elevation = np.degrees(row_elevations(luma.shape[0]))
    known = (clipped < BLOB_CLIPPED) & np.isfinite(luma)
    if valid is not None:
        known &= valid
    ground = luma[(elevation < -HORIZON_BAND_DEG)[:, None] & known]
    sky = luma[(elevation > HORIZON_BAND_DEG)[:, None] & known]
    if ground.size < 16 or sky.size < 16:
        return 0.0
    return math.log(max(float(np.median(ground)), LOG_FLOOR) / max(float(np.median(sky)), LOG_FLOOR))


#: :func:`blue_sky_share` judges the sky above this elevation (degrees) ...
SKY_MIN_ELEVATION_DEG = 15.0
#: ... and counts a pixel as blue sky when its blue exceeds its red by this factor.
BLUE_OVER_RED = 1.15


def is_blue_sky(rgb: np.ndarray) -> np.ndarray:
    """Whether linear RGB pixels ``(..., 3)`` are blue sky: blue above :data:`BLUE_OVER_RED`
    × red (Rayleigh scattering, :func:`blue_sky_share`); NaN compares False (not blue)."""
    return rgb[..., 2] > BLUE_OVER_RED * rgb[..., 0]


def blue_sky_share(image: np.ndarray, clipped: np.ndarray, valid: np.ndarray | None = None, *, min_level: float = 0.0,
                   mean: float | None = None) -> float:
    """The share of the photo's upper sky that is blue: over the known, unclipped pixels above
    :data:`SKY_MIN_ELEVATION_DEG`, the solid-angle share whose blue exceeds red by
    :data:`BLUE_OVER_RED` (and whose luminance is at least ``min_level`` × the photo's
    solid-angle mean over its known pixels, clipped ones at their clipped value). A clear
    sky is blue — Rayleigh scattering, radiance ∝ λ⁻⁴ (Strutt 1871, "On the light from the
    sky, its polarization and colour") puts several times more blue than red into it — and
    bright, one of the scene's main sources, while a ceiling, a wall, foliage or an overcast
    sky are not blue and a dark room's bluish shadows are not bright; a sun needs a sky
    (:class:`envlight.recover.RecoverParams`, ``sun_min_blue_sky``, ``sun_min_sky_level``). Domain: ``image``
    ``(H, W, 3)`` linear ≥ 0 (non-finite pixels count as not blue), ``clipped`` ``(H, W)`` in
    [0, 1] (pixels ≥ :data:`BLOB_CLIPPED` are not judged), ``valid`` optional ``(H, W)``
    bool, ``min_level`` ≥ 0, ``mean`` that solid-angle mean if the caller has it; range [0, 1],
    or NaN when no pixel there is known and unclipped (nothing to judge). Invariant under
    exposure (a common scale) and heading."""
    h, w = clipped.shape
    omega_rows = row_solid_angles(h, w)
    known = np.ones((h, w), bool) if valid is None else np.asarray(valid, dtype=bool)
    above = np.degrees(row_elevations(h)) > SKY_MIN_ELEVATION_DEG
    weights = ((np.asarray(clipped[above]) < BLOB_CLIPPED) & known[above]) * omega_rows[above][:, None]
    total = float(np.sum(weights))
    if not total > 0.0:
        return math.nan
    sky = image[above]
    with np.errstate(invalid="ignore"):
        blue = is_blue_sky(sky)
        if min_level > 0.0:
            if mean is None:
                luma = np.nan_to_num(image.astype(np.float64) @ LUMA_REC709, nan=0.0, posinf=0.0)
                mean = float(np.sum(np.where(known, luma, 0.0) * omega_rows[:, None])) / float(np.sum(known * omega_rows[:, None]))
            blue &= np.nan_to_num(sky.astype(np.float64) @ LUMA_REC709, nan=0.0, posinf=0.0) >= min_level * mean
    return float(np.sum(weights * blue)) / total


def blue_sky_cue(image: np.ndarray, clipped: np.ndarray, valid: np.ndarray | None, min_level: float = 0.0,
                 mean: float | None = None) -> float:
    """:func:`blue_sky_share`, 0 where there is nothing to judge (no known, unclipped pixel
    above :data:`SKY_MIN_ELEVATION_DEG`: no sky in view) — the cue, and the sun test's."""
    return float(np.nan_to_num(blue_sky_share(image, clipped, valid, min_level=min_level, mean=mean)))


def _blob(image: np.ndarray, luma: np.ndarray, clipped: np.ndarray, labels: np.ndarray, label: int, rows: np.ndarray, cols: np.ndarray,
          area: float, flux: np.ndarray, scene: dict[str, float]) -> Blob:
    """One blob's cues and centres (:func:`clipped_blobs`), from a window around it."""
    import cv2

    from envlight.clipping import CLIP_TOLERANCE

    h, w = labels.shape
    pixel_angle = math.pi / h
    omega_rows = row_solid_angles(h, w)
    radius = math.degrees(math.acos(min(max(1.0 - area / (2.0 * math.pi), -1.0), 1.0)))
    d1 = max(RING_MIN_DEG, RING_RADIUS * radius, 1.5 * math.degrees(pixel_angle))  # at least 1.5 pixels wide
    reach = int(math.ceil(math.radians(3.0 * d1) / pixel_angle)) + 1
    top, bottom = max(int(rows.min()) - reach, 0), min(int(rows.max()) + reach + 1, h)
    # columns: the blob's circular span around its mean column, padded; the window's own
    # coordinates never wrap, so no distance runs through the seam
    centre = int(np.round(np.angle(np.mean(np.exp(2j * np.pi * (cols + 0.5) / w))) / (2 * np.pi) * w)) % w
    offset = (cols - centre + w // 2) % w - w // 2
    first, last = int(offset.min()) - reach, int(offset.max()) + reach
    if last - first + 1 >= w:
        first, last = -(w // 2), w - w // 2 - 1
    window_cols = (centre + np.arange(first, last + 1)) % w
    inside_window = labels[top:bottom][:, window_cols] == label
    outside = cv2.distanceTransform((~inside_window).astype(np.uint8), cv2.DIST_L2, 5) * np.float32(pixel_angle)
    window_luma = luma[top:bottom][:, window_cols]
    unclipped = clipped[top:bottom][:, window_cols] < BLOB_CLIPPED
    ring_omega = omega_rows[top:bottom][:, None]
    rings = []
    for low, high in ((0.0, math.radians(d1)), (math.radians(d1), math.radians(3.0 * d1))):
        weight = ((outside > low) & (outside <= high) & unclipped) * ring_omega
        wsum = float(np.sum(weight))
        rings.append(float(np.sum(window_luma * weight)) / wsum if wsum > 0.0 else math.nan)
    ring1, ring2 = rings
    # core centre: the centroid weighted by the squared depth inside the part where every
    # channel is clipped (a sun's whitest aureole; in a clipped sky the blue channel clips
    # first, far from the sun), else inside the whole blob
    core = np.zeros_like(inside_window)
    white = np.min(image[rows, cols], axis=1) >= CLIP_TOLERANCE
    core[rows[white] - top, (offset - first)[white]] = True
    depth_map = cv2.distanceTransform((core if core.any() else inside_window).astype(np.uint8), cv2.DIST_L2, 5)
    depth = depth_map[rows - top, (offset - first)]
    directions = pixel_to_direction(cols.astype(np.float64), rows.astype(np.float64), w, h)
    vector = np.sum(directions * ((depth.astype(np.float64) ** 2 + 1e-12) * omega_rows[rows])[:, None], axis=0)
    direction = vector / max(float(np.linalg.norm(vector)), 1e-300)
    # the aureole's iso-luminance contour: pixels next to the core where every channel is
    # clipped (a blue sky's red channel clips last, nearest the sun: the tightest contour
    # around it), else next to the blob, that stay bright (sky continuing, not an occluder)
    contour = None
    if core.any():
        window_min = np.min(image[top:bottom][:, window_cols], axis=2)
        beside = cv2.distanceTransform((~core).astype(np.uint8), cv2.DIST_L2, 5) * np.float32(pixel_angle)
        contour = _contour_centre((beside > 0.0) & (beside <= 1.5 * pixel_angle) & (window_min >= CONTOUR_LUMINANCE),
                                  top, window_cols, (h, w), direction, radius)
    if contour is None:
        contour = _contour_centre((outside > 0.0) & (outside <= 1.5 * pixel_angle) & unclipped & (window_luma >= CONTOUR_LUMINANCE),
                                  top, window_cols, (h, w), direction, radius)
    _, elevation = direction_to_azimuth_elevation(direction)
    ring1_value = ring1 if math.isfinite(ring1) else LOG_FLOOR
    ring2_value = ring2 if math.isfinite(ring2) else ring1_value
    cues = {
        "log_solid_angle": math.log(max(area, 1e-12)),
        "log_ring1": math.log(max(ring1_value, LOG_FLOOR)),
        "log_falloff": math.log(max(ring1_value, LOG_FLOOR) / max(ring2_value, LOG_FLOOR)),
        "sin_elevation": math.sin(float(elevation)),
        "log_scene_mean": scene["log_scene_mean"],
        "log_clipped_share": scene["log_clipped_share"],
        "log_energy_share": scene["log_energy_share"],
        "log_ground_over_sky": scene["log_ground_over_sky"],
        "blue_sky_share": scene["blue_sky_share"],
    }
    return Blob(label=label, rows=rows, cols=cols, direction=tuple(float(c) for c in direction),  # type: ignore[arg-type]
                solid_angle_sr=area, radius_deg=radius, elevation_deg=math.degrees(float(elevation)),
                irradiance=tuple(float(c) for c in flux), cues=cues,  # type: ignore[arg-type]
                contour_direction=None if contour is None else tuple(float(c) for c in contour),  # type: ignore[arg-type]
                surrounded=math.isfinite(ring1), scene_energy=scene["total"])


def _contour_centre(edge: np.ndarray, top: int, window_cols: np.ndarray, shape: tuple[int, int], core: np.ndarray,
                    radius_deg: float) -> np.ndarray | None:
    """:func:`envlight.frame.small_circle_centre` of the ``edge`` pixels of a blob's window (rows from
    ``top``, panorama columns ``window_cols``, panorama ``shape``), or None — also when the
    centre lies farther than the blob's radius (at least 1°) from its ``core`` direction:
    then the edge is not a disc's contour."""

    h, w = shape
    rows, cols = np.nonzero(edge)
    points = pixel_to_direction(window_cols[cols].astype(np.float64), (rows + top).astype(np.float64), w, h)
    centre = small_circle_centre(points, row_solid_angles(h, w)[rows + top])
    if centre is None or float(np.dot(centre, core)) < math.cos(math.radians(max(radius_deg, 1.0))):
        return None
    return centre
