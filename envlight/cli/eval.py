"""``envlight eval``: score a lighting rig against a ground-truth HDR panorama."""

from __future__ import annotations

from typing import Any

import click

from envlight.cli.options import input_options
from envlight.limits import MAX_EVAL_NORMALS, MAX_TRUTH_WIDTH


@click.command()
@click.argument("rig", type=click.Path(dir_okay=False))
@click.option("--truth", required=True, type=click.Path(dir_okay=False), help="Ground-truth HDR panorama of the same scene (EXR/HDR; LDR is linearised).")
@click.option("--normals", type=click.IntRange(400, MAX_EVAL_NORMALS), default=1000, show_default=True, help="Fibonacci normals for the diffuse irradiance comparison.")
@click.option("--truth-width", type=click.IntRange(16, MAX_TRUTH_WIDTH), default=256, show_default=True, help="Integrate the truth area-downsampled to this width.")
@click.option("--key-share", type=click.FloatRange(0, 1), default=0.25, show_default=True, help="Minimum share of the irradiance facing it for the truth's brightest compact source to count as its key light.")
@click.option("--json", "json_out", type=click.Path(dir_okay=False, allow_dash=True), default="-", show_default=True, help="Where to write the JSON ('-' = stdout).")
@input_options
@click.pass_context
def command(ctx: click.Context, rig: str, truth: str, normals: int, truth_width: int, key_share: float, json_out: str, allow_aspect: bool, max_pixels: int) -> None:
    """Score RIG (a lights.json from detect) against --truth: diffuse irradiance relative
    RMSE (scale-invariant and plain), shadow matte MAE of a sphere on a floor, key-light
    angle. JSON to stdout (or --json FILE), a one-line summary to stderr."""
    from envlight import io
    from envlight.errors import InputError
    from envlight.evaluate import EvalParams, evaluate_rig, rig_arrays

    params = EvalParams(normals=normals, truth_width=truth_width, key_share=key_share)
    document = io.read_json(rig)
    try:
        rig_arrays(document)
    except InputError as exc:
        raise InputError(f"{rig}: {exc}") from None
    panorama = io.read_panorama(truth, allow_aspect=allow_aspect, max_pixels=max_pixels)
    result = evaluate_rig(document, panorama.pixels, params)
    out: dict[str, Any] = {"rig": str(rig), "truth_path": str(truth)} | result.to_dict()
    out["truth"] |= {"nonfinite_pixels": panorama.nonfinite_pixels, "negative_pixels": panorama.negative_pixels}
    if json_out == "-":
        click.echo(io.dumps_json(out), nl=False)
    else:
        io.write_json(json_out, out)
    if not (ctx.find_root().obj or {}).get("quiet"):
        click.echo(f"{rig}: {result.summary()}", err=True)
