"""``envlight hdr``'s work: several frames (or one image) → one HDR EXR.

:class:`MergeWork` reads the frames (their exposure times from ``--exposure-times``,
``--ev`` or EXIF), merges them (:func:`envlight.hdr.merge_bracket`) or makes the thesis's
pseudo-HDR of one image (:func:`envlight.hdr.pseudo_hdr`), and writes the EXR and its mask
with :func:`envlight.io.write_merge`, the writer ``envlight run`` uses too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from envlight import io
from envlight.errors import ImageShapeError, InputError, ParameterError
from envlight.hdr import HDRResult, MergeParams, PseudoHDRParams, ev_times, merge_bracket, pseudo_hdr
from envlight.hdr import exposure_times as checked_exposure_times
from envlight.jobs.sphere import place_result, sphere_codes
from envlight.limits import MAX_EXPOSURE_TIME, MIN_EXPOSURE_TIME, InputLimits

if TYPE_CHECKING:
    from envlight.metadata import PanoCrop

PHYSICAL = f"[{MIN_EXPOSURE_TIME:g}, {MAX_EXPOSURE_TIME:g}] seconds"


def parse_number_list(text: str, option: str, *, fractions: bool) -> list[float]:
    """``"1/1000,1/250,0.0166"`` → floats; items are decimals or (``fractions``) ``a/b``,
    finite. Raises ParameterError naming ``option`` and the offending item."""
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
            example = "1/1000,1/250,1/60" if fractions else "-2,0,2"
            raise ParameterError(f"{option}: {item!r} is not {kind} (give comma-separated values, e.g. {example})") from None
        if not math.isfinite(value):
            raise ParameterError(f"{option}: {item!r} is not finite")
        values.append(value)
    return values


def frame_times(paths: tuple[str, ...], exposure_times: str | None, ev: str | None) -> tuple[list[float], str]:
    """Exposure time of every frame (seconds, within :data:`PHYSICAL`) and where it came
    from: ``exposure_times`` ("1/1000,1/250,…"), ``ev`` ("-2,0,2": 2^EV s) or each file's
    EXIF ExposureTime. Raises ParameterError naming the option."""
    if exposure_times is not None and ev is not None:
        raise ParameterError("--exposure-times/--ev: give either --exposure-times or --ev, not both")
    if ev is not None:
        evs = parse_number_list(ev, "--ev", fractions=False)
        if len(evs) != len(paths):
            raise ParameterError(f"--ev: {len(evs)} value(s) for {len(paths)} frame(s); give one EV per frame, in the order of the files")
        try:
            return [float(t) for t in ev_times(evs)], "--ev (2^EV s)"
        except ParameterError as exc:
            raise ParameterError(f"--ev: {exc}") from None
    if exposure_times is None:
        return _exif_times(paths), "EXIF ExposureTime"
    values = parse_number_list(exposure_times, "--exposure-times", fractions=True)
    try:  # the count and the physical range, as merge_bracket checks them
        return [float(t) for t in checked_exposure_times(values, len(paths))], "--exposure-times"
    except ParameterError as exc:
        raise ParameterError(f"--exposure-times: {exc}") from None


def _exif_times(paths: tuple[str, ...]) -> list[float]:
    """Every frame's EXIF ExposureTime (ParameterError if one is missing or unphysical)."""
    times, missing = [], []
    for path in paths:
        seconds = io.read_exposure_time(path)
        if seconds is None:
            missing.append(path)
        elif not MIN_EXPOSURE_TIME <= seconds <= MAX_EXPOSURE_TIME:
            raise ParameterError(f"--exposure-times: {path}: EXIF ExposureTime is {seconds!r}; exposure times must be within {PHYSICAL} (override with --exposure-times)")
        times.append(seconds if seconds is not None else 0.0)
    if missing:
        raise ParameterError(f"--exposure-times: no EXIF ExposureTime in {', '.join(missing)}; give --exposure-times 1/1000,1/250,... or --ev -2,0,2")
    return times


