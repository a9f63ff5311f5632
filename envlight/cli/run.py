"""``envlight run``: the whole pipeline, as the thesis chains it, into one folder."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import click

from envlight.cli.detect import detect_options
from envlight.cli.options import finish, info, input_options, output_dir_option, run_many

if TYPE_CHECKING:
    from envlight.batch import Task


@click.command()
@click.argument("panoramas", nargs=-1, required=True, type=click.Path())
@output_dir_option
@click.option("--keep-stages", is_flag=True, help="Also write every detection stage's artefact.")
@detect_options
@input_options
@click.pass_context
def command(ctx: click.Context, panoramas: tuple[str, ...], output_dir: str, keep_stages: bool, **options: Any) -> None:
    """Run every stage on each PANORAMA into OUTDIR/<stem>/ with a manifest.json.

    Stages, in the thesis's order: detect (lights.json, mask.png, overlay.jpg), pseudo_hdr
    (hdr.exr, for LDR input), cubemap (cubemap.exr, an hcross of hdr.exr or the input).

    The manifest lists each artefact with its stage, parameters and the input's SHA-256;
    a stage whose input and parameters are unchanged is not recomputed. A PANORAMA may be
    a folder: its image files are taken, each into its own OUTDIR/<stem>/.
    """
    from envlight.batch import discover
    from envlight.errors import ParameterError
    from envlight.io import check_output_dir
    from envlight.jobs import RunWork, detect_job

    try:
        work = RunWork(detect_job(options | {"keep_stages": keep_stages}))
    except ParameterError as exc:
        raise click.BadParameter(str(exc)) from None
    check_output_dir(output_dir, panoramas)
    tasks = discover(panoramas, output_dir)

    def run_one(task: Task) -> None:
        _, ran = work(task.path, task.folder)
        info(ctx, f"{task.path}: ran {', '.join(ran) if ran else 'nothing (up to date)'}")

    finish(run_many(ctx, tasks, run_one))
