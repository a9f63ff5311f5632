"""Benchmark ``envlight.hdr``: bracket-merge accuracy on the corpus, the pseudo-HDR's limits,
and the time per merge at 2K/4K/8K.

Run: ``python benchmarks/hdr_bench.py [--part accuracy|calibrate|cliplevel|prior|limits|pseudo|timing|all] [--repeat 3]
[--sizes 2048,4096,8192] [--quality 90]``

Accuracy: every corpus HDR is the truth. Brackets −4…+4 EV and −8…+2 EV (2 EV steps) are
simulated with :func:`envlight.hdr.simulate_bracket` (exposure × k × 2^EV, clip at 1,
sRGB-encode, 8 bit, JPEG through ``cv2.imencode``), for two base exposures k: "mid-grey"
(median luminance → 0.18, a camera's auto exposure at EV 0) and "unit" (the HDR values as
stored). Each is merged by both methods ("debevec" = envlight's numpy eq 6, "opencv" =
guarded ``cv2.createMergeDebevec``; "cv2-raw" = the unguarded OpenCV call with the sRGB
response, for reference) and scored:

* radiance: median relative luminance error over pixels with every channel in [16, 239]
  in at least one frame ("well exposed");
* lights: lights detected (``envlight.jobs.detect_panorama``) on the truth whose region is
  not clipped in the merge, matched by direction (< 2°) on the merge: median and worst
  |irradiance ratio − 1|;
* rig: diffuse-irradiance error of the rig detected on the merge vs brute force on the
  truth (``rig_irradiance``, ``brute_force_irradiance``, ``relative_rmse`` scale-invariant,
  512 Fibonacci normals); "map" is the same error for the merged map itself (brute force on
  the merge: the best any rig could do).

Calibrate: the same brackets merged with the sRGB curve and with a response calibrated from
the frames (``cv2.createCalibrateDebevec``): radiance error only.

Cliplevel: the rig error of detection on the merge as it reads today (an HDR, no clip
level) against the same merge handed to detection with ``clip_level`` = the clipped value
(so detect's LDR clip priors apply), when any pixel is clipped, once with the LDR region
growth that a clip level selects and once with detect's HDR growth kept — a measurement for
a possible change in detect, not what ``envlight detect merged.exr`` does.

Limits: for the lights clipped in every frame of the −8…+2 EV merges, the gain their clipped
pixels need against what the unclipped pixels around them show, and two ways of guessing it
without metadata (a rule on the brightness of the ring around the core, fitted leave one
scene out and scored on the merged map beside the true gains; the sun step's sky model at
the light's own elevation; inverse shading of the unlit surfaces) — trials that measure why
envlight does none of them.

Prior: the same merges with every light's clipped core scaled by a constant gain (5–40×,
with or without detect's dark-surround test), and the gain each case would need.

Pseudo: the EV 0 frame alone (mid-grey, JPEG) vs its pseudo-HDR (thesis defaults and sRGB)
vs the real −8…+2 bracket: peak/median luminance ratio and rig error.

Timing: 6-frame brackets (−8…+2 EV) of courtyard upscaled to each width; medians over
``--repeat`` runs of each method, side by side in one process.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from scenes import resampled  # noqa: E402

from envlight import hdr, io  # noqa: E402
from envlight.detect import HDR_GROW  # noqa: E402
from envlight.evaluate import (  # noqa: E402
    brute_force_irradiance,
    downsample_truth,
    fibonacci_normals,
    relative_rmse,
    rig_irradiance,
)
from envlight.frame import angular_distance_deg  # noqa: E402
from envlight.jobs import DetectJob, detect_panorama  # noqa: E402

NAMES = ("city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset")
BRACKETS = {"-4..+4": [-4, -2, 0, 2, 4], "-8..+2": [-8, -6, -4, -2, 0, 2]}
LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
NORMALS = fibonacci_normals(512)
JOB = DetectJob(read_metadata=False)


def panorama(pixels: np.ndarray) -> io.Panorama:
    return io.Panorama.from_array(pixels, path="bench.exr")


def well_exposed(frames: list[np.ndarray]) -> np.ndarray:
    mask = np.zeros(frames[0].shape[:2], dtype=bool)
    for f in frames:
        mask |= ((f >= 16) & (f <= 239)).all(axis=2)
    return mask


def rig_error(source: io.Panorama, truth_e: np.ndarray) -> tuple[float, object, object]:
    """Rig error of detection on ``source``: :func:`panorama` of a truth, or
    :func:`envlight.hdr.bracket_panorama` of a merge (saturation as ``envlight detect``
    reads it back from the merged EXR)."""
    _, result, document = detect_panorama(source, JOB)
    return relative_rmse(rig_irradiance(document, NORMALS), truth_e), result, document


def light_errors(truth_result, merged_result, clipped: np.ndarray, scale: float) -> tuple[list[float], int]:
    """|irradiance ratio − 1| of each truth light not clipped in the merge (merge / (scale · truth))."""
    errors, skipped = [], 0
    for light in truth_result.lights:
        if clipped[truth_result.labels == light.label].any():
            skipped += 1
            continue
        matches = [m for m in merged_result.lights if angular_distance_deg(np.array(m.direction), np.array(light.direction)) < 2.0]
        errors.append(abs(matches[0].irradiance_luminance / (scale * light.irradiance_luminance) - 1.0) if matches else float("inf"))
    return errors, skipped


def accuracy(quality: int) -> None:
    print(f"\n### Bracket merge accuracy (JPEG q{quality})\n")
    print("| scene | base | bracket | method | radiance median rel. error | well exposed | clipped px | lights compared (clipped) | light error median / max | rig error | map error |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    summary: dict[tuple[str, str, str], list[float]] = {}
    for name in NAMES:
        truth = io.read_panorama(ROOT / "fixtures" / "corpus" / f"{name}.exr").pixels
        truth_e = brute_force_irradiance(downsample_truth(truth), NORMALS)
        truth_rig, truth_result, _ = rig_error(panorama(truth), truth_e)
        for base, scale in (("mid-grey", hdr.mid_grey_scale(truth)), ("unit", 1.0)):
            for bracket, evs in BRACKETS.items():
                frames, times = hdr.simulate_bracket(truth, evs, scale=scale, jpeg_quality=quality)
                good = well_exposed(frames)
                t_luma = (truth * np.float32(scale)) @ LUMA
                for method in ("debevec", "opencv", "cv2-raw"):
                    if method == "cv2-raw":
                        raw = cv2.createMergeDebevec().process(frames, times.astype(np.float32), hdr.srgb_response().astype(np.float32).reshape(256, 1, 3))
                        nonfinite = int((~np.isfinite(raw)).sum())
                        radiance = np.nan_to_num(raw, nan=0.0, posinf=0.0)
                        guarded = hdr.merge_bracket(frames, times)
                        source = dataclasses.replace(hdr.bracket_panorama(guarded), pixels=radiance)
                        clipped = guarded.clipped
                        note = f" ({nonfinite} non-finite)" if nonfinite else ""
                    else:
                        merged = hdr.merge_bracket(frames, times, hdr.MergeParams(method=method))
                        radiance, clipped, note = merged.radiance, merged.clipped, ""
                        source = hdr.bracket_panorama(merged)
                    m_luma = radiance @ LUMA
                    rad_error = float(np.median(np.abs(m_luma[good] - t_luma[good]) / np.maximum(t_luma[good], 1e-12)))
                    error, result, _ = rig_error(source, truth_e)
                    map_error = relative_rmse(brute_force_irradiance(downsample_truth(radiance), NORMALS), truth_e)
                    errors, skipped = light_errors(truth_result, result, clipped, scale)
                    finite = [e for e in errors if np.isfinite(e)]
                    light_text = f"{statistics.median(finite):.3f} / {max(errors):.3f}" if finite else "–"
                    summary.setdefault((base, bracket, method), []).append(error)
                    print(f"| {name} | {base} | {bracket} | {method}{note} | {rad_error:.4f} | {good.mean():.3f} | {int(clipped.sum())} | "
                          f"{len(errors)} ({skipped}) | {light_text} | {error:.4f} | {map_error:.4f} |", flush=True)
        print(f"| {name} | truth HDR | | | | | | | | {truth_rig:.4f} | 0 |", flush=True)
    print("\nMean rig error over the 8 scenes:\n")
    print("| base | bracket | debevec | opencv | cv2-raw |")
    print("| --- | --- | --- | --- | --- |")
    for base in ("mid-grey", "unit"):
        for bracket in BRACKETS:
            cells = [f"{statistics.mean(summary[(base, bracket, m)]):.4f}" for m in ("debevec", "opencv", "cv2-raw")]
            print(f"| {base} | {bracket} | " + " | ".join(cells) + " |")


def calibrate(quality: int) -> None:
    print(f"\n### Calibrated vs sRGB response (radiance median rel. error where well exposed, JPEG q{quality})\n")
    print("| scene | base | bracket | srgb | calibrate | calibration note |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in NAMES:
        truth = io.read_panorama(ROOT / "fixtures" / "corpus" / f"{name}.exr").pixels
        for base, scale in (("mid-grey", hdr.mid_grey_scale(truth)), ("unit", 1.0)):
            for bracket, evs in BRACKETS.items():
                frames, times = hdr.simulate_bracket(truth, evs, scale=scale, jpeg_quality=quality)
                good = well_exposed(frames)
                t_luma = ((truth * np.float32(scale)) @ LUMA)[good]
                cells, notes = [], ""
                for response in ("srgb", "calibrate"):
                    merged = hdr.merge_bracket(frames, times, hdr.MergeParams(response=response))
                    m_luma = (merged.radiance @ LUMA)[good]
                    cells.append(f"{float(np.median(np.abs(m_luma - t_luma) / np.maximum(t_luma, 1e-12))):.4f}")
                    notes = "; ".join(merged.notes) or notes
                print(f"| {name} | {base} | {bracket} | {cells[0]} | {cells[1]} | {notes or '–'} |", flush=True)


def cliplevel(quality: int) -> None:
    print(f"\n### Rig error if detect were told the merge's clip level (JPEG q{quality})\n")
    print("| scene | base | bracket | clipped px | as HDR (today) | with clip_level = clipped value | the same, HDR growth kept |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    today, told, told_hdr = [], [], []
    for name in NAMES:
        truth = io.read_panorama(ROOT / "fixtures" / "corpus" / f"{name}.exr").pixels
        truth_e = brute_force_irradiance(downsample_truth(truth), NORMALS)
        for base, scale in (("mid-grey", hdr.mid_grey_scale(truth)), ("unit", 1.0)):
            for bracket, evs in BRACKETS.items():
                frames, times = hdr.simulate_bracket(truth, evs, scale=scale, jpeg_quality=quality)
                merged = hdr.merge_bracket(frames, times)
                errors = []
                clip = max(merged.clipped_value) if merged.clipped.any() else None
                hdr_growth = dataclasses.replace(JOB, params=dataclasses.replace(JOB.params, grow=HDR_GROW))
                for clip_level, job in ((None, JOB), (clip, JOB), (clip, hdr_growth)):
                    pano = dataclasses.replace(hdr.bracket_panorama(merged), clip_level=clip_level)
                    _, _, document = detect_panorama(pano, job)
                    errors.append(relative_rmse(rig_irradiance(document, NORMALS), truth_e))
                for column, error in zip((today, told, told_hdr), errors):
                    column.append(error)
                print(f"| {name} | {base} | {bracket} | {int(merged.clipped.sum())} | " + " | ".join(f"{e:.4f}" for e in errors) + " |", flush=True)
    means = " | ".join(f"**{statistics.mean(c):.4f}**" for c in (today, told, told_hdr))
    counts = " | ".join(str(sum(e <= 0.08 for e in c)) for c in (today, told, told_hdr))
    print(f"| **mean** | | | | {means} |")
    print(f"| **cases ≤ 0.08** | | | | {counts} |")


def merged_cases(quality: int, job: DetectJob):
    """Every −8…+2 EV case (8 scenes × 2 base exposures): ``(label, truth × scale, truth
    irradiance, merge, analysis image, detect result, lights.json)``, detected with ``job``
    on the merge as ``envlight detect merged.exr`` reads it."""
    for name in NAMES:
        truth = io.read_panorama(ROOT / "fixtures" / "corpus" / f"{name}.exr").pixels
        truth_e = brute_force_irradiance(downsample_truth(truth), NORMALS)
        for base, scale in (("mid-grey", hdr.mid_grey_scale(truth)), ("unit", 1.0)):
            frames, times = hdr.simulate_bracket(truth, BRACKETS["-8..+2"], scale=scale, jpeg_quality=quality)
            merged = hdr.merge_bracket(frames, times)
            image, result, document = detect_panorama(hdr.bracket_panorama(merged), job)
            yield f"{name} {base}", truth * np.float32(scale), truth_e, merged, image, result, document


def scaled_rig_error(document: dict, factors: dict[int, float], truth_e: np.ndarray) -> float:
    """Rig error of ``document`` with light ``i``'s irradiance multiplied by ``factors[i]``."""
    rig = {**document, "lights": [dict(light) for light in document["lights"]]}
    for index, factor in factors.items():
        rig["lights"][index]["irradiance"] = [c * factor for c in rig["lights"][index]["irradiance"]]
    return relative_rmse(rig_irradiance(rig, NORMALS), truth_e)


