"""Batches: discovery and output folders, -j and Dask give the same artefacts as -j 1,
one summary line per input, resumable with --skip-existing, failures isolated."""

from __future__ import annotations

import functools
import io as stdio
import json
from pathlib import Path

import numpy as np
import pytest

from envlight import batch, io
from envlight.cli.batching import Progress
from envlight.jobs import DetectJob, DetectWork
from tests.clitools import run_cli as _run
from tests.synthetic import SyntheticLight, render_lights


@functools.cache
def _pano(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    light = SyntheticLight(float(rng.uniform(-170, 170)), float(rng.uniform(5, 60)), 6.0, 5000.0, 200.0)
    return render_lights([light], 64, 128, supersample=2)[0]


@pytest.fixture()
def photo_tree(tmp_path):
    """in/{a,b}.exr, in/sub/{a,c}.exr (a name clash across folders), in/bad.exr (junk),
    in/.hidden.exr and in/notes.txt (ignored)."""
    root = tmp_path / "in"
    (root / "sub").mkdir(parents=True)
    for i, rel in enumerate(("a.exr", "b.exr", "sub/a.exr", "sub/c.exr")):
        io.write_exr(root / rel, _pano(i), dtype="float")
    (root / "bad.exr").write_bytes(b"not an exr")
    (root / ".hidden.exr").write_bytes(b"x")
    (root / "notes.txt").write_text("x")
    return root


def _outputs(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("lights.json"))}


# --------------------------------------------------------------------------- discovery


def test_discover_mirrors_subfolders_and_never_collides(photo_tree, tmp_path):
    out = tmp_path / "out"
    flat = batch.discover([str(photo_tree)], out)
    assert [Path(t.path).name for t in flat] == ["a.exr", "b.exr", "bad.exr"]  # sorted, hidden/txt skipped
    deep = batch.discover([str(photo_tree)], out, recursive=True)
    folders = {Path(t.path).relative_to(photo_tree).as_posix(): Path(t.folder).relative_to(out).as_posix() for t in deep}
    assert folders == {"a.exr": "a", "b.exr": "b", "bad.exr": "bad", "sub/a.exr": "sub/a", "sub/c.exr": "sub/c"}
    assert [t.index for t in deep] == list(range(len(deep)))
    only_c = batch.discover([str(photo_tree)], out, pattern="C.EXR", recursive=True)  # case-insensitive glob
    assert [Path(t.path).name for t in only_c] == ["c.exr"]


def test_discover_never_returns_nothing_for_something(tmp_path):
    """A folder whose only images are envlight's own artefacts (under OUTDIR) is itself a
    task, which then fails visibly: the commands need no "no image files" case."""
    out = tmp_path / "scan" / "out"
    out.mkdir(parents=True)
    (out / "a.exr").write_bytes(b"x")
    (tasks,) = batch.discover([str(tmp_path / "scan")], out, recursive=True)
    assert tasks.path == str(tmp_path / "scan")
    assert [t.path for t in batch.discover([str(out / "a.exr")], out)] == [str(out / "a.exr")]  # a file is taken as given


def test_discover_same_stem_and_duplicates(tmp_path):
    out = tmp_path / "out"
    for name in ("x.exr", "x.jpg"):
        (tmp_path / name).write_bytes(b"")
    (tmp_path / "two").mkdir()
    (tmp_path / "two" / "x.exr").write_bytes(b"")
    items = [str(tmp_path / "x.exr"), str(tmp_path / "x.jpg"), str(tmp_path / "two"), str(tmp_path / "x.exr"), str(tmp_path / "missing.jpg")]
    tasks = batch.discover(items, out)
    assert [Path(t.folder).name for t in tasks] == ["x", "x.jpg", "x.exr", "missing"]  # same file twice: one task
    assert len({t.folder for t in tasks}) == len(tasks)


# --------------------------------------------------------------------------- library driver


def test_pool_and_serial_give_identical_artefacts_and_records(photo_tree, tmp_path):
    work = DetectWork(DetectJob(images=False))
    results = {}
    for jobs in (1, 2):
        out = tmp_path / f"out{jobs}"
        tasks = batch.discover([str(photo_tree)], out, recursive=True)
        seen = []
        records = batch.run_batch(tasks, work, jobs=jobs, max_tasks_per_child=2, on_record=seen.append)
        assert len(seen) == len(tasks) and [r["index"] for r in records] == list(range(len(tasks)))
        results[jobs] = (_outputs(out), records)
    assert results[1][0] == results[2][0] and len(results[1][0]) == 4
    for one, two in zip(results[1][1], results[2][1]):
        assert {k: v for k, v in one.items() if k not in ("seconds", "output", "traceback")} == {k: v for k, v in two.items() if k not in ("seconds", "output", "traceback")}
    bad = next(r for r in results[2][1] if r["path"].endswith("bad.exr"))
    assert bad["status"] == "error" and bad["exit_code"] == 1 and "bad.exr" in bad["error"] and bad["lights"] is None
    good = next(r for r in results[2][1] if r["path"].endswith("b.exr"))
    assert good["status"] == "ok" and good["lights"] >= 1 and len(good["key_light"]["direction"]) == 3
    assert batch.exit_code(results[2][1]) == 1


