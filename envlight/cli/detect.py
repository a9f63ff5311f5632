"""``envlight detect``: find the light sources and ambient light of panoramas."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import click

from envlight.cli.options import batch_options, finish, input_options, output_dir_option
from envlight.limits import MAX_ANALYSIS_WIDTH, MAX_CONTRAST_GAIN, MAX_CONTRAST_OFFSET, MAX_LIGHTS, MAX_ROUNDS


def detect_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """The detection options (also ``envlight run``'s and ``preview``'s), as
    :func:`envlight.jobs.detect_job` reads them."""
    options = [
        click.option("--thesis", is_flag=True, help="Reproduce the thesis literally: encoded values, levels-read eq 4.2, one round, bbox size, eq 4.8 CCT."),
        click.option("--alpha", type=click.FloatRange(-MAX_CONTRAST_GAIN, MAX_CONTRAST_GAIN), help=f"Eq 4.2 contrast gain α, within ±{MAX_CONTRAST_GAIN:g}. [default: 1; thesis 7.2857 = levels 220-255]"),
        click.option("--beta", type=click.FloatRange(-MAX_CONTRAST_OFFSET, MAX_CONTRAST_OFFSET), help=f"Eq 4.2 contrast offset β, within ±{MAX_CONTRAST_OFFSET:g}. [default: 0; thesis -1602.86]"),
        click.option("--threshold", type=click.FloatRange(0, 1, min_open=True), help="Eq 4.4 threshold t (pixels > t·max). [default: 0.9]"),
        click.option("--grow", type=click.FloatRange(0, 1, min_open=True), help="Grow regions down to this fraction of the peak. [default: 0.9 LDR, 0.02 HDR]"),
        click.option("--rounds", type=click.IntRange(1, MAX_ROUNDS), help="Threshold rounds, each finding dimmer lights. [default: 4; thesis 1]"),
        click.option("--size-k", type=click.FloatRange(0, 1, min_open=True), help="Eq 4.5 k: largest light, as a fraction of the sphere/image. [default: 0.004]"),
        click.option("--size-measure", type=click.Choice(["solid_angle", "bbox"]), help="Eq 4.5 size measure. [default: solid_angle; thesis bbox]"),
        click.option("--large", type=click.Choice(["split", "ambient"]), help="Regions over --size-k: split into lights, or leave to the ambient SH. [default: split; thesis ambient]"),
        click.option("--max-lights", type=click.IntRange(0, MAX_LIGHTS), help="Keep at most N lights, by irradiance. [default: 8]"),
        click.option("--recover", type=click.Choice(["prior", "clip-gain", "none"]), help="LDR photos: estimate the energy clipped off suns, windows and lamps from what survives (prior), scale isolated lamps by a fixed gain (clip-gain, the former default), or keep the clipped measure (none). [default: prior; none with --thesis]"),
        click.option("--cct", "cct_method", type=click.Choice(["ohno2013", "thesis"]), help="CCT method. [default: ohno2013; thesis: eqs 4.7-4.8]"),
        click.option("--rig", type=click.Choice(["adaptive", "full"]), help="adaptive: only the lights and effects the scene calls for (docs/effects.md); full: every detected light (thesis). [default: adaptive; full with --thesis]"),
        click.option("--quality", type=click.Choice(["fast", "balanced", "best"]), default="balanced", show_default=True, help="Preset trading accuracy for time (docs/accuracy.md): fast = analysis at 512 px; balanced = analysis at 2048 px (both decode a large JPEG at reduced size, 1/2-1/8 in the DCT domain); best = full resolution, up to 16 lights, no light folded into the SH, threshold rounds down to 5 × the mean luminance — it decodes and analyses every pixel, so it needs far more memory and time (an 8K JPEG: ≈ 1.7 GB, 4.4 float32 copies of the image, against ≈ 0.25 GB). Explicit options override it."),
        click.option("--analysis-width", type=click.IntRange(8, MAX_ANALYSIS_WIDTH), help="Detect on the panorama area-downsampled to this width (full size if smaller). [default: from --quality: 512 / 2048 / full]"),
        click.option("--pseudo-hdr", is_flag=True, help="Thesis order (§4.4): turn an LDR input into its pseudo-HDR (envlight hdr) before detection and ambient; recovers nothing above the clip level (docs/hdr.md)."),
    ]
    for option in reversed(options):
        f = option(f)
    return f


def photo_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """Photo-sphere metadata overrides and the sun step (docs/sun.md)."""
    options = [
        click.option("--lat", type=click.FloatRange(-90, 90), help="Latitude in degrees (north +); overrides EXIF GPS."),
        click.option("--lon", type=click.FloatRange(-180, 360), help="Longitude in degrees (east +); overrides EXIF GPS."),
        click.option("--time", "capture_time", metavar="DATETIME", help="Capture time, ISO 8601 ('2024-06-21T18:30:00+02:00') or EXIF form; overrides EXIF."),
        click.option("--utc-offset", metavar="±HH:MM", help="UTC offset of a local capture time without one ('+02:00', '-7'); overrides EXIF OffsetTimeOriginal."),
        click.option("--heading", type=float, help="Compass heading (°, from north towards east) of the panorama centre; overrides GPano:PoseHeadingDegrees."),
        click.option("--yaw", type=float, default=0.0, show_default=True, help="Rotate the panorama by whole columns so the old azimuth YAW (degrees, in [-360, 360]) becomes the centre (the heading follows)."),
        click.option("--sun-tolerance", type=click.FloatRange(0, 180, min_open=True), help="Largest angle (°) between the predicted sun and a light labelled sun. [default: 10]"),
        click.option("--no-metadata", is_flag=True, help="Ignore the files' XMP/EXIF (overrides still apply)."),
    ]
    for option in reversed(options):
        f = option(f)
    return f


@click.command()
@click.argument("panoramas", nargs=-1, required=True, type=click.Path())
@output_dir_option
@click.option("--json", "json_out", type=click.Path(dir_okay=False, allow_dash=True), help="Also write the JSON here; '-' prints it to stdout (one line per input).")
@click.option("--keep-stages", is_flag=True, help="Also write every stage's artefact (luminance/contrast/normalised.exr, regions.json).")
@click.option("--no-images", is_flag=True, help="Skip mask.png and overlay.jpg.")
@detect_options
@photo_options
@input_options
@batch_options
@click.pass_context
def command(ctx: click.Context, panoramas: tuple[str, ...], output_dir: str, json_out: str | None, keep_stages: bool, no_images: bool, **options: Any) -> None:
    """Detect light sources and ambient light in each PANORAMA (JPEG/PNG/TIFF/EXR/HDR).

    Writes OUTDIR/<stem>/lights.json, mask.png and overlay.jpg per input. A failing input
    is reported on stderr and the others still run; the exit code is 0 only if all succeeded.
    A PANORAMA may be a folder (--glob, --recursive; sub-folders mirrored under OUTDIR);
    -j N runs N worker processes, --dask a cluster, with identical results (docs/batch.md).
    """
    from envlight.batch import discover
    from envlight.cli.batching import drive
    from envlight.errors import ParameterError
    from envlight.io import check_output_dir, dumps_json, write_json
    from envlight.jobs import DetectWork, detect_job

    try:
        job = detect_job(options | {"keep_stages": keep_stages, "images": not no_images})
    except ParameterError as exc:
        raise click.BadParameter(str(exc)) from None
    check_output_dir(output_dir, panoramas)
    if json_out and json_out != "-":
        check_output_dir(os.path.dirname(json_out) or ".", panoramas)
    tasks = discover(panoramas, output_dir, pattern=options["pattern"], recursive=options["recursive"])  # never empty: see batch.discover
    documents: dict[int, Any] = {}
    printed = [0]  # --json -: documents go to stdout in input order, whatever finishes first

    def note(rec: dict[str, Any]) -> str:
        documents[rec["index"]] = rec["document"]
        while json_out == "-" and printed[0] < len(tasks) and printed[0] in documents:
            if documents[printed[0]] is not None:
                click.echo(dumps_json(documents[printed[0]], compact=len(tasks) > 1), nl=False)
            printed[0] += 1
        skipped = " (exists, skipped)" if rec["status"] == "skipped" else ""
        return f"{rec['path']}: {rec['lights']} lights -> {rec['output']}{skipped}"

    records, code = drive(
        ctx, tasks, DetectWork(job), jobs=options["jobs"], dask=options["dask"], skip_existing=options["skip_existing"],
        summary=options["summary"], label="detect: ", on_record=note,
    )
    done = [documents[r["index"]] for r in records if documents.get(r["index"]) is not None]
    if json_out and json_out != "-" and done:
        write_json(json_out, done[0] if len(done) == 1 else done)
    finish(code)
