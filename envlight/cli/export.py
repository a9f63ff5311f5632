"""``envlight export``: a rig (lights.json) as a glTF / three.js / Unity / Blender / ARCore file."""

from __future__ import annotations

from pathlib import Path

import click

from envlight.cli.options import info
from envlight.limits import MAX_EXPORT_SCALE

TARGETS = ("gltf", "threejs", "unity", "blender", "arcore")


@click.command()
@click.argument("rig", type=click.Path(dir_okay=False))
@click.option("--to", "target", type=click.Choice(TARGETS), required=True, help="Target engine/format (see docs/exports.md).")
@click.option("-o", "--output", type=click.Path(dir_okay=False, allow_dash=True), help="Output file; '-' prints to stdout. [default: beside RIG, lights.gltf, lights.threejs.json, ...]")
@click.option("--scale", type=click.FloatRange(0, MAX_EXPORT_SCALE, min_open=True), default=1.0, show_default=True, help=f"Multiply every radiometric value (a calibration to nits, or an exposure); at most {MAX_EXPORT_SCALE:g}.")
@click.option("--intensity", type=click.Choice(["photometric", "rgb"]), help="Light intensity: luminance of the irradiance (lux for nits input) or its largest component. [default: photometric for gltf/blender, rgb otherwise]")
@click.option("--panorama", type=click.Path(dir_okay=False), help="Panorama the three.js page / Blender world loads. [default: the rig's input path]")
@click.pass_context
def command(ctx: click.Context, rig: str, target: str, output: str | None, scale: float, intensity: str | None, panorama: str | None) -> None:
    """Convert the lighting rig RIG (an ``envlight detect`` lights.json) for an engine.

    Each target gets its own frame (lights line up with the same panorama shown by the
    engine's own equirectangular mapping) and SH layout; see docs/exports.md.
    """
    from envlight.errors import InputError, ParameterError
    from envlight.export import EXPORTERS, ExportParams, export_text
    from envlight.io import read_json, write_bytes

    try:
        params = ExportParams(scale=scale, intensity=intensity, panorama=panorama)
    except ParameterError as exc:
        raise click.BadParameter(str(exc)) from None
    document = read_json(rig)
    try:
        text = export_text(document, target, params)
    except InputError as exc:
        raise InputError(f"{rig}: {exc}") from None
    if output == "-":
        click.echo(text, nl=False)
        return
    path = Path(output) if output else Path(rig).with_name(Path(rig).stem + EXPORTERS[target].suffix)
    write_bytes(path, text.encode("utf-8"))
    info(ctx, f"{rig}: {len(document.get('lights') or [])} lights -> {path} ({target})")
