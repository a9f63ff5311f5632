"""Many inputs, one machine or a cluster: discovery, output folders, parallel mapping, summary.

A batch is a list of :class:`Task` s (input path → its own output folder) and a picklable
per-file ``work`` callable (``work(path, folder) -> (document, artefacts)``: the
:class:`envlight.jobs.DetectWork` or :class:`~envlight.jobs.CubemapWork` of a command).
:func:`run_batch` maps ``work`` over the tasks in this process (``jobs=1``), in a pool of
worker processes (``jobs=N``) or on a Dask cluster (``client=``), and turns every outcome —
success, failure, skip — into one summary :func:`record`. The work is the same function
in every mode and every input gets its own folder, so the artefacts do not depend on the
mode or the number of workers.

Memory stays bounded: a worker holds one image at a time, so at most ``jobs`` images are
decoded at once (at most ``2 × jobs`` paths are queued); workers are replaced after
``max_tasks_per_child`` files so allocator fragmentation cannot grow without bound; results
sent back are small (the rig document, a few kB). A worker killed mid-file (e.g. by the
out-of-memory killer) costs that one input an ``error`` record, not the batch.
"""

from __future__ import annotations

import os
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from envlight import io
from envlight.errors import ParameterError, describe_failure

if TYPE_CHECKING:
    from concurrent.futures import Future

#: Files a pool worker processes before it is replaced (bounds fragmentation growth).
MAX_TASKS_PER_CHILD = 32
#: The artefact whose presence means an input's set is complete (written last).
DONE_MARKER = "lights.json"
#: A batch's per-file work, picklable: ``work(path, folder) -> (document, artefacts written)``.
Work = Callable[[str, str], tuple[dict[str, Any], tuple[str, ...]]]


@dataclass(frozen=True)
class Task:
    """One input of a batch: its position, path and output folder."""

    index: int
    path: str
    folder: str


# --------------------------------------------------------------------------- discovery


def discover(items: Sequence[str], outdir: str | os.PathLike[str], *, pattern: str | None = None, recursive: bool = False) -> list[Task]:
    """The tasks for command-line ``items`` (files and/or folders), in a stable order.

    A file is taken as given (even if it does not exist: it then fails with the usual
    one-line error). A folder contributes its image files (:func:`io.list_images`,
    ``pattern``/``recursive``), sorted; a folder with none is taken as given too, so it is
    reported as a failed input while the others still run. Files under ``outdir`` (when it
    lies inside a scanned folder, e.g. ``envlight detect . --recursive``) are envlight's own
    artefacts and are skipped. Output folders: a given file, or a file directly in a
    given folder, gets ``OUTDIR/<stem>``; a file in a sub-folder mirrors its relative path,
    ``DIR/a/b/x.jpg`` → ``OUTDIR/a/b/x``. Folders never collide: a clash (``x.jpg`` and
    ``x.exr``, or the same name in two given folders) falls back to ``<name>``
    (``x.exr``), then ``<stem>-2``, ``-3``… in order. The same file reached twice is one task.
    """
    entries: list[tuple[str, Path]] = []  # (path, relative parent under OUTDIR)
    own = Path(outdir).resolve()
    for item in items:
        path = Path(item)
        if path.is_dir():
            found_any = False
            for found in io.list_images(path, pattern, recursive=recursive):
                if own in found.resolve().parents:
                    continue  # envlight's own artefacts (OUTDIR inside a scanned folder) are not inputs
                entries.append((str(found), found.parent.relative_to(path)))
                found_any = True
            if not found_any:  # an empty folder (or a folder named like a file) fails visibly, alone
                entries.append((str(item), Path(".")))
        else:
            entries.append((str(item), Path(".")))
    out = Path(outdir)
    tasks: list[Task] = []
    owners: dict[Path, Path] = {}
    seen: set[Path] = set()
    for path, parent in entries:
        source = Path(path).resolve()
        if source in seen:
            continue
        seen.add(source)
        name = Path(path)
        base = out / parent
        candidates = [base / name.stem, base / name.name] + [base / f"{name.stem}-{n}" for n in range(2, len(entries) + 2)]
        for folder in candidates:
            if owners.setdefault(folder, source) == source:
                tasks.append(Task(len(tasks), path, str(folder)))
                break
    return tasks


# --------------------------------------------------------------------------- per-file work


