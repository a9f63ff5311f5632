"""What accuracy costs in time: envlight's knobs scored on the corpus (docs/accuracy.md).

For every real HDR panorama of ``fixtures/corpus`` (1024×512) three input conditions are
made and scored against the original HDR with :func:`envlight.evaluate.score_rig`:

* ``hdr``     — the HDR itself (EXR file);
* ``bracket`` — a simulated exposure bracket, EV −8 … +2 in 2-EV steps, 8-bit sRGB JPEG
  (quality 90) frames merged by :func:`envlight.hdr.merge_bracket` (only if
  ``envlight.hdr`` is importable; frames are made in memory, the time counts the merge
  and the detection, not the decoding of 6 JPEG files);
* ``phone``   — a single phone photo: auto-exposed so the solid-angle mean luminance is
  0.18, clipped at 1, sRGB-encoded, 8-bit JPEG quality 90.

The files are upscaled (bilinear, in linear light) to 2048×1024 ("2K") and 8192×4096
("8K"). Errors are measured on the 2K files through the whole per-file process
(:func:`envlight.jobs.detect_file`: read, decode, analyse, write artefacts), timings at 2K
on every scene and at 8K on ``--timing-scenes`` scenes; each row reports medians over
scenes. Every row changes one knob from the defaults (``DetectJob()``).

Usage::

    pip install matplotlib   # benchmark-only dependency (never imported by envlight/)
    python benchmarks/accuracy.py                 # full run, ~15 min on 2 cores
    python benchmarks/accuracy.py --quick         # 3 scenes, a few rows, for a smoke test
    python benchmarks/accuracy.py --presets-only  # only the --quality preset comparison

Outputs (``--out``, default ``benchmarks/results``): ``accuracy.csv``, ``accuracy.md``
(the table), ``presets.md``, and the plot ``docs/accuracy.png``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")

from scenes import resampled  # noqa: E402

from envlight import io  # noqa: E402
from envlight.capture import CaptureParams, exposure_scale, photograph  # noqa: E402
from envlight.evaluate import EvalResult, TruthReference, prepare_truth, score_environment, score_rig  # noqa: E402
from envlight.jobs import (  # noqa: E402
    QUALITY_PRESETS,
    DetectJob,
    detect_file,
    detect_panorama,
    quality_job,
    replace_params,
    write_detect_artefacts,
)

CORPUS = ROOT / "fixtures" / "corpus"
SCENES = ("city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset")
TIMING_SCENES = ("city", "sunrise")
BRACKET_EVS = (-8.0, -6.0, -4.0, -2.0, 0.0, 2.0)
JPEG_QUALITY = 90
SIZES = {"2K": 2048, "8K": 8192}
#: a rig that misses the key light gets this angle in the medians (documented in docs/accuracy.md)
MISSED_KEY_DEG = 180.0
Y0 = 0.282095  # SH band-0 constant (envlight.ambient.SH_CONSTANTS[0])


def have_module(name: str) -> bool:
    try:
        __import__(name)
    except Exception:  # a module mid-change elsewhere counts as absent
        return False
    return True


# --------------------------------------------------------------------------- input conditions


def phone_codes(radiance: np.ndarray) -> np.ndarray:
    """The phone capture of envlight.capture (mean metering -> 0.18, clip, sRGB, 8 bit),
    before the JPEG step (make_inputs writes the JPEG)."""
    return photograph(radiance, CaptureParams("mean", jpeg_quality=None))


def make_inputs(truths: dict[str, np.ndarray], folder: Path, timing_scenes: tuple[str, ...]) -> dict[tuple[str, str, str], Path]:
    """Write the hdr (EXR, half) and phone (JPEG) files; key (condition, size, scene)."""
    files: dict[tuple[str, str, str], Path] = {}
    for scene, truth in truths.items():
        for size, width in SIZES.items():
            big = resampled(truth, width)
            if size == "2K" or scene in timing_scenes:
                path = folder / f"{scene}-{size}.exr"
                io.write_exr(path, big, dtype="half")
                files[("hdr", size, scene)] = path
            path = folder / f"{scene}-{size}.jpg"
            io.write_image(path, phone_codes(big), quality=JPEG_QUALITY)
            files[("phone", size, scene)] = path
            del big
    return files


def bracket_frames(truth: np.ndarray, width: int) -> tuple[list[np.ndarray], np.ndarray]:
    from envlight.hdr import simulate_bracket

    big = resampled(truth, width)
    return simulate_bracket(big, BRACKET_EVS, scale=exposure_scale(big, CaptureParams("mean")), jpeg_quality=JPEG_QUALITY)


# --------------------------------------------------------------------------- rows


@dataclass(frozen=True)
class Row:
    """One configuration: a knob set to a value, everything else at the defaults."""

    knob: str
    value: str
    job: DetectJob
    transform: Callable[[dict[str, Any]], dict[str, Any]] | None = None  # rig post-processing
    cubemap: Any = None  # envlight.cubemap.CubemapParams: score the cube map instead of the rig
    conditions: tuple[str, ...] = ("hdr", "bracket", "phone")

    @property
    def name(self) -> str:
        return f"{self.knob}={self.value}"


def thesis_mean_ambient(rig: dict[str, Any]) -> dict[str, Any]:
    """The thesis ambient (§4.5.2) as a rig: the SH replaced by the DC term alone, equal to
    a constant grey radiance of the panorama's mean luminance ``Ȳ`` (lights included, as the
    thesis takes the mean of the whole luminance image): ``c_0 = 4π Y_0 Ȳ``, others 0."""
    c0 = 4.0 * np.pi * Y0 * float(rig["ambient"]["mean_luminance"])
    sh = [[c0, c0, c0]] + [[0.0, 0.0, 0.0]] * 8
    return rig | {"ambient": rig["ambient"] | {"sh": sh}}


def build_rows(quick: bool, with_hdr: bool, with_cubemap: bool) -> list[Row]:
    """The knob table: the default, then one knob changed per row."""
    base = DetectJob()
    every = ("hdr", "bracket", "phone")
    files = ("hdr", "phone")
    rows = [Row("default", "-", base)]
    widths = (256, 1024) if quick else (256, 512, 1024)
    rows += [Row("analysis_width", str(w), dataclasses.replace(base, analysis_width=w)) for w in widths]
    rows.append(Row("analysis_width", "full", dataclasses.replace(base, analysis_width=None)))
    for n in (1, 4) if quick else (1, 2, 4, 16):
        rows.append(Row("max_lights", str(n), replace_params(base, max_lights=n)))
    rows.append(Row("ambient", "thesis mean", base, transform=thesis_mean_ambient))
    if not quick:
        rows += [Row("rounds", str(r), replace_params(base, rounds=r), conditions=files) for r in (1, 2)]
        rows.append(Row("stop_ratio", "5", replace_params(base, stop_ratio=5.0), conditions=files))
        rows.append(Row("cct", "thesis", replace_params(base, cct_method="thesis"), conditions=files))
        rows.append(Row("size_measure", "bbox", replace_params(base, size_measure="bbox"), conditions=files))
        rows.append(Row("large", "ambient", replace_params(base, large="ambient"), conditions=files))
        rows.append(Row("rig", "full", dataclasses.replace(base, rig="full"), conditions=every))
    for w in (256, 512, 1024) if not quick else (512,):
        rows.append(Row("fast_decode", f"width {w}", dataclasses.replace(base, analysis_width=w, fast_decode=True), conditions=("phone",)))
    if with_hdr:
        rows.append(Row("pseudo_hdr", "on", dataclasses.replace(base, pseudo_hdr=True), conditions=("phone",)))
    rows += [Row("quality", q, quality_job(q), conditions=files) for q in QUALITY_PRESETS if q != "balanced"]
    if with_cubemap:
        from envlight.cubemap import CubemapParams

        for size in (32, 64, 128, 256):
            rows.append(Row("cubemap face", str(size), base, cubemap=CubemapParams(face_size=size), conditions=files))
        for name in ("bilinear", "nearest"):
            rows.append(Row("cubemap filter", f"{name} 128", base, cubemap=CubemapParams(face_size=128, filter=name), conditions=files))
    return rows


# --------------------------------------------------------------------------- running


def run_file(path: Path, row: Row, outdir: Path) -> tuple[Any, float, float]:
    """The whole per-file process for ``row`` on one file; returns (rig or cube map, wall s, CPU s)."""
    wall, cpu = time.perf_counter(), time.process_time()
    if row.cubemap is not None:
        from envlight.cubemap import equirect_to_cube

        output: Any = equirect_to_cube(io.read_panorama(path).pixels, row.cubemap)
    else:
        output = detect_file(path, outdir / path.stem, row.job).document
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return (row.transform(output) if row.transform else output), wall, cpu


def run_bracket(frames: list[np.ndarray], times: np.ndarray, row: Row, outdir: Path, name: str) -> tuple[dict[str, Any], float, float]:
    from envlight.hdr import bracket_panorama, merge_bracket

    wall, cpu = time.perf_counter(), time.process_time()
    panorama = bracket_panorama(merge_bracket(frames, times), name)
    image, result, document = detect_panorama(panorama, row.job)
    write_detect_artefacts(outdir / name, image, result, document, row.job)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return (row.transform(document) if row.transform else document), wall, cpu


def cube_samples(cube: Any, pooled: int = 64) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Texel directions, radiance and solid angles of a cube map, faces pooled to at most
    ``pooled`` texels a side by block sums of L·Ω and Ω (energy exact; the pooled texel sits
    at its block's centre direction)."""
    from envlight.cubeface import FACES, cube_to_envlight, face_directions, texel_solid_angles

    size = cube.face_size
    block = max(1, size // pooled)
    if size % block:
        block = 1
    n = size // block
    omega = texel_solid_angles(size)
    dirs, radiance, solid = [], [], []
    for name, face in zip(FACES, cube.faces):
        energy = (face.astype(np.float64) * omega[:, :, None]).reshape(n, block, n, block, 3).sum(axis=(1, 3))
        area = omega.reshape(n, block, n, block).sum(axis=(1, 3))
        d = cube_to_envlight(face_directions(name, n))
        dirs.append((d / np.linalg.norm(d, axis=-1, keepdims=True)).reshape(-1, 3))
        radiance.append((energy / area[:, :, None]).reshape(-1, 3))
        solid.append(area.reshape(-1))
    return np.concatenate(dirs), np.concatenate(radiance), np.concatenate(solid)


def score(output: Any, reference: TruthReference) -> dict[str, float]:
    if isinstance(output, dict):
        result: EvalResult = score_rig(output, reference)
    else:
        result = score_environment(*cube_samples(output), reference)
    angle = result.key_light_angle_deg
    if reference.key_direction is not None and angle is None and isinstance(output, dict):
        angle = MISSED_KEY_DEG
    return {
        "irr_si": float(result.irradiance_rmse_si),
        "irr_plain": float(result.irradiance_rmse),
        "shadow": float(result.shadow_mae) if result.shadow_mae is not None else float("nan"),
        "key_deg": float("nan") if angle is None else float(angle),
    }


def median(values: list[float]) -> float:
    finite = [v for v in values if np.isfinite(v)]
    return float(statistics.median(finite)) if finite else float("nan")


def benchmark(rows: list[Row], conditions: list[str], truths: dict[str, np.ndarray], references: dict[str, TruthReference],
              files: dict[tuple[str, str, str], Path], timing_scenes: tuple[str, ...], work: Path, log: Callable[[str], None]) -> list[dict[str, Any]]:
    records = []
    frames_cache: dict[tuple[str, str], tuple[list[np.ndarray], np.ndarray]] = {}
    for condition in conditions:
        for row in rows:
            if condition not in row.conditions:
                continue
            scores: list[dict[str, float]] = []
            times: dict[str, list[float]] = {size: [] for size in SIZES}
            cpus: dict[str, list[float]] = {size: [] for size in SIZES}
            for size in SIZES:
                scenes = list(truths) if size == "2K" else [s for s in timing_scenes if s in truths]
                if condition == "bracket" and size == "8K":
                    scenes = []  # 6 × 8K frames per scene: not timed (memory), see the notes
                for scene in scenes:
                    out = work / "out" / condition / size
                    if condition == "bracket":
                        key = (scene, size)
                        if key not in frames_cache:  # 8K: 6 × 100 MB per scene, kept for all rows
                            frames_cache[key] = bracket_frames(truths[scene], SIZES[size])
                        document, seconds, cpu = run_bracket(*frames_cache[key], row, out, scene)
                    else:
                        document, seconds, cpu = run_file(files[(condition, size, scene)], row, out)
                    times[size].append(seconds)
                    cpus[size].append(cpu)
                    if size == "2K":
                        scores.append(score(document, references[scene]))
            record = {
                "condition": condition,
                "knob": row.knob,
                "value": row.value,
                "irr_si": median([s["irr_si"] for s in scores]),
                "irr_plain": median([s["irr_plain"] for s in scores]),
                "shadow": median([s["shadow"] for s in scores]),
                "key_deg": median([s["key_deg"] for s in scores]),
                "time_2k_s": median(times["2K"]),
                "time_8k_s": median(times["8K"]),
                "cpu_2k_s": median(cpus["2K"]),
                "cpu_8k_s": median(cpus["8K"]),
                "scenes": len(scores),
                "per_scene_irr_si": ";".join(f"{s['irr_si']:.4f}" for s in scores),
            }
            records.append(record)
            log(f"{condition:8s} {row.name:28s} irr_si {record['irr_si']:.4f} plain {record['irr_plain']:.4f} shadow {record['shadow']:.4f} "
                f"key {record['key_deg']:.2f}° 2K {record['time_2k_s']:.3f}s (CPU {record['cpu_2k_s']:.3f}) 8K {record['time_8k_s']:.3f}s (CPU {record['cpu_8k_s']:.3f})")
    return records


# --------------------------------------------------------------------------- outputs


def cost(record: dict[str, Any]) -> float:
    """The time axis of the Pareto front: CPU seconds per 8K panorama (2K where 8K is not
    timed). CPU rather than wall time because the machine is shared: wall times carry the
    other processes' load, CPU times do not (both are in the table)."""
    value = record["cpu_8k_s"]
    return value if np.isfinite(value) else record["cpu_2k_s"]


def pareto(points: list[tuple[float, float]]) -> list[bool]:
    """True where no other point is at least as fast and as accurate and better in one."""
    flags = []
    for i, (t, e) in enumerate(points):
        dominated = any((t2 <= t and e2 <= e) and (t2 < t or e2 < e) for j, (t2, e2) in enumerate(points) if j != i)
        flags.append(not dominated)
    return flags


def write_outputs(records: list[dict[str, Any]], out: Path, plot: Path, notes: list[str]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "accuracy.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(records[0]))
        writer.writeheader()
        writer.writerows(records)
    for condition in dict.fromkeys(r["condition"] for r in records):
        rows = [r for r in records if r["condition"] == condition and not r["knob"].startswith("cubemap")]
        front = pareto([(cost(r), r["irr_si"]) for r in rows])  # rigs only: a cube map is another artefact
        for r, f in zip(rows, front):
            r["pareto_8k"] = f
    lines = [
        "| condition | knob | value | irradiance rel. RMSE (scale-inv.) | plain | shadow matte MAE | key light ° | wall 2K s | wall 8K s | CPU 2K s | CPU 8K s | Pareto |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in records:
        lines.append(
            f"| {r['condition']} | {r['knob']} | {r['value']} | {r['irr_si']:.4f} | {r['irr_plain']:.3f} | {r['shadow']:.4f} | "
            f"{r['key_deg']:.2f} | {r['time_2k_s']:.3f} | {r['time_8k_s']:.3f} | {r['cpu_2k_s']:.3f} | {r['cpu_8k_s']:.3f} | {'●' if r.get('pareto_8k') else ''} |"
        )
    lines += [""] + [f"- {n}" for n in notes]
    (out / "accuracy.md").write_text("\n".join(lines) + "\n")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib missing (pip install matplotlib): no plot", file=sys.stderr)
        return
    conditions = list(dict.fromkeys(r["condition"] for r in records))
    fig, axes = plt.subplots(1, len(conditions), figsize=(5.5 * len(conditions), 4.8), squeeze=False)
    for ax, condition in zip(axes[0], conditions):
        rows = [r for r in records if r["condition"] == condition]
        xs = [cost(r) for r in rows]
        ys = [r["irr_si"] for r in rows]
        ax.scatter(xs, ys, c=["0.6" if r["knob"].startswith("cubemap") else "C3" if r.get("pareto_8k") else "C0" for r in rows], s=24, zorder=3,
                   marker="o")
        front = sorted((x, y) for x, y, r in zip(xs, ys, rows) if r.get("pareto_8k"))
        if front:
            ax.step([p[0] for p in front], [p[1] for p in front], where="post", color="C3", lw=1, label="Pareto front")
        for x, y, r in zip(xs, ys, rows):
            ax.annotate(f"{r['knob']}={r['value']}" if r["knob"] != "default" else "default", (x, y), fontsize=5,
                        xytext=(3, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU s per 8K panorama (bracket: 2K)")
        ax.set_ylabel("irradiance rel. RMSE, scale-invariant")
        ax.set_title(f"input: {condition}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("envlight: error vs time, corpus medians (errors on 2K inputs; red = Pareto front of rigs; grey = cube maps)", fontsize=9)
    fig.tight_layout()
    plot.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(plot, dpi=130)
    print(f"plot: {plot}", file=sys.stderr)


# --------------------------------------------------------------------------- presets


def preset_comparison(truths: dict[str, np.ndarray], references: dict[str, TruthReference], files: dict[tuple[str, str, str], Path],
                      timing_scenes: tuple[str, ...], work: Path, repeats: int, log: Callable[[str], None]) -> list[str]:
    """``envlight detect --quality Q`` per preset: error on the phone photos at 2K and 8K and
    on the HDR at 2K (all scenes, in process), and the whole process — ``python -m envlight
    detect FILE --quality Q`` in a fresh interpreter, artefacts written — on the 8K phone
    JPEGs: wall and CPU (user + system of the child) time, median of ``repeats`` × timing
    scenes, presets interleaved so the machine's load hits all alike."""
    import resource

    lines = ["| preset | settings | phone 2K irr. RMSE (s.-i.) | phone 8K irr. RMSE | phone 8K shadow MAE | phone 8K key ° | hdr 2K irr. RMSE | CLI 8K JPEG wall s | CLI 8K JPEG CPU s |",
             "|---|---|---|---|---|---|---|---|---|"]
    wall: dict[str, list[float]] = {q: [] for q in QUALITY_PRESETS}
    cpu: dict[str, list[float]] = {q: [] for q in QUALITY_PRESETS}
    for _ in range(repeats):
        for scene in timing_scenes:
            for quality in QUALITY_PRESETS:
                out = work / "cli" / quality
                before, start = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
                subprocess.run([sys.executable, "-m", "envlight", "-q", "detect", str(files[("phone", "8K", scene)]), "-o", str(out),
                                "--quality", quality], check=True)
                wall[quality].append(time.perf_counter() - start)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu[quality].append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    per_preset: dict[str, dict[str, list[dict[str, float]]]] = {}
    for quality, settings in QUALITY_PRESETS.items():
        row = Row("quality", quality, quality_job(quality))
        errors: dict[str, list[dict[str, float]]] = {"phone 2K": [], "phone 8K": [], "hdr 2K": []}
        for scene in truths:
            for label, key in (("phone 2K", ("phone", "2K", scene)), ("phone 8K", ("phone", "8K", scene)), ("hdr 2K", ("hdr", "2K", scene))):
                document, _, _ = run_file(files[key], row, work / "presets" / quality / label.replace(" ", "-"))
                errors[label].append(score(document, references[scene]))
        per_preset[quality] = errors
        described = ", ".join(f"{k}={v}" for k, v in settings.items())
        lines.append(
            f"| {quality} | {described} | {median([e['irr_si'] for e in errors['phone 2K']]):.4f} | "
            f"{median([e['irr_si'] for e in errors['phone 8K']]):.4f} | {median([e['shadow'] for e in errors['phone 8K']]):.4f} | "
            f"{median([e['key_deg'] for e in errors['phone 8K']]):.2f} | {median([e['irr_si'] for e in errors['hdr 2K']]):.4f} | "
            f"{median(wall[quality]):.2f} | {median(cpu[quality]):.2f} |"
        )
        log(lines[-1])
    lines.append("")
    lines.append(f"best / fast, CLI on 8K JPEGs: wall {median(wall['best']) / median(wall['fast']):.2f}×, "
                 f"CPU {median(cpu['best']) / median(cpu['fast']):.2f}× (medians of {repeats} × {len(timing_scenes)} runs each)")
    for label in ("phone 2K", "phone 8K"):
        fast = [e["irr_si"] for e in per_preset["fast"][label]]
        best = [e["irr_si"] for e in per_preset["best"][label]]
        wins = sum(b < f for b, f in zip(best, fast))
        lines.append(f"{label}: per-scene irradiance error best − fast: " + ", ".join(f"{s} {b - f:+.4f}" for s, b, f in zip(truths, best, fast))
                     + f"; best better on {wins}/{len(best)}; mean {float(np.mean(best)):.4f} vs {float(np.mean(fast)):.4f}")
    for line in lines[-3:]:
        log(line)
    return lines


def read_records(paths: list[Path]) -> list[dict[str, Any]]:
    """Rows of earlier runs: ``accuracy.csv`` files, or the stderr logs of a run (lines
    ``condition knob=value irr_si … [plain …] shadow … key …° 2K …s (CPU …) 8K …s (CPU …)``;
    a log without ``plain`` leaves it NaN)."""
    import re

    records: list[dict[str, Any]] = []
    pattern = re.compile(
        r"^(\S+)\s+(.+?)=(.+?)\s+irr_si (\S+)(?: plain (\S+))? shadow (\S+) key (\S+)° 2K (\S+)s \(CPU (\S+)\) 8K (\S+)s \(CPU (\S+)\)$")
    for path in paths:
        if path.suffix == ".csv":
            with open(path, newline="") as fh:
                for row in csv.DictReader(fh):
                    records.append({k: (float(v) if k not in ("condition", "knob", "value", "per_scene_irr_si") else v) for k, v in row.items()})
            continue
        for line in path.read_text().splitlines():
            m = pattern.match(line.strip())
            if m:
                c, knob, value, si, plain, shadow, key, t2, c2, t8, c8 = m.groups()
                records.append({"condition": c, "knob": knob, "value": value.strip(), "irr_si": float(si),
                                "irr_plain": float(plain) if plain else float("nan"), "shadow": float(shadow), "key_deg": float(key),
                                "time_2k_s": float(t2), "time_8k_s": float(t8), "cpu_2k_s": float(c2), "cpu_8k_s": float(c8),
                                "scenes": len(SCENES), "per_scene_irr_si": ""})
    for r in records:
        r["scenes"] = int(r["scenes"])
    return records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    parser.add_argument("--plot", type=Path, default=ROOT / "docs" / "accuracy.png")
    parser.add_argument("--quick", action="store_true", help="3 scenes, a few rows")
    parser.add_argument("--timing-scenes", type=int, default=len(TIMING_SCENES), help="scenes timed at 8K")
    parser.add_argument("--presets-only", action="store_true")
    parser.add_argument("--no-presets", action="store_true")
    parser.add_argument("--repeats", type=int, default=3, help="CLI runs per scene and preset")
    parser.add_argument("--conditions", default="hdr,bracket,phone")
    parser.add_argument("--combine", type=Path, nargs="+", help="only rebuild the table and plot from these CSVs / run logs")
    parser.add_argument("--note", action="append", default=[], help="a note line under the table (with --combine)")
    parser.add_argument("--knobs", default="", help="comma-separated knob names to run (default: all rows)")
    args = parser.parse_args()

    def log(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    if args.combine:
        order = {"hdr": 0, "bracket": 1, "phone": 2}
        records = sorted(read_records(args.combine), key=lambda r: order.get(r["condition"], 9))
        write_outputs(records, args.out, args.plot, args.note)
        return
    scenes = ("city", "interior", "sunrise") if args.quick else SCENES
    timing_scenes = TIMING_SCENES[: args.timing_scenes]
    truths = {s: io.read_panorama(CORPUS / f"{s}.exr").pixels for s in scenes}
    references = {s: prepare_truth(t) for s, t in truths.items()}
    work = Path(tempfile.mkdtemp(prefix="envlight-accuracy-"))
    notes: list[str] = []
    try:
        log(f"writing inputs to {work}")
        files = make_inputs(truths, work, timing_scenes)
        with_hdr = have_module("envlight.hdr")
        conditions = [c for c in args.conditions.split(",") if c]
        if "bracket" in conditions and not with_hdr:
            conditions.remove("bracket")
            notes.append("bracket condition skipped: envlight.hdr is not importable")
        if not have_module("envlight.cubemap"):
            notes.append("cubemap filter / face size rows skipped: envlight.cubemap does not exist in this tree")
        if not args.presets_only:
            rows = build_rows(args.quick, with_hdr, have_module("envlight.cubemap"))
            if args.knobs:
                rows = [r for r in rows if r.knob in args.knobs.split(",")]
            records = benchmark(rows, conditions, truths, references, files, timing_scenes, work, log)
            write_outputs(records, args.out, args.plot, notes)
        if not args.no_presets:
            lines = preset_comparison(truths, references, files, timing_scenes, work, args.repeats, log)
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "presets.md").write_text("\n".join(lines) + "\n")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
