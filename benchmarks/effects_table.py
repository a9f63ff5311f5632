"""Adaptive vs full rig on the real corpus: light count, diffuse error, shadow decisions.

Usage::

    python benchmarks/effects_table.py            # markdown tables on stdout (docs/effects.md)
    python benchmarks/effects_table.py --no-sweep # only the per-scene table

For each panorama of fixtures/corpus, detection runs once (``DetectJob(rig="full")``, the
thesis behaviour), then :func:`envlight.effects.apply_effects` builds the adaptive rig from
it. Both rigs are scored with :func:`envlight.evaluate.score_rig` against the panorama
itself (1000 Fibonacci normals, truth at 256 columns; shadow matte of a unit sphere on the
floor; key-light angle). The sweep repeats the adaptive step for several values of
``max_step_increase`` to show the trade-off the default was chosen from. ``effects ms`` is
the median of 3 runs of ``apply_effects`` on the scene; the preview table times
:func:`envlight.preview.render_preview` on the city scene (median of 3).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from scenes import photo_file, resampled  # noqa: E402

from envlight import io  # noqa: E402
from envlight.effects import EffectsParams, apply_effects  # noqa: E402
from envlight.evaluate import EvalParams, prepare_truth, score_rig  # noqa: E402
from envlight.jobs import DetectJob, detect_panorama  # noqa: E402

CORPUS = ROOT / "fixtures" / "corpus"
NAMES = ("city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset")
SWEEP = (0.0, 0.002, 0.004, 0.006, 0.008, 0.01, 0.015)


def fmt(value: float | None, spec: str = ".4f") -> str:
    return "n/a" if value is None else format(value, spec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-sweep", action="store_true", help="skip the threshold sweep")
    parser.add_argument("--phone", action="store_true", help="only the simulated phone-photo table")
    parser.add_argument("--phone-holdout", type=Path, metavar="BLOBS_NPZ", help="with --phone: each scene's clipped-light prior fitted on the other scenes")
    parser.add_argument("--holdout", action="store_true", help="only both rigs scored on 2000 normals with the truth at 1024 columns")
    parser.add_argument("--next", type=float, metavar="STEP", help="only the cost of one light fewer than the adaptive rig at max_step_increase=STEP")
    args = parser.parse_args()
    if args.phone:
        phone_table(args.phone_holdout)
        return
    scenes = []
    for name in NAMES:
        panorama = io.read_panorama(CORPUS / f"{name}.exr")
        _, _, full = detect_panorama(panorama, DetectJob(rig="full", images=False, read_metadata=False))
        reference = prepare_truth(panorama.pixels, EvalParams())
        times = []
        for _ in range(3):
            start = time.perf_counter()
            adaptive = apply_effects(full, panorama.pixels)
            times.append(time.perf_counter() - start)
        scenes.append((name, panorama, full, adaptive, reference, statistics.median(times)))
    if args.next is not None:
        next_step_table(scenes, args.next)
        return
    if args.holdout:
        holdout_table(scenes)
        return

    print("| scene | lights full | lights adaptive | diffuse err full | diffuse err adaptive | ratio | shadow MAE full | shadow MAE adaptive | shadows | key share | key radius ° | key r_eff ° | ambient | cubemap | effects ms |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    totals = [0, 0]
    errors_full, errors_adaptive = [], []
    for name, _, full, adaptive, reference, seconds in scenes:
        s_full, s_adaptive = score_rig(full, reference), score_rig(adaptive, reference)
        effects = adaptive["effects"]
        totals[0] += len(full["lights"])
        totals[1] += len(adaptive["lights"])
        errors_full.append(s_full.irradiance_rmse_si)
        errors_adaptive.append(s_adaptive.irradiance_rmse_si)
        shadows = effects["shadows"]
        print(
            f"| {name} | {len(full['lights'])} | {len(adaptive['lights'])} | {fmt(s_full.irradiance_rmse_si)} | "
            f"{fmt(s_adaptive.irradiance_rmse_si)} | {s_adaptive.irradiance_rmse_si / s_full.irradiance_rmse_si:.3f} | "
            f"{fmt(s_full.shadow_mae)} | {fmt(s_adaptive.shadow_mae)} | {shadows['mode']} | {fmt(shadows['key_share'], '.3f')} | "
            f"{fmt(shadows['angular_radius_deg'], '.2f')} | {fmt(shadows['effective_radius_deg'], '.2f')} | {effects['ambient']['mode']} | {effects['reflections']['cubemap']} | {1000 * seconds:.0f} |"
        )
    mean_ratio = statistics.mean(errors_adaptive) / statistics.mean(errors_full)
    median_ratio = statistics.median(errors_adaptive) / statistics.median(errors_full)
    print(f"| **all** | **{totals[0]}** | **{totals[1]}** ({totals[1] / totals[0]:.0%}) | mean {statistics.mean(errors_full):.4f} | "
          f"mean {statistics.mean(errors_adaptive):.4f} | mean {mean_ratio:.3f}, median {median_ratio:.3f} | | | | | | | | | |")

    print()
    print("| preview size (each half) | render_preview s (median of 3, city) |")
    print("|---|---|")
    from envlight.preview import PreviewParams, render_preview

    _, city, _, city_rig, _, _ = scenes[0]
    for width, height in ((160, 90), (640, 360)):
        times = []
        for _ in range(3):
            start = time.perf_counter()
            render_preview(city_rig, city.pixels, PreviewParams(width=width, height=height))
            times.append(time.perf_counter() - start)
        print(f"| {width}×{height} | {statistics.median(times):.2f} |")

    print()
    print("| analysis width | scene | lights | apply_effects s (median of 3) |")
    print("|---|---|---|---|")
    import dataclasses

    _, courtyard, courtyard_full, _, _, _ = scenes[1]
    big = resampled(courtyard.pixels, 2048)  # the default analysis width
    _, _, big_full = detect_panorama(dataclasses.replace(courtyard, pixels=big), DetectJob(rig="full", images=False, read_metadata=False))
    times = []
    for _ in range(3):
        start = time.perf_counter()
        apply_effects(big_full, big)
        times.append(time.perf_counter() - start)
    print(f"| 2048 (upscaled) | courtyard | {len(big_full['lights'])} | {statistics.median(times):.2f} |")

    print()
    print("| lights | fit_rig ms (400 normals, random rig and truth, median of 20) |")
    print("|---|---|")
    from envlight.evaluate import fibonacci_normals
    from envlight.scoring import fit_rig

    normals = fibonacci_normals(EffectsParams().normals)
    rng = np.random.default_rng(0)
    for count in (1, 4, 8):
        directions = rng.normal(size=(count, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        irradiance, truth = rng.uniform(0.1, 2.0, (count, 3)), rng.uniform(0.0, 1.0, (len(normals), 3))
        times = []
        for _ in range(20):
            start = time.perf_counter()
            fit_rig(directions, irradiance, normals, truth)
            times.append(time.perf_counter() - start)
        print(f"| {count} | {1000 * statistics.median(times):.1f} |")

    if args.no_sweep:
        return
    print()
    print("| max_step_increase | lights adaptive / full | mean err ratio | held-out ratio (2000 n, 1024 px) | median err ratio | worst scene ratio | shadows (city, courtyard, forest, sunrise, sunset) |")
    print("|---|---|---|---|---|---|---|")
    held = held_out_truths(scenes)
    for step in SWEEP:
        params = EffectsParams(max_step_increase=step, max_total_increase=max(step, EffectsParams().max_total_increase))
        count = full_count = 0
        e_full, e_adaptive, h_full, h_adaptive, modes = [], [], [], [], {}
        for (name, panorama, full, _, reference, _), dense in zip(scenes, held):
            adaptive = apply_effects(full, panorama.pixels, params)
            count += len(adaptive["lights"])
            full_count += len(full["lights"])
            e_full.append(score_rig(full, reference).irradiance_rmse_si)
            e_adaptive.append(score_rig(adaptive, reference).irradiance_rmse_si)
            h_full.append(score_rig(full, dense).irradiance_rmse_si)
            h_adaptive.append(score_rig(adaptive, dense).irradiance_rmse_si)
            modes[name] = adaptive["effects"]["shadows"]["mode"]
        worst = max(a / f for a, f in zip(e_adaptive, e_full))
        print(f"| {step} | {count} / {full_count} | {statistics.mean(e_adaptive) / statistics.mean(e_full):.3f} | "
              f"{sum(h_adaptive) / sum(h_full):.3f} | "
              f"{statistics.median(e_adaptive) / statistics.median(e_full):.3f} | {worst:.2f} | "
              f"{', '.join(modes[n] for n in ('city', 'courtyard', 'forest', 'sunrise', 'sunset'))} |")


#: A grid the adaptive step never sees (it decides on 400 turned normals at 256 columns and
#: fits on the same normals at ``fit_truth_width`` = 512 columns).
HELD_OUT = EvalParams(normals=2000, truth_width=1024)


def held_out_truths(scenes: list) -> list:
    """The truth of every scene on :data:`HELD_OUT`."""
    return [prepare_truth(panorama.pixels, HELD_OUT) for _, panorama, *_ in scenes]


def holdout_table(scenes: list) -> None:
    """Both rigs scored on :data:`HELD_OUT`, and the adaptive ÷ full ratio of summed errors
    (on the decisions' grid and held out) for three widths of the fit's own truth
    (``EffectsParams.fit_truth_width``) and with the fit off."""
    held = held_out_truths(scenes)
    print()
    print("| scene | diffuse err full (1000 n, 256 px) | adaptive | full (2000 n, 1024 px) | adaptive | fit gains |")
    print("|---|---|---|---|---|---|")
    sums = np.zeros(4)
    for (name, _, full, adaptive, reference, _), dense in zip(scenes, held):
        row = [score_rig(rig, ref).irradiance_rmse_si for ref in (reference, dense) for rig in (full, adaptive)]
        sums += row
        gains = ", ".join(f"{g:.2f}" for g in adaptive["effects"]["fit"].get("gains", []))
        print(f"| {name} | " + " | ".join(f"{e:.4f}" for e in row) + f" | {gains} |")
    print(f"| **ratio of sums** | | {sums[1] / sums[0]:.3f} | | {sums[3] / sums[2]:.3f} | |")
    print()
    print("| fit | lights | adaptive ÷ full (1000 n, 256 px) | held out (2000 n, 1024 px) | sunrise adaptive, held out |")
    print("|---|---|---|---|---|")
    full_sums = sums[0], sums[2]
    for label, params in (("fit_truth_width 256", EffectsParams(fit_truth_width=256)), ("fit_truth_width 512 (default)", EffectsParams()),
                          ("fit_truth_width 1024", EffectsParams(fit_truth_width=1024)), ("off (fit=False)", EffectsParams(fit=False))):
        count, adaptive_sums, sunrise = 0, np.zeros(2), 0.0
        for (name, panorama, full, _, reference, _), dense in zip(scenes, held):
            rig = apply_effects(full, panorama.pixels, params)
            count += len(rig["lights"])
            errors = [score_rig(rig, ref).irradiance_rmse_si for ref in (reference, dense)]
            adaptive_sums += errors
            sunrise = errors[1] if name == "sunrise" else sunrise
        print(f"| {label} | {count} | {adaptive_sums[0] / full_sums[0]:.3f} | {adaptive_sums[1] / full_sums[1]:.3f} | {sunrise:.4f} |")


def next_step_table(scenes: list, step: float) -> None:
    """What one more light fewer would cost: for the adaptive rig at ``max_step_increase =
    step``, every remaining fold and pairwise merge (the SH compensated as the adaptive step
    does it, any separation), scored like the tables above; the cheapest per scene, and the
    rise of the summed error that would keep the mean within 10 % of the full rig's."""
    import itertools

    from envlight.effects import _Light, _merged_rig
    from envlight.merging import fold_into_sh, merge_into_sh

    print()
    print(f"| scene (max_step_increase {step}) | lights | diffuse err adaptive | cheapest next step | its rise | next | its rise |")
    print("|---|---|---|---|---|---|---|")
    params = EffectsParams(max_step_increase=step, max_total_increase=max(step, EffectsParams().max_total_increase))
    e_full = e_adaptive = 0.0
    count = 0
    for name, panorama, full, _, reference, _ in scenes:
        adaptive = apply_effects(full, panorama.pixels, params)
        base = score_rig(adaptive, reference).irradiance_rmse_si
        e_full += score_rig(full, reference).irradiance_rmse_si
        e_adaptive += base
        count += len(adaptive["lights"])
        lights = [_Light(dict(record), (i,)) for i, record in enumerate(adaptive["lights"])]
        sh = np.asarray(adaptive["ambient"]["sh"], dtype=np.float64)
        options = []
        for i, light in enumerate(lights):
            rig = {"lights": [x.record for j, x in enumerate(lights) if j != i], "ambient": {"sh": fold_into_sh(sh, light.direction, light.irradiance)}}
            kind = " (the sun)" if light.record.get("kind") == "sun" else ""
            options.append((score_rig(rig, reference).irradiance_rmse_si - base, f"fold light {i}{kind}"))
        for i, j in itertools.combinations(range(len(lights)), 2):
            merged, rest = _merged_rig(lights, i, j, adaptive, cct=False)
            rig = {"lights": [x.record for x in rest], "ambient": {"sh": merge_into_sh(sh, [lights[i], lights[j]], merged)}}
            options.append((score_rig(rig, reference).irradiance_rmse_si - base, f"merge {i}+{j}"))
        options.sort()
        cells = [f"{label} | {rise:+.4f}" for rise, label in options[:2]] + ["– | –"] * (2 - len(options[:2]))
        shadows = adaptive["effects"]["shadows"]["mode"]
        print(f"| {name} ({shadows}) | {len(adaptive['lights'])} | {base:.4f} | " + " | ".join(cells) + " |")
    print(f"| **all** | **{count}** | sum {e_adaptive:.4f} (full {e_full:.4f}, ratio {e_adaptive / e_full:.3f}) | "
          f"room for a rise of {1.1 * e_full - e_adaptive:+.4f} within 10 % | | | |")


def phone_table(blobs_npz: Path | None = None) -> None:
    """Both rigs from a simulated single phone photo (:mod:`envlight.capture`, mean
    metering, JPEG q90), scored against the HDR; the adaptive rig decided on the estimated
    radiance detection measured, as ``envlight detect`` decides it. With ``blobs_npz``
    (clip_prior_fit's blob collection (--cache)) each scene's clipped-light prior is fitted on the others."""
    import tempfile

    from clip_prior_fit import load_blobs
    from photo_bench import held_out_recover

    from envlight.capture import CaptureParams

    blobs = load_blobs(blobs_npz) if blobs_npz else None

    print("| scene (phone photo) | lights full | lights adaptive | diffuse err full | diffuse err adaptive | shadows | key share | key radius ° | key r_eff ° |")
    print("|---|---|---|---|---|---|---|---|---|")
    totals = [0, 0]
    with tempfile.TemporaryDirectory() as tmp:
        for name in NAMES:
            hdr = io.read_panorama(CORPUS / f"{name}.exr")
            reference = prepare_truth(hdr.pixels, EvalParams())
            path = Path(tmp) / f"{name}.png"
            photo = photo_file(hdr.pixels, CaptureParams("mean"), path)
            radiance, _, full = detect_panorama(photo, DetectJob(rig="full", images=False, read_metadata=False,
                                                                 recover=held_out_recover(blobs, name)))
            adaptive = apply_effects(full, radiance)
            totals[0] += len(full["lights"])
            totals[1] += len(adaptive["lights"])
            shadows = adaptive["effects"]["shadows"]
            print(f"| {name} | {len(full['lights'])} | {len(adaptive['lights'])} | {fmt(score_rig(full, reference).irradiance_rmse_si)} | "
                  f"{fmt(score_rig(adaptive, reference).irradiance_rmse_si)} | {shadows['mode']} | {fmt(shadows['key_share'], '.3f')} | "
                  f"{fmt(shadows['angular_radius_deg'], '.2f')} | {fmt(shadows['effective_radius_deg'], '.2f')} |")
    print(f"| **all** | **{totals[0]}** | **{totals[1]}** | | | | | | |")


if __name__ == "__main__":
    main()