def done_marker(work: Work) -> str:
    """The file whose presence means ``work`` completed an input's folder: the work's
    ``marker`` attribute (e.g. ``cubemap.exr``), else :data:`DONE_MARKER`."""
    return str(getattr(work, "marker", DONE_MARKER))


def record(task: Task, status: str, seconds: float, document: dict[str, Any] | None = None, *, error: str | None = None, exit_code: int = 0, internal: bool = False, trace: str | None = None, marker: str = DONE_MARKER) -> dict[str, Any]:
    """The summary record of one input (one JSON line of ``--summary``).

    ``status``: ``ok`` | ``skipped`` (``--skip-existing`` found a complete set) | ``error``.
    ``lights``: light count (null for work that makes no rig, e.g. cube maps);
    ``key_light``: direction (envlight-v1, toward the light) and azimuth/elevation of the
    first (highest-irradiance) light, or null. ``output``: the folder's ``marker`` file.
    ``document`` rides along for the caller and is not part of the summary line.
    """
    lights = (document or {}).get("lights") or []
    key = lights[0] if lights else None
    return {
        "index": task.index,
        "path": task.path,
        "output": str(Path(task.folder) / marker),
        "status": status,
        "error": error,
        "exit_code": exit_code,
        "lights": len(lights) if document is not None and "lights" in document else None,
        "key_light": None if key is None else {k: key.get(k) for k in ("direction", "azimuth_deg", "elevation_deg")},
        "seconds": round(seconds, 4),
        "internal": internal,
        "traceback": trace,
        "document": document,
    }


def summary_line(rec: dict[str, Any]) -> dict[str, Any]:
    """``rec`` without the fields that are only for the caller (document, traceback...)."""
    return {k: v for k, v in rec.items() if k not in ("document", "traceback", "internal", "index")}


def run_task(work: Work, task: Task, skip_existing: bool = False) -> dict[str, Any]:
    """Run ``work`` on one task and return its :func:`record`; never raises (except
    KeyboardInterrupt/SystemExit). With ``skip_existing``, a folder holding a readable
    ``lights.json`` (the work's :func:`done_marker`) is not recomputed: the record is built
    from that file (a JSON marker is read; any other marker stands for itself)."""
    start = time.perf_counter()
    marker = done_marker(work)
    if skip_existing:
        done = Path(task.folder) / marker
        if done.is_file():
            try:
                document = io.read_json(done) if done.suffix == ".json" else {"outputs": [str(done)]}
                return record(task, "skipped", time.perf_counter() - start, document, marker=marker)
            except io.InputError:
                pass  # unreadable: recompute
    try:
        document, _ = work(task.path, task.folder)
    except Exception as exc:
        message, code, internal = describe_failure(exc, task.path)
        return record(task, "error", time.perf_counter() - start, error=message, exit_code=code, internal=internal,
                      trace="".join(traceback.format_exception(exc)), marker=marker)
    return record(task, "ok", time.perf_counter() - start, document, marker=marker)


# --------------------------------------------------------------------------- drivers


def _init_worker() -> None:
    """Pool worker set-up: one thread per library, since the pool is the parallelism."""
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover - cv2 is a dependency
        pass


_POOL_WORK: tuple[Work, bool] | None = None


def _init_pool(work: Work, skip_existing: bool) -> None:
    global _POOL_WORK
    _init_worker()
    _POOL_WORK = (work, skip_existing)


def _pool_task(task: Task) -> dict[str, Any]:
    assert _POOL_WORK is not None
    work, skip_existing = _POOL_WORK
    return run_task(work, task, skip_existing)


def _serial(work: Work, tasks: Sequence[Task], skip_existing: bool) -> Iterator[dict[str, Any]]:
    for task in tasks:
        yield run_task(work, task, skip_existing)


