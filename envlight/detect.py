"""Light detection: the thesis pipeline (eqs 4.1–4.9) on an equirect panorama.

Stages, each a pure function (thesis = Salcedo Sanson 2017, equation numbers as there):

1. :func:`luminance`    eq 4.1  Rec.709 luminance
2. :func:`contrast`     eq 4.2  ``g = α f + β`` (optionally saturated)
3. :func:`normalise`    eq 4.3  ``2 P / (min + max)``
4. :func:`threshold`    eq 4.4  ``n > t · max n``
5. :func:`label_regions` connected regions, joined across the u=0 seam and over the poles
6. :func:`region_sizes` eq 4.5  size constraint (solid-angle fraction or pixel bbox)
7. :func:`light_properties`     direction, colour, CCT (eqs 4.7–4.8), intensity (eq 4.9),
   irradiance, solid angle ...

:func:`detect` chains them. It extends the thesis in two documented ways (both off with
``thesis=True`` / ``rounds=1, grow=threshold``): thresholds are applied in ``rounds``
(each round finds lights below the brighter ones already taken, so a lamp is not lost
beside the sun), and each region grows by hysteresis down to ``grow`` × the round's peak,
so a sun's bright aureole belongs to the sun instead of the ambient. What it does about LDR
input's clipped lights (the saturated pixels, the clipped-light estimate, the clip-gain rule)
is :mod:`envlight.clipping`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from envlight.ambient import mean_luminance, sh_project
from envlight.cct import METHODS as CCT_METHODS
from envlight.cct import CCTResult, correlated_colour_temperature
from envlight.clipping import annotate_lights, at_clip_level, expand_clipped_lights, recover_for_detect
from envlight.errors import ParameterError, check_choice, check_range
from envlight.frame import (
    FRAME,
    LUMA_REC709,
    column_azimuths,
    direction_to_azimuth_elevation,
    direction_to_pixel,
    nonzero_flat,
    row_elevations,
    row_solid_angles,
)
from envlight.metadata import fill_unknown
from envlight.recover import RecoverParams, RecoverResult

# cv2 is imported inside the functions that use it: envlight.rig imports this module for
# export, which never needs OpenCV, and cv2 must not be imported before envlight.io has set
# OPENCV_IO_ENABLE_OPENEXR (read when cv2 is imported).

SIZE_MEASURES = ("solid_angle", "bbox")
LARGE_REGION_POLICIES = ("split", "ambient")
RECOVER_METHODS = ("prior", "clip-gain", "none")
#: The thesis's quoted contrast numbers (§4.3, eq 4.2), read as 8-bit input levels.
THESIS_LEVELS = (220.0, 255.0)


def thesis_contrast_coefficients(low: float = THESIS_LEVELS[0], high: float = THESIS_LEVELS[1]) -> tuple[float, float]:
    """Eq 4.2's (α, β) for the thesis's quoted numbers, read as input levels [low, high].

    Taken literally, ``g = 220 f + 255`` saturates every pixel of a 0–255 image, so the
    numbers are read as the levels control they come from: ``[low, high]`` is stretched to
    ``[0, 255]``, i.e. ``α = 255 / (high − low)``, ``β = −low · α`` (≈ 7.29, −1602.9).
    """
    alpha = 255.0 / (high - low)
    return alpha, -low * alpha


@dataclass(frozen=True)
class DetectParams:
    """Parameters of :func:`detect` (every one is recorded in the JSON ``params``).

    alpha, beta: eq 4.2 contrast gain and offset, on luminance in input units (on the
        0–255 encoded scale with ``thesis``).
    saturate: upper clip of eq 4.2's output (the 8-bit ceiling 255 in thesis mode), or None.
    threshold: eq 4.4 fraction ``t`` of the maximum, in (0, 1].
    grow: hysteresis fraction of a round's peak a region grows down to, in (0, threshold];
        None = ``threshold`` for LDR input (clipped highlights carry no gradient) and
        :data:`HDR_GROW` for HDR.
    rounds: threshold passes (thesis: 1); a later pass runs only while its peak luminance
        exceeds ``stop_ratio`` × the mean luminance.
    size_k, size_measure: eq 4.5 — a region is a light source only if its size is at most
        ``size_k`` of the sphere ("solid_angle") or of the image ("bbox", pixel bbox).
    large: what becomes of a region larger than ``size_k``: "split" (default) tiles it
        into pieces of at most ~``size_k`` (each a light: a window or a softbox is then a
        few directional lights, which is what a renderer can shade), "ambient" (thesis)
        leaves it to the SH. Regions larger than ``split_max`` of the sphere (a sky) are
        always ambient.
    recover: LDR only — how the energy clipped off lights is estimated (:data:`RECOVER_METHODS`):
        "prior" (default), the cue-based prior of :mod:`envlight.recover` applied to the
        clipped blobs before detection; "clip-gain", the lamp rule of ``clip_gain`` /
        ``clip_surround`` below; "none", the clipped measure (a lower bound) as is.
    clip_gain, clip_surround: with ``recover="clip-gain"``: a clipped light whose surroundings are darker
        than ``clip_surround`` × the clip level is a lamp, far brighter than the sensor
        could record; its irradiance is scaled by ``clip_gain`` (1 disables; see
        :func:`envlight.clipping.expand_clipped_lights` and docs/detect.md for the measured effect).
    max_lights: keep at most this many regions, ranked by irradiance.
    cct_method: one of :data:`envlight.cct.METHODS`.
    thesis: reproduce the thesis literally (encoded values, plain pixel mean, one round).
    """

    alpha: float = 1.0
    beta: float = 0.0
    saturate: float | None = None
    threshold: float = 0.9
    grow: float | None = None
    rounds: int = 4
    stop_ratio: float = 20.0
    size_k: float = 0.004
    size_measure: str = "solid_angle"
    max_lights: int = 8
    cct_method: str = "ohno2013"
    large: str = "split"
    split_max: float = 0.125
    clip_gain: float = 10.0
    clip_surround: float = 0.1
    recover: str = "prior"
    thesis: bool = False

    def __post_init__(self) -> None:
        check_range("alpha", self.alpha)
        check_range("beta", self.beta)
        if self.saturate is not None:
            check_range("saturate", self.saturate, 0.0, open_low=True)
        check_range("threshold", self.threshold, 0.0, 1.0, open_low=True)
        if self.grow is not None:
            check_range("grow", self.grow, 0.0, self.threshold, open_low=True)
        if not isinstance(self.rounds, int) or self.rounds < 1:
            raise ParameterError(f"rounds={self.rounds!r} must be an integer >= 1")
        check_range("stop_ratio", self.stop_ratio, 0.0)
        check_range("size_k", self.size_k, 0.0, 1.0, open_low=True)
        check_choice("size_measure", self.size_measure, SIZE_MEASURES)
        if not isinstance(self.max_lights, int) or self.max_lights < 0:
            raise ParameterError(f"max_lights={self.max_lights!r} must be an integer >= 0")
        check_choice("cct_method", self.cct_method, CCT_METHODS)
        check_choice("large", self.large, LARGE_REGION_POLICIES)
        check_range("split_max", self.split_max, 0.0, 1.0)
        check_range("clip_gain", self.clip_gain, 1.0)
        check_range("clip_surround", self.clip_surround, 0.0, 1.0)
        check_choice("recover", self.recover, RECOVER_METHODS)

    @classmethod
    def for_thesis(cls, **overrides: object) -> DetectParams:
        """The thesis's literal settings: levels-read eq 4.2, one round, no growth, bbox size,
        large regions left to the ambient, eq 4.8 CCT."""
        alpha, beta = thesis_contrast_coefficients()
        values: dict[str, object] = dict(
            alpha=alpha, beta=beta, saturate=255.0, rounds=1, grow=0.9, size_measure="bbox",
            cct_method="thesis", large="ambient", clip_gain=1.0, recover="none", thesis=True,
        )
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]


HDR_GROW = 0.02
NOT_COMPUTED = CCTResult(None, None, "not computed")


@dataclass(frozen=True)
class Light:
    """One detected light source (field names and units as in the output contract)."""

    direction: tuple[float, float, float]
    azimuth_deg: float
    elevation_deg: float
    pixel: tuple[float, float]
    color_rgb: tuple[float, float, float]
    cct: CCTResult
    irradiance: tuple[float, float, float]
    intensity_thesis: float
    solid_angle_sr: float
    angular_radius_deg: float
    peak_radiance: tuple[float, float, float]
    clipped_fraction: float
    label: int
    #: "measured" (∫ L dω of the pixels) or "clip-prior" (an LDR lamp's clipped energy
    #: scaled by :func:`envlight.clipping.expand_clipped_lights`), "estimated" (an LDR light's clipped energy
    #: estimated by :mod:`envlight.recover`); the sun step may set "sky-model".
    irradiance_source: str = "measured"
    #: "sun" for a recognised sun, else None.
    kind: str | None = None
    #: For an "estimated" light: its luminance irradiance bounds ``(low, high)`` (low = the
    #: clipped measure) and the cues of the estimate (:class:`envlight.recover.Estimate`);
    #: for a clipped light no cue estimated, ``(low, None)``: a lower bound only.
    irradiance_range: tuple[float, float | None] | None = None
    cues: dict[str, float] | None = None
    #: For a sun recognised in an LDR photo: the equivalent angular radius (degrees) of the
    #: clipped region its direction was placed in — the sun is in that region, so the
    #: direction is known to about this (docs/detect.md, "Clipped lights"); None otherwise.
    direction_uncertainty_deg: float | None = None

    @property
    def irradiance_luminance(self) -> float:
        return float(np.dot(self.irradiance, LUMA_REC709))


@dataclass(frozen=True)
class Ambient:
    """Ambient light: the thesis scalar and order-2 SH of radiance with lights removed."""

    mean_luminance: float
    sh: np.ndarray  # (9, 3) float64


@dataclass(frozen=True)
class Stages:
    """The intermediate image of every stage, for ``--keep-stages``."""

    luminance: np.ndarray
    contrast: np.ndarray
    normalised: np.ndarray
    regions: tuple[dict[str, object], ...]


@dataclass(frozen=True)
class DetectResult:
    """What :func:`detect` found. ``labels`` maps each pixel to its light's ``label`` (0 = none)."""

    lights: tuple[Light, ...]
    ambient: Ambient
    labels: np.ndarray
    stages: Stages
    params: DetectParams
    frame: str = field(default=FRAME)
    #: the radiance the lights and SH were measured on when it is not the input image: an
    #: LDR photo with its clipped blobs' estimated energy (:mod:`envlight.recover`), else None.
    radiance: np.ndarray | None = None


