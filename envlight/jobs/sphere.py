"""Photo spheres as whole spheres.

A phone's photo sphere that did not cover every direction is stored as a crop of its full
equirect canvas, the crop described by GPano XMP (docs/sun.md). ``detect`` places it in its
canvas with a mask of the unknown part (:func:`envlight.jobs.photo.detect_photo`, by
:func:`place_sphere`); the commands that resample or expand the whole sphere place it too,
the part the phone did not see black (zero radiance), so that a cube map's faces and
directions are the sphere's, not the crop stretched to 2:1: ``cubemap`` and ``run``'s cube
map (:func:`read_sphere`), ``hdr``'s pseudo-HDR and ``run``'s (the crop's codes expanded,
then placed: :func:`sphere_codes`, :func:`place_result`), ``preview`` (:func:`place_sphere`;
with ``--lights``, :func:`read_sphere`).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from envlight import io
from envlight.errors import ImageShapeError
from envlight.io.merged import PLACED_ATTRIBUTE
from envlight.jobs.options import DEFAULT_ANALYSIS_WIDTH
from envlight.limits import InputLimits
from envlight.metadata import (
    PanoCrop,
    PhotoMetadata,
    bound_canvas,
    crop_for_image,
    parse_metadata,
    place_in_canvas,
    without_crop,
)

if TYPE_CHECKING:
    from envlight.hdr import HDRResult

#: A partial panorama's canvas is made at no more than this many times the stored image's
#: pixels (or :data:`DEFAULT_ANALYSIS_WIDTH` × half of it, if that is more): the unknown
#: area carries no information, and without a cap a 100 KB JPEG whose GPano claims a
#: 16000×8000 canvas around a tiny crop would cost a full-size canvas (docs/robustness.md).
CANVAS_FACTOR = 16


def canvas_width(crop: PanoCrop, image_shape: tuple[int, int], analysis_width: int | None) -> int:
    """The canvas width :func:`envlight.metadata.place_in_canvas` may use for ``crop``:
    ``analysis_width`` (None: the crop's full width), capped so the canvas has at most
    ``CANVAS_FACTOR ×`` the stored image's pixels (``image_shape`` (H, W)) or
    ``DEFAULT_ANALYSIS_WIDTH² / 2``, whichever is more."""
    budget = max(CANVAS_FACTOR * image_shape[0] * image_shape[1], DEFAULT_ANALYSIS_WIDTH * DEFAULT_ANALYSIS_WIDTH // 2)
    cap = crop.full_width if crop.full_width * crop.full_height <= budget else max(2, int(math.sqrt(2 * budget)))
    return cap if analysis_width is None else min(analysis_width, cap)


def sphere_metadata(path: str | Path, limits: InputLimits) -> PhotoMetadata:
    """The photo-sphere metadata of ``path``: parsed (:func:`envlight.metadata.parse_metadata`),
    its GPano crop dropped when the declared canvas is over ``limits.max_pixels``
    (:func:`~envlight.metadata.bound_canvas`) or is not the stored image's shape
    (:func:`~envlight.metadata.crop_for_image`), each with a warning in ``warnings`` — an
    image that is then not 2:1 is refused with that reason (ImageShapeError) unless
    ``limits.allow_aspect`` — and, silently, when the file is a merge already placed in its
    canvas (:data:`envlight.io.merged.PLACED_ATTRIBUTE`)."""
    raw = io.read_photo_metadata(path)
    parsed = parse_metadata(raw.xmp, raw.exif, raw.gps, raw.problems)
    metadata = bound_canvas(parsed, limits.max_pixels)
    size = None
    if metadata.crop is not None:
        if Path(path).suffix.lower() == ".exr" and PLACED_ATTRIBUTE in io.read_exr_attributes(path):  # already in its canvas
            return without_crop(metadata, None)
        size = io.read_image_size(path)
        metadata = crop_for_image(metadata, *size)
    dropped = metadata.warnings[len(parsed.warnings):] if parsed.crop is not None and metadata.crop is None else ()
    if dropped and not limits.allow_aspect:  # the image alone must then be a panorama
        width, height = size or io.read_image_size(path)
        if width != 2 * height:
            raise ImageShapeError(f"{path}: {'; '.join(dropped)}, and the {width}x{height} image is not a 2:1 panorama "
                                  "(use --allow-aspect to take it as one)")
    return metadata


def sphere_limits(limits: InputLimits, crop: PanoCrop | None) -> InputLimits:
    """``limits`` for reading an image placed by ``crop``: a crop's image has the crop's shape,
    whatever its aspect (``allow_aspect``); unchanged without a crop."""
    return limits if crop is None or limits.allow_aspect else dataclasses.replace(limits, allow_aspect=True)


def place_sphere(pixels: np.ndarray, crop: PanoCrop, analysis_width: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``pixels`` ``(h, w[, C])`` in the full canvas of ``crop``
    (:func:`envlight.metadata.place_in_canvas`: ``(canvas, valid)``, unknown pixels 0), at
    most :func:`canvas_width` wide."""
    return place_in_canvas(pixels, crop, analysis_width=canvas_width(crop, pixels.shape[:2], analysis_width))


def read_sphere(path: str | Path, limits: InputLimits = InputLimits(), metadata: PhotoMetadata | None = None) -> tuple[io.Panorama, PanoCrop | None]:
    """:func:`envlight.io.read_panorama` of ``path``; a partial photo sphere (its GPano crop,
    :func:`sphere_metadata`, or ``metadata``'s if given) is accepted whatever its aspect and
    placed in its canvas (:func:`place_sphere`). Returns the panorama and the crop it was
    placed by (None: read as it is)."""
    metadata = sphere_metadata(path, limits) if metadata is None else metadata
    crop = metadata.crop
    if crop is None:
        return io.read_panorama(path, **limits.read_options()), None
    panorama = io.read_panorama(path, **sphere_limits(limits, crop).read_options())
    canvas, _ = place_sphere(panorama.pixels, crop)
    return dataclasses.replace(panorama, pixels=np.ascontiguousarray(canvas), clipped=None,
                               source_size=(panorama.width, panorama.height), reduce=1), crop


def sphere_codes(path: str | Path, limits: InputLimits) -> tuple[np.ndarray, PanoCrop | None]:
    """The decoder's codes of an LDR image (:func:`envlight.io.read_codes`) as stored, and the
    GPano crop (:func:`sphere_metadata`) its expansion is to be placed by
    (:func:`place_result`; None: a whole panorama). A partial sphere is accepted whatever
    its aspect."""
    crop = sphere_metadata(path, limits).crop
    return io.read_codes(path, **sphere_limits(limits, crop).read_options()), crop


def place_result(result: HDRResult, crop: PanoCrop | None) -> HDRResult:
    """A merge of a partial sphere's stored image placed in its canvas (:func:`place_sphere`):
    radiance 0, nothing clipped or underexposed where the phone did not see, its ``known``
    mask the part it did (so its clipped share is the photo's)."""
    if crop is None:
        return result
    planes = np.concatenate([result.radiance, result.clipped[:, :, None], result.underexposed[:, :, None]], axis=2, dtype=np.float32)
    canvas, known = place_sphere(planes, crop)
    return dataclasses.replace(result, radiance=np.ascontiguousarray(canvas[:, :, :3]), clipped=canvas[:, :, 3] >= 0.5,
                               underexposed=canvas[:, :, 4] >= 0.5, known=known)
