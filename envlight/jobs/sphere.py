"""Photo spheres as whole spheres.

A phone's photo sphere that did not cover every direction is stored as a crop of its full
equirect canvas, the crop described by GPano XMP (docs/sun.md). ``detect`` places it in its
canvas itself, with a mask of the unknown part (:func:`envlight.jobs.photo.detect_photo`);
the commands that resample or expand the whole sphere — ``cubemap``, ``hdr``'s pseudo-HDR,
``preview`` and ``run``'s later stages — read it with :func:`read_sphere` /
:func:`sphere_codes`: the crop in its canvas, the part the phone did not see black (zero
radiance), so a cube map's faces and directions are the sphere's, not the crop stretched to
2:1.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from envlight import io
from envlight.limits import InputLimits

if TYPE_CHECKING:
    from envlight.metadata import PanoCrop, PhotoMetadata


def sphere_metadata(path: str | Path, limits: InputLimits) -> PhotoMetadata:
    """The photo-sphere metadata of ``path``: parsed (:func:`envlight.metadata.parse_metadata`),
    its GPano crop dropped when the declared canvas is over ``limits.max_pixels``
    (:func:`~envlight.metadata.bound_canvas`) or is not the stored image's shape
    (:func:`~envlight.metadata.crop_for_image`), each with a warning in ``warnings``."""
    from envlight.metadata import bound_canvas, crop_for_image, parse_metadata

    raw = io.read_photo_metadata(path)
    metadata = bound_canvas(parse_metadata(raw.xmp, raw.exif, raw.gps, raw.problems), limits.max_pixels)
    if metadata.crop is None or metadata.crop.is_full:
        return metadata
    return crop_for_image(metadata, *io.read_image_size(path))


def sphere_crop(path: str | Path, limits: InputLimits) -> PanoCrop | None:
    """The GPano crop :func:`read_sphere` places ``path`` by (None: a whole panorama)."""
    crop = sphere_metadata(path, limits).crop
    return None if crop is None or crop.is_full else crop


def place_sphere(pixels: np.ndarray, crop: PanoCrop) -> np.ndarray:
    """``pixels`` ``(h, w, C)`` (any channels) in the full canvas of ``crop``, unknown pixels 0
    (:func:`envlight.metadata.place_in_canvas`), the canvas capped as detection caps it
    (:func:`envlight.jobs.photo.canvas_width`: a tiny crop in a huge declared canvas does not
    cost the canvas)."""
    from envlight.jobs.photo import canvas_width
    from envlight.metadata import place_in_canvas

    canvas, _ = place_in_canvas(pixels, crop, analysis_width=canvas_width(crop, pixels.shape[:2], None))
    return canvas


def read_sphere(path: str | Path, limits: InputLimits = InputLimits()) -> tuple[io.Panorama, PanoCrop | None]:
    """:func:`envlight.io.read_panorama` of ``path``; a partial photo sphere (its GPano crop,
    :func:`sphere_crop`) is accepted whatever its aspect and placed in its canvas
    (:func:`place_sphere`). Returns the panorama and the crop it was placed by (None: read as
    it is)."""
    crop = sphere_crop(path, limits)
    if crop is None:
        return io.read_panorama(path, **limits.read_options()), None
    panorama = io.read_panorama(path, **(limits.read_options() | {"allow_aspect": True}))
    return dataclasses.replace(panorama, pixels=np.ascontiguousarray(place_sphere(panorama.pixels, crop)), clipped=None,
                               source_size=(panorama.width, panorama.height), reduce=1), crop


def sphere_codes(path: str | Path, limits: InputLimits) -> np.ndarray | None:
    """The decoder's 8-bit-or-16-bit codes of an LDR image (:func:`envlight.io.read_codes`),
    a partial photo sphere's placed in its canvas (:func:`place_sphere`, unknown codes 0)."""
    crop = sphere_crop(path, limits)
    raw = io.read_codes(path, **(limits.read_options() | ({"allow_aspect": True} if crop is not None else {})))
    if crop is None or raw.dtype not in (np.uint8, np.uint16):
        return raw
    return np.rint(place_sphere(raw.astype(np.float32), crop)).astype(raw.dtype)
