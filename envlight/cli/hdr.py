"""``envlight hdr``: a real exposure bracket, or the thesis's pseudo-HDR of one image, to EXR."""

from __future__ import annotations

from pathlib import Path

import click

from envlight.cli.options import finish, info, input_options
from envlight.limits import MAX_BRACKET_FRAMES

MODES = ("auto", "pseudo", "bracket")


@click.command()
@click.argument("inputs", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Output EXR. [default: <first input's stem>_hdr.exr in the current folder]")
@click.option("--mode", type=click.Choice(MODES), default="auto", show_default=True, help="pseudo: thesis pseudo-HDR of one image; bracket: merge real exposures; auto: pseudo for one input without times, else bracket.")
@click.option("--exposure-times", help="Bracket: exposure time of each frame in seconds, comma-separated, in file order (1/1000,1/250,1/60 or 0.001,...). [default: EXIF ExposureTime]")
@click.option("--ev", help="Bracket: EV offset of each frame instead of times, comma-separated (--ev=-2,0,2; Δt = 2^EV s).")
@click.option("--response", type=click.Choice(["srgb", "calibrate"]), help="Camera response: the sRGB curve, or calibrated from the frames (Debevec & Malik 1997). [default: srgb for brackets, calibrate for pseudo]")
@click.option("--merge", "method", type=click.Choice(["debevec", "opencv"]), help="debevec: envlight's eq-6 merge (zero weight at clipped/black codes); opencv: cv2.createMergeDebevec. [default: debevec for brackets, opencv for pseudo]")
@click.option("--exposures", type=click.IntRange(1, 15), default=5, show_default=True, help="Pseudo: number of synthetic exposures (eq 4.2).")
@click.option("--stops", type=click.FloatRange(0, 8, min_open=True), default=2.0, show_default=True, help="Pseudo: EV between synthetic exposures.")
@click.option("--saturation", type=click.IntRange(128, 255), default=250, show_default=True, help="Codes at or above this count as clipped.")
@click.option("--align", is_flag=True, help="Bracket: align hand-held frames (median threshold bitmaps, cv2.createAlignMTB; translation, wraps in azimuth).")
@click.option("--half", is_flag=True, help="Write half floats (values above 65504 are clamped) instead of 32-bit floats.")
@click.option("--no-mask", is_flag=True, help="Do not write <out>_clipped.png (white = clipped in every frame).")
@click.option("--json", "json_out", type=click.Path(dir_okay=False, allow_dash=True), help="Write the merge summary as JSON here ('-' = stdout).")
@input_options
@click.pass_context
def command(ctx: click.Context, inputs: tuple[str, ...], output: str | None, mode: str, exposure_times: str | None, ev: str | None,
            response: str | None, method: str | None, exposures: int, stops: float, saturation: int, align: bool, half: bool,
            no_mask: bool, json_out: str | None, allow_aspect: bool, max_pixels: int) -> None:
    """Merge INPUTS into one HDR panorama (float EXR, radiance relative to 1 s exposure).

    Several 8-bit frames of one scene: a real exposure bracket merged by Debevec & Malik's
    method, times from EXIF or --exposure-times/--ev. One LDR image: the thesis's
    pseudo-HDR (§4.4), which cannot recover anything above the image's clip level (see
    docs/hdr.md). Pixels clipped in every frame get the saturated value divided by the
    shortest exposure and are marked white in <out>_clipped.png; `envlight detect` reads
    them back from the EXR header as saturated. The first input's photo-sphere metadata
    (GPano XMP, EXIF place and time) is copied into the EXR header, so detection on the
    merge finds the sun and compass directions as on the photos (docs/sun.md).
    """
    from envlight import io
    from envlight.errors import OutputError, ParameterError
    from envlight.hdr import MergeParams, PseudoHDRParams
    from envlight.jobs.merge import MergeWork
    from envlight.limits import InputLimits

    if mode == "auto":
        mode = "pseudo" if len(inputs) == 1 and exposure_times is None and ev is None else "bracket"
    if len(inputs) > MAX_BRACKET_FRAMES:
        raise click.BadParameter(f"{len(inputs)} inputs; a bracket has at most {MAX_BRACKET_FRAMES} frames", param_hint="INPUTS")
    if mode == "pseudo" and len(inputs) != 1:
        raise click.BadParameter(f"the pseudo-HDR is made from one image; got {len(inputs)} inputs", param_hint="--mode")
    if mode == "pseudo" and (exposure_times is not None or ev is not None or align):
        raise click.BadParameter("--exposure-times, --ev and --align apply to brackets, not to the pseudo-HDR", param_hint="--mode")
    out = Path(output) if output else Path(f"{Path(inputs[0]).stem}_hdr.exr")
    if out.suffix.lower() != ".exr":
        raise click.BadParameter(f"{out}: the output must be an .exr file", param_hint="--output")
    mask_path = io.merged.mask_path(out)
    for path in inputs:
        if Path(path).exists() and Path(path).resolve() in (out.resolve(), mask_path.resolve()):
            raise OutputError(f"{out}: would overwrite the input {path}")
    try:
        if mode == "pseudo":
            params: PseudoHDRParams | MergeParams = PseudoHDRParams(exposures=exposures, stops=stops, response=response or "calibrate",
                                                                    method=method or "opencv", saturation=saturation)
        else:
            params = MergeParams(response=response or "srgb", method=method or "debevec", saturation=saturation, align=align)
        result, summary = MergeWork(params, exposure_times, ev, half, not no_mask, InputLimits(allow_aspect, max_pixels))(inputs, out)
    except ParameterError as exc:
        raise click.BadParameter(str(exc)) from None
    if json_out == "-":
        click.echo(io.dumps_json(summary), nl=False)
    elif json_out:
        io.write_json(json_out, summary)
    for note in result.notes:
        info(ctx, f"envlight: note: {note}")
    info(ctx, f"{', '.join(inputs)}: {result.mode} ({len(result.exposure_times)} exposures, {result.method}, {result.response_kind} response) -> {out}; "
              f"{'clipped in the input' if result.mode == 'pseudo' else 'clipped in every frame'} {100 * result.clipped_fraction:.3g}%"
              + (f" (value {max(result.clipped_value):.4g})" if result.mode == "bracket" else "")
              + (f", mask -> {mask_path}" if not no_mask else ""))
    finish(0)
