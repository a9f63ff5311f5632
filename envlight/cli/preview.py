"""``envlight preview``: render what a rig simulates beside the panorama-lit reference."""

from __future__ import annotations

from typing import Any

import click

from envlight.cli.options import info, input_options
from envlight.limits import MAX_PREVIEW_LIGHT_PIXELS, MAX_PREVIEW_PIXELS, MAX_PREVIEW_SIDE


@click.command()
@click.argument("panorama", type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), default="preview.png", show_default=True, help="PNG (or JPEG) to write.")
@click.option("--lights", "lights_json", type=click.Path(dir_okay=False), help="Render this lights.json instead of detecting the panorama's rig.")
@click.option("--rig", type=click.Choice(["adaptive", "full"]), default="adaptive", show_default=True, help="Rig to detect when --lights is not given.")
@click.option("--quality", type=click.Choice(["fast", "balanced", "best"]), default="balanced", show_default=True, help="Detection preset when --lights is not given (as envlight detect --quality).")
@click.option("--width", type=click.IntRange(16, MAX_PREVIEW_SIDE), default=640, show_default=True, help=f"Width of each half in pixels; width × height at most {MAX_PREVIEW_PIXELS}.")
@click.option("--height", type=click.IntRange(9, MAX_PREVIEW_SIDE), default=360, show_default=True, help="Height in pixels.")
@click.option("--fov", type=click.FloatRange(1, 170), default=50.0, show_default=True, help="Horizontal field of view in degrees.")
@input_options
@click.pass_context
def command(ctx: click.Context, panorama: str, output: str, lights_json: str | None, rig: str, quality: str, width: int, height: int, fov: float, **options: Any) -> None:
    """Render a diffuse and a mirror sphere on a shadow catcher inside PANORAMA: left lit by
    the rig (lights, shadows as its effects block decides, SH ambient, cubemap reflections),
    right by the full panorama (image-based reference). Pure numpy ray casting, no GPU."""
    from envlight import io
    from envlight.jobs import detect_job, detect_panorama, read_for_detect
    from envlight.jobs.sphere import place_sphere, read_sphere
    from envlight.preview import PreviewParams, render_preview

    if width * height > MAX_PREVIEW_PIXELS:
        raise click.BadParameter(f"{width}x{height} has {width * height} pixels per half, over {MAX_PREVIEW_PIXELS} (2048x1024)", param_hint="--width/--height")
    job = detect_job(options | {"rig": rig, "quality": quality, "images": False})
    if lights_json:  # no detection: the panorama only, a partial sphere placed in its canvas
        from envlight.errors import InputError
        from envlight.evaluate import rig_arrays
        from envlight.preview import rig_effects

        document = io.read_json(lights_json)
        try:
            rig_arrays(document)  # lights[].direction / irradiance and ambient.sh, finite
            rig_effects(document)
        except InputError as exc:
            raise click.BadParameter(f"{lights_json}: not a usable lights.json document ({exc})", param_hint="--lights") from None
        sphere = read_sphere(panorama, job.limits)[0].pixels
    else:  # detected from a full decode (detect may decode a wide JPEG reduced), rendered from every pixel
        loaded, metadata = read_for_detect(panorama, job, full_resolution=True)
        _, _, document = detect_panorama(loaded, job, metadata)
        sphere = loaded.pixels if metadata.crop is None else place_sphere(loaded.pixels, metadata.crop)[0]
    count = len(document.get("lights") or [])
    if count * width * height > MAX_PREVIEW_LIGHT_PIXELS:
        raise click.BadParameter(f"{count} lights at {width}x{height}: lights × pixels {count * width * height} is over "
                                 f"{MAX_PREVIEW_LIGHT_PIXELS}; give a smaller --width/--height", param_hint="--width/--height")
    preview = render_preview(document, sphere, PreviewParams(width=width, height=height, fov_deg=fov))
    io.write_image(output, preview.image)
    info(ctx, f"{panorama}: {len(document.get('lights', []))} lights -> {output}")
