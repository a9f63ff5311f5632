"""Options shared by several commands, and the many-inputs driver."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import click

from envlight import DEFAULT_MAX_PIXELS
from envlight.limits import MAX_JOBS, MAX_MAX_PIXELS

T = TypeVar("T")


def input_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--allow-aspect`` and ``--max-pixels``: how panoramas are accepted."""
    f = click.option(
        "--max-pixels",
        type=click.IntRange(1, MAX_MAX_PIXELS),
        default=DEFAULT_MAX_PIXELS,
        show_default=True,
        help="Refuse images with more pixels than this (checked from the header, before decoding).",
    )(f)
    f = click.option("--allow-aspect", is_flag=True, help="Accept images that are not 2:1.")(f)
    return f


def output_dir_option(f: Callable[..., Any]) -> Callable[..., Any]:
    return click.option(
        "-o",
        "--output-dir",
        type=click.Path(),  # checked by io.check_output_dir: exit 3, one line
        default="envlight-out",
        show_default=True,
        help="Folder for the artefacts; each input gets OUTDIR/<stem>/.",
    )(f)


def _set_quiet(ctx: click.Context, param: click.Parameter, value: bool) -> None:
    if value:
        root = ctx.find_root()
        root.obj = root.obj or {}
        root.obj["quiet"] = True


def batch_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """Many inputs (see envlight/batch.py, docs/batch.md): folders, parallel workers, resume, summary, Dask."""
    options = [
        click.option("--glob", "pattern", metavar="PATTERN", help="In folders, take files whose name matches PATTERN (e.g. '*.jpg'). [default: every supported image]"),
        click.option("--recursive", is_flag=True, help="Descend into sub-folders (outputs mirror their relative paths under OUTDIR)."),
        click.option("-j", "--jobs", type=click.IntRange(1, MAX_JOBS), default=1, show_default=True, help="Worker processes (each holds one image at a time)."),
        click.option("--skip-existing", is_flag=True, help="Skip inputs whose OUTDIR folder already has a complete result (resume a run)."),
        click.option("--summary", type=click.Path(dir_okay=False), help="Write one JSON line per input here (path, status, error, lights, key light, seconds)."),
        click.option("--dask", metavar="ADDRESS", help="Run on the Dask cluster at ADDRESS (tcp://host:8786); needs envlight-rig[dask] and a shared filesystem."),
        click.option("-q", "--quiet", is_flag=True, expose_value=False, callback=_set_quiet, help="No progress or per-file lines, only errors (as envlight -q)."),
    ]
    for option in reversed(options):
        f = option(f)
    return f


def info(ctx: click.Context, message: str) -> None:
    """A progress/log line on stderr, unless ``-q``."""
    if not (ctx.find_root().obj or {}).get("quiet"):
        click.echo(message, err=True)


def run_many(ctx: click.Context, items: Iterable[T], work: Callable[[T], Any]) -> int:
    """Run ``work(item)`` for every item (an input path, or a batch task with a ``path``); a
    failure is reported in one line naming the input and the rest still run. Returns the
    exit code: 0 if all succeeded, else the largest failure code."""
    from envlight.cli import report_failure

    code = 0
    for item in items:
        try:
            work(item)
        except KeyboardInterrupt:
            raise
        except Exception as exc:
            code = max(code, report_failure(ctx, getattr(item, "path", item), exc))
    return code


def finish(code: int) -> None:
    """Exit with ``code`` (flushing stdout first)."""
    sys.stdout.flush()
    if code:
        raise click.exceptions.Exit(code)