def _pool(work: Work, tasks: Sequence[Task], skip_existing: bool, jobs: int, max_tasks_per_child: int) -> Iterator[dict[str, Any]]:
    """Map over ``jobs`` worker processes, at most ``2 × jobs`` tasks submitted at a time.

    A worker that dies (killed, out of memory) breaks the pool: the tasks then in flight
    and unfinished are re-run one at a time in a single-worker pool, so only the input that
    kills its worker again gets an ``error`` record, and the batch goes on; a task the broken
    pool refused to take goes back to the queue.
    """
    import multiprocessing
    import sys
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    # forkserver: workers start from a clean interpreter, not a fork of a process whose
    # library thread pools (OpenCV, BLAS) may be mid-use.
    context = multiprocessing.get_context("forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn")
    renew = {"max_tasks_per_child": max_tasks_per_child} if sys.version_info >= (3, 11) else {}
    pending, suspects = deque(tasks), deque()
    while pending or suspects:
        isolate = not pending  # suspects of a broken pool: one at a time
        queue = suspects if isolate else pending
        workers = 1 if isolate else jobs
        with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_pool, initargs=(work, skip_existing), **renew) as pool:
            inflight: dict[Future[dict[str, Any]], Task] = {}
            broken = False
            while (queue or inflight) and not broken:
                while queue and len(inflight) < 2 * workers and not (isolate and inflight):
                    task = queue.popleft()
                    try:
                        inflight[pool.submit(_pool_task, task)] = task
                    except BrokenProcessPool:  # a worker died since the last wait: this one never ran
                        queue.appendleft(task)
                        broken = True
                        break
                if broken:
                    break
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for future in done:
                    task = inflight.pop(future)
                    try:
                        yield future.result()
                    except BrokenProcessPool:
                        broken = True
                        if isolate:
                            yield record(task, "error", 0.0, error=f"{task.path}: the worker process died (killed, or out of memory)", exit_code=1, marker=done_marker(work))
                        else:
                            suspects.append(task)
            if broken:
                unfinished = []
                for future, task in inflight.items():  # what finished before the pool broke stands
                    if future.done() and future.exception() is None:
                        yield future.result()
                    else:
                        unfinished.append(task)
                suspects.extend(unfinished)  # isolated, one task is in flight and it failed: none left


def _dask(work: Work, tasks: Sequence[Task], skip_existing: bool, client: Any) -> Iterator[dict[str, Any]]:
    from distributed import as_completed

    futures = client.map(run_task, [work] * len(tasks), tasks, [skip_existing] * len(tasks), pure=False, key=[f"envlight-{t.index}-{os.getpid()}-{time.time_ns()}" for t in tasks])
    by_key = {f.key: t for f, t in zip(futures, tasks)}
    try:
        for future in as_completed(futures):
            task = by_key[future.key]
            try:
                yield future.result()
            except Exception as exc:  # the worker died (KilledWorker), or the task could not run
                message, code, internal = describe_failure(exc, task.path)
                yield record(task, "error", 0.0, error=message, exit_code=code, internal=internal, marker=done_marker(work))
    finally:
        client.cancel(futures)


def connect_dask(address: str) -> Any:
    """A ``distributed.Client`` for a scheduler ``address`` (``tcp://host:8786``); the
    optional extra ``envlight-rig[dask]`` provides it."""
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError("--dask needs dask.distributed: pip install 'envlight-rig[dask]'") from None
    try:
        return Client(address, timeout="10s")
    except OSError as exc:
        raise ParameterError(f"--dask {address!r}: cannot reach the scheduler ({exc})") from None


def run_batch(
    tasks: Sequence[Task],
    work: Work,
    *,
    jobs: int = 1,
    client: Any = None,
    skip_existing: bool = False,
    max_tasks_per_child: int = MAX_TASKS_PER_CHILD,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run ``work`` over ``tasks`` and return every :func:`record`, in task order.

    ``jobs=1`` runs here; ``jobs>1`` in that many worker processes (one image each at a
    time, replaced after ``max_tasks_per_child`` files); ``client`` (a
    ``distributed.Client``) on its cluster — inputs and outputs must then be on a
    filesystem the workers share. ``on_record`` sees each record as it completes
    (completion order). A failing input never stops the others.
    """
    if jobs < 1:
        raise ParameterError(f"jobs={jobs!r} must be >= 1")
    if client is not None:
        stream: Iterable[dict[str, Any]] = _dask(work, tasks, skip_existing, client)
    elif jobs == 1 or len(tasks) <= 1:
        stream = _serial(work, tasks, skip_existing)
    else:
        stream = _pool(work, tasks, skip_existing, min(jobs, len(tasks)), max_tasks_per_child)
    records = []
    for rec in stream:
        records.append(rec)
        if on_record is not None:
            on_record(rec)
    return sorted(records, key=lambda r: r["index"])


def exit_code(records: Iterable[dict[str, Any]]) -> int:
    """0 if every input succeeded or was skipped, else the largest failure code."""
    return max((r["exit_code"] for r in records), default=0)
