"""Benchmark ``envlight detect`` and friends as whole processes: time, peak RSS, start-up.

Run: ``python benchmarks/detect_bench.py [--repeat 7] [--parts jpeg,help,hdr,cubemap,batch,stages]``

Every figure is measured side by side in one run (interleaved, so a change in the machine's
load hits both sides of a ratio alike); medians over ``--repeat`` runs. Children are started
from a small launcher process (:data:`LAUNCHER`) that reports their wall time and peak RSS
(``ru_maxrss`` from ``os.wait4``); for ``-j N`` it also samples the summed RSS of the whole
process tree (``/proc``) every 5 ms. Inputs are made from corpus ``sunrise.exr`` upscaled to
8192 × 4096: ``smooth`` (as upscaled; decodes fast, a harsh baseline) and ``grain`` (plus
Gaussian noise of σ = 6 codes, like a phone's sensor noise: a 4× larger file), sRGB JPEG q90.

Parts (issue 16's targets):

* ``jpeg``: ``envlight detect`` with defaults on each 8K JPEG: peak RSS, and the *marginal*
  time (minus the same command on a 256 × 128 JPEG) against the marginal time of
  ``python -c "import cv2; cv2.imread(X)"`` (minus the same on the small JPEG); also
  ``--quality best``;
* ``help``: ``envlight --help`` and ``envlight detect --help`` against ``python -c pass``;
* ``hdr``: ``envlight detect`` on the 8K image as float EXR (ZIP) and as Radiance ``.hdr``:
  peak RSS against one float32 copy of the image (and against a process that only imports
  numpy/cv2/OpenEXR, the interpreter's share);
* ``cubemap``: ``envlight cubemap`` of the 8K EXR (2048-px faces, half hcross): peak RSS
  against one float32 copy of the panorama plus the float32 faces;
* ``batch``: ``envlight detect -j 2`` on a folder of four 8K JPEGs: the tree's peak summed
  RSS against 2 × the single-file figure + 100 MB;
* ``stages``: in process, ``cv2.imread`` then the detect path's steps on the smooth 8K JPEG;
* ``decode``: the reduced decode against the full one on the 8 corpus scenes as simulated
  8192- and 5760-px phone photos, each rig scored against the scene's HDR (not in the
  default ``--parts``: about two minutes).

Prints Markdown tables (paste them into docs/performance.md).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

USER_ENV = dict(os.environ)  # what the children get
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy loads: as the CLI runs

import cv2  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from scenes import resampled  # noqa: E402

from envlight import io  # noqa: E402
from envlight.draw import display_image  # noqa: E402

MB = 2**20
WIDTH = 8192

#: Runs a command and prints its wall time, peak RSS and exit status; with ``--tree`` first,
#: also the peak of the summed RSS of the command's process tree (sampled every 5 ms). The
#: command is started from this small process, not from the benchmark itself: a child forked
#: from a parent holding large arrays reports the parent's RSS as its own ru_maxrss.
LAUNCHER = r"""
import os, subprocess, sys, time
tree = sys.argv[1] == "--tree"
args = sys.argv[2:] if tree else sys.argv[1:]
page = os.sysconf("SC_PAGE_SIZE")

def descendants(pid):
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        found.append(p)
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as fh:
                    todo.extend(int(c) for c in fh.read().split())
        except OSError:
            pass
    return found

def rss(pid):
    try:
        with open(f"/proc/{pid}/statm") as fh:
            return int(fh.read().split()[1]) * page
    except OSError:
        return 0

start = time.perf_counter()
proc = subprocess.Popen(args, stdout=subprocess.DEVNULL)
peak_tree = 0
while tree:
    pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
    if pid:
        break
    peak_tree = max(peak_tree, sum(rss(p) for p in descendants(proc.pid)))
    time.sleep(0.005)
else:
    _, status, usage = os.wait4(proc.pid, 0)
