"""``envlight hdr``: a real exposure bracket, or the thesis's pseudo-HDR of one image, to EXR."""

from __future__ import annotations

from pathlib import Path

import click

from envlight.cli.options import finish, info, input_options
from envlight.limits import MAX_BRACKET_FRAMES, MAX_EXPOSURE_TIME, MIN_EXPOSURE_TIME

MODES = ("auto", "pseudo", "bracket")
PHYSICAL = f"[{MIN_EXPOSURE_TIME:g}, {MAX_EXPOSURE_TIME:g}] seconds"


def parse_number_list(text: str, option: str, *, fractions: bool) -> list[float]:
    """``"1/1000,1/250,0.0166"`` → floats; items are decimals or (``fractions``) ``a/b``.

    Raises :class:`click.BadParameter` naming the option and the offending item.
    """
    values = []
    for raw in text.split(","):
        item = raw.strip()
        try:
            if fractions and "/" in item:
                numerator, denominator = item.split("/", 1)
                value = float(numerator) / float(denominator)
            else:
                value = float(item)
        except (ValueError, ZeroDivisionError):
            kind = "a number or a fraction like 1/250" if fractions else "a number"
            raise click.BadParameter(f"{item!r} is not {kind} (give comma-separated values, e.g. {'1/1000,1/250,1/60' if fractions else '-2,0,2'})", param_hint=option) from None
        if value != value or value in (float("inf"), float("-inf")):
            raise click.BadParameter(f"{item!r} is not finite", param_hint=option)
        values.append(value)
    return values


def frame_times(paths: tuple[str, ...], exposure_times: str | None, ev: str | None) -> tuple[list[float], str]:
    """Exposure time of every frame (seconds) and where it came from."""
    from envlight.errors import ParameterError
    from envlight.hdr import ev_times
    from envlight.io import read_exposure_time

    if exposure_times is not None and ev is not None:
        raise click.BadParameter("give either --exposure-times or --ev, not both", param_hint="--exposure-times/--ev")
    if exposure_times is not None:
        times = parse_number_list(exposure_times, "--exposure-times", fractions=True)
        source, option = "--exposure-times", "--exposure-times"
    elif ev is not None:
        evs = parse_number_list(ev, "--ev", fractions=False)
        if len(evs) != len(paths):
            raise click.BadParameter(f"{len(evs)} value(s) for {len(paths)} frame(s); give one EV per frame, in the order of the files", param_hint="--ev")
        try:
            return [float(t) for t in ev_times(evs)], "--ev (2^EV s)"
        except ParameterError as exc:
            raise click.BadParameter(str(exc), param_hint="--ev") from None
    else:
        times = []
        missing = []
        for path in paths:
            seconds = read_exposure_time(path)
            if seconds is None:
                missing.append(path)
            elif not MIN_EXPOSURE_TIME <= seconds <= MAX_EXPOSURE_TIME:
                raise click.BadParameter(f"{path}: EXIF ExposureTime is {seconds!r}; exposure times must be within {PHYSICAL} (override with --exposure-times)", param_hint="--exposure-times")
            times.append(seconds if seconds is not None else 0.0)
        if missing:
            listed = ", ".join(missing)
            raise click.BadParameter(f"no EXIF ExposureTime in {listed}; give --exposure-times 1/1000,1/250,... or --ev -2,0,2", param_hint="--exposure-times")
        return times, "EXIF ExposureTime"
    if len(times) != len(paths):
        raise click.BadParameter(f"{len(times)} value(s) for {len(paths)} frame(s); give one time per frame, in the order of the files", param_hint=option)
    for item, value in zip(exposure_times.split(","), times):
        if not MIN_EXPOSURE_TIME <= value <= MAX_EXPOSURE_TIME:
            raise click.BadParameter(f"{item.strip()!r} = {value:g} s; exposure times must be within {PHYSICAL}", param_hint=option)
    return times, source


def check_sizes(paths: tuple[str, ...]) -> None:
    """All frames share one size (read from the headers), else an error naming the files."""
    from envlight.errors import ImageShapeError
    from envlight.io import read_image_size

    sizes = {path: read_image_size(path) for path in paths}
    first = paths[0]
    for path in paths[1:]:
        if sizes[path] != sizes[first]:
            (w0, h0), (w1, h1) = sizes[first], sizes[path]
            raise ImageShapeError(f"frames differ in size: {first} is {w0}x{h0} but {path} is {w1}x{h1}; a bracket's frames must share one size")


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
    from envlight.errors import ImageShapeError, InputError, OutputError, ParameterError
    from envlight.hdr import MergeParams, PseudoHDRParams, merge_bracket, panorama_codes, pseudo_hdr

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
    source: str | None = None  # a pseudo-HDR's times are its schedule's
    try:
        if mode == "pseudo":
            if Path(inputs[0]).suffix.lower() in io.HDR_SUFFIXES:
                raise InputError(f"{inputs[0]}: already HDR; the pseudo-HDR is made from an 8-bit LDR image")
            params: PseudoHDRParams | MergeParams = PseudoHDRParams(exposures=exposures, stops=stops, response=response or "calibrate",
                                          method=method or "opencv", saturation=saturation)
            try:  # the codes straight from the decoder (no float copy of the image)
                codes = io.read_ldr_frame(inputs[0], allow_aspect=allow_aspect, max_pixels=max_pixels)
            except ImageShapeError:  # a 16-bit image is rounded to 8 bits (the thesis works on 8-bit images)
                codes = panorama_codes(io.read_panorama(inputs[0], allow_aspect=allow_aspect, max_pixels=max_pixels))
            result = pseudo_hdr(codes, params)
        else:
            params = MergeParams(response=response or "srgb", method=method or "debevec", saturation=saturation, align=align)
            for path in inputs:
                io.read_image_size(path)  # missing/unreadable files first, with the usual message
            check_sizes(inputs)
            times, source = frame_times(inputs, exposure_times, ev)
            frames = [io.read_ldr_frame(path, allow_aspect=allow_aspect, max_pixels=max_pixels) for path in inputs]
            result = merge_bracket(frames, times, params)
    except ParameterError as exc:
        raise click.BadParameter(str(exc)) from None
    written = io.write_merge(out, result, inputs, times_source=source, half=half, mask=not no_mask)
    summary = result.summary() | written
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