def ldr_codes(path: str, limits: InputLimits) -> tuple[np.ndarray, PanoCrop | None] | None:
    """The 8-bit codes ``(H, W, 3) uint8`` of an LDR image, as the pseudo-HDR takes them (a
    16-bit image rounded to 8 bits: the thesis works on 8-bit images), and the GPano crop of
    a partial photo sphere, whose expansion is then placed in its canvas
    (:func:`envlight.jobs.sphere.place_result`; None: a whole panorama); or None for an HDR
    file (EXR, Radiance, a float TIFF), which has no codes to expand."""
    if Path(path).suffix.lower() in io.HDR_SUFFIXES:
        return None
    raw, crop = sphere_codes(path, limits)  # once, straight from the decoder
    if raw.dtype == np.uint8:
        return np.ascontiguousarray(raw), crop
    if raw.dtype == np.uint16:  # 16-bit sRGB codes to 8 (the sRGB curve is the same at both depths)
        return np.rint(raw.astype(np.float32) / np.float32(257.0)).astype(np.uint8), crop
    return None  # a float image (a float TIFF) is read as HDR: no codes


def pseudo_hdr_of(path: str, params: PseudoHDRParams, limits: InputLimits) -> HDRResult | None:
    """The thesis's pseudo-HDR (:func:`envlight.hdr.pseudo_hdr`) of an LDR image's codes
    (:func:`ldr_codes`), a partial photo sphere's placed in its canvas after the expansion
    (:func:`envlight.jobs.sphere.place_result`); None for an HDR file. ``envlight hdr`` and
    ``envlight run``'s pseudo-HDR stage both make it here."""
    got = ldr_codes(path, limits)
    if got is None:
        return None
    codes, crop = got
    return place_result(pseudo_hdr(codes, params), crop)


def check_sizes(paths: tuple[str, ...]) -> None:
    """All frames share one size (read from the headers), else an error naming the files."""
    sizes = {path: io.read_image_size(path) for path in paths}
    first = paths[0]
    for path in paths[1:]:
        if sizes[path] != sizes[first]:
            (w0, h0), (w1, h1) = sizes[first], sizes[path]
            raise ImageShapeError(f"frames differ in size: {first} is {w0}x{h0} but {path} is {w1}x{h1}; a bracket's frames must share one size")


@dataclass(frozen=True)
class MergeWork:
    """One ``envlight hdr``: the pseudo-HDR of one LDR image (``params`` a
    :class:`PseudoHDRParams`) or the merge of a bracket's frames (a :class:`MergeParams`),
    with the exposure times of :func:`frame_times`; written as half floats with ``half``,
    with the clipped mask with ``mask``."""

    params: PseudoHDRParams | MergeParams
    exposure_times: str | None = None
    ev: str | None = None
    half: bool = False
    mask: bool = True
    limits: InputLimits = field(default_factory=InputLimits)

    def merge(self, inputs: tuple[str, ...]) -> tuple[HDRResult, str | None]:
        """The merge of ``inputs`` and where its exposure times came from (None: a
        pseudo-HDR's schedule)."""
        if isinstance(self.params, PseudoHDRParams):
            result = pseudo_hdr_of(inputs[0], self.params, self.limits)
            if result is None:
                raise InputError(f"{inputs[0]}: already HDR; the pseudo-HDR is made from an 8-bit LDR image")
            return result, None
        check_sizes(inputs)  # missing/unreadable files first, with the usual message
        times, source = frame_times(inputs, self.exposure_times, self.ev)
        frames = [io.read_ldr_frame(path, **self.limits.read_options()) for path in inputs]
        return merge_bracket(frames, times, self.params), source

    def __call__(self, inputs: tuple[str, ...], output: Path) -> tuple[HDRResult, dict[str, Any]]:
        """Merge ``inputs`` into ``output`` (and its mask); returns the result and its JSON
        summary (:meth:`HDRResult.summary` and what was written)."""
        result, source = self.merge(inputs)
        written = io.write_merge(output, result, inputs, times_source=source, half=self.half, mask=self.mask)
        return result, result.summary() | written