# --------------------------------------------------------------------------- stages


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec.709 relative luminance ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` (thesis eq 4.1).

    Domain: RGB ``(..., 3)`` (linear, or encoded in thesis mode), finite; range: same
    units, shape ``(...)``, float32 for float32 input.
    """
    rgb = np.asarray(rgb)
    dtype = rgb.dtype if rgb.dtype.kind == "f" else np.float64
    return rgb.astype(dtype, copy=False) @ LUMA_REC709.astype(dtype)


def contrast(f: np.ndarray, alpha: float, beta: float, saturate: float | None = None) -> np.ndarray:
    """Contrast adjustment ``g = α f + β`` (thesis eq 4.2), clipped to [0, saturate] if given.

    Domain: any finite ``f``; range: ``α f + β`` (real), or [0, saturate] when saturating
    (the 8-bit ``saturate_cast`` of the thesis's OpenCV implementation).
    """
    g = np.asarray(f, dtype=np.float32) * np.float32(alpha) + np.float32(beta)
    if saturate is not None:
        np.clip(g, 0.0, saturate, out=g)
    return g


def normalise(p: np.ndarray) -> np.ndarray:
    """Normalisation ``n = 2 P / (min P + max P)`` (thesis eq 4.3).

    Maps the mid-range to 1. Domain: finite ``P``; range: real. When ``min + max = 0``
    (an all-black image, or a range symmetric about 0) the scale is undefined and the
    result is ``P`` unscaled, so eq 4.4's relative threshold still applies unchanged.
    """
    p = np.asarray(p, dtype=np.float32)
    if p.size == 0:
        return p.copy()
    denominator = float(np.min(p)) + float(np.max(p))
    if denominator == 0.0 or not math.isfinite(denominator):
        return p.copy()
    return p * np.float32(2.0 / denominator)


def threshold(n: np.ndarray, t: float, *, peak: float | None = None) -> np.ndarray:
    """Bright-pixel mask ``n > t · max n`` (thesis eq 4.4); ``peak`` overrides ``max n``.

    Domain: finite ``n``, ``t`` in (0, 1]; range: boolean mask. An image whose maximum is
    not positive has no bright pixels (empty mask).
    """
    top = float(np.max(n)) if peak is None else peak
    if n.size == 0 or not top > 0.0:
        return np.zeros(np.shape(n), dtype=bool)
    return n > np.float32(t * top)


def label_regions(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected regions of ``mask`` on the sphere: joined across the u=0/u=W−1 seam and
    over each pole (all pixels of the top row touch each other at the zenith, likewise the
    bottom row at the nadir).

    Returns ``(labels, count)``: ``labels`` int32 ``(H, W)`` with 0 = background and
    regions numbered 1..count in raster order of their first pixel.
    """
    import cv2

    mask = np.asarray(mask, dtype=bool)
    h, w = mask.shape
    if not mask.any():
        return np.zeros((h, w), dtype=np.int32), 0
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    parent = np.arange(count, dtype=np.int64)

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = int(parent[a])
        return a

    def union_pairs(a: np.ndarray, b: np.ndarray) -> None:
        keep = (a > 0) & (b > 0) & (a != b)
        for x, y in set(zip(a[keep].tolist(), b[keep].tolist())):
            rx, ry = find(x), find(y)
            if rx != ry:
                parent[max(rx, ry)] = min(rx, ry)

    left, right = labels[:, 0], labels[:, w - 1]
    if w > 1:
        union_pairs(left, right)
        if h > 1:  # diagonal neighbours across the seam
            union_pairs(left[1:], right[:-1])
            union_pairs(left[:-1], right[1:])
    for row in (labels[0], labels[h - 1]):
        ids = np.unique(row[row > 0])
        if ids.size > 1:
            union_pairs(np.full(ids.size - 1, ids[0]), ids[1:])
    roots = np.array([find(i) for i in range(count)], dtype=np.int64)
    if np.array_equal(roots, np.arange(count)):
        return labels, count - 1  # nothing joined across the seam or a pole: already dense
    _, dense = np.unique(roots, return_inverse=True)  # roots sorted: background root 0 stays 0
    return dense.astype(np.int32)[labels], int(dense.max())


def region_sizes(labels: np.ndarray, count: int, *, measure: str = "solid_angle") -> np.ndarray:
    """Size of each region as a fraction of the whole, for eq 4.5 (thesis §4.3).

    ``measure="solid_angle"``: ``Ω_R / 4π`` with exact per-row pixel solid angles (pixels
    near the poles count for what they cover). ``"bbox"``: the thesis's pixel bounding
    box, ``w_R h_R / (W H)``, with the box taken the short way round the seam.
    Returns ``(count,)`` float64 in (0, 1] for regions 1..count.
    """
    check_choice("measure", measure, SIZE_MEASURES)
    h, w = labels.shape
    rows, cols = np.divmod(nonzero_flat(labels), w)
    ids = labels[rows, cols] - 1
    if measure == "solid_angle":
        omega = row_solid_angles(h, w)
        return np.bincount(ids, weights=omega[rows], minlength=count) / (4.0 * np.pi)
    sizes = np.zeros(count)
    order = np.lexsort((cols, ids))
    ids, rows, cols = ids[order], rows[order], cols[order]
    bounds = np.searchsorted(ids, np.arange(count + 1))
    for i in range(count):
        if bounds[i] == bounds[i + 1]:
            continue  # a label with no pixels left (e.g. dropped as unseeded) has size 0
        r = rows[bounds[i] : bounds[i + 1]]
        c = np.unique(cols[bounds[i] : bounds[i + 1]])
        gaps = np.diff(np.concatenate([c, [c[0] + w]]))  # circular gaps between used columns
        width = w - (int(gaps.max()) - 1)
        sizes[i] = width * (int(r.max()) - int(r.min()) + 1) / (w * h)
    return sizes


def intensity_thesis(mean_luminance_region: float, max_luminance: float) -> float:
    """Light intensity (thesis eq 4.9): the region's mean luminance relative to the image
    maximum, ``I = mean_R(Y) / max(Y)``.

    Domain: luminances ≥ 0; range: [0, 1] (0 when the image maximum is 0).
    """
    if not max_luminance > 0.0:
        return 0.0
    return float(min(max(mean_luminance_region / max_luminance, 0.0), 1.0))


# --------------------------------------------------------------------------- detection


def _find_regions(luma: np.ndarray, normalised: np.ndarray, params: DetectParams, grow: float) -> tuple[np.ndarray, list[dict[str, object]]]:
    """Rounds of eq 4.4 + hysteresis growth + eq 4.5; returns candidate labels and records."""
    import cv2

    h, w = luma.shape
    labels = np.zeros((h, w), dtype=np.int32)
    available = np.ones((h, w), dtype=bool)
    records: list[dict[str, object]] = []
    background = mean_luminance(luma, solid_angle=not params.thesis)
    next_label = 1
    label_sizes: dict[int, float] = {}
    for round_index in range(params.rounds):
        if not available.any():
            break
        mask = available.view(np.uint8)
        peak = float(cv2.minMaxLoc(normalised, mask=mask)[1])  # the largest available value
        if not peak > 0.0:
            break
        if round_index > 0:
            peak_luma = float(cv2.minMaxLoc(luma, mask=mask)[1])
            if not peak_luma > params.stop_ratio * background:
                break
        seeds = available & threshold(normalised, params.threshold, peak=peak)
        grown = available & threshold(normalised, grow, peak=peak) if grow < params.threshold else seeds
        region_labels, count = label_regions(grown)
        seeded = np.unique(region_labels[seeds])
        seeded = seeded[seeded > 0]
        if seeded.size == 0:
            break
        if seeded.size < count:  # drop the grown regions that hold no seed
            keep = np.zeros(count + 1, dtype=bool)
            keep[seeded] = True
            region_labels = np.where(keep[region_labels], region_labels, 0)
        sizes = region_sizes(region_labels, count, measure=params.size_measure)
        touching = _touching_labels(labels, region_labels) if next_label > 1 else {}
        pixels_of = _region_pixels(region_labels, count)
        flat_labels = labels.reshape(-1)  # a view: writes go to labels
        for rid in seeded:
            size = float(sizes[rid - 1])
            members = pixels_of(int(rid))
            if rid in touching:  # the fringe of a light taken in an earlier round
                host = touching[rid]
                if label_sizes[host] + size <= params.size_k:
                    flat_labels[members] = host
                    label_sizes[host] += size
                continue  # a fringe too large to join stays in the ambient
            accepted = size <= params.size_k
            if not accepted and params.large == "split" and size <= params.split_max:
                rows, cols = np.divmod(members, w)
                tiles = _split_tiles(rows, cols, (h, w), params.size_k, luma=luma)
                flat_labels[members] = next_label - 1 + tiles
                for tile in range(1, int(tiles.max()) + 1):
                    label_sizes[next_label] = params.size_k
                    records.append({"round": round_index + 1, "size": size, "size_measure": params.size_measure,
                                    "accepted": True, "reason": f"tile {tile} of a region larger than size_k={params.size_k}", "label": next_label})
                    next_label += 1
                continue
            record: dict[str, object] = {
                "round": round_index + 1,
                "size": size,
                "size_measure": params.size_measure,
                "accepted": accepted,
                "reason": "ok" if accepted else f"larger than size_k={params.size_k} (eq 4.5)",
            }
            if accepted:
                record["label"] = next_label
                flat_labels[members] = next_label
                label_sizes[next_label] = size
                next_label += 1
            records.append(record)
        available &= region_labels == 0
    return labels, records


def _region_pixels(region_labels: np.ndarray, count: int) -> Callable[[int], np.ndarray]:
    """``pixels_of(rid)``: the flat pixel indices of region ``rid`` (1..count) of a label map,
    in raster order — one sort for all regions instead of a full-image comparison each."""
    flat = region_labels.reshape(-1)
    members = nonzero_flat(region_labels)
    order = members[np.argsort(flat[members], kind="stable")]
    bounds = np.concatenate([[0], np.cumsum(np.bincount(flat[members], minlength=count + 1)[1:])])
    return lambda rid: order[bounds[rid - 1] : bounds[rid]]


def _split_anchor(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int], luma: np.ndarray | None) -> float:
    """Azimuth (radians) the split grid is centred on: the horizontal direction of the
    region's (pixels ``rows``, ``cols``) luminance × solid-angle weighted centroid, else (a
    region symmetric about the vertical, e.g. a uniform ring round a pole) of the whole
    panorama's. Tied to the content, not to column 0, so rolling the panorama by k columns
    rolls the tiles with it."""
    h, w = shape
    az = column_azimuths(w)
    row_weight = row_solid_angles(h, w) * np.cos(row_elevations(h))
    weight = row_weight[rows] * (1.0 if luma is None else np.maximum(luma[rows, cols], 0.0))

    def everywhere() -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # only if the region's own is undefined
        wt = np.broadcast_to(row_weight[:, None] * (1.0 if luma is None else np.maximum(luma, 0.0)), (h, w))
        return wt, np.sin(az), np.cos(az)

    for weights in (lambda: (weight, np.sin(az[cols]), np.cos(az[cols])), everywhere):
        wt, sin_az, cos_az = weights()
        sx, sz, total = float(np.sum(wt * sin_az)), float(np.sum(wt * cos_az)), float(np.sum(wt))
        if total > 0.0 and math.hypot(sx, sz) > 1e-6 * total:
            return math.atan2(sx, sz)
    return -math.pi


def _split_tiles(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int], size_k: float, *, luma: np.ndarray | None = None) -> np.ndarray:
    """Tile a region (pixels ``rows``, ``cols`` of an ``shape`` panorama) into pieces of at
    most ~``size_k`` of the sphere: a grid of cells ``Δ = sqrt(4π size_k)`` high in elevation
    and ``≈ Δ`` wide on the sphere (fewer cells in azimuth towards the poles), centred in
    azimuth on :func:`_split_anchor`. Returns each pixel's tile number, 1..n (int32)."""
    h, w = shape
    step = math.sqrt(4.0 * math.pi * size_k)
    el = row_elevations(h)[rows]
    band = np.floor((np.pi / 2.0 - el) / step).astype(np.int64)
    centre = np.pi / 2.0 - (band + 0.5) * step
    per_band = np.maximum(1, np.floor(2.0 * np.pi * np.cos(np.clip(centre, -np.pi / 2, np.pi / 2)) / step)).astype(np.int64)
    turn = (column_azimuths(w)[cols] - _split_anchor(rows, cols, shape, luma)) / (2.0 * np.pi)
    cell = np.floor(np.mod(turn * per_band + 0.5, per_band)).astype(np.int64)
    _, tile = np.unique(band * 100000 + np.minimum(cell, per_band - 1), return_inverse=True)
    return tile.reshape(-1).astype(np.int32) + 1


def _touching_labels(labels: np.ndarray, regions: np.ndarray) -> dict[int, int]:
    """For each region of ``regions`` 8-adjacent (across the seam too) to a labelled pixel
    of ``labels``, the smallest such label."""
    import cv2

    wrapped = np.concatenate([labels[:, -1:], labels, labels[:, :1]], axis=1).astype(np.float32)
    grown = cv2.dilate(wrapped, np.ones((3, 3), np.uint8))[:, 1:-1]
    rows, cols = np.nonzero((regions > 0) & (grown > 0))
    touching: dict[int, int] = {}
    for rid, lab in zip(regions[rows, cols].tolist(), grown[rows, cols].astype(np.int64).tolist()):
        touching[rid] = min(touching.get(rid, lab), lab)
    return touching


def light_properties(
    image: np.ndarray,
    luma: np.ndarray,
    labels: np.ndarray,
    count: int,
    *,
    clipped: np.ndarray | None = None,
    cct_method: str | None = "ohno2013",
) -> list[Light]:
    """Properties of regions ``1..count`` of ``labels`` (the image must be finite).

    * direction: luminance × solid-angle weighted mean of the pixels' unit vectors,
      ``d = Σ Y_i Ω_i ω_i / |Σ Y_i Ω_i ω_i|`` (never a mean of pixel coordinates, which
      breaks at the seam and near the poles);
    * irradiance ``E = ∫_R L(ω) dω ≈ Σ L_i Ω_i`` (RGB, input units × sr) — the irradiance
      the region delivers to a surface facing it;
    * colour: mean linear RGB, ``Σ L_i Ω_i / Σ Ω_i``; CCT of that colour (:mod:`envlight.cct`);
    * solid angle ``Ω_R = Σ Ω_i``; angular radius of the equal-area cap,
      ``r = arccos(1 − Ω_R / 2π)``;
    * peak radiance: RGB of the region's most luminous pixel;
    * clipped fraction: solid-angle share of the region at the LDR clip level (``clipped``:
      per-pixel fraction in [0, 1], None for HDR);
    * intensity_thesis: eq 4.9.

    ``cct_method=None`` skips the CCT (``NOT_COMPUTED``), for callers that rank first.
    """
    h, w = labels.shape
    rows, cols = np.divmod(nonzero_flat(labels), w)
    if count == 0 or rows.size == 0:
        return []
    ids = labels[rows, cols] - 1
    omega = row_solid_angles(h, w)[rows]
    el = row_elevations(h)[rows]
    az = column_azimuths(w)[cols]
    y = luma[rows, cols].astype(np.float64)
    rgb = image[rows, cols].astype(np.float64)
    weight = np.maximum(y, 0.0) * omega
    cos_el = np.cos(el)
    vx = np.bincount(ids, weights=weight * np.sin(az) * cos_el, minlength=count)
    vy = np.bincount(ids, weights=weight * np.sin(el), minlength=count)
    vz = np.bincount(ids, weights=-weight * np.cos(az) * cos_el, minlength=count)
    area = np.bincount(ids, weights=omega, minlength=count)
    flux = np.stack([np.bincount(ids, weights=rgb[:, c] * omega, minlength=count) for c in range(3)], axis=1)
    mean_y = np.bincount(ids, weights=y * omega, minlength=count) / np.maximum(area, 1e-300)
    clip = np.zeros_like(area) if clipped is None else np.bincount(ids, weights=clipped[rows, cols] * omega, minlength=count) / np.maximum(area, 1e-300)
    order = np.lexsort((-y, ids))
    first = np.searchsorted(ids[order], np.arange(count))
    peak_index = order[np.minimum(first, ids.size - 1)]
    max_y = float(np.max(luma)) if luma.size else 0.0
    lights: list[Light] = []
    for i in range(count):
        vector = np.array([vx[i], vy[i], vz[i]])
        norm = float(np.linalg.norm(vector))
        if not norm > 0.0:  # a black region: fall back to its solid-angle centroid
            mask = ids == i
            vector = np.array(
                [
                    np.sum(omega[mask] * np.sin(az[mask]) * cos_el[mask]),
                    np.sum(omega[mask] * np.sin(el[mask])),
                    np.sum(-omega[mask] * np.cos(az[mask]) * cos_el[mask]),
                ]
            )
            norm = float(np.linalg.norm(vector))
            if not norm > 0.0:
                vector, norm = np.array([0.0, 1.0, 0.0]), 1.0
        direction = vector / norm
        azimuth, elevation = direction_to_azimuth_elevation(direction)
        u, v = direction_to_pixel(direction, w, h)
        colour = flux[i] / area[i]
        lights.append(
            Light(
                direction=tuple(float(c) for c in direction),  # type: ignore[arg-type]
                azimuth_deg=float(np.degrees(azimuth)),
                elevation_deg=float(np.degrees(elevation)),
                pixel=(float(u), float(v)),
                color_rgb=tuple(float(c) for c in colour),  # type: ignore[arg-type]
                cct=NOT_COMPUTED if cct_method is None else correlated_colour_temperature(colour, method=cct_method),
                irradiance=tuple(float(c) for c in flux[i]),  # type: ignore[arg-type]
                intensity_thesis=intensity_thesis(float(mean_y[i]), max_y),
                solid_angle_sr=float(area[i]),
                angular_radius_deg=float(np.degrees(np.arccos(np.clip(1.0 - area[i] / (2.0 * np.pi), -1.0, 1.0)))),
                peak_radiance=tuple(float(c) for c in rgb[peak_index[i]]),  # type: ignore[arg-type]
                clipped_fraction=float(np.clip(clip[i], 0.0, 1.0)),
                label=i + 1,
            )
        )
    return lights


def detect(image: np.ndarray, params: DetectParams = DetectParams(), *, clip_level: float | None = None, clipped: np.ndarray | None = None,
           valid: np.ndarray | None = None, recover: RecoverParams | None = None, recovered: RecoverResult | None = None) -> DetectResult:
    """Detect the light sources and ambient light of a panorama.

    ``image``: ``(H, W, 3)`` float32, finite, non-negative (as :func:`envlight.io.read_panorama`
    returns it): linear light, or encoded [0, 1] values with ``params.thesis``.
    ``clip_level``: the LDR clip level (1.0) or None for HDR; it selects the default growth
    and, if ``clipped`` is not given, marks pixels whose brightest channel reaches it.
    ``clipped``: optional ``(H, W)`` fraction of each pixel at the clip level (for an image
    downsampled from a larger one).
    ``valid``: optional ``(H, W)`` bool map of known pixels (a partial photo sphere placed in
    its full canvas, :func:`envlight.metadata.place_in_canvas`): unknown pixels are never
    light, and the ambient counts them at the known ambient's mean radiance (neither dark
    nor bright; :func:`envlight.metadata.fill_unknown`).

    ``recover``: the :class:`envlight.recover.RecoverParams` of ``params.recover="prior"``
    (None = defaults): an LDR image's clipped blobs get their estimated energy before the
    regions are found (:func:`envlight.clipping.recover_for_detect`), and the lights holding them say so
    (``irradiance_source`` "estimated", ``irradiance_range``, ``cues``, ``kind`` "sun");
    ``recovered``: that estimate already made for this ``image`` (not made again; made
    before ``valid`` zeroes the unknown area, which is zeroed in it too).

    Lights are ranked by irradiance (largest first); the ambient SH are of the radiance with
    the kept lights' pixels removed, so lights + SH count every pixel exactly once.
    """
    image = np.asarray(image, dtype=np.float32)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ParameterError(f"image must have shape (H, W, 3); got {image.shape}")
    h, w = image.shape[:2]
    if valid is not None:
        valid = np.asarray(valid, dtype=bool)
        if valid.shape != (h, w):
            raise ParameterError(f"valid must have shape {(h, w)}; got {valid.shape}")
        image = np.where(valid[:, :, None], image, np.float32(0.0))
    if clipped is None and clip_level is not None:
        clipped = at_clip_level(image, clip_level)
    if recovered is None:
        recovered = recover_for_detect(image, params, clip_level=clip_level, clipped=clipped, recover=recover, valid=valid)
    luma = luminance(image)
    if recovered is not None:
        measured_luma, image, luma = luma, recovered.image, luma.copy()
        if valid is not None:  # an estimate made before the unknown area was zeroed
            image = np.where(valid[:, :, None], image, np.float32(0.0))
        changed = nonzero_flat(recovered.owner)  # the estimate changes only the pixels it owns
        luma.reshape(-1)[changed] = luminance(image.reshape(-1, 3)[changed])
    scale = 255.0 if params.thesis else 1.0  # the thesis works on the 0–255 encoded scale
    g = contrast(luma * np.float32(scale), params.alpha, params.beta, params.saturate)
    n = normalise(g)
    grow = params.grow if params.grow is not None else (params.threshold if clip_level is not None else HDR_GROW)
    candidates, records = _find_regions(luma, n, params, grow)
    count = int(candidates.max()) if candidates.size else 0
    lights = light_properties(image, luma, candidates, count, clipped=clipped, cct_method=None)  # CCT of the kept ones below
    if recovered is not None:
        lights = annotate_lights(lights, candidates, recovered, measured_luma, luma)
    if clip_level is not None and params.recover == "clip-gain" and params.clip_gain > 1.0:
        lights = expand_clipped_lights(lights, luma, candidates, clip_level=clip_level, gain=params.clip_gain, surround=params.clip_surround)
    lights.sort(key=lambda light: (-light.irradiance_luminance, light.label))
    kept = [replace(light, cct=correlated_colour_temperature(np.asarray(light.color_rgb), method=params.cct_method)) for light in lights[: params.max_lights]]
    relabel = np.zeros(count + 1, dtype=np.int32)
    for rank, light in enumerate(kept, start=1):
        relabel[light.label] = rank
    labels = relabel[candidates]
    for record in records:
        if "label" in record:
            rank = int(relabel[int(record["label"])])  # type: ignore[call-overload]
            record["label"] = rank or None
            if rank == 0:
                record["accepted"] = False
                record["reason"] = f"beyond max_lights={params.max_lights} by irradiance"
    kept = [replace(light, label=rank) for rank, light in enumerate(kept, start=1)]
    weight = (labels == 0).astype(np.float32)
    ambient_image, ambient_luma = image, luma
    if valid is not None:
        ambient_image = fill_unknown(image, valid, labels == 0)
        ambient_luma = luminance(ambient_image)
    ambient = Ambient(
        mean_luminance=mean_luminance(ambient_luma, solid_angle=not params.thesis),
        sh=sh_project(ambient_image, weight),
    )
    stages = Stages(luminance=luma, contrast=g, normalised=n, regions=tuple(records))
    radiance = image if recovered is not None and recovered.estimates else None
    return DetectResult(lights=tuple(kept), ambient=ambient, labels=labels, stages=stages, params=params, radiance=radiance)