def prior(quality: int) -> None:
    """A trial, not what envlight does: each light's clipped core (its pixels clipped in every
    frame of a −8…+2 EV merge) scaled by a constant gain, optionally only where the ring from
    2 to 4 radii around it is darker than ``surround`` × the clipped value (detect's LDR lamp
    test, :func:`envlight.clipping.surround_luminance`). Full rig (every light keeps its
    region), no metadata. The last row is the gain each case's clipped pixels would need:
    their energy in the truth over their energy in the merge."""
    from envlight.clipping import surround_luminance
    from envlight.detect import luminance
    from envlight.frame import row_solid_angles

    gains, surrounds = (5.0, 10.0, 20.0, 40.0), (None, 0.1, 0.01)
    print(f"\n### Constant gain on the clipped cores of −8…+2 EV merges (JPEG q{quality}, trial)\n")
    cases = []
    for label, truth, truth_e, merged, image, result, document in merged_cases(quality, dataclasses.replace(JOB, rig="full")):
        h, w = image.shape[:2]
        clipped = cv2.resize(merged.clipped.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
        luma = luminance(image)
        energy = luma * row_solid_angles(h, w)[:, None]
        level = float(max(merged.clipped_value))
        lights = []
        for index, light in enumerate(result.lights):
            region = result.labels == light.label
            core, total = float((energy * clipped)[region].sum()), float(energy[region].sum())
            ring = surround_luminance(luma, result.labels, light)
            lights.append((index, core, total, 0.0 if ring is None else ring / level))
        true_energy = luminance(cv2.resize(truth, (w, h), interpolation=cv2.INTER_AREA)) * row_solid_angles(h, w)[:, None]
        core_energy = float(np.sum(energy * clipped))
        needed = float(np.sum(true_energy * clipped)) / core_energy if core_energy > 0 else 1.0
        cases.append((label, document, lights, truth_e, needed))
    print("| gain | surround test | " + " | ".join(c[0] for c in cases) + " | mean | cases ≤ 0.08 |")
    print("|---|---|" + "---|" * (len(cases) + 2))
    for gain in (1.0, *gains):
        for surround in ((None,) if gain == 1.0 else surrounds):
            errors = []
            for _, document, lights, truth_e, _ in cases:
                factors = {index: (total + (gain - 1.0) * core) / total for index, core, total, dark in lights
                           if core > 0.0 and total > 0.0 and (surround is None or dark < surround)}
                errors.append(scaled_rig_error(document, factors, truth_e))
            label = "–" if surround is None else f"< {surround} × clipped value"
            print(f"| {gain:g} | {label} | " + " | ".join(f"{e:.3f}" for e in errors) +
                  f" | {statistics.mean(errors):.3f} | {sum(e <= 0.08 for e in errors)} |", flush=True)
    print("| gain the truth needs | (clipped pixels: truth ÷ merge) | " + " | ".join(f"{c[4]:.1f}" for c in cases) + " | | |")


def spearman(a: list[float], b: list[float]) -> float:
    """Spearman's rank correlation (Spearman 1904): Pearson's r of the ranks, ties given
    their average rank, in [−1, 1]."""

    def ranks(values: list[float]) -> np.ndarray:
        values = np.asarray(values, dtype=np.float64)
        rank = np.empty(values.size)
        rank[np.argsort(values, kind="stable")] = np.arange(values.size)
        for value in np.unique(values):
            rank[values == value] = rank[values == value].mean()
        return rank

    return float(np.corrcoef(ranks(a), ranks(b))[0, 1])


def limits(quality: int) -> None:
    """What the pixels around a light clipped in every frame say about its energy — trials, not
    what envlight does. (1) Each clipped core (8-connected, full resolution) holding ≥ 0.2 % of
    the truth's energy: the gain it needs (truth ÷ merge over its pixels) against what can be
    observed — its size, elevation, and the mean merged luminance of the 1-pixel rings around
    it over the clipped value — with Spearman's rank correlations. (2) Without place and time:
    the sun step's sky-model energy (geometric mean of the clipped and clear-sky bounds) at
    the light's own elevation, for the most irradiant clipped light above the horizon or for
    all of them. (3) Inverse shading: surfaces assumed Lambertian with one albedo and normals
    from their direction (floor up below −20°, walls facing the camera within ±20°), the
    gains of the three most irradiant clipped lights (1–100, log grid) chosen to minimise the
    mean absolute log residual of the unclipped, unlit pixels against albedo × irradiance.
    (4) The observable that correlates best (ring 1) as a leave-one-scene-out regression of
    the log gain, applied to the merged map's cores, against the gains each core needs —
    scored on the map itself (brute force), the best any rig detected on it could do."""
    import itertools

    from envlight.frame import direction_grid, row_elevations, row_solid_angles
    from envlight.sun import sky_horizontal_irradiance, sky_model_irradiance

    cores, cases, maps = [], [], []
    for label, truth, truth_e, merged, image, result, document in merged_cases(quality, dataclasses.replace(JOB, rig="full")):
        level = float(max(merged.clipped_value))
        h, w = merged.clipped.shape
        omega = row_solid_angles(h, w)[:, None]
        merge_y, truth_y = merged.radiance @ LUMA, truth @ LUMA
        count, components, _, centroids = cv2.connectedComponentsWithStats(merged.clipped.astype(np.uint8), connectivity=8)
        found = []  # every core: (its label, ring 1, gain needed, share)
        truth_energy, elevations = float((truth_y * omega).sum()), np.degrees(row_elevations(h))
        for k in range(1, count):
            core = components == k
            share = float((truth_y * omega)[core].sum()) / truth_energy
            rings, inside = [], core
            for d in range(1, 4):
                grown = cv2.dilate(core.astype(np.uint8), np.ones((2 * d + 1, 2 * d + 1), np.uint8)).astype(bool)
                rings.append(float(merge_y[grown & ~inside].mean()) / level)
                inside = grown
            gain = float((truth_y * omega)[core].sum() / (merge_y * omega)[core].sum())
            found.append((k, rings[0], gain, share))
            if share >= 0.002:
                cores.append((label, int(core.sum()), float(np.interp(centroids[k][1], np.arange(h), elevations)), share, gain, rings))
        maps.append((label, merged.radiance, truth_e, components, found))
        # (2) the sky model at each clipped light's own elevation
        ah, aw = image.shape[:2]
        clipped_lights = sorted((i for i, light in enumerate(result.lights) if light.clipped_fraction > 0),
                                key=lambda i: -result.lights[i].irradiance_luminance)
        sky_factors = {}
        for i in clipped_lights:
            light = result.lights[i]
            if light.elevation_deg <= 0.0:
                continue
            sky = float(np.dot(sky_horizontal_irradiance(image, result.labels == light.label), LUMA))
            energy = sky_model_irradiance(light.irradiance_luminance, 90.0 - light.elevation_deg, sky)[0]
            if energy is not None:
                sky_factors[i] = max(energy / light.irradiance_luminance, 1.0)
        first = next(iter(sky_factors), None)  # the most irradiant clipped light above the horizon
        brightest = {} if first is None else {first: sky_factors[first]}
        # (3) inverse shading
        elevation = np.degrees(row_elevations(ah))[:, None] * np.ones((1, aw))
        normals = -direction_grid(ah, aw).astype(np.float64)[ah // 2]
        normals[:, 1] = 0.0
        normals = np.concatenate([normals / np.linalg.norm(normals, axis=1, keepdims=True), [[0.0, 1.0, 0.0]]])
        which = np.where(elevation < -20.0, aw, np.arange(aw)[None, :])
        small_clip = cv2.resize(merged.clipped.astype(np.float32), (aw, ah), interpolation=cv2.INTER_AREA)
        image_y = image.astype(np.float64) @ LUMA
        use = (result.labels == 0) & (small_clip == 0) & (elevation < 20.0) & (image_y > 0)
        log_y, pixel_normal = np.log(image_y[use]), which[use]
        base_e = brute_force_irradiance(image, normals) @ LUMA
        fitted = clipped_lights[:3]
        parts = [float(np.dot(document["lights"][i]["irradiance"], LUMA)) * np.maximum(normals @ np.asarray(document["lights"][i]["direction"]), 0.0)
                 for i in fitted]
        best = (np.inf, ())
        for gains in itertools.product(np.geomspace(1.0, 100.0, 21), repeat=len(fitted)):
            residual = log_y - np.log(np.maximum((base_e + sum((g - 1.0) * p for g, p in zip(gains, parts)))[pixel_normal], 1e-12))
            best = min(best, (float(np.mean(np.abs(residual - np.median(residual)))), gains))
        errors = [scaled_rig_error(document, {}, truth_e), scaled_rig_error(document, brightest, truth_e),
                  scaled_rig_error(document, sky_factors, truth_e), scaled_rig_error(document, dict(zip(fitted, best[1])), truth_e)]
        cases.append((label, errors, ", ".join(f"{g:.1f}" for g in best[1]) or "–"))
    print(f"\n### Clipped cores of −8…+2 EV merges: the gain they need and what is observable (JPEG q{quality})\n")
    print("| case | core px | elevation ° | share of truth energy | gain needed | ring 1 / 2 / 3 ÷ clipped value |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label, size, elevation, share, gain, rings in cores:
        print(f"| {label} | {size} | {elevation:.1f} | {share:.3f} | {gain:.1f} | " + " / ".join(f"{r:.3f}" for r in rings) + " |")
    gains = [np.log(c[4]) for c in cores]
    print(f"\n{len(cores)} cores; gains needed {min(c[4] for c in cores):.1f}–{max(c[4] for c in cores):.1f}; Spearman ρ of the gain with: "
          f"size {spearman(gains, [c[1] for c in cores]):+.2f}, elevation {spearman(gains, [c[2] for c in cores]):+.2f}, "
          + ", ".join(f"ring {d + 1} {spearman(gains, [c[5][d] for c in cores]):+.2f}" for d in range(3)))
    # (4) the best observable as a predictor: log gain = a + b log ring 1, fitted (weights √share, cores with
    # share ≥ 0.2 %) on the other scenes' cores and applied to every core of the held-out scene's merged map
    print(f"\n### Map error with the clipped cores scaled (brute force on the merged map, JPEG q{quality})\n")
    print("| case | as merged | gain from ring 1, leave-one-scene-out fit (a, b) | the gain each core needs |")
    print("| --- | --- | --- | --- |")
    columns = ([], [], [])
    for label, radiance, truth_e, components, found in maps:
        scene = label.split()[0]
        train = [(ring, gain, share) for other, _, _, _, cs in maps if other.split()[0] != scene for _, ring, gain, share in cs if share >= 0.002]
        weight = np.sqrt([t[2] for t in train])
        design = np.stack([np.ones(len(train)), np.log([t[0] for t in train])], axis=1)
        a, b = np.linalg.lstsq(design * weight[:, None], np.log([t[1] for t in train]) * weight, rcond=None)[0]
        errors = []
        for rule in ("none", "ring", "needed"):
            scaled = radiance.copy()
            for k, ring, gain, _ in found:
                scaled[components == k] *= {"none": 1.0, "ring": max(1.0, float(np.exp(a + b * np.log(max(ring, 1e-3))))), "needed": gain}[rule]
            errors.append(relative_rmse(brute_force_irradiance(downsample_truth(scaled), NORMALS), truth_e))
        for column, error in zip(columns, errors):
            column.append(error)
        print(f"| {label} | {errors[0]:.3f} | {errors[1]:.3f} ({a:.2f}, {b:.2f}) | {errors[2]:.3f} |")
    print("| **mean** | " + " | ".join(f"**{statistics.mean(c):.3f}**" for c in columns) + " |")
    print("| **cases ≤ 0.08** | " + " | ".join(str(sum(e <= 0.08 for e in c)) for c in columns) + " |")
    print(f"\n### Rig error with the clipped lights' energy guessed without metadata (full rig, JPEG q{quality})\n")
    print("| case | as detected | sky model, brightest clipped light | sky model, every clipped light above the horizon | inverse shading | its gains |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label, errors, gains_text in cases:
        print(f"| {label} | " + " | ".join(f"{e:.3f}" for e in errors) + f" | {gains_text} |")
    columns = list(zip(*(c[1] for c in cases)))
    print("| **mean** | " + " | ".join(f"**{statistics.mean(c):.3f}**" for c in columns) + " | |")
    print("| **cases ≤ 0.08** | " + " | ".join(str(sum(e <= 0.08 for e in c)) for c in columns) + " | |")


def pseudo(quality: int) -> None:
    print(f"\n### Pseudo-HDR vs the LDR frame vs a real bracket (mid-grey EV 0, JPEG q{quality})\n")
    print("| scene | peak/median truth | LDR | pseudo (calibrate, opencv) | pseudo (srgb, debevec) | bracket −8…+2 | rig error LDR | pseudo (calibrate, opencv) | pseudo (srgb, debevec) | bracket |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in NAMES:
        truth = io.read_panorama(ROOT / "fixtures" / "corpus" / f"{name}.exr").pixels
        truth_e = brute_force_irradiance(downsample_truth(truth), NORMALS)
        scale = hdr.mid_grey_scale(truth)
        frames, times = hdr.simulate_bracket(truth, BRACKETS["-8..+2"], scale=scale, jpeg_quality=quality)
        ldr_codes = frames[BRACKETS["-8..+2"].index(0)]
        ldr = cv2.LUT(ldr_codes, hdr.srgb_response().astype(np.float32).reshape(256, 1, 3))
        results = {
            "thesis": hdr.pseudo_hdr(ldr_codes),
            "srgb": hdr.pseudo_hdr(ldr_codes, hdr.PseudoHDRParams(response="srgb", method="debevec")),
            "bracket": hdr.merge_bracket(frames, times),
        }
        images = {"LDR": ldr} | {k: r.radiance for k, r in results.items()}

        def ratio(x: np.ndarray) -> float:
            y = x @ LUMA
            return float(y.max() / max(float(np.median(y)), 1e-12))

        ldr_panorama = io.Panorama.from_array(ldr, kind="ldr", path="ldr.jpg")
        _, _, document = detect_panorama(ldr_panorama, JOB)
        errors = [relative_rmse(rig_irradiance(document, NORMALS), truth_e)]
        errors += [rig_error(hdr.bracket_panorama(results[k]), truth_e)[0] for k in ("thesis", "srgb", "bracket")]
        ratios = [ratio(truth)] + [ratio(images[k]) for k in ("LDR", "thesis", "srgb", "bracket")]
        print(f"| {name} | " + " | ".join(f"{r:.4g}" for r in ratios) + " | " + " | ".join(f"{e:.4f}" for e in errors) + " |", flush=True)


def timing(sizes: list[int], repeat: int) -> None:
    print(f"\n### Time per merge (6 frames, −8…+2 EV; median of {repeat})\n")
    print("| width | frames MB | debevec (numpy) s | opencv (guarded) s | cv2.createMergeDebevec alone s | pseudo-HDR (thesis defaults) s |")
    print("| --- | --- | --- | --- | --- | --- |")
    source = io.read_panorama(ROOT / "fixtures" / "corpus" / "courtyard.exr").pixels
    for width in sizes:
        big = resampled(source, width)
        frames, times = hdr.simulate_bracket(big, BRACKETS["-8..+2"], scale=1.0)
        del big
        response = hdr.srgb_response().astype(np.float32).reshape(256, 1, 3)
        runs: dict[str, list[float]] = {"debevec": [], "opencv": [], "raw": [], "pseudo": []}
        for _ in range(repeat):
            for key, fn in merge_calls(frames, times, response):
                start = time.perf_counter()
                fn()
                runs[key].append(time.perf_counter() - start)
        megabytes = sum(f.nbytes for f in frames) / 1e6
        cells = [f"{statistics.median(runs[k]):.2f}" for k in ("debevec", "opencv", "raw", "pseudo")]
        print(f"| {width} | {megabytes:.0f} | " + " | ".join(cells) + " |", flush=True)


def merge_calls(frames: list[np.ndarray], times: np.ndarray, response: np.ndarray) -> list[tuple[str, object]]:
    """The timed calls, interleaved per repeat so load changes hit all of them alike."""
    return [
        ("debevec", lambda: hdr.merge_bracket(frames, times)),
        ("opencv", lambda: hdr.merge_bracket(frames, times, hdr.MergeParams(method="opencv"))),
        ("raw", lambda: cv2.createMergeDebevec().process(frames, times.astype(np.float32), response)),
        ("pseudo", lambda: hdr.pseudo_hdr(frames[4])),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=["accuracy", "calibrate", "cliplevel", "prior", "limits", "pseudo", "timing", "all"], default="all")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--sizes", default="2048,4096,8192")
    parser.add_argument("--quality", type=int, default=90)
    args = parser.parse_args()
    print(f"cv2 {cv2.__version__}, {cv2.getNumThreads()} threads")
    if args.part in ("accuracy", "all"):
        accuracy(args.quality)
    if args.part in ("calibrate", "all"):
        calibrate(args.quality)
    if args.part in ("cliplevel", "all"):
        cliplevel(args.quality)
    if args.part in ("prior", "all"):
        prior(args.quality)
    if args.part in ("limits", "all"):
        limits(args.quality)
    if args.part in ("pseudo", "all"):
        pseudo(args.quality)
    if args.part in ("timing", "all"):
        timing([int(s) for s in args.sizes.split(",")], args.repeat)


if __name__ == "__main__":
    main()
