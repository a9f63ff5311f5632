"""The ``envlight`` command line: a thin click layer over the library.

One module per subcommand (``envlight/cli/<name>.py`` exposing ``command``), loaded only
when that command runs (or ``--help`` lists it), so ``envlight --help`` stays fast.
Errors become one line on stderr and an exit code (see :mod:`envlight.errors`);
``-v`` adds the traceback.
"""

from __future__ import annotations

import importlib
import os
import sys

import click

from envlight import __version__

#: subcommand name -> module defining ``command``.
COMMANDS = {
    "cubemap": "envlight.cli.cubemap",
    "detect": "envlight.cli.detect",
    "equirect": "envlight.cli.equirect",
    "export": "envlight.cli.export",
    "hdr": "envlight.cli.hdr",
    "eval": "envlight.cli.eval",
    "preview": "envlight.cli.preview",
    "run": "envlight.cli.run",
}


#: subcommand name -> the first sentence of its help, for ``envlight --help``'s command list
#: (which then imports no command module; tests check these against the commands' own help).
SUMMARIES = {
    "cubemap": "Convert each equirectangular PANORAMA to a cube map (OpenGL/KTX faces; +Z = panorama centre).",
    "detect": "Detect light sources and ambient light in each PANORAMA (JPEG/PNG/TIFF/EXR/HDR).",
    "equirect": "Convert each cube map CUBE (hcross, vcross, strip or <stem>_px…) to an equirectangular panorama.",
    "eval": "Score RIG (a lights.json from detect) against --truth: diffuse irradiance relative RMSE (scale-invariant and plain), shadow matte MAE of a sphere on a floor, key-light angle.",
    "export": "Convert the lighting rig RIG (an ``envlight detect`` lights.json) for an engine.",
    "hdr": "Merge INPUTS into one HDR panorama (float EXR, radiance relative to 1 s exposure).",
    "preview": "Render a diffuse and a mirror sphere on a shadow catcher inside PANORAMA: left lit by the rig (lights, shadows as its effects block decides, SH ambient, cubemap reflections), right by the full panorama (image-based reference).",
    "run": "Run every stage on each PANORAMA into OUTDIR/<stem>/ with a manifest.json.",
}


class LazyGroup(click.Group):
    """A group whose subcommands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command list as click writes it from the commands, but from :data:`SUMMARIES`:
        importing the eight command modules was half of ``envlight --help``'s own time."""
        limit = formatter.width - 6 - max(len(name) for name in COMMANDS)
        rows = [(name, click.Command(name, help=SUMMARIES[name]).get_short_help_str(limit)) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        return importlib.import_module(COMMANDS[name]).command


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, "--version", prog_name="envlight")
@click.option("-v", "--verbose", is_flag=True, help="Show tracebacks and debug messages on stderr.")
@click.option("-q", "--quiet", is_flag=True, help="Only errors on stderr.")
@click.pass_context
def cli(ctx: click.Context, verbose: bool, quiet: bool) -> None:
    """Turn 360° equirectangular panoramas into lighting rigs for AR and 3D rendering.

    Data goes to stdout or to files; messages and progress go to stderr.
    Exit codes: 0 success, 1 an input failed, 2 usage error, 3 an output could not be
    written, 4 internal error.
    """
    ctx.ensure_object(dict)
    ctx.obj["verbose"] = verbose
    ctx.obj["quiet"] = quiet


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: run the CLI and map every failure to an exit code."""
    # One BLAS thread unless the user says otherwise (read when numpy loads, which is after
    # this): envlight's matrix products are small, and OpenBLAS's spinning worker threads
    # took the second core from OpenCV's threads and the decode (docs/performance.md).
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    args = sys.argv[1:] if argv is None else argv
    verbose = any(a in ("-v", "--verbose") for a in args)
    if argv is None:  # the process is envlight's own (console script, python -m envlight)
        _quiet_threads(verbose)
    try:
        # standalone_mode=False makes click *return* the code of a click.exceptions.Exit
        # raised inside a command (e.g. by options.finish) instead of raising it.
        returned = cli.main(args=args, prog_name="envlight", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.Abort:
        click.echo("envlight: aborted", err=True)
        sys.exit(130)
    except Exception as exc:  # an input or parameter problem, or a bug: one line unless -v
        sys.exit(_report(exc, verbose))
    sys.exit(returned if isinstance(returned, int) and not isinstance(returned, bool) else 0)


def _quiet_threads(verbose: bool) -> None:
    """Without ``-v``, an exception that ends a background thread prints nothing: such
    threads only get work ahead (maps, imports), and whoever needs their result re-raises
    the failure in one line (e.g. ``cubemap --face-size`` past memory). With ``-v`` the
    traceback is printed as usual."""
    import threading

    if not verbose:
        threading.excepthook = lambda args: None


def _report(exc: BaseException, verbose: bool, *, path: object = None) -> int:
    """Print one failure on stderr (:func:`envlight.errors.describe_failure`; the traceback
    first with ``-v``) and return its exit code."""
    import traceback

    from envlight.errors import describe_failure

    if verbose:
        traceback.print_exception(exc)
    message, code, internal = describe_failure(exc, path)
    click.echo(failure_line(message, internal), err=True)
    return code


def failure_line(message: str, internal: bool) -> str:
    """The stderr line of a failure (:func:`envlight.errors.describe_failure`'s message)."""
    return f"envlight: {'internal error' if internal else 'error'}: {message}"


def report_failure(ctx: click.Context, path: object, exc: BaseException) -> int:
    """Report one failed input on stderr (one line; traceback with -v); return its exit code."""
    return _report(exc, bool((ctx.find_root().obj or {}).get("verbose")), path=path)
