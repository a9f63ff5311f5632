"""envlight's exceptions: one root, specific subclasses, each with its CLI exit code.

Exit codes (documented in docs/cli.md):

====  ==========================================================================
0     every input succeeded
1     at least one input could not be read or is not a valid panorama (InputError)
2     bad command line or parameter value (click usage error, ParameterError)
3     an artefact could not be written (OutputError)
4     internal error (a bug: please report it with the ``-v`` traceback)
====  ==========================================================================

Library errors also subclass the matching stdlib type (as rasterio's
``RasterioIOError(RasterioError, OSError)``), so ``except OSError`` still works.
"""

from __future__ import annotations


class EnvlightError(Exception):
    """Root of every error envlight raises on purpose."""

    exit_code = 1


class InputError(EnvlightError, OSError):
    """An input file is missing, unreadable, truncated or of an unsupported kind."""

    exit_code = 1


class ImageShapeError(InputError):
    """The image decodes but is not a usable panorama (aspect, channels, size)."""


class ParameterError(EnvlightError, ValueError):
    """A parameter has a value outside its allowed set or range."""

    exit_code = 2


class OutputError(EnvlightError, OSError):
    """An artefact could not be written (unwritable directory, output inside input...)."""

    exit_code = 3


INTERNAL_ERROR_EXIT_CODE = 4


def describe_failure(exc: BaseException, path: object = None) -> tuple[str, int, bool]:
    """How a failure is reported: ``(one-line message, exit code, internal?)``.

    The message is the exception's text on one line, prefixed by ``path`` unless it already
    names it. An :class:`EnvlightError` exits with its ``exit_code``; a MemoryError with 1
    (the input was too large for this machine); anything else is a bug: exit code
    :data:`INTERNAL_ERROR_EXIT_CODE`, the message prefixed by the exception's type. The
    command line prints ``envlight: error: MESSAGE`` (``internal error:`` for a bug); a
    batch's summary records the same message and code.
    """
    message = " ".join(str(exc).split()) or type(exc).__name__
    if path is not None and str(path) not in message:
        message = f"{path}: {message}"
    if isinstance(exc, EnvlightError):
        return message, exc.exit_code, False
    if isinstance(exc, MemoryError):
        return message, 1, False
    return f"{type(exc).__name__}: {message}", INTERNAL_ERROR_EXIT_CODE, True


def check_choice(name: str, value: str, allowed: object) -> str:
    """Return ``value`` if it is one of ``allowed`` (an iterable of str), else raise.

    The message names the parameter and lists the allowed values, e.g.
    ``method='foo' is not one of 'ohno2013', 'thesis'``.
    """
    allowed_list = sorted(allowed)  # type: ignore[call-overload]
    if value not in allowed_list:
        listed = ", ".join(repr(a) for a in allowed_list)
        raise ParameterError(f"{name}={value!r} is not one of {listed}")
    return value


def check_range(
    name: str, value: float, low: float | None = None, high: float | None = None, *, open_low: bool = False
) -> float:
    """Return ``value`` if it is finite and within [low, high] (``(low, high]`` if open_low)."""
    import math

    ok = isinstance(value, (int, float)) and math.isfinite(value)
    if ok and low is not None:
        ok = value > low if open_low else value >= low
    if ok and high is not None:
        ok = value <= high
    if not ok:
        lo = "-inf" if low is None else repr(low)
        hi = "inf" if high is None else repr(high)
        bracket = "(" if open_low else "["
        raise ParameterError(f"{name}={value!r} must be a finite number in {bracket}{lo}, {hi}]")
    return value
