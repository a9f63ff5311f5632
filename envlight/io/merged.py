"""The merged-EXR saturation contract: what ``envlight hdr`` (and ``envlight run``'s
``hdr.exr``) records about clipping in the EXR header, how a reader takes it back, and the
same thing in memory.

A merged bracket (``envlight:hdr_mode`` = ``bracket``) gives every pixel clipped in every
frame the value ``R(255) / Δt_min`` in its saturated channels (the saturated value divided
by the shortest exposure, docs/hdr.md); no merged value of a channel exceeds it, so such a
pixel's radiance is only a lower bound. The header records:

* :data:`CLIPPED_VALUE_ATTRIBUTE` — that value per channel, ``"r,g,b"``, each ``%.7g`` of
  the float32 value (a pseudo-HDR records its merge's value too, but its clipped pixels —
  clipped in the input image — are not at one value, so readers do not use it);
* :data:`CLIPPED_FRACTION_ATTRIBUTE` — the fraction of pixels the merge flagged clipped
  (``%.6g``; for a pseudo-HDR, clipped in the input); informational, not read back;
* :data:`HDR_MODE_ATTRIBUTE` — ``bracket`` or ``pseudo``.

A reader (:func:`with_merge_saturation`) marks ``Panorama.clipped`` = 1 where some channel
is at ≥ :data:`AT_CLIPPED` × its clipped value (the 0.1 % margin absorbs the 7 digits and
the half-float rounding of ``--half`` files, ≤ 2⁻¹¹ relative) and sets
``Panorama.clipped_value`` to the largest channel's value; in a half-float file the values
are first clamped to :data:`~envlight.io.exr.HALF_MAX`, as the writer clamped the pixels.
Nothing is marked when no pixel is at its value. :func:`merged_panorama` is the same in
memory (through the same text, so its values are the file's), and :func:`write_merge` the
one writer of a merge's EXR, its header and its mask.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from envlight.errors import ParameterError
from envlight.io.exr import HALF_MAX, write_exr
from envlight.io.files import write_image
from envlight.io.panorama import Panorama
from envlight.io.photo import photo_metadata_attributes, read_photo_metadata

if TYPE_CHECKING:
    from envlight.hdr import HDRResult

#: EXR header attribute: the value, per channel, given to pixels clipped in every frame of
#: a merged bracket (``"r,g,b"``, ``%.7g`` each).
CLIPPED_VALUE_ATTRIBUTE = "envlight:clipped_value"
#: EXR header attribute: the fraction of pixels the merge flagged clipped (``%.6g``).
CLIPPED_FRACTION_ATTRIBUTE = "envlight:clipped_fraction"
#: EXR header attribute: ``bracket`` or ``pseudo`` (:attr:`envlight.hdr.HDRResult.mode`).
HDR_MODE_ATTRIBUTE = "envlight:hdr_mode"
#: ``Panorama.made_by`` of each :data:`HDR_MODE_ATTRIBUTE` value.
MADE_BY = {"bracket": "bracket", "pseudo": "pseudo-hdr"}
#: A channel at ≥ this fraction of its clipped value counts as clipped.
AT_CLIPPED = 0.999
#: What :func:`write_merge` records as the times' source of a pseudo-HDR.
PSEUDO_TIMES_SOURCE = "pseudo-HDR schedule"


def saturation_attributes(mode: str, clipped_value: Sequence[float], clipped_fraction: float) -> dict[str, str]:
    """The header attributes of the contract (module docstring) for a merge in ``mode``
    whose clipped pixels got ``clipped_value`` (per channel) and cover ``clipped_fraction``."""
    return {
        HDR_MODE_ATTRIBUTE: mode,
        CLIPPED_VALUE_ATTRIBUTE: ",".join(f"{v:.7g}" for v in clipped_value),
        CLIPPED_FRACTION_ATTRIBUTE: f"{clipped_fraction:.6g}",
    }


def clipped_values(header: dict[str, Any], *, half: bool = False) -> list[float] | None:
    """A merged bracket's per-channel value of pixels clipped in every frame, from its EXR
    header (:data:`CLIPPED_VALUE_ATTRIBUTE`; clamped to the largest half float for ``half``
    files), or None (no bracket, or no valid value: three finite values > 0)."""
    text = header.get(CLIPPED_VALUE_ATTRIBUTE)
    if text is None or header.get(HDR_MODE_ATTRIBUTE) != "bracket":
        return None
    try:
        values = [float(v) for v in str(text).split(",")]
    except ValueError:
        return None
    if len(values) != 3 or not all(math.isfinite(v) and v > 0.0 for v in values):
        return None
    return [min(v, HALF_MAX) for v in values] if half else values


def at_clipped_value(pixels: np.ndarray, values: list[float]) -> np.ndarray:
    """``(H, W) float32`` 1 where some channel of ``pixels`` is at ≥ :data:`AT_CLIPPED` × its ``values``."""
    levels = np.float32(AT_CLIPPED) * np.asarray(values, dtype=np.float32)
    at = (pixels[..., 0] >= levels[0]) | (pixels[..., 1] >= levels[1]) | (pixels[..., 2] >= levels[2])
    return at.astype(np.float32)


def with_merge_saturation(panorama: Panorama, header: dict[str, Any], *, half: bool = False, at: np.ndarray | None = None) -> Panorama:
    """``panorama`` with a merge's saturation from its EXR ``header`` (module docstring).

    Sets ``made_by`` for an EXR of ``envlight hdr`` (either mode); for a bracket with any
    pixel at its clipped value, ``clipped`` and ``clipped_value`` too. Other EXRs are
    returned as they are. ``half``: the file stores half floats. ``at``: the clipped map
    already taken at full size and area-reduced with the pixels (the strip reader's),
    instead of from ``panorama.pixels``.
    """
    mode = header.get(HDR_MODE_ATTRIBUTE)
    if mode in MADE_BY:
        panorama = dataclasses.replace(panorama, made_by=MADE_BY[mode])
    values = clipped_values(header, half=half)
    if values is None:
        return panorama
    if at is None:
        at = at_clipped_value(panorama.pixels, values)
    if not at.any():  # nothing clipped in every frame: the merge is the scene's radiance throughout
        return panorama
    return dataclasses.replace(panorama, clipped=at, clipped_value=max(values))


def merged_panorama(radiance: np.ndarray, mode: str, clipped_value: Sequence[float], path: str = "merged.exr") -> Panorama:
    """The :class:`Panorama` a float EXR of a merge reads back as: ``radiance`` as HDR with
    the saturation of :func:`with_merge_saturation` (through the header's text). So
    detection in memory treats the merge as on file: a clipped sun may get the sky model,
    and the adaptive rig is not fitted to lower bounds."""
    panorama = Panorama.from_array(radiance, kind="hdr", path=path)
    return with_merge_saturation(panorama, saturation_attributes(mode, clipped_value, 0.0))


def mask_path(path: str | os.PathLike[str]) -> Path:
    """Where :func:`write_merge` puts the clipped mask of the EXR ``path``: ``<stem>_clipped.png``."""
    path = Path(path)
    return path.with_name(f"{path.stem}_clipped.png")


#: The EXR attribute of a merge of a partial photo sphere already placed in its canvas
#: (:func:`write_merge` of a result with ``known``; read by :func:`envlight.jobs.sphere.sphere_metadata`).
PLACED_ATTRIBUTE = "envlight:gpano_crop_placed"


def write_merge(path: str | os.PathLike[str], result: HDRResult, inputs: Sequence[str | os.PathLike[str]], *,
                times_source: str | None = None, stage: str | None = None, half: bool = False, mask: bool = False) -> dict[str, Any]:
    """Write a merge (``envlight hdr``, or ``envlight run``'s pseudo-HDR) as an EXR, atomically.

    The header: :meth:`envlight.hdr.HDRResult.attributes` (units, mode, method, response,
    times and the saturation attributes of this module; ``stage`` replaces its
    ``envlight:stage``), ``envlight:inputs`` (the inputs' file names), ``envlight:times_source``
    (``times_source``; None: :data:`PSEUDO_TIMES_SOURCE`, for a pseudo-HDR only) and the photo
    metadata of the first input that has any (:func:`~envlight.io.photo.photo_metadata_attributes`,
    named by ``envlight:metadata_from``), so the sun step works on the merge as on the
    photos; a merge placed in a partial photo sphere's canvas (``result.known`` set) is marked
    :data:`PLACED_ATTRIBUTE` (the copied GPano XMP still names the crop, which readers then
    leave alone). ``half``: half floats (clamped at 65504). ``mask``: also the 8-bit mask at
    :func:`mask_path`, 255 where ``result.clipped``. Returns the record ``envlight hdr``
    adds to its summary: inputs, times_source, metadata_from (None if none), output paths.
    """
    if times_source is None:
        if result.mode != "pseudo":
            raise ParameterError("a bracket's EXR needs the source of its exposure times")
        times_source = PSEUDO_TIMES_SOURCE
    attributes = result.attributes() | {"envlight:inputs": ",".join(Path(p).name for p in inputs), "envlight:times_source": times_source}
    if stage is not None:
        attributes["envlight:stage"] = stage
    if result.known is not None:
        attributes[PLACED_ATTRIBUTE] = "1"
    metadata_from = None
    for item in inputs:  # place, time and GPano heading of the first photo that has any (docs/sun.md)
        carried = photo_metadata_attributes(read_photo_metadata(item))
        if carried:
            attributes |= carried | {"envlight:metadata_from": Path(item).name}
            metadata_from = str(item)
            break
    write_exr(path, result.radiance, dtype="half" if half else "float", attributes=attributes)
    written = [str(path)]
    if mask:
        write_image(mask_path(path), (result.clipped * 255).astype(np.uint8))
        written.append(str(mask_path(path)))
    return {"inputs": [str(p) for p in inputs], "times_source": times_source, "metadata_from": metadata_from, "output": written}