def test_skip_existing_resumes_only_missing_inputs(photo_tree, tmp_path):
    work = DetectWork(DetectJob(images=False))
    out = tmp_path / "out"
    tasks = batch.discover([str(photo_tree)], out, recursive=True)
    first = batch.run_batch(tasks, work)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("lights.json")}
    (out / "b" / "lights.json").unlink()  # as if interrupted before b finished
    second = batch.run_batch(tasks, work, jobs=2, skip_existing=True)
    status = {Path(r["path"]).relative_to(photo_tree).as_posix(): r["status"] for r in second}
    assert status == {"a.exr": "skipped", "b.exr": "ok", "bad.exr": "error", "sub/a.exr": "skipped", "sub/c.exr": "skipped"}
    for path, mtime in before.items():
        if path.parent.name != "b":
            assert path.stat().st_mtime_ns == mtime  # not rewritten
    skipped = next(r for r in second if r["status"] == "skipped")
    original = next(r for r in first if r["path"] == skipped["path"])
    assert skipped["lights"] == original["lights"] and skipped["key_light"] == original["key_light"]


def test_run_task_never_raises_on_a_bug():
    def broken(path, folder):
        raise ZeroDivisionError("boom")

    rec = batch.run_task(broken, batch.Task(0, "p.exr", "out/p"))
    assert rec["status"] == "error" and rec["exit_code"] == 4 and rec["internal"]
    assert rec["error"] == "ZeroDivisionError: p.exr: boom" and "Traceback" in rec["traceback"]
    with pytest.raises(Exception, match="jobs=0"):
        batch.run_batch([], broken, jobs=0)


# --------------------------------------------------------------------------- Dask


def test_dask_local_cluster_matches_serial(photo_tree, tmp_path):
    distributed = pytest.importorskip("distributed")
    work = DetectWork(DetectJob(images=False))
    serial_out = tmp_path / "serial"
    serial = batch.run_batch(batch.discover([str(photo_tree)], serial_out, recursive=True), work)
    dask_out = tmp_path / "dask"
    tasks = batch.discover([str(photo_tree)], dask_out, recursive=True)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as client:
            records = batch.run_batch(tasks, work, client=client)
            (dask_out / "a" / "lights.json").unlink()
            resumed = batch.run_batch(tasks, work, client=client, skip_existing=True)
    assert _outputs(dask_out) == _outputs(serial_out)
    assert [r["status"] for r in records] == [r["status"] for r in serial]
    assert sorted(r["status"] for r in resumed) == ["error", "ok", "skipped", "skipped", "skipped"]


# --------------------------------------------------------------------------- CLI


def test_cli_folder_jobs_summary_and_json_order(photo_tree, tmp_path, capsys):
    summary = tmp_path / "s.jsonl"
    args = ["detect", str(photo_tree), "--recursive", "--no-images", "-o", str(tmp_path / "out"), "-j", "2", "--summary", str(summary), "--json", "-"]
    code, out, err = _run(args, capsys)
    assert code == 1  # bad.exr failed, the rest ran
    assert "bad.exr" in err and "error:" in err
    lines = [json.loads(line) for line in summary.read_text().splitlines()]
    assert len(lines) == 5 and {line["status"] for line in lines} == {"ok", "error"}
    assert set(lines[0]) == {"path", "output", "status", "error", "exit_code", "lights", "key_light", "seconds"}
    printed = [json.loads(line)["input"]["path"] for line in out.splitlines()]
    assert printed == [str(photo_tree / n) for n in ("a.exr", "b.exr", "sub/a.exr", "sub/c.exr")]  # input order
    code, _, err = _run([*args[:-2], "--skip-existing"], capsys)
    assert code == 1 and "(exists, skipped)" in err
    assert [json.loads(x)["status"] for x in summary.read_text().splitlines()].count("skipped") == 4


