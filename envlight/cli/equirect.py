"""``envlight equirect``: a cube map (any layout of ``envlight cubemap``) back to a panorama."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from envlight.cli.options import finish, info, run_many
from envlight.limits import MAX_EQUIRECT_WIDTH, MAX_MAX_PIXELS


def read_cube(path: str, layout: str, vcross_style: str | None, max_pixels: int) -> tuple[tuple[Any, ...], str, str]:
    """Read a cube map file (or the six ``<stem>_<face>`` files) → (faces, layout, input kind).

    ``layout='auto'`` takes the EXR's ``envlight:layout`` attribute, else ``faces`` for a
    ``*_px.*`` name, else the image's aspect ratio (4:3 hcross, 3:4 vcross, 6:1 strip).
    """
    from envlight import io
    from envlight.cubemap import FACES, detect_layout, split
    from envlight.errors import ImageShapeError, InputError

    source = Path(path)
    attributes: dict[str, Any] = {}
    if source.suffix.lower() == ".exr" and source.exists():
        attributes = io.read_exr_attributes(source)
    style = vcross_style or str(attributes.get("envlight:vcross_style", "rotated"))
    if layout == "auto":
        if "envlight:layout" in attributes:
            layout = str(attributes["envlight:layout"])
        elif source.stem.endswith("_px"):
            layout = "faces"
        else:
            width, height = io.read_image_size(source)
            layout = detect_layout(width, height)
    if layout == "faces":
        if not source.stem.endswith("_px"):
            raise InputError(f"{path}: layout 'faces' needs the +X file, named <stem>_px{source.suffix}")
        stem = source.stem[: -len("_px")]
        panoramas = [io.read_panorama(source.with_name(f"{stem}_{face}{source.suffix}"), allow_aspect=True, max_pixels=max_pixels) for face in FACES]
        faces = tuple(p.pixels for p in panoramas)
        if any(f.shape != faces[0].shape or f.shape[0] != f.shape[1] for f in faces):
            raise ImageShapeError(f"{path}: the six face files must be square and of one size")
        return faces, layout, panoramas[0].kind
    panorama = io.read_panorama(source, allow_aspect=True, max_pixels=max_pixels)
    try:
        faces = split(panorama.pixels, layout, vcross_style=style)
    except ImageShapeError as exc:
        raise ImageShapeError(f"{path}: {exc}") from None
    return faces, layout, panorama.kind


@click.command()
@click.argument("cubes", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Output panorama (one input). [default: <input stem>_equirect.<format> in the current folder]")
@click.option("--layout", type=click.Choice(["auto", "hcross", "vcross", "faces", "strip"]), default="auto", show_default=True, help="Input layout; auto reads the envlight:layout EXR attribute, a *_px name, or the aspect ratio.")
@click.option("--vcross-style", type=click.Choice(["rotated", "unrotated"]), help="vcross -Z cell style. [default: from the EXR header, else rotated]")
@click.option("--width", type=click.IntRange(2, MAX_EQUIRECT_WIDTH), help=f"Panorama width (even, at most {MAX_EQUIRECT_WIDTH}; height = width/2; width²/2 within --max-pixels). [default: 4 x face size, at most {MAX_EQUIRECT_WIDTH}]")
@click.option("--filter", "filter_", type=click.Choice(["bilinear", "nearest"]), default="bilinear", show_default=True)
@click.option("--dtype", type=click.Choice(["half", "float"]), default="float", show_default=True, help="EXR sample type.")
@click.option("--format", "fmt", type=click.Choice(["exr", "hdr", "png"]), help="exr, hdr or png (LDR input only). [default: from -o, else exr]")
@click.option("--max-pixels", type=click.IntRange(1, MAX_MAX_PIXELS), default=16384 * 8192, show_default=True, help="Refuse larger images (checked from the header).")
@click.pass_context
def command(ctx: click.Context, cubes: tuple[str, ...], output: str | None, layout: str, vcross_style: str | None, width: int | None, filter_: str, dtype: str, fmt: str | None, max_pixels: int) -> None:
    """Convert each cube map CUBE (hcross, vcross, strip or <stem>_px…) to an equirectangular panorama.

    Uses the conventions of ``envlight cubemap`` (docs/cubemap.md), so a round trip returns
    the original orientation.
    """
    from envlight.cli.cubemap import output_format, write_cube_images
    from envlight.cubemap import cube_to_equirect
    from envlight.errors import ParameterError

    if output is not None and len(cubes) > 1:
        raise click.BadParameter("-o names one file; give one CUBE with -o, or several without", param_hint="-o")
    if width is not None and width % 2:
        raise click.BadParameter(f"--width={width} must be even (height = width / 2)", param_hint="--width")
    try:
        formats = {path: output_format(output or f"{Path(path).stem}_equirect", fmt) for path in cubes}
    except ParameterError as exc:
        raise click.BadParameter(str(exc)) from None

    def work(path: str) -> None:
        faces, used, kind = read_cube(path, layout, vcross_style, max_pixels)
        size = width if width is not None else min(4 * faces[0].shape[0], MAX_EQUIRECT_WIDTH)
        if size * (size // 2) > max_pixels:
            raise ParameterError(f"{path}: a {size}x{size // 2} panorama has {size * (size // 2)} pixels, over --max-pixels={max_pixels} (give a smaller --width)")
        pano = cube_to_equirect(faces, width, filter=filter_)
        target = Path(output or f"{Path(path).stem.removesuffix('_px')}_equirect")
        stem = target.with_suffix("") if target.suffix.lower().lstrip(".") in ("exr", "hdr", "png") else target
        written = stem.with_name(f"{stem.name}.{formats[path]}")
        attributes = {"envlight:frame": "envlight-v1", "envlight:source_layout": used, "envlight:filter": filter_}
        write_cube_images([pano], [written], formats[path], dtype, attributes, kind)
        info(ctx, f"{path}: {used} -> {written} ({pano.shape[1]}x{pano.shape[0]})")

    finish(run_many(ctx, cubes, work))
