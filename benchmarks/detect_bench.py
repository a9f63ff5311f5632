"""Benchmark ``envlight detect``: per-stage times at 1K/2K/4K/8K and peak RSS.

Run: ``python benchmarks/detect_bench.py [--repeat 5] [--sizes 1024,2048,4096,8192]``

For each width it makes an sRGB JPEG (quality 90) by upscaling a corpus panorama, then
measures, side by side in one run, medians over ``--repeat`` runs:

* in process: ``cv2.imread`` alone, then each step of the detect path (read: decode,
  linearise and area-downsample to the analysis width; detect with effects; artefacts);
* whole process: ``envlight detect X.jpg`` as a subprocess vs a subprocess that only does
  ``cv2.imread`` of the same file (both pay interpreter start-up), with each child's peak
  RSS (``ru_maxrss`` from ``os.wait4``) against the size of the float32 image. Both children
  get the caller's environment: the envlight CLI sets ``OPENBLAS_NUM_THREADS=1`` for itself
  (unless set), the imread script runs as a user would type it; the baseline is also timed
  with ``OPENBLAS_NUM_THREADS=1`` (numpy's BLAS threads slow the bare script's start-up).

This process itself runs numpy with one BLAS thread, as the CLI does.

Prints a Markdown table (paste it into docs/performance.md).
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

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from envlight import io  # noqa: E402
from envlight.draw import display_image  # noqa: E402
from envlight.jobs import DetectJob, detect_panorama, read_for_detect, write_detect_artefacts  # noqa: E402


def make_jpeg(width: int, folder: Path) -> Path:
    source = io.read_panorama(ROOT / "fixtures" / "corpus" / "sunrise.exr").pixels
    big = cv2.resize(source, (width, width // 2), interpolation=cv2.INTER_LINEAR)
    path = folder / f"pano_{width}.jpg"
    cv2.imwrite(str(path), cv2.cvtColor(display_image(big), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])
    return path


def timed(fn, repeat: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


#: Runs a command and prints its wall time and peak RSS. The command is started from this
#: small process, not from the benchmark itself: a child forked from a parent holding large
#: arrays reports the parent's RSS as its own ru_maxrss (measured: 2.9 GB for the 8K detect,
#: where /usr/bin/time -f %M gave 0.33 GB for an 8K JPEG detect at the time).
LAUNCHER = """
import os, subprocess, sys, time
start = time.perf_counter()
proc = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL)
_, status, usage = os.wait4(proc.pid, 0)
print(time.perf_counter() - start, usage.ru_maxrss * 1024, status)
"""


def child(args: list[str], env: dict[str, str] | None = None) -> tuple[float, int]:
    """Wall time (s) and peak RSS (bytes) of one child process (see :data:`LAUNCHER`)."""
    out = subprocess.run([sys.executable, "-c", LAUNCHER, *args], capture_output=True, text=True, check=True, env=env or USER_ENV)
    elapsed, rss, status = out.stdout.split()
    if int(status) != 0:
        raise RuntimeError(f"{args} failed: {out.stderr}")
    return float(elapsed), int(rss)


def measure(width: int, folder: Path, repeat: int) -> dict[str, float]:
    """Side-by-side medians for one panorama width."""
    path = make_jpeg(width, folder)
    job = DetectJob()
    whole, rss, base, base_blas1 = [], [], [], []
    imread = [sys.executable, "-c", f"import cv2; cv2.imread({str(path)!r})"]
    for _ in range(repeat):  # first, while this process is small; interleaved, so load changes hit both alike
        t, r = child([sys.executable, "-m", "envlight", "-q", "detect", str(path), "-o", str(folder / "cli")])
        whole.append(t)
        rss.append(r)
        base.append(child(imread)[0])
        base_blas1.append(child(imread, env={**USER_ENV, "OPENBLAS_NUM_THREADS": "1"})[0])
    t_imread, _ = timed(lambda: cv2.imread(str(path)), repeat)
    t_read, (pano, metadata) = timed(lambda: read_for_detect(path, job), repeat)
    detect_panorama(pano, job, metadata)  # warm-up (first CCT call builds the Planck table)
    t_detect, (image, result, document) = timed(lambda: detect_panorama(pano, job, metadata), repeat)
    t_write, _ = timed(lambda: write_detect_artefacts(folder / f"out_{width}", image, result, document, job), repeat)
    float_bytes = width * (width // 2) * 3 * 4
    return {
        "width": width,
        "imread": t_imread,
        "read": t_read,
        "detect": t_detect,
        "write": t_write,
        "inproc_ratio": (t_read + t_detect + t_write) / t_imread,
        "whole": statistics.median(whole),
        "whole_imread": statistics.median(base),
        "whole_ratio": statistics.median(w / b for w, b in zip(whole, base)),
        "whole_imread_blas1": statistics.median(base_blas1),
        "whole_ratio_blas1": statistics.median(w / b for w, b in zip(whole, base_blas1)),
        "rss_mb": statistics.median(rss) / 2**20,
        "rss_ratio": statistics.median(rss) / float_bytes,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--sizes", default="1024,2048,4096,8192")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(int(s), Path(tmp), args.repeat) for s in args.sizes.split(",")]
    print("| width | cv2.imread | read (decode, linearise, downsample) | detect + effects | write artefacts | in-process / imread "
          "| whole process | imread process | whole / imread | imread process, 1 BLAS thread | whole / that | peak RSS | RSS / float32 image |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['width']} | {r['imread']*1000:.0f} ms | {r['read']*1000:.0f} ms | {r['detect']*1000:.0f} ms | {r['write']*1000:.0f} ms "
            f"| {r['inproc_ratio']:.2f}× | {r['whole']:.2f} s | {r['whole_imread']:.2f} s | {r['whole_ratio']:.2f}× "
            f"| {r['whole_imread_blas1']:.2f} s | {r['whole_ratio_blas1']:.2f}× | {r['rss_mb']:.0f} MB | {r['rss_ratio']:.2f}× |"
        )


if __name__ == "__main__":
    main()
