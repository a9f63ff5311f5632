"""Where a recognised sun is placed in a phone photo, against the truth's dominant source.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/sun_placement.py --holdout /tmp/blobs.npz
[--captures mean,geometric] [--methods shipped,gradient,widest-row]``

For each sun scene of the 28 (scenes.SUN_SCENES) with a dominant compact source in its
HDR (``envlight.evaluate.dominant_source``) and each capture, the photo's clipped-light
estimate (:func:`envlight.recover.recover_clipped`, the prior fitted on the other scenes
with ``--holdout``) is made; for the blob recognised as the sun, each placement method's
direction is compared with the truth's source. Methods:

* ``shipped``: :func:`envlight.recover.sun_centre` (the small circle through the white
  core's bright edge, else the core's depth-weighted centroid);
* ``gradient``: the point where the great circles along the log-luminance gradients of the
  unclipped, bright pixels within 3 pixels of the blob converge (least squares on the
  sphere: the eigenvector of ``Σ Ω n nᵀ`` of smallest eigenvalue, ``n = p × t``);
* ``widest-row``: ``shipped``, lowered to the elevation of the blob's widest row
  (``n_row cos(el)``) when the blob's lowest pixel in the centre's column is within 10° of
  the horizon and that row lies above it;
* ``profile``: the elevation of the power-law aureole ``log L = a − n log(el − el_sun)``
  fitted (least squares, ``el_sun`` on a 0.25° grid, ``n`` ≥ 0) to the unclipped luminance
  above the blob in ``shipped``'s column (±1 pixel), up to 40° above its top;
* ``sky-fit``: the sun direction whose sky model best explains the whole upper sky at 128
  columns — ``log L`` linear in ``[1, cos θ, 1 / (cos θ + 0.1), log(γ + 0.03), γ, cos² γ]``
  (a Perez-like gradation in the zenith angle θ and indicatrix in the angle γ from the sun,
  in log), clipped pixels as lower bounds (censored), a Cauchy loss against occluders —
  over candidates at the blob's pixels, then refined on 1.5° and 0.5° grids.

``--synthetic``: instead, the synthetic clear skies of ``tests/synthetic.sunny_scene``
(Perez-like, brighter towards the horizon, a known sun) at 4°, 8°, 12° and 20° elevation,
under mean and geometric metering at 0 and +1 EV; with ``--tone-mapped``, those skies at
10°, 25°, 40°, 55° and 70°, two seeds, through Reinhard's and the ACES curve under both
meterings (40 photos: the suns a tone curve leaves only a small core, docs/detect.md).

Prints every case's angle per method (or "no sun"), how many cases had a recognised sun, and the uncertainty the rig states for it
(``direction_uncertainty_deg``: the blob's equivalent angular radius), and, per method, how
many are within 3° and how many within that stated uncertainty, with the angle's median and
90th-percentile share of it. Trials only: the package
ships ``shipped`` (docs/accuracy.md, "One photo").
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from clip_prior_fit import load_blobs  # noqa: E402
from photo_bench import held_out_recover  # noqa: E402
from scenes import SUN_SCENES, capture_names, photo_file, scene_paths  # noqa: E402

from envlight import io  # noqa: E402
from envlight.blobs import BLOB_CLIPPED, CONTOUR_LUMINANCE, Blob  # noqa: E402
from envlight.capture import ALL_CAPTURES, CAPTURES, photograph  # noqa: E402
from envlight.clipping import analysis_image  # noqa: E402
from envlight.detect import luminance  # noqa: E402
from envlight.evaluate import EvalParams, dominant_source  # noqa: E402
from envlight.frame import (  # noqa: E402
    angular_distance_deg,
    area_downsample,
    azimuth_elevation_to_direction,
    direction_to_azimuth_elevation,
    direction_to_pixel,
    pixel_to_direction,
    row_elevations,
    row_solid_angles,
)
from envlight.recover import (  # noqa: E402
    RecoverParams,
    at_work_width,
    recover_clipped,
    sun_centre,
)

HORIZON_CUT_DEG = 10.0


def gradient_centre(image: np.ndarray, clipped: np.ndarray, blob: Blob, band_px: float = 3.0) -> np.ndarray | None:
    """Where the log-luminance gradients around ``blob`` converge (see the module docstring)."""
    import cv2

    h, w = clipped.shape
    logl = np.log(np.maximum(luminance(image).astype(np.float64), 1e-4))
    inside = np.zeros((h, w), np.uint8)
    inside[blob.rows, blob.cols] = 1
    tiled = np.concatenate([inside[:, -w // 2:], inside, inside[:, : w // 2]], axis=1)  # distances across the seam
    dist = cv2.distanceTransform((1 - tiled).astype(np.uint8), cv2.DIST_L2, 5)[:, w // 2: w // 2 + w]
    ring = (dist > 0) & (dist <= band_px) & (clipped < BLOB_CLIPPED) & (np.exp(logl) >= CONTOUR_LUMINANCE)
    ring[0, :] = ring[-1, :] = False
    r, c = np.nonzero(ring)
    if r.size < 8:
        return None
    cf, rf = c.astype(np.float64), r.astype(np.float64)
    p = pixel_to_direction(cf, rf, w, h)
    du = pixel_to_direction((cf + 1) % w, rf, w, h) - pixel_to_direction((cf - 1) % w, rf, w, h)
    dv = pixel_to_direction(cf, rf + 1, w, h) - pixel_to_direction(cf, rf - 1, w, h)
    lu = (logl[r, (c + 1) % w] - logl[r, (c - 1) % w]) / np.linalg.norm(du, axis=1)
    lv = (logl[r + 1, c] - logl[r - 1, c]) / np.linalg.norm(dv, axis=1)
    t = lu[:, None] * du / np.linalg.norm(du, axis=1)[:, None] + lv[:, None] * dv / np.linalg.norm(dv, axis=1)[:, None]
    g = np.linalg.norm(t, axis=1)
    ok = g > 1e-6
    n = np.cross(p[ok], t[ok] / g[ok][:, None])
    m = (n * row_solid_angles(h, w)[r[ok]][:, None]).T @ n
    s = np.linalg.eigh(m)[1][:, 0]
    return s if s @ np.asarray(blob.direction) >= 0 else -s


def widest_row_centre(blob: Blob, shape: tuple[int, int]) -> np.ndarray:
    """``shipped``, lowered to the widest row of a blob cut by the horizon (module docstring)."""
    h, w = shape
    centre = np.asarray(sun_centre(blob))
    u, _ = direction_to_pixel(centre, w, h)
    near = np.abs((blob.cols - int(u) % w + w // 2) % w - w // 2) <= 1
    elevation_rows = np.degrees(row_elevations(h))
    if not near.any() or elevation_rows[int(blob.rows[near].max())] > HORIZON_CUT_DEG:
        return centre
    widest = float(elevation_rows[int(np.argmax(np.bincount(blob.rows, minlength=h) * np.cos(np.radians(elevation_rows))))])
    azimuth, elevation = direction_to_azimuth_elevation(centre)
    if widest <= 0.0 or widest >= math.degrees(float(elevation)):
        return centre
    return azimuth_elevation_to_direction(azimuth, math.radians(widest))


def profile_centre(image: np.ndarray, clipped: np.ndarray, blob: Blob, span_deg: float = 40.0) -> np.ndarray | None:
    """``profile`` (see the module docstring)."""
    h, w = clipped.shape
    centre = np.asarray(sun_centre(blob))
    u, _ = direction_to_pixel(centre, w, h)
    cols = [(int(u) + k) % w for k in (-1, 0, 1)]
    inside = np.zeros((h, w), bool)
    inside[blob.rows, blob.cols] = True
    rows_in = np.nonzero(inside[:, cols].any(axis=1))[0]
    if not rows_in.size:
        return None
    top, bottom = int(rows_in.min()), int(rows_in.max())
    elevations = np.degrees(row_elevations(h))
    luma = luminance(image)[:, cols].mean(axis=1)
    above = [r for r in range(top - 1, -1, -1) if elevations[r] <= elevations[top] + span_deg and clipped[r, cols].max() < BLOB_CLIPPED and luma[r] > 1e-3]
    if len(above) < 6:
        return None
    el, y = elevations[above], np.log(luma[above])
    best = None
    for candidate in np.arange(max(elevations[bottom] - 2.0, -5.0), elevations[top] - 0.25, 0.25):
        design = np.stack([np.ones_like(el), -np.log(el - candidate)], axis=1)
        beta = np.linalg.lstsq(design, y, rcond=None)[0]
        residual = float(np.sum((design @ beta - y) ** 2))
        if beta[1] >= 0.0 and (best is None or residual < best[0]):
            best = (residual, candidate)
    if best is None:
        return None
    azimuth, _ = direction_to_azimuth_elevation(centre)
    return azimuth_elevation_to_direction(float(azimuth), math.radians(best[1]))


def _sky_fit_scores(p: np.ndarray, y: np.ndarray, censored: np.ndarray, omega: np.ndarray, candidates: np.ndarray, iterations: int = 4) -> np.ndarray:
    """``sky-fit``'s robust, censored least-squares loss for each candidate sun ``(K, 3)``."""
    cos_gamma = np.clip(p @ candidates.T, -1.0, 1.0)
    gamma = np.arccos(cos_gamma)
    cos_theta = np.broadcast_to(p[:, 1:2], cos_gamma.shape)
    design = np.stack([np.ones_like(cos_gamma), cos_theta, 1.0 / (cos_theta + 0.1), np.log(gamma + 0.03), gamma, cos_gamma**2], axis=-1)
    weights = np.where(censored[:, None], 0.0, omega[:, None] * np.ones(cos_gamma.shape))
    residual = np.zeros(cos_gamma.shape)
    for _ in range(iterations):
        normal = np.einsum("nkb,nk,nkc->kbc", design, weights, design) + 1e-6 * np.eye(design.shape[-1])
        beta = np.linalg.solve(normal, np.einsum("nkb,nk,n->kb", design, weights, y)[..., None])[..., 0]
        predicted = np.einsum("nkb,kb->nk", design, beta)
        residual = np.where(censored[:, None], np.maximum(y[:, None] - predicted, 0.0), y[:, None] - predicted)
        weights = omega[:, None] / (1.0 + (residual / 0.5) ** 2)  # Cauchy weights: occluders, clouds
        weights = np.where(censored[:, None] & (predicted >= y[:, None]), 0.0, weights)  # a bound already met
    return np.sum(omega[:, None] * np.log1p((residual / 0.5) ** 2), axis=0)


