"""One photo sphere, real lights: the rig from a single 8-bit capture of each real HDR.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/photo_bench.py [--holdout blobs.npz]
[--captures mean,geometric] [--scenes a,b] [--methods sh,today,new,oracle] [--per-scene]
[--csv out.csv] [--width 2048]``; ``--timing``: only the estimate's cost on 2K photos;
``--width``: each HDR resampled to that width before it is photographed (a phone's photo
clips at its own pixels: 2048 columns clip finer than 1024), scored against the HDR as it is.

Scenes: the 8 of ``fixtures/corpus`` and the 20 of ``../shared/corpus-train`` (28 real
HDRs, 1024×512). Each is photographed by :mod:`envlight.capture` under every capture of
:data:`envlight.capture.CAPTURES` (two meterings × −1/0/+1 EV, and tone-mapped; also, by
name, :data:`envlight.capture.UNSEEN_CAPTURES`, captures nothing was fitted on), written as
a PNG of the JPEG's codes, read back as ``envlight detect`` reads a file, and its rig scored
against the HDR with ``envlight eval``'s metric (:func:`envlight.evaluate.score_rig`: diffuse
irradiance over 1000 normals with the SH evaluated analytically, scale-invariant relative
RMSE; shadow matte MAE; key-light angle).

Methods:

* ``sh``      — an ambient-only rig of the photo as it is (``max_lights=0``, nothing
  recovered): the floor any rig must beat;
* ``today``   — the pipeline before the clipped-light estimate (``recover="clip-gain"``,
  the lamp rule of docs/detect.md);
* ``new``     — the default pipeline;
* ``oracle``  — the default pipeline on the photo with its clipped pixels replaced by the
  truth's exposed radiance (run as HDR input): what a perfect energy estimate would give.

Without ``--holdout`` the figures are in-sample: the shipped prior was fitted on these 28
scenes. With ``--holdout BLOBS`` each scene is detected with the prior and the ground's
albedo (``sun_ground_albedo``) refitted on the other 27 scenes' blobs
(:func:`held_out_recover`); the rest of the design (which cues, the pair of models, the sun
test's thresholds with its blue and bright sky, the disc share, the others' cap) was
chosen on these scenes and stays in-sample. Two settings were picked leave one scene
out from several such runs (``benchmarks/nested_pick.py``), and the constants shipped are
the picks: the fit's weight power (0.5 for all 28 scenes, clip_prior_fit.WEIGHT_POWER) and
the sky's weight (0.75 for all 28, RecoverParams.sun_sky_weight), both re-picked with the
estimate as shipped (docs/accuracy.md, "One photo").

Prints, per capture, the median (and mean) over scenes of each method's error, the number of
sun scenes (:data:`SUN_SCENES` whose HDR has a dominant compact source, so a key light can
be scored: 6 of the 8) whose strongest light is within 3° of it with hard shadows, and with
``--per-scene`` every row.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from clip_prior_fit import PAIR, TARGETS, WEIGHT_POWER, fit_ground_albedo, fit_prior, load_blobs  # noqa: E402
from scenes import SUN_SCENES, capture_names, photo_file, resampled, scene_names, scene_paths  # noqa: E402

from envlight import io  # noqa: E402
from envlight.capture import ALL_CAPTURES, CAPTURES, exposure_scale  # noqa: E402
from envlight.clipping import at_clip_level  # noqa: E402
from envlight.detect import DetectParams  # noqa: E402
from envlight.evaluate import EvalParams, TruthReference, prepare_truth, score_rig  # noqa: E402
from envlight.jobs import DetectJob, detect_panorama  # noqa: E402
from envlight.recover import RecoverParams, recover_clipped  # noqa: E402

METHODS = ("sh", "today", "new", "oracle")


def held_out_recover(blobs: dict[str, np.ndarray] | None, scene: str, *, target: str = PAIR,
                     power: float = WEIGHT_POWER) -> RecoverParams | None:
    """The shipped estimate's parameters for ``scene`` with what is fitted from data — the
    prior (``target``, weights to ``power``) and the ground's albedo — fitted on the other
    scenes' blobs; None without a blob collection (the shipped ones) — for every benchmark
    that detects phone photos of the 28 scenes (``--holdout``)."""
    if blobs is None:
        return None
    return RecoverParams(prior=fit_prior(blobs, exclude=scene, target=target, power=power),
                         sun_ground_albedo=fit_ground_albedo(blobs, exclude=scene))


def job_for(method: str, recover: RecoverParams | None = None) -> DetectJob:
    if method == "sh":
        return DetectJob(params=DetectParams(max_lights=0, recover="none"), images=False, read_metadata=False)
    if method == "today":
        return DetectJob(params=DetectParams(recover="clip-gain"), images=False, read_metadata=False)
    return DetectJob(images=False, read_metadata=False, recover=recover)


def oracle_panorama(photo: io.Panorama, truth: np.ndarray, scale: float) -> io.Panorama:
    """The photo with its clipped pixels at the truth's exposed radiance, as an HDR input."""
    clipped = at_clip_level(photo.pixels, 1.0)
    pixels = np.where(clipped[:, :, None], truth * np.float32(scale), photo.pixels).astype(np.float32)
    return dataclasses.replace(photo, pixels=pixels, kind="hdr", clip_level=None, clipped=None)


