"""``envlight equirect``: a cube map (any layout of ``envlight cubemap``) back to a panorama."""

from __future__ import annotations

from pathlib import Path

import click

from envlight import DEFAULT_MAX_PIXELS
from envlight.cli.cubemap import FORMATS
from envlight.cli.options import finish, info, run_many
from envlight.limits import MAX_EQUIRECT_WIDTH, MAX_MAX_PIXELS


@click.command()
@click.argument("cubes", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Output panorama (one input). [default: <input stem>_equirect.<format> in the current folder]")
@click.option("--layout", type=click.Choice(["auto", "hcross", "vcross", "faces", "strip"]), default="auto", show_default=True, help="Input layout; auto reads the envlight:layout EXR attribute, a *_px name, or the aspect ratio.")
@click.option("--vcross-style", type=click.Choice(["rotated", "unrotated"]), help="vcross -Z cell style. [default: from the EXR header, else rotated]")
@click.option("--width", type=click.IntRange(2, MAX_EQUIRECT_WIDTH), help=f"Panorama width (even, at most {MAX_EQUIRECT_WIDTH}; height = width/2; width²/2 within --max-pixels). [default: 4 x face size, at most {MAX_EQUIRECT_WIDTH}]")
@click.option("--filter", "filter_", type=click.Choice(["bilinear", "nearest"]), default="bilinear", show_default=True)
@click.option("--dtype", type=click.Choice(["half", "float"]), default="float", show_default=True, help="EXR sample type.")
@click.option("--format", "fmt", type=click.Choice(FORMATS), help="exr, hdr or png (LDR input only). [default: from -o, else exr]")
@click.option("--max-pixels", type=click.IntRange(1, MAX_MAX_PIXELS), default=DEFAULT_MAX_PIXELS, show_default=True, help="Refuse larger images (checked from the header).")
@click.pass_context
def command(ctx: click.Context, cubes: tuple[str, ...], output: str | None, layout: str, vcross_style: str | None, width: int | None, filter_: str, dtype: str, fmt: str | None, max_pixels: int) -> None:
    """Convert each cube map CUBE (hcross, vcross, strip or <stem>_px…) to an equirectangular panorama.

    Uses the conventions of ``envlight cubemap`` (docs/cubemap.md), so a round trip returns
    the original orientation.
    """
    from envlight.errors import ParameterError
    from envlight.jobs.cube import EquirectWork, output_format

    if output is not None and len(cubes) > 1:
        raise click.BadParameter("-o names one file; give one CUBE with -o, or several without", param_hint="-o")
    if width is not None and width % 2:
        raise click.BadParameter(f"--width={width} must be even (height = width / 2)", param_hint="--width")
    try:
        formats = {path: output_format(output or f"{Path(path).stem}_equirect", fmt) for path in cubes}
    except ParameterError as exc:
        raise click.BadParameter(str(exc)) from None
    job = EquirectWork(layout, vcross_style, width, filter_, dtype, max_pixels)

    def work(path: str) -> None:
        written, used, (w, h) = job.convert(path, output or f"{Path(path).stem.removesuffix('_px')}_equirect", formats[path])
        info(ctx, f"{path}: {used} -> {written} ({w}x{h})")

    finish(run_many(ctx, cubes, work))