print(time.perf_counter() - start, usage.ru_maxrss * 1024, status, peak_tree)
"""


def child(args: list[str], *, tree: bool = False) -> tuple[float, int, int]:
    """Wall time (s), peak RSS (bytes) and, with ``tree``, the peak summed RSS of its process
    tree (bytes) of one child process (see :data:`LAUNCHER`)."""
    launcher = [sys.executable, "-c", LAUNCHER] + (["--tree"] if tree else [])
    out = subprocess.run([*launcher, *args], capture_output=True, text=True, check=True, env=USER_ENV)
    elapsed, rss, status, peak_tree = out.stdout.split()
    if int(status) != 0:
        raise RuntimeError(f"{args} failed: {out.stderr}")
    return float(elapsed), int(rss), int(peak_tree)


def envlight_command() -> list[str]:
    """The installed ``envlight`` console script beside this interpreter (as a user runs it),
    else ``python -m envlight``."""
    script = Path(sys.executable).parent / "envlight"
    return [str(script)] if script.exists() else [sys.executable, "-m", "envlight"]


def upscaled(width: int) -> np.ndarray:
    return resampled(io.read_panorama(ROOT / "fixtures" / "corpus" / "sunrise.exr").pixels, width)


def write_jpeg(path: Path, linear: np.ndarray, *, grain: float = 0.0) -> Path:
    codes = display_image(linear)
    if grain:
        noise = np.random.default_rng(16).normal(0.0, grain, codes.shape).astype(np.float32)
        codes = np.clip(codes + noise, 0, 255).astype(np.uint8)
    cv2.imwrite(str(path), cv2.cvtColor(codes, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])
    return path


def make_inputs(folder: Path) -> dict[str, Path]:
    big = upscaled(WIDTH)
    inputs = {
        "smooth": write_jpeg(folder / "smooth_8k.jpg", big),
        "grain": write_jpeg(folder / "grain_8k.jpg", big, grain=6.0),
        "tiny": write_jpeg(folder / "tiny.jpg", cv2.resize(big, (256, 128), interpolation=cv2.INTER_AREA)),
        "exr": folder / "pano_8k.exr",
        "hdr": folder / "pano_8k.hdr",
    }
    io.write_exr(inputs["exr"], big, dtype="float")
    io.write_hdr(inputs["hdr"], big)
    return inputs


def median(values: list[float]) -> float:
    return statistics.median(values)


def part_jpeg(inputs: dict[str, Path], folder: Path, repeat: int) -> list[str]:
    envlight = envlight_command()

    def detect(path: Path, *extra: str) -> list[str]:
        return [*envlight, "-q", "detect", str(path), "-o", str(folder / "out"), *extra]

    def imread(path: Path) -> list[str]:
        return [sys.executable, "-c", f"import cv2; cv2.imread({str(path)!r})"]

    runs: dict[str, list[tuple[float, int, int]]] = {}
    commands = {"detect tiny": detect(inputs["tiny"]), "imread tiny": imread(inputs["tiny"])}
    for kind in ("smooth", "grain"):
        commands[f"detect {kind}"] = detect(inputs[kind])
        commands[f"imread {kind}"] = imread(inputs[kind])
        commands[f"best {kind}"] = detect(inputs[kind], "--quality", "best")
    for _ in range(repeat):
        for name, args in commands.items():
            runs.setdefault(name, []).append(child(args))
    t = {name: median([r[0] for r in values]) for name, values in runs.items()}
    m = {name: median([r[1] for r in values]) / MB for name, values in runs.items()}
    float_mb = WIDTH * WIDTH // 2 * 3 * 4 / MB
    lines = [
        "| 8K JPEG | file | detect | detect, 256 px JPEG | imread | imread, 256 px JPEG | marginal detect / marginal imread "
        "| peak RSS (target ≤ 400 MB) | `--quality best` peak RSS | `--quality best` time |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for kind in ("smooth", "grain"):
        ratio = (t[f"detect {kind}"] - t["detect tiny"]) / (t[f"imread {kind}"] - t["imread tiny"])
        lines.append(
            f"| {kind} | {inputs[kind].stat().st_size / MB:.1f} MB | {t[f'detect {kind}']:.2f} s | {t['detect tiny']:.2f} s "
            f"| {t[f'imread {kind}']:.2f} s | {t['imread tiny']:.2f} s | **{ratio:.2f}×** | **{m[f'detect {kind}']:.0f} MB** "
            f"| {m[f'best {kind}']:.0f} MB ({m[f'best {kind}'] / float_mb:.2f}× the float32 image) | {t[f'best {kind}']:.2f} s |"
        )
    lines.append(f"\nsmall-JPEG detect peak RSS: {m['detect tiny']:.0f} MB (the interpreter and libraries); float32 8K image: {float_mb:.0f} MB")
    return lines


def part_help(repeat: int) -> list[str]:
    envlight = envlight_command()
    commands = {
        "python -c pass": [sys.executable, "-c", "pass"],
        "envlight --help": [*envlight, "--help"],
        "envlight detect --help": [*envlight, "detect", "--help"],
    }
    runs: dict[str, list[float]] = {}
    for _ in range(repeat):
        for name, args in commands.items():
            runs.setdefault(name, []).append(child(args)[0])
    base = median(runs["python -c pass"])
    lines = ["| command | median | ÷ `python -c pass` (target ≤ 3×) |", "|---|---|---|"]
    for name, values in runs.items():
        lines.append(f"| `{name}` | {median(values) * 1000:.0f} ms | {median(values) / base:.2f}× |")
    return lines


def part_hdr(inputs: dict[str, Path], folder: Path, repeat: int) -> list[str]:
    envlight = envlight_command()
    float_mb = WIDTH * WIDTH // 2 * 3 * 4 / MB
    faces_mb = 6 * (WIDTH // 4) ** 2 * 3 * 4 / MB
    commands = {
        "detect EXR": [*envlight, "-q", "detect", str(inputs["exr"]), "-o", str(folder / "out")],
        "detect HDR": [*envlight, "-q", "detect", str(inputs["hdr"]), "-o", str(folder / "out")],
        "cubemap EXR": [*envlight, "-q", "cubemap", str(inputs["exr"]), "-o", str(folder / "cube.exr")],
        "imports only": [sys.executable, "-c", "import numpy, cv2, OpenEXR, colour"],
    }
    runs: dict[str, list[tuple[float, int, int]]] = {}
    for _ in range(repeat):
        for name, args in commands.items():
            runs.setdefault(name, []).append(child(args))
    t = {name: median([r[0] for r in values]) for name, values in runs.items()}
    m = {name: median([r[1] for r in values]) / MB for name, values in runs.items()}
    lines = [
        f"| 8K float input ({float_mb:.0f} MB as float32) | time | peak RSS | ÷ float32 image | target |",
        "|---|---|---|---|---|",
        f"| `detect` EXR (float, ZIP; {inputs['exr'].stat().st_size / MB:.0f} MB file) | {t['detect EXR']:.2f} s | {m['detect EXR']:.0f} MB | **{m['detect EXR'] / float_mb:.2f}×** | ≤ 1.5× |",
        f"| `detect` Radiance .hdr ({inputs['hdr'].stat().st_size / MB:.0f} MB file) | {t['detect HDR']:.2f} s | {m['detect HDR']:.0f} MB | **{m['detect HDR'] / float_mb:.2f}×** | ≤ 1.5× |",
        f"| `cubemap` EXR → 2048-px half hcross | {t['cubemap EXR']:.2f} s | {m['cubemap EXR']:.0f} MB "
        f"| **{m['cubemap EXR'] / (float_mb + faces_mb):.2f}×** of image + float32 faces ({float_mb + faces_mb:.0f} MB) | ≤ 2× |",
        f"| `python -c 'import numpy, cv2, OpenEXR, colour'` | {t['imports only']:.2f} s | {m['imports only']:.0f} MB | {m['imports only'] / float_mb:.2f}× | |",
    ]
    return lines


def part_batch(inputs: dict[str, Path], folder: Path, repeat: int, jobs: int = 2, files: int = 4) -> list[str]:
    envlight = envlight_command()
    batch = folder / "batch"
    batch.mkdir(exist_ok=True)
    for i in range(files):
        target = batch / f"pano{i}.jpg"
        if not target.exists():
            os.link(inputs["grain" if i % 2 else "smooth"], target)
    single, tree, tree_serial, times = [], [], [], []
    for _ in range(repeat):
        single.append(max(child([*envlight, "-q", "detect", str(inputs[k]), "-o", str(folder / "out")])[1] for k in ("smooth", "grain")))
        t, _, peak = child([*envlight, "-q", "detect", str(batch), "-j", str(jobs), "-o", str(folder / "batch-out")], tree=True)
        tree.append(peak)
        times.append(t)
        tree_serial.append(child([*envlight, "-q", "detect", str(batch), "-o", str(folder / "batch-out")], tree=True)[2])
    one, total = median(single) / MB, median(tree) / MB
    return [
        f"| `detect -j {jobs}` on {files} 8K JPEGs | time | peak summed RSS of the process tree | single-file peak RSS | target {jobs} × single + 100 MB |",
        "|---|---|---|---|---|",
        f"| | {median(times):.2f} s | **{total:.0f} MB** | {one:.0f} MB | {jobs * one + 100:.0f} MB |",
        f"\n(the same folder with `-j 1`: {median(tree_serial) / MB:.0f} MB)",
    ]


def timed(fn, repeat: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return median(times), result


def part_stages(inputs: dict[str, Path], folder: Path, repeat: int) -> list[str]:
    from envlight.jobs import DetectJob, detect_panorama, read_for_detect, write_detect_artefacts

    path, job = inputs["smooth"], DetectJob()
    t_imread, _ = timed(lambda: cv2.imread(str(path)), repeat)
    t_read, (pano, metadata) = timed(lambda: read_for_detect(path, job), repeat)
    detect_panorama(pano, job, metadata)  # warm-up (first CCT call builds the Planck table)
    t_detect, (image, result, document) = timed(lambda: detect_panorama(pano, job, metadata), repeat)
    t_write, _ = timed(lambda: write_detect_artefacts(folder / "stages", image, result, document, job), repeat)
    return [
        "| smooth 8K JPEG, in process | cv2.imread | read (decode, linearise, downsample) | detect + effects | write artefacts | sum / imread |",
        "|---|---|---|---|---|---|",
        f"| | {t_imread * 1000:.0f} ms | {t_read * 1000:.0f} ms | {t_detect * 1000:.0f} ms | {t_write * 1000:.0f} ms | {(t_read + t_detect + t_write) / t_imread:.2f}× |",
    ]


def part_decode(folder: Path, widths: tuple[int, ...] = (8192, 5760)) -> list[str]:
    """The reduced decode against the full one on the corpus as simulated phone photos
    (benchmarks/accuracy.py's ``phone_codes``, JPEG q90): the default job with and without
    ``fast_decode``, in process, each rig scored against the scene's HDR."""
    from accuracy import CORPUS, JPEG_QUALITY, SCENES, phone_codes, score

    from envlight.evaluate import prepare_truth
    from envlight.jobs import DetectJob, detect_file
    from envlight.jobs.photo import decode_reduction

    lines = [
        "| scene | width | reduce | irr. RMSE (s.-i.) full decode → reduced | key light ° | lights | largest direction change of a light |",
        "|---|---|---|---|---|---|---|",
    ]
    changes: dict[int, list[float]] = {w: [] for w in widths}
    for scene in SCENES:
        truth = io.read_panorama(CORPUS / f"{scene}.exr").pixels
        reference = prepare_truth(truth)
        for width in widths:
            path = folder / f"{scene}-{width}.jpg"
            io.write_image(path, phone_codes(resampled(truth, width)), quality=JPEG_QUALITY)
            jobs = (DetectJob(fast_decode=False), DetectJob())
            full, reduced = (detect_file(path, None, job).document for job in jobs)
            scores = [score(d, reference) for d in (full, reduced)]
            moved = [float(np.degrees(np.arccos(np.clip(np.dot(a["direction"], b["direction"]), -1.0, 1.0))))
                     for a, b in zip(full["lights"], reduced["lights"])]
            changes[width].append(scores[1]["irr_si"] - scores[0]["irr_si"])
            lines.append(
                f"| {scene} | {width} | {decode_reduction(path, jobs[1])} | {scores[0]['irr_si']:.4f} → {scores[1]['irr_si']:.4f} "
                f"| {scores[0]['key_deg']:.1f} → {scores[1]['key_deg']:.1f} | {len(full['lights'])} → {len(reduced['lights'])} "
                f"| {max(moved, default=0.0):.2f}° |"
            )
    for width, deltas in changes.items():
        lines.append(f"\n{width} px: irradiance error reduced − full, median {median(deltas):+.4f}, range {min(deltas):+.4f} … {max(deltas):+.4f}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--parts", default="jpeg,help,hdr,cubemap,batch,stages")
    args = parser.parse_args()
    parts = args.parts.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        inputs = make_inputs(folder)
        print(f"load average before: {os.getloadavg()[0]:.1f}; command: python benchmarks/detect_bench.py --repeat {args.repeat} --parts {args.parts}")
        for name in parts:
            if name == "jpeg":
                lines = part_jpeg(inputs, folder, args.repeat)
            elif name == "help":
                lines = part_help(args.repeat * 3)
            elif name in ("hdr", "cubemap"):
                if "hdr" in parts and name == "cubemap":
                    continue  # measured with hdr
                lines = part_hdr(inputs, folder, args.repeat)
            elif name == "batch":
                lines = part_batch(inputs, folder, max(1, args.repeat // 2))
            elif name == "decode":
                lines = part_decode(folder)
            elif name == "stages":
                lines = part_stages(inputs, folder, args.repeat)
            else:
                raise SystemExit(f"unknown part {name!r}")
            print(f"\n### {name}\n")
            print("\n".join(lines), flush=True)
        print(f"\nload average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