def sky_fit_centre(image: np.ndarray, clipped: np.ndarray, blob: Blob, fit_width: int = 128) -> np.ndarray | None:
    """``sky-fit`` (see the module docstring)."""
    h0, w0 = clipped.shape
    inside = np.zeros((h0, w0), np.float32)
    inside[blob.rows, blob.cols] = 1.0
    small, small_clipped, small_inside = (area_downsample(a, fit_width) for a in (image, clipped, inside))
    h, w = small_clipped.shape
    rr, cc = np.mgrid[0:h, 0:w]
    p = pixel_to_direction(cc.ravel() + 0.5, rr.ravel() + 0.5, w, h)
    luma = luminance(small).ravel().astype(np.float64)
    censored = small_clipped.ravel() >= BLOB_CLIPPED
    keep = (p[:, 1] > math.sin(math.radians(2.0))) & ((luma > 1e-4) | censored)
    p, luma, censored = p[keep], luma[keep], censored[keep]
    omega = np.repeat(row_solid_angles(h, w), w)[keep]
    y = np.where(censored, 0.0, np.log(np.maximum(luma, 1e-4)))
    br, bc = np.nonzero(small_inside >= 0.3)
    candidates = pixel_to_direction(bc + 0.5, br + 0.5, w, h)
    if not len(candidates):
        return None
    scores = np.concatenate([_sky_fit_scores(p, y, censored, omega, candidates[i:i + 64]) for i in range(0, len(candidates), 64)])
    best = candidates[int(np.argmin(scores))]
    for step in (1.5, 0.5):
        t1 = np.cross(best, [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1) + 1e-12
        t2 = np.cross(best, t1)
        grid = np.array([best + math.radians(step) * (a * t1 + b * t2) for a in range(-2, 3) for b in range(-2, 3)])
        grid /= np.linalg.norm(grid, axis=1, keepdims=True)
        best = grid[int(np.argmin(_sky_fit_scores(p, y, censored, omega, grid)))]
    return best


def place(method: str, image: np.ndarray, clipped: np.ndarray, blob: Blob) -> np.ndarray | None:
    """The sun direction ``method`` (module docstring) gives ``blob`` of the analysis ``image``."""
    if method == "shipped":
        return np.asarray(sun_centre(blob))
    if method == "widest-row":
        return widest_row_centre(blob, clipped.shape)
    return {"gradient": gradient_centre, "profile": profile_centre, "sky-fit": sky_fit_centre}[method](image, clipped, blob)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--holdout", type=Path, metavar="BLOBS_NPZ", help="clip_prior_fit's blob collection (--cache): each scene's prior fitted on the others")
    parser.add_argument("--captures", default=",".join(CAPTURES), help="envlight.capture.ALL_CAPTURES names")
    parser.add_argument("--methods", default="shipped,gradient,widest-row")
    parser.add_argument("--synthetic", action="store_true", help="the synthetic skies of tests/synthetic.py instead of the corpus")
    parser.add_argument("--tone-mapped", action="store_true", help="with --synthetic: the tone-mapped synthetic skies")
    args = parser.parse_args()
    captures = capture_names(parser, args.captures)
    blobs = load_blobs(args.holdout) if args.holdout else None
    methods = args.methods.split(",")
    angles: dict[str, list[float]] = {m: [] for m in methods}
    stated: list[float] = []
    print("| scene | capture | " + " | ".join(methods) + " | stated uncertainty |\n|---|---|" + "---|" * (len(methods) + 1))
    cases = 0
    for name, key, capture, image, clipped, params in (synthetic_cases(args.tone_mapped) if args.synthetic else corpus_cases(captures, blobs)):
        cases += 1
        suns = [e.blob for e in recover_clipped(image, clipped, params).estimates if e.kind == "sun"]
        if not suns:
            print(f"| {name} | {capture} | " + " | ".join("no sun" for _ in methods) + " | |")
            continue
        small, small_clipped, _ = at_work_width(image, clipped, None, params.work_width)
        found = {method: place(method, small, small_clipped, suns[0]) for method in methods}
        cells = []
        for method in methods:
            angle = math.nan if found[method] is None else float(angular_distance_deg(found[method], key))
            angles[method].append(angle)
            cells.append(f"{angle:.1f}°")
        stated.append(suns[0].radius_deg)
        print(f"| {name} | {capture} | " + " | ".join(cells) + f" | {suns[0].radius_deg:.1f}° |")
    print(f"a sun recognised in {len(stated)} of {cases} cases")
    for method in methods:
        values = angles[method]
        ratio = np.asarray(values) / np.asarray(stated)
        print(f"{method}: {sum(a <= 3.0 for a in values)} of {len(values)} recognised suns within 3°, median {np.nanmedian(values):.2f}°; "
              f"{int(np.sum(ratio <= 1.0))} within the stated uncertainty, the angle a median {np.nanmedian(ratio):.2f} of it "
              f"({np.nanpercentile(ratio, 90):.2f} at the 90th percentile)")
    return 0


def corpus_cases(captures: list[str], blobs: dict[str, np.ndarray] | None):
    """(name, the truth's source direction, capture, analysis image, clipped map, params) of every corpus case."""
    paths = scene_paths()
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        for name in [s for s in SUN_SCENES if s in paths]:
            truth = io.read_panorama(paths[name]).pixels
            key, _, _ = dominant_source(truth, EvalParams())
            if key is None:
                continue
            params = held_out_recover(blobs, name) or RecoverParams()
            for capture in captures:
                file = tmp / f"{name}-{capture}.png"
                image, clipped = analysis_image(photo_file(truth, ALL_CAPTURES[capture], file, analysis_width=2048).pixels, 2048, clip_level=1.0)
                yield name, key, capture, image, clipped, params


def synthetic_cases(tone_mapped: bool = False):
    """The same for tests/synthetic.sunny_scene skies (see the module docstring)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from synthetic import sunny_scene

    from envlight.capture import CaptureParams
    from envlight.clipping import at_clip_level
    from envlight.transfer import srgb_to_linear

    if tone_mapped:
        skies = [(elevation, seed) for elevation in (10.0, 25.0, 40.0, 55.0, 70.0) for seed in (0, 1)]
        captures = [CaptureParams(metering, tone=tone) for tone in ("reinhard", "aces") for metering in ("mean", "geometric")]
    else:
        skies = [(elevation, 0) for elevation in (4.0, 8.0, 12.0, 20.0)]
        captures = [CaptureParams("mean"), CaptureParams("geometric"), CaptureParams("mean", ev=1.0), CaptureParams("geometric", ev=1.0)]
    for elevation, seed in skies:
        scene, truth = sunny_scene(sun_elevation_deg=elevation, seed=seed)
        for capture in captures:
            linear = srgb_to_linear(photograph(scene, capture) / np.float32(255.0))
            yield (f"sun at {elevation:g}° (seed {seed})", np.asarray(truth["direction"]), f"{capture.metering} {capture.ev:+g} EV {capture.tone}",
                   linear, at_clip_level(linear, 1.0).astype(np.float32), RecoverParams())


if __name__ == "__main__":
    raise SystemExit(main())
