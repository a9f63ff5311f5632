"""``envlight cubemap``: a panorama as a cube map (cross, strip or six faces)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from envlight.cli.options import batch_options, finish, info, input_options, run_many
from envlight.limits import MAX_FACE_SIZE

if TYPE_CHECKING:
    from envlight.jobs import CubemapWork

#: ``--format`` and ``--compression`` choices and default, as envlight.jobs.cube.FORMATS,
#: envlight.io.EXR_COMPRESSIONS and envlight.jobs.cube.EXR_COMPRESSION (which load numpy;
#: tests/test_jobs.py checks that the copies agree).
FORMATS = ("exr", "hdr", "png")
COMPRESSIONS = ("none", "rle", "zips", "zip", "piz")
EXR_COMPRESSION = "piz"

@click.command()
@click.argument("panoramas", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Output file (one input), e.g. cube.exr; 'faces' writes <stem>_px … <stem>_nz. [default: <input stem>_cube.<format> in the current folder]")
@click.option("--output-dir", type=click.Path(), help="Batch mode: PANORAMAS may be folders; each input gets OUTDIR/<stem>/cubemap.<format>, with -j, --summary, --skip-existing, --dask (docs/batch.md).")
@click.option("--layout", type=click.Choice(["hcross", "vcross", "faces", "strip"]), default="hcross", show_default=True, help="hcross 4N x 3N, vcross 3N x 4N, strip 6N x N (+X -X +Y -Y +Z -Z), or six files.")
@click.option("--face-size", type=click.IntRange(1, MAX_FACE_SIZE), help=f"Face edge N in texels, at most {MAX_FACE_SIZE}; the six faces' 6·N² texels count against --max-pixels. [default: panorama width / 4, at most {MAX_FACE_SIZE}]")
@click.option("--quality", type=click.Choice(["fast", "balanced", "best"]), default="balanced", show_default=True, help="Preset (docs/accuracy.md): fast = bilinear, half; balanced = area, half; best = area, float. --filter/--dtype override it.")
@click.option("--filter", "filter_", type=click.Choice(["area", "bilinear", "nearest"]), help="area: average over each texel's footprint (no aliasing); bilinear/nearest: point samples. [default: from --quality, area]")
@click.option("--dtype", type=click.Choice(["half", "float"]), help="EXR sample type. [default: from --quality, half]")
@click.option("--compression", type=click.Choice(COMPRESSIONS), default=EXR_COMPRESSION, show_default=True, help="EXR compression (all lossless).")
@click.option("--format", "fmt", type=click.Choice(FORMATS), help="exr, hdr (Radiance RGBE) or png (LDR input only, sRGB). [default: from -o, else exr]")
@click.option("--vcross-style", type=click.Choice(["rotated", "unrotated"]), default="rotated", show_default=True, help="vcross -Z cell: rotated 180° (Filament/cmft/CubeMapGen) or as is (Unity/DirectXTex).")
@input_options
@batch_options
@click.pass_context
def command(ctx: click.Context, panoramas: tuple[str, ...], output: str | None, output_dir: str | None, layout: str, face_size: int | None, quality: str, filter_: str | None, dtype: str | None, compression: str, fmt: str | None, vcross_style: str, allow_aspect: bool, max_pixels: int, **batch: Any) -> None:
    """Convert each equirectangular PANORAMA to a cube map (OpenGL/KTX faces; +Z = panorama centre).

    The EXR header records layout, face order, frame and filter (envlight:* attributes).
    Conventions and a labelled picture: docs/cubemap.md.
    """
    from envlight.errors import ParameterError
    from envlight.jobs import CubemapWork
    from envlight.jobs.cube import output_format
    from envlight.limits import InputLimits

    if output is not None and len(panoramas) > 1:
        raise click.BadParameter("-o names one file; give one PANORAMA with -o, or several without (or --output-dir)", param_hint="-o")
    if output is not None and output_dir is not None:
        raise click.BadParameter("give -o FILE (one input) or --output-dir DIR (a batch), not both", param_hint="--output-dir")
    try:
        job = CubemapWork.for_quality(quality, filter=filter_, dtype=dtype, face_size=face_size, layout=layout, vcross_style=vcross_style,
                                      fmt=fmt or "exr", compression=compression, limits=InputLimits(allow_aspect, max_pixels))
        formats = {path: output_format(output or f"{Path(path).stem}_cube", fmt) for path in panoramas}
    except ParameterError as exc:
        raise click.BadParameter(str(exc)) from None
    if output_dir is not None:
        finish(batch_cubemaps(ctx, panoramas, output_dir, job, batch))
        return
    used = [f"--{name.replace('_', '-')}" for name in ("jobs", "summary", "skip_existing", "dask", "pattern", "recursive")
            if batch.get(name) not in (None, False, 1)]
    if used:
        raise click.BadParameter(f"{', '.join(used)}: only with --output-dir DIR (batch mode)", param_hint="--output-dir")

    def work(path: str) -> None:
        written = dataclasses.replace(job, fmt=formats[path]).convert(path, output or f"{Path(path).stem}_cube")
        info(ctx, f"{path}: {layout} cube map -> {', '.join(map(str, written))}")

    finish(run_many(ctx, panoramas, work))


def batch_cubemaps(ctx: click.Context, panoramas: tuple[str, ...], output_dir: str, work: CubemapWork, options: dict[str, Any]) -> int:
    """Cube maps for files and folders into OUTDIR/<stem>/ through the batch driver."""
    from envlight.batch import discover
    from envlight.cli.batching import drive
    from envlight.io import check_output_dir

    check_output_dir(output_dir, panoramas)
    tasks = discover(panoramas, output_dir, pattern=options["pattern"], recursive=options["recursive"])  # never empty: a folder without images is itself a (failing) task

    def note(rec: dict[str, Any]) -> str:
        skipped = " (exists, skipped)" if rec["status"] == "skipped" else ""
        return f"{rec['path']}: {work.params.layout} cube map -> {rec['output']}{skipped}"

    _, code = drive(ctx, tasks, work, jobs=options["jobs"], dask=options["dask"], skip_existing=options["skip_existing"],
                    summary=options["summary"], label="cubemap: ", on_record=note)
    return code
