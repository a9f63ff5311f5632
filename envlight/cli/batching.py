"""Batch runs from the CLI: progress on stderr, failure lines, the summary file, Dask.

Progress is a redrawn bar on a terminal and plain periodic lines otherwise; the work itself
is :mod:`envlight.batch`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TextIO

import click

if TYPE_CHECKING:
    from envlight.batch import Task, Work


class Progress:
    """Counts finished inputs and shows it on ``stream`` (stderr).

    On a terminal: one line redrawn in place (``\\r``), at most 10 times a second; other
    messages go above it (:meth:`message`). Not a terminal (a log file, CI): a plain line
    every ``interval`` seconds and one at the end. ``enabled=False`` (``-q``, or a single
    input) shows nothing but still passes messages through.
    """

    def __init__(self, total: int, *, label: str = "", enabled: bool = True, stream: TextIO | None = None, interval: float = 10.0) -> None:
        self.total, self.label, self.enabled = total, label, enabled and total > 1
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval = interval
        self.done = self.failed = self.skipped = 0
        self.start = time.monotonic()
        self._last = -float("inf") if self.tty else self.start  # bar at once; lines after `interval`
        self._drawn = False

    def _text(self) -> str:
        elapsed = time.monotonic() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        extra = []
        if self.failed:
            extra.append(f"{self.failed} failed")
        if self.skipped:
            extra.append(f"{self.skipped} skipped")
        tail = f", {', '.join(extra)}" if extra else ""
        eta_text = f", ETA {eta:.0f} s" if eta == eta and self.done < self.total else ""
        return f"{self.label}{self.done}/{self.total} done{tail}, {rate:.2f} files/s{eta_text}"

    def _bar(self) -> str:
        width = 24
        filled = int(width * self.done / max(1, self.total))
        return f"[{'#' * filled}{'.' * (width - filled)}] {self._text()}"

    def update(self, rec: dict[str, Any]) -> None:
        """Count one finished input (a :func:`envlight.batch.record`)."""
        self.done += 1
        self.failed += rec["status"] == "error"
        self.skipped += rec["status"] == "skipped"
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            if now - self._last >= 0.1 or self.done == self.total:
                self._clear()
                self.stream.write(self._bar())
                self.stream.flush()
                self._drawn, self._last = True, now
        elif now - self._last >= self.interval or self.done == self.total:
            self.stream.write(self._text() + "\n")
            self.stream.flush()
            self._last = now

    def message(self, text: str) -> None:
        """A line above the bar (errors, per-file notes)."""
        self._clear()
        self.stream.write(text + "\n")
        if self._drawn:
            self.stream.write(self._bar())
        self.stream.flush()

    def _clear(self) -> None:
        if self.tty and self._drawn:
            self.stream.write("\r\x1b[2K")

    def close(self) -> None:
        if self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False


def drive(ctx: click.Context, tasks: list[Task], work: Work, *, jobs: int, dask: str | None, skip_existing: bool, summary: str | None, label: str,
          on_record: Callable[[dict[str, Any]], str | None] | None = None) -> tuple[list[dict[str, Any]], int]:
    """Run a batch for a command: returns (records in task order, exit code).

    Each failure is reported on stderr in one line as it happens (its traceback with
    ``-v``); ``summary`` gets one JSON line per input as it completes; ``on_record(rec)``
    (completion order, every record) lets the command stream JSON; the line it returns
    is printed for a successful or skipped input unless ``-q``.
    """

    from envlight import batch
    from envlight.cli import failure_line
    from envlight.io import JsonLinesWriter

    root = ctx.find_root().obj or {}
    quiet, verbose = bool(root.get("quiet")), bool(root.get("verbose"))
    progress = Progress(len(tasks), label=label, enabled=not quiet)
    client = batch.connect_dask(dask) if dask else None
    writer = JsonLinesWriter(summary) if summary else None

    def handle(rec: dict[str, Any]) -> None:
        if writer is not None:
            writer.write(batch.summary_line(rec))
        note = on_record(rec) if on_record is not None else None
        if rec["status"] == "error":
            if verbose and rec.get("traceback"):
                progress.message(rec["traceback"].rstrip())
            progress.message(failure_line(rec["error"], bool(rec.get("internal"))))
        elif note and not quiet:
            progress.message(note)
        progress.update(rec)

    try:
        records = batch.run_batch(tasks, work, jobs=jobs, client=client, skip_existing=skip_existing, on_record=handle)
    finally:
        progress.close()
        if writer is not None:
            writer.close()
        if client is not None:
            client.close()
    sys.stderr.flush()
    return records, batch.exit_code(records)