def run(names: list[str], captures: list[str], methods: list[str], folder: Path, *, blobs: dict[str, np.ndarray] | None = None,
        target: str = PAIR, overrides: dict[str, float | int] | None = None,
        weight_power: float = WEIGHT_POWER, width: int | None = None) -> list[dict[str, object]]:
    """Every (scene, capture, method) row; with ``blobs`` (clip_prior_fit's collection) the
    prior used on a scene is fitted on the other scenes only; with ``width`` each HDR is
    resampled to that width (area average down, bilinear up) before it is photographed,
    and scored against the HDR as it is."""
    rows: list[dict[str, object]] = []
    paths = scene_paths()
    for name in names:
        truth = io.read_panorama(paths[name]).pixels
        reference: TruthReference = prepare_truth(truth, EvalParams())
        recover = held_out_recover(blobs, name, target=target, power=weight_power) or RecoverParams()
        recover = dataclasses.replace(recover, **(overrides or {}))  # trials override even what was fitted
        photographed = truth if width is None else resampled(truth, width)
        for capture in captures:
            params = ALL_CAPTURES[capture]
            path = folder / f"{name}-{capture}.png"
            photo = photo_file(photographed, params, path)
            clipped_share = float(np.mean(at_clip_level(photo.pixels, 1.0)))
            for method in methods:
                start = time.perf_counter()
                if method == "oracle":
                    panorama = oracle_panorama(photo, photographed, exposure_scale(photographed, params))
                    _, _, document = detect_panorama(panorama, job_for("new"))
                else:
                    _, _, document = detect_panorama(photo, job_for(method, recover))
                seconds = time.perf_counter() - start
                score = score_rig(document, reference)
                shadows = document.get("effects", {}).get("shadows", {}).get("mode")
                rows.append({
                    "scene": name, "capture": capture, "method": method, "error": score.irradiance_rmse_si,
                    "shadow_mae": score.shadow_mae, "key_deg": score.key_light_angle_deg, "lights": len(document["lights"]),
                    "shadows": shadows, "sun": name in SUN_SCENES and reference.key_direction is not None, "clipped_share": clipped_share, "seconds": seconds,
                })
    return rows


def _median(values: list[float]) -> float:
    return statistics.median(values) if values else float("nan")


def report(rows: list[dict[str, object]], captures: list[str], methods: list[str], *, per_scene: bool) -> None:
    print("| capture | " + " | ".join(f"{m} median (mean)" for m in methods) + " | sun scenes: key ≤ 3° & hard (new) |")
    print("|---" * (len(methods) + 2) + "|")
    for capture in captures:
        cells = []
        for method in methods:
            errors = [float(r["error"]) for r in rows if r["capture"] == capture and r["method"] == method and r["error"] is not None]
            cells.append(f"{_median(errors):.3f} ({statistics.mean(errors):.3f})" if errors else "–")
        suns = [r for r in rows if r["capture"] == capture and r["method"] == "new" and r["sun"]]
        good = sum(1 for r in suns if r["key_deg"] is not None and float(r["key_deg"]) <= 3.0 and r["shadows"] == "hard")
        print(f"| {capture} | " + " | ".join(cells) + f" | {good}/{len(suns)} |")
    if per_scene:
        print()
        print("| scene | capture | clipped | " + " | ".join(methods) + " | key ° (new) | shadows (new) |")
        print("|---" * (len(methods) + 5) + "|")
        for scene in dict.fromkeys(r["scene"] for r in rows):
            for capture in captures:
                got = {r["method"]: r for r in rows if r["scene"] == scene and r["capture"] == capture}
                new = got.get("new", {})
                key = new.get("key_deg")
                print(f"| {scene} | {capture} | {float(next(iter(got.values()))['clipped_share']):.3f} | "
                      + " | ".join(f"{float(got[m]['error']):.3f}" if m in got and got[m]['error'] is not None else "–" for m in methods)
                      + f" | {'–' if key is None else f'{float(key):.1f}'} | {new.get('shadows', '–')} |")
    new_times = [float(r["seconds"]) for r in rows if r["method"] == "new"]
    today_times = [float(r["seconds"]) for r in rows if r["method"] == "today"]
    if new_times and today_times:
        print(f"\ndetect_panorama median seconds per photo: today {_median(today_times):.3f}, new {_median(new_times):.3f}")