def test_cli_cubemap_batch_jobs_summary_and_resume(photo_tree, tmp_path, capsys):
    """``envlight cubemap DIR --output-dir OUT``: OUT/<stem>/cubemap.exr per input, identical
    with -j 1 and -j 2, a summary line per input, --skip-existing resumes."""
    outputs = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"out{jobs}"
        summary = tmp_path / f"s{jobs}.jsonl"
        code, _, err = _run(["cubemap", str(photo_tree), "--recursive", "--output-dir", str(out), "-j", jobs, "--summary", str(summary), "--face-size", "8"], capsys)
        assert code == 1 and "bad.exr" in err  # bad.exr failed, the rest ran
        outputs[jobs] = {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*.exr"))}
        lines = [json.loads(line) for line in summary.read_text().splitlines()]
        assert sorted((Path(x["path"]).name, x["status"], x["lights"]) for x in lines) == [
            ("a.exr", "ok", None), ("a.exr", "ok", None), ("b.exr", "ok", None), ("bad.exr", "error", None), ("c.exr", "ok", None)]
    assert sorted(outputs["1"]) == ["a/cubemap.exr", "b/cubemap.exr", "sub/a/cubemap.exr", "sub/c/cubemap.exr"]
    assert outputs["1"] == outputs["2"]
    (tmp_path / "out1" / "b" / "cubemap.exr").unlink()
    code, _, err = _run(["cubemap", str(photo_tree), "--recursive", "--output-dir", str(tmp_path / "out1"), "--skip-existing", "--face-size", "8"], capsys)
    assert code == 1 and err.count("(exists, skipped)") == 3 and (tmp_path / "out1" / "b" / "cubemap.exr").is_file()
    code, _, err = _run(["cubemap", str(photo_tree / "a.exr"), "-j", "2"], capsys)  # batch options need --output-dir
    assert code == 2 and "--jobs: only with --output-dir" in err


def test_cli_empty_folder_is_a_failed_input(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    code, _, err = _run(["detect", str(tmp_path / "empty"), "-o", str(tmp_path / "out")], capsys)
    assert code == 1 and str(tmp_path / "empty") in err  # reported, one line (issue 5's choice)
    code, _, err = _run(["-q", "detect", str(tmp_path / "empty"), "--glob", "*.jpg", "-o", str(tmp_path / "out")], capsys)
    assert code == 1 and err.count("\n") == 1


# --------------------------------------------------------------------------- progress


class _Stream(stdio.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


@pytest.mark.parametrize("tty", [True, False])
def test_progress_bar_on_terminal_plain_lines_otherwise(tty):
    stream = _Stream(tty)
    progress = Progress(3, label="detect: ", stream=stream, interval=3600)
    for status in ("ok", "error", "skipped"):
        progress.update({"status": status})
    progress.message("a note")
    progress.close()
    text = stream.getvalue()
    assert "3/3 done, 1 failed, 1 skipped" in text and "a note\n" in text
    assert ("\r" in text and "[####" in text) if tty else ("\r" not in text and text.count("done") == 1)  # the final line only: interval not reached
    silent = _Stream(tty)
    quiet = Progress(3, stream=silent, enabled=False)
    quiet.update({"status": "ok"})
    assert silent.getvalue() == ""


def test_cli_detect_quiet_flag_silences_progress_and_notes(photo_tree, tmp_path, capsys):
    args = ["detect", str(photo_tree), "--glob", "?.exr", "--no-images", "-o", str(tmp_path / "out"), "-j", "2"]
    code, _, err = _run([*args, "-q"], capsys)
    assert code == 0 and err == ""
    code, _, err = _run([*args, "--skip-existing"], capsys)
    assert code == 0 and err.count("(exists, skipped)") == 2 and "2/2 done" in err


class _KillOn:
    """Per-file work that kills its own worker process on one input (as the OOM killer would)."""

    def __init__(self, victim: str) -> None:
        self.victim = victim

    def __call__(self, path, folder):
        import os
        import signal

        if path == self.victim:
            os.kill(os.getpid(), signal.SIGKILL)
        return {"lights": [{"direction": [0, 1, 0]}]}, ()


def test_pool_survives_a_killed_worker(tmp_path):
    tasks = [batch.Task(i, f"p{i}.exr", str(tmp_path / f"p{i}")) for i in range(6)]
    records = batch.run_batch(tasks, _KillOn("p2.exr"), jobs=2)
    assert [r["status"] for r in records] == ["ok", "ok", "error", "ok", "ok", "ok"]
    assert "worker process died" in records[2]["error"] and batch.exit_code(records) == 1


class _BreakingPool:
    """A stand-in for ProcessPoolExecutor that runs tasks in process and breaks as a pool does
    when a worker dies: the victim's future fails with BrokenProcessPool, and every later
    ``submit`` raises it — the race in which a worker dies between two waits."""

    def __init__(self, workers, mp_context=None, initializer=None, initargs=(), **_):
        self.broken = False
        initializer(*initargs)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def submit(self, fn, task):
        from concurrent.futures import Future
        from concurrent.futures.process import BrokenProcessPool

        if self.broken:
            raise BrokenProcessPool("A child process terminated abruptly")
        future = Future()
        if task.path == "p2.exr":
            self.broken = True
            future.set_exception(BrokenProcessPool("A child process terminated abruptly"))
        else:
            future.set_result(fn(task))
        return future


def test_a_pool_broken_between_two_waits_refuses_no_task(tmp_path, monkeypatch):
    import collections
    import concurrent.futures

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", _BreakingPool)
    monkeypatch.setattr(batch, "_init_worker", lambda: None)  # the pool runs in this process: keep its threads
    monkeypatch.setattr(batch, "_POOL_WORK", None)
    calls: collections.Counter[str] = collections.Counter()

    def work(path, folder):
        calls[path] += 1
        return {"lights": []}, ()

    tasks = [batch.Task(i, f"p{i}.exr", str(tmp_path / f"p{i}")) for i in range(6)]
    records = batch.run_batch(tasks, work, jobs=2)
    assert [r["status"] for r in records] == ["ok", "ok", "error", "ok", "ok", "ok"]
    assert "worker process died" in records[2]["error"]
    assert all(calls[f"p{i}.exr"] == 1 for i in (0, 1, 3, 4, 5))  # what finished before the break is not run again
