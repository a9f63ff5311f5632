"""Cube map export benchmark (issue 3): envlight vs py360convert, speed and accuracy.

Inputs are made in a temp folder: a corpus EXR upscaled (INTER_CUBIC) to W = 2K/4K/8K,
tone-scaled and encoded as sRGB JPEG (quality 92). For each size, face size W/4:

* in-process: ``equirect_to_cube`` cold (map caches cleared) and warm vs
  ``py360convert.e2c`` cold and warm (py360convert 1.0.4 keeps its samplers in
  ``functools.lru_cache``s, cleared for "cold"), and a floor: six bare ``cv2.remap`` calls
  with the maps already built; medians of ``--repeats`` runs;
* accuracy: mean relative error ``mean(|x - ref| / (|ref| + 1e-3))`` and
  ``mean|x - ref| / mean|ref|`` against an independent 4x4-supersampled reference
  (issue formulas, bilinear taps), on a random sample of texels on all six faces; also at
  W/8 (area must at least halve bilinear's error);
* whole process (8K, or ``--whole``): fresh interpreters timing
  ``envlight cubemap in.jpg -o out.exr`` (hcross, half) vs a script that only decodes the
  JPEG and writes an EXR of the output's size (ZIPS, and ZIP), and vs the same
  script calling py360convert (``dice`` = the 4x3 cross);
* EXR codec write times for the 8K hcross.

``--write-docs`` replaces the marked block in docs/performance.md with the tables.
Run: ``python benchmarks/cubemap_bench.py --write-docs`` (py360convert is a benchmark-only
dependency).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "performance.md"
START, END = "<!-- cubemap-bench:start -->", "<!-- cubemap-bench:end -->"
PY360_KEYS = {"px": "R", "nx": "L", "py": "U", "ny": "D", "pz": "F", "nz": "B"}  # same orientation (verified below)

ISSUE_FACES = {
    "px": lambda a, b: (1.0 + 0 * a, -b, -a),
    "nx": lambda a, b: (-1.0 + 0 * a, -b, a),
    "py": lambda a, b: (a, 1.0 + 0 * a, b),
    "ny": lambda a, b: (a, -1.0 + 0 * a, -b),
    "pz": lambda a, b: (a, -b, 1.0 + 0 * a),
    "nz": lambda a, b: (-a, -b, -1.0 + 0 * a),
}


def make_inputs(folder: Path, widths: list[int], source: str) -> dict[int, Path]:
    import cv2

    from envlight.io import read_panorama, write_image
    from envlight.transfer import linear_to_srgb

    pano = read_panorama(ROOT / "fixtures" / "corpus" / f"{source}.exr").pixels
    scale = np.percentile(pano, 99.5)
    paths = {}
    for width in widths:
        big = cv2.resize(pano, (width, width // 2), interpolation=cv2.INTER_CUBIC)
        rgb = np.round(linear_to_srgb(np.clip(big / scale, 0, 1)) * 255).astype(np.uint8)
        paths[width] = folder / f"pano{width}.jpg"
        write_image(paths[width], rgb, quality=92)
    return paths


def reference_samples(pano: np.ndarray, size: int, count: int, seed: int = 0):
    """(face index, j, i) of ``count`` random texels and their 4x4-supersampled values."""
    import cv2

    height, width = pano.shape[:2]
    rng = np.random.default_rng(seed)
    faces = rng.integers(0, 6, count)
    i = rng.integers(0, size, count)
    j = rng.integers(0, size, count)
    sub = (np.arange(4) + 0.5) / 4
    su, sv = np.meshgrid(sub, sub)
    a = 2 * (i[:, None] + su.ravel()[None, :]) / size - 1
    b = 2 * (j[:, None] + sv.ravel()[None, :]) / size - 1
    d = np.zeros(a.shape + (3,))
    for k, name in enumerate(ISSUE_FACES):
        m = faces == k
        x, y, z = ISSUE_FACES[name](a[m], b[m])
        d[m] = np.stack([x, y, -z], axis=-1)  # envlight = (x, y, -z)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    u = (np.arctan2(d[..., 0], -d[..., 2]) + np.pi) / (2 * np.pi) * width - 0.5
    v = (np.pi / 2 - np.arcsin(np.clip(d[..., 1], -1, 1))) / np.pi * height - 0.5
    shape = (-1, 256)  # cv2.remap wants fewer than 32767 rows and columns
    mu = u.astype(np.float32).reshape(shape)
    mv = np.clip(v, 0, height - 1).astype(np.float32).reshape(shape)
    taps = cv2.remap(pano, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP).reshape(count, 16, 3)
    return faces, j, i, taps.mean(axis=1)


def errors(values: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    diff = np.abs(values - ref)
    return float(np.mean(diff / (np.abs(ref) + 1e-3))), float(diff.mean() / np.abs(ref).mean())


def pick(faces: list[np.ndarray], f, j, i) -> np.ndarray:
    stack = np.stack(faces)
    return stack[f, j, i]


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def clear_caches() -> None:
    from envlight import cubemap as cm

    for fn in (cm.face_maps, cm.corner_maps, cm._downsample_weights):
        fn.cache_clear()


def clear_py360_caches() -> int:
    """Clear py360convert's lru caches (module functions and classmethods of py360convert.utils);
    returns how many were cleared."""
    import inspect

    from py360convert import utils

    cleared = 0
    candidates = list(vars(utils).values())
    for cls in [c for c in candidates if inspect.isclass(c) and c.__module__ == utils.__name__]:
        candidates += [getattr(a, "__func__", a) for a in vars(cls).values()]
    for obj in candidates:
        if hasattr(obj, "cache_clear"):
            obj.cache_clear()
            cleared += 1
    return cleared


def in_process(paths: dict[int, Path], repeats: int, samples: int) -> list[dict]:
    import cv2
    import py360convert

    from envlight import cubemap as cm
    from envlight.io import read_panorama

    rows = []
    for width, path in paths.items():
        pano = read_panorama(path).pixels
        for divisor in (4, 8):
            size = width // divisor
            f, j, i, ref = reference_samples(pano, size, samples)
            row = {"width": width, "size": size}
            calls = {}
            for name in ("area", "bilinear"):
                params = cm.CubemapParams(face_size=size, filter=name)

                def cold(params=params, pano=pano):
                    clear_caches()
                    return cm.equirect_to_cube(pano, params)

                calls[f"{name}_cold"] = cold
                calls[f"{name}_warm"] = lambda params=params, pano=pano: cm.equirect_to_cube(pano, params)
                row[f"{name}_err"] = errors(pick(list(cm.equirect_to_cube(pano, params).faces), f, j, i), ref)
            out = py360convert.e2c(pano, face_w=size, mode="bilinear", cube_format="dict")
            row["p360_err"] = errors(pick([out[PY360_KEYS[k]] for k in cm.FACES], f, j, i), ref)
            def p360_cold(size=size, pano=pano):
                clear_py360_caches()
                return py360convert.e2c(pano, face_w=size, mode="bilinear", cube_format="dict")

            calls["p360_cold"] = p360_cold
            calls["p360_warm"] = lambda size=size, pano=pano: py360convert.e2c(pano, face_w=size, mode="bilinear", cube_format="dict")
            if divisor == 4:  # interleaved, so load changes hit all alike
                maps = cm.face_maps(size, width, width // 2)  # the floor: one bilinear gather per texel, maps ready, no filter

                def floor(pano=pano, maps=maps):
                    return [cv2.remap(pano, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP) for u, v in maps]

                calls["floor"] = floor
                timings: dict[str, list[float]] = {k: [] for k in calls}
                for _ in range(repeats):
                    for key, fn in calls.items():
                        timings[key].append(median_time(fn, 1))
                row.update({k: statistics.median(v) for k, v in timings.items()})
            rows.append(row)
            print(row, file=sys.stderr)
    return rows


BASELINE = """
import sys, numpy as np
from envlight import io
import cv2
raw = cv2.imread(sys.argv[1], cv2.IMREAD_COLOR)
n = raw.shape[1] // 4
canvas = np.zeros((3 * n, 4 * n, 3), np.float16)
canvas[: raw.shape[0], :] = raw[: 3 * n] * np.float16(1 / 255)
io.write_exr(sys.argv[2], canvas, dtype="half", compression=sys.argv[3])
"""

PY360 = """
import sys, numpy as np, py360convert
from envlight import io
pano = io.read_panorama(sys.argv[1]).pixels
cube = py360convert.e2c(pano, face_w=pano.shape[1] // 4, mode="bilinear", cube_format="dice")
io.write_exr(sys.argv[2], np.clip(cube, -65504, 65504).astype(np.float16), dtype="half", compression="zips")
"""


def whole_process(path: Path, folder: Path, repeats: int) -> dict[str, float]:
    (folder / "baseline.py").write_text(BASELINE)
    (folder / "py360.py").write_text(PY360)
    envlight = [sys.executable, "-m", "envlight", "-q", "cubemap", str(path), "-o", str(folder / "ours.exr")]
    commands = {
        "envlight": envlight,
        "envlight_bilinear": envlight[:-2] + ["--filter", "bilinear", "-o", str(folder / "ours_bilinear.exr")],
        "baseline_zips": [sys.executable, str(folder / "baseline.py"), str(path), str(folder / "b.exr"), "zips"],
        "baseline_zip": [sys.executable, str(folder / "baseline.py"), str(path), str(folder / "b.exr"), "zip"],
        "baseline_none": [sys.executable, str(folder / "baseline.py"), str(path), str(folder / "b.exr"), "none"],
        "py360": [sys.executable, str(folder / "py360.py"), str(path), str(folder / "p.exr")],
    }
    times: dict[str, list[float]] = {k: [] for k in commands}
    for _ in range(repeats):  # interleaved, so load changes hit all alike
        for name, cmd in commands.items():
            t = time.perf_counter()
            subprocess.run(cmd, check=True, cwd=folder)
            times[name].append(time.perf_counter() - t)
    print(times, file=sys.stderr)
    return {k: statistics.median(v) for k, v in times.items()}


def codec_times(path: Path, folder: Path, repeats: int) -> list[tuple[str, float, float]]:
    from envlight import cubemap as cm
    from envlight import io

    pano = io.read_panorama(path).pixels
    cube = cm.equirect_to_cube(pano)
    image = cm.assemble(cube.faces, "hcross", dtype=np.float16)
    out = []
    for codec in io.EXR_COMPRESSIONS:
        target = folder / f"codec_{codec}.exr"
        seconds = median_time(lambda codec=codec, target=target: io.write_exr(target, image, dtype="half", compression=codec), repeats)
        out.append((codec, seconds, target.stat().st_size / 1e6))
    return out


def render(rows, whole, codecs, args) -> str:
    load = os.getloadavg()[0]
    lines = [
        START,
        f"Measured by `python benchmarks/cubemap_bench.py --write-docs` ({os.cpu_count()} CPUs, "
        f"load average {load:.1f} at the end; the ratios are measured side by side, interleaved, "
        f"so they hold better than absolute times on a shared machine; medians of {args.repeats} runs).",
        "Input: corpus `courtyard.exr` upscaled (INTER_CUBIC) and encoded as sRGB JPEG q92.",
        "",
        "In-process, face size W/4 (cold = map caches cleared, envlight's and py360convert 1.0.4's own "
        "`lru_cache`d samplers; py360convert `e2c`, bilinear):",
        "",
        "| input | face | envlight area cold | area warm | bilinear cold | bilinear warm | py360convert cold | py360convert warm "
        "| py360 cold ÷ area cold | py360 warm ÷ area warm | py360 cold ÷ bilinear cold | py360 warm ÷ bilinear warm "
        "| floor: 6 bare remaps | py360 cold ÷ floor |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "area_cold" in r:
            lines.append(
                f"| {r['width']}x{r['width'] // 2} | {r['size']} | {r['area_cold']:.3f} s | {r['area_warm']:.3f} s | "
                f"{r['bilinear_cold']:.3f} s | {r['bilinear_warm']:.3f} s | {r['p360_cold']:.3f} s | {r['p360_warm']:.3f} s | "
                f"{r['p360_cold'] / r['area_cold']:.1f}x | {r['p360_warm'] / r['area_warm']:.1f}x | "
                f"{r['p360_cold'] / r['bilinear_cold']:.1f}x | {r['p360_warm'] / r['bilinear_warm']:.1f}x | "
                f"{r['floor']:.3f} s | {r['p360_cold'] / r['floor']:.1f}x |"
            )
    lines += [
        "",
        "The floor is six `cv2.remap` calls (`INTER_LINEAR`, float32 maps already built, no filtering, nothing else): "
        "the cheapest resampling that reads a bilinear sample per texel, so no cube map of this quality can be "
        "faster than py360convert by more than the last column on this machine.",
    ]
    lines += [
        "",
        f"Mean relative error against an independent 4x4-supersampled reference ({args.samples} random texels over the "
        "six faces; first figure `mean(|x-ref|/(|ref|+1e-3))`, second `mean|x-ref|/mean|ref|`):",
        "",
        "| input | face | area | bilinear | py360convert | area / bilinear |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        a, b, p = r["area_err"], r["bilinear_err"], r["p360_err"]
        lines.append(f"| {r['width']} | {r['size']} | {a[0]:.4f} / {a[1]:.4f} | {b[0]:.4f} / {b[1]:.4f} | {p[0]:.4f} / {p[1]:.4f} | {a[0] / b[0]:.2f} |")
    if whole:
        w = whole
        lines += [
            "",
            f"Whole process, {args.whole_width}x{args.whole_width // 2} JPEG → {args.whole_width // 4}-face hcross half EXR "
            "(fresh interpreter each run, including imports):",
            "",
            "| command | median | envlight ÷ this |",
            "|---|---|---|",
            f"| `envlight cubemap in.jpg -o out.exr` (area) | {w['envlight']:.2f} s | 1.00 |",
            f"| `envlight cubemap in.jpg -o out.exr --filter bilinear` | {w['envlight_bilinear']:.2f} s | {w['envlight'] / w['envlight_bilinear']:.2f} |",
            f"| decode JPEG + write same-size EXR (ZIPS) | {w['baseline_zips']:.2f} s | {w['envlight'] / w['baseline_zips']:.2f} |",
            f"| decode JPEG + write same-size EXR (ZIP, OpenEXR's default) | {w['baseline_zip']:.2f} s | {w['envlight'] / w['baseline_zip']:.2f} |",
            f"| decode JPEG + write same-size EXR (uncompressed) | {w['baseline_none']:.2f} s | {w['envlight'] / w['baseline_none']:.2f} |",
            f"| decode + py360convert `e2c` + write EXR (ZIPS) | {w['py360']:.2f} s | {w['envlight'] / w['py360']:.2f} |",
        ]
    if codecs:
        lines += [
            "",
            f"EXR codecs for the {args.whole_width // 4}-face half hcross (`io.write_exr`, OpenEXR threads = CPUs):",
            "",
            "| codec | write | size |",
            "|---|---|---|",
        ]
        lines += [f"| {c} | {s:.2f} s | {mb:.0f} MB |" for c, s, mb in codecs]
    lines.append(END)
    return "\n".join(lines)


def write_docs(block: str) -> None:
    text = DOC.read_text() if DOC.exists() else "# Performance\n"
    if START in text and END in text:
        head, rest = text.split(START, 1)
        text = head + block + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n## Cube maps (envlight cubemap)\n\n" + block + "\n"
    DOC.write_text(text)


def quality_presets(path: Path, folder: Path, repeats: int, samples: int) -> list[dict]:
    """``envlight cubemap --quality Q`` per preset, whole process (fresh interpreter, file
    written; presets interleaved, medians of ``repeats``), and the error of the file it wrote
    (read back, so half-float rounding counts) against the 4x4-supersampled reference."""
    from envlight import cubemap as cm
    from envlight.io import read_panorama

    times: dict[str, list[float]] = {q: [] for q in cm.QUALITY_PRESETS}
    for _ in range(repeats):
        for quality in cm.QUALITY_PRESETS:
            cmd = [sys.executable, "-m", "envlight", "-q", "cubemap", str(path), "-o", str(folder / f"q_{quality}.exr"), "--quality", quality]
            t = time.perf_counter()
            subprocess.run(cmd, check=True, cwd=folder)
            times[quality].append(time.perf_counter() - t)
    pano = read_panorama(path).pixels
    size = pano.shape[1] // 4
    f, j, i, ref = reference_samples(pano, size, samples)
    rows = []
    for quality, preset in cm.QUALITY_PRESETS.items():
        written = folder / f"q_{quality}.exr"
        faces = cm.split(read_panorama(written, allow_aspect=True).pixels, "hcross")
        rows.append({"quality": quality, **preset, "err": errors(pick(list(faces), f, j, i), ref),
                     "seconds": statistics.median(times[quality]), "mb": written.stat().st_size / 1e6})
        print(rows[-1], file=sys.stderr)
    return rows


def render_presets(rows: list[dict], width: int, repeats: int) -> str:
    lines = [f"`envlight cubemap --quality Q` on a {width}-wide JPEG, face {width // 4}, hcross EXR, whole process "
             f"(median of {repeats}); error of the written file against the 4x4-supersampled reference:", "",
             "| preset | filter | dtype | mean rel. error | mean abs. / mean | wall s | file MB |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['quality']} | {r['filter']} | {r['dtype']} | {r['err'][0]:.5f} | {r['err'][1]:.5f} | {r['seconds']:.2f} | {r['mb']:.1f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--widths", default="2048,4096,8192")
    parser.add_argument("--whole-width", type=int, default=8192)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--samples", type=int, default=199_936)
    parser.add_argument("--source", default="courtyard")
    parser.add_argument("--skip-whole", action="store_true")
    parser.add_argument("--write-docs", action="store_true")
    parser.add_argument("--presets", action="store_true", help="only the --quality presets, whole process at --whole-width")
    args = parser.parse_args()
    os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")
    widths = [int(w) for w in args.widths.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if args.presets:
            paths = make_inputs(folder, [args.whole_width], args.source)
            print(render_presets(quality_presets(paths[args.whole_width], folder, args.repeats, args.samples), args.whole_width, args.repeats))
            return
        paths = make_inputs(folder, sorted(set(widths + [args.whole_width])), args.source)
        rows = in_process({w: paths[w] for w in widths}, args.repeats, args.samples)
        whole = None if args.skip_whole else whole_process(paths[args.whole_width], folder, args.repeats)
        codecs = None if args.skip_whole else codec_times(paths[args.whole_width], folder, args.repeats)
    block = render(rows, whole, codecs, args)
    print(textwrap.dedent(block))
    if args.write_docs:
        write_docs(block)


if __name__ == "__main__":
    main()