def timing(repeat: int) -> None:
    """The estimate's cost on 2048×1024 photos (each scene's mean capture, upscaled): the
    median over scenes of ``detect_panorama`` with ``recover="prior"`` minus the same call
    with ``recover="none"``, timed alternately in one run (``repeat`` runs each)."""
    paths = scene_paths()
    extra, alone = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("city", "noon_grass", "studio", "interior", "chinese_garden", "forest"):
            truth = resampled(io.read_panorama(paths[name]).pixels, 2048)
            path = Path(tmp) / f"{name}.png"
            photo = photo_file(truth, CAPTURES["mean"], path)
            times: dict[str, list[float]] = {"prior": [], "none": []}
            for _ in range(repeat):
                for method in ("prior", "none"):
                    job = DetectJob(params=DetectParams(recover=method), images=False, read_metadata=False)
                    start = time.perf_counter()
                    detect_panorama(photo, job)
                    times[method].append(time.perf_counter() - start)
            clipped = at_clip_level(photo.pixels, 1.0).astype(np.float32)
            start = time.perf_counter()
            recover_clipped(photo.pixels, clipped)
            alone.append(time.perf_counter() - start)
            extra.append(statistics.median(times["prior"]) - statistics.median(times["none"]))
            print(f"{name}: detect {statistics.median(times['none']):.3f} s -> {statistics.median(times['prior']):.3f} s; "
                  f"recover_clipped alone {alone[-1]:.3f} s", file=sys.stderr)
    print(f"2048×1024 photo: added time median {statistics.median(extra):.3f} s (max {max(extra):.3f}); "
          f"recover_clipped alone median {statistics.median(alone):.3f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--captures", default=",".join(CAPTURES))
    parser.add_argument("--scenes", default="", help="comma-separated scene names (default: all 28)")
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--per-scene", action="store_true")
    parser.add_argument("--csv", type=Path, help="also write every row to this CSV")
    parser.add_argument("--holdout", type=Path, metavar="BLOBS_NPZ",
                        help="score 'new' held out: each scene with the prior fitted on the other scenes' blobs "
                             "(the cache of benchmarks/clip_prior_fit.py --cache, collected first if missing)")
    parser.add_argument("--target", choices=TARGETS, default=PAIR, help=f"with --holdout: what the prior models (shipped: {PAIR})")
    parser.add_argument("--weight-power", type=float, default=WEIGHT_POWER, help="with --holdout: the prior's fit weights, energy share "
                        f"to this power (shipped: {WEIGHT_POWER}); benchmarks/nested_pick.py picks it per scene from several runs' CSVs")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="a RecoverParams field for 'new' (trials), e.g. --set sun_disc_radius_deg=20")
    parser.add_argument("--width", type=int, help="photograph each HDR resampled to this width (the truth stays as it is)")
    parser.add_argument("--timing", action="store_true", help="only the estimate's cost on 2K photos")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    if args.timing:
        timing(args.repeat)
        return
    blobs = None
    if args.holdout:
        blobs = load_blobs(args.holdout)
    names = scene_names(parser, args.scenes, list(scene_paths()))
    captures = capture_names(parser, args.captures)
    methods = [m for m in args.methods.split(",") if m]
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        parser.error(f"unknown --methods {', '.join(unknown)}: methods are {', '.join(METHODS)}")
    with tempfile.TemporaryDirectory() as tmp:
        defaults = RecoverParams()  # each value in its field's type (max_blobs=16 an int)
        overrides = {key: type(getattr(defaults, key))(value) for key, value in (item.split("=") for item in args.set if item)}
        rows = run(names, captures, methods, Path(tmp), blobs=blobs, target=args.target, overrides=overrides,
                   weight_power=args.weight_power, width=args.width)
    report(rows, captures, methods, per_scene=args.per_scene)
    if args.csv:
        with open(args.csv, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)


if __name__ == "__main__":
    main()
