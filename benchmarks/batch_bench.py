"""Batch throughput of ``envlight detect``: serial vs worker pool vs Dask, and driver overhead.

    python benchmarks/batch_bench.py [--repeat 3] [--jpeg-width 1024] [--jobs 1 2]

Builds a mixed folder in benchmarks/_work/batch_in (the 8 corpus EXRs and 8 JPEG photo
spheres made from them: exposed to mid-grey 0.18, clipped, sRGB, ``--jpeg-width`` wide),
then, side by side in one run, times :func:`envlight.batch.run_batch` with the real
per-file work (``DetectWork``, images on) for each ``-j`` and on an in-process-launched Dask
``LocalCluster`` of 2 worker processes × 1 thread; the median of ``--repeat`` runs. Every
mode's lights.json files are compared byte for byte with ``-j 1``'s. Driver overhead per
file is timed with a no-op work function over 200 tasks. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from envlight import batch, io  # noqa: E402
from envlight.capture import CaptureParams, photograph  # noqa: E402
from envlight.jobs import DetectJob, DetectWork  # noqa: E402

WORK = ROOT / "benchmarks" / "_work"
CORPUS = ROOT / "fixtures" / "corpus"


def noop(path: str, folder: str) -> tuple[dict, tuple]:
    """Per-file work that does nothing: what is left is the driver's own cost."""
    return {"lights": []}, ()


class RssWork:
    """``work`` plus the worker process's peak RSS so far (MB) in the returned document
    copy (lights.json on disk is already written and unaffected)."""

    def __init__(self, work) -> None:
        self.work = work

    def __call__(self, path: str, folder: str) -> tuple[dict, tuple]:
        document, artefacts = self.work(path, folder)
        return dict(document, _peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024), artefacts


def build_inputs(jpeg_width: int) -> Path:
    import cv2

    folder = WORK / "batch_in"
    if folder.exists():
        shutil.rmtree(folder)
    (folder / "jpeg").mkdir(parents=True)
    for exr in sorted(CORPUS.glob("*.exr")):
        shutil.copy(exr, folder / exr.name)
        codes = photograph(io.read_panorama(exr).pixels, CaptureParams("mean", jpeg_quality=None))
        codes = cv2.resize(codes, (jpeg_width, jpeg_width // 2), interpolation=cv2.INTER_LINEAR)
        io.write_image(folder / "jpeg" / f"{exr.stem}.jpg", codes)
    return folder


def outputs(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("lights.json"))}


def timed(tasks_for, work, **kwargs) -> tuple[float, Path, list]:
    out = WORK / "batch_out"
    if out.exists():
        shutil.rmtree(out)
    tasks = tasks_for(out)
    start = time.perf_counter()
    records = batch.run_batch(tasks, work, **kwargs)
    return time.perf_counter() - start, out, records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--jpeg-width", type=int, default=1024)
    parser.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()

    load_before = os.getloadavg()[0]
    source = build_inputs(args.jpeg_width)
    tasks_for = lambda out: batch.discover([str(source)], out, recursive=True)  # noqa: E731
    n = len(tasks_for(WORK / "x"))
    work = RssWork(DetectWork(DetectJob()))
    peak_rss: dict[str, float] = {}
    rows: list[tuple[str, float, float]] = []
    reference: dict[str, bytes] | None = None
    identical = {}

    def run(label: str, **kwargs) -> None:
        nonlocal reference
        times = []
        for _ in range(args.repeat):
            seconds, out, records = timed(tasks_for, work, **kwargs)
            assert all(r["status"] == "ok" for r in records), [r["error"] for r in records if r["error"]]
            times.append(seconds)
            peak_rss[label] = max(r["document"]["_peak_rss_mb"] for r in records)
            got = outputs(out)
            if reference is None:
                reference = got
            identical[label] = got == reference and len(got) == n
            if not identical[label]:
                differ = sorted(k for k in set(got) | set(reference) if got.get(k) != reference.get(k))
                print(f"{label}: lights.json differs from the first mode's for {differ}", file=sys.stderr)
        median = statistics.median(times)
        rows.append((label, median, n / median))

    for jobs in args.jobs:
        run(f"-j {jobs}", jobs=jobs)

    dask_rows = []
    try:
        import warnings

        from distributed import Client, LocalCluster

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, Client(cluster) as client:
                client.run(lambda: os.environ.setdefault("OMP_NUM_THREADS", "1"))
                client.map(lambda x: x, range(4))  # warm up the connection
                run("--dask (2 workers x 1 thread)", client=client)
                for _ in range(2):  # warm-up, then measured
                    t_dask, _, _ = timed(lambda out: [batch.Task(i, f"noop{i}", str(out / f"n{i}")) for i in range(200)], noop, client=client)
                dask_rows.append(("--dask", t_dask / 200))
    except ImportError:
        print("dask.distributed not installed: Dask rows skipped", file=sys.stderr)
    noop_tasks = lambda out: [batch.Task(i, f"noop{i}", str(out / f"n{i}")) for i in range(200)]  # noqa: E731
    t_serial, _, _ = timed(noop_tasks, noop)
    t_pool, _, _ = timed(noop_tasks, noop, jobs=2)

    print(f"\nload average (1 min) before / after: {load_before:.1f} / {os.getloadavg()[0]:.1f}")
    print(f"\n{n} inputs ({n // 2} EXR 1024x512, {n // 2} JPEG {args.jpeg_width}x{args.jpeg_width // 2}), {os.cpu_count()} CPUs, median of {args.repeat}\n")
    print("| mode | wall time (s) | files/s | speed-up vs first | peak RSS of a worker process (MB) | lights.json identical to -j 1 |")
    print("|---|---|---|---|---|---|")
    for label, seconds, rate in rows:
        print(f"| {label} | {seconds:.2f} | {rate:.2f} | {rows[0][1] / seconds:.2f}x | {peak_rss[label]:.0f} | {'yes' if identical[label] else 'NO'} |")
    print("\n| driver | overhead per file (no-op work, 200 tasks) |")
    print("|---|---|")
    print(f"| serial (-j 1) | {t_serial / 200 * 1e3:.3f} ms |")
    print(f"| pool (-j 2, incl. worker start) | {t_pool / 200 * 1e3:.3f} ms |")
    for label, per in dask_rows:
        print(f"| {label} (LocalCluster, 2 procs) | {per * 1e3:.3f} ms |")


if __name__ == "__main__":
    main()
