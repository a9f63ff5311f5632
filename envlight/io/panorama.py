"""The decoded panorama: :class:`Panorama`, what every reader returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from envlight.errors import ParameterError, check_choice

#: ``Panorama.kind`` values.
KINDS = ("ldr", "hdr")


@dataclass(frozen=True)
class Panorama:
    """A decoded panorama and what the loader did to it.

    ``pixels`` is ``(H, W, 3) float32``: linear light when ``linearised`` (LDR decoded from
    sRGB, or HDR as stored), else the encoded LDR values scaled to [0, 1] (``--thesis``).
    ``clip_level`` is the value an LDR sensor clips at (1.0), ``None`` for HDR.
    """

    pixels: np.ndarray
    path: str
    kind: str  # "ldr" | "hdr"
    linearised: bool
    bit_depth: int  # 8, 16 for LDR; 16 (half) or 32 for HDR
    clip_level: float | None
    nonfinite_pixels: int
    negative_pixels: int
    #: JPEG DCT-domain decode reduction (1, 2, 4, 8; see :func:`envlight.io.read_panorama`) and the
    #: file's own (width, height) when ``reduce > 1`` or the loader downsampled (``analysis_width``).
    reduce: int = 1
    source_size: tuple[int, int] | None = None
    #: For an LDR image area-downsampled by the loader (``analysis_width``): the fraction of
    #: each pixel's source pixels that were clipped (any channel at the top code), (H, W).
    #: For a merged bracket (an EXR from ``envlight hdr``): 1 where the pixel was clipped
    #: in every frame (:func:`envlight.io.merged.with_merge_saturation`), its radiance only a lower bound.
    clipped: np.ndarray | None = None
    #: A merged bracket's value of pixels clipped in every frame (largest channel), else None.
    clipped_value: float | None = None
    #: For an EXR written by ``envlight hdr``: "bracket" or "pseudo-hdr" (its
    #: ``envlight:hdr_mode``); None for any other input.
    made_by: str | None = None

    @classmethod
    def from_array(cls, pixels: np.ndarray, *, kind: str = "hdr", path: str = "<array>", linearised: bool = True,
                   bit_depth: int | None = None, clip_level: float | None = None, nonfinite_pixels: int = 0,
                   negative_pixels: int = 0, **extra: Any) -> Panorama:
        """A Panorama of an ``(H, W, 3)`` array held in memory (float32, not copied if it is).

        Defaults describe a clean array: linear light, no sample set to 0; ``bit_depth`` 8
        for ``kind`` "ldr", 32 for "hdr"; ``clip_level`` 1.0 for LDR unless given (HDR: none
        unless given). ``extra``: the optional fields (``clipped``, ``made_by``, ...).
        """
        check_choice("kind", kind, KINDS)
        array = np.asarray(pixels, dtype=np.float32)
        if array.ndim != 3 or array.shape[2] != 3:
            raise ParameterError(f"pixels: expected an (H, W, 3) array, got shape {array.shape}")
        return cls(
            pixels=array,
            path=path,
            kind=kind,
            linearised=linearised,
            bit_depth=bit_depth if bit_depth is not None else (8 if kind == "ldr" else 32),
            clip_level=1.0 if kind == "ldr" and clip_level is None else clip_level,
            nonfinite_pixels=nonfinite_pixels,
            negative_pixels=negative_pixels,
            **extra,
        )

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def source_width(self) -> int:
        """Width of the file (differs from :attr:`width` for a reduced decode)."""
        return self.width if self.source_size is None else int(self.source_size[0])

    @property
    def source_height(self) -> int:
        return self.height if self.source_size is None else int(self.source_size[1])

    def input_record(self) -> dict[str, Any]:
        """The ``input`` block of the output contract (the file's size, not the decoded one)."""
        record = {
            "path": self.path,
            "width": self.source_width,
            "height": self.source_height,
            "kind": self.kind,
            "linearised": self.linearised,
            "bit_depth": self.bit_depth,
            "nonfinite_pixels": self.nonfinite_pixels,
            "negative_pixels": self.negative_pixels,
        }
        if self.reduce > 1:
            record["decode_reduce"] = self.reduce
        if self.made_by is not None:  # an EXR of envlight hdr (with_merge_saturation)
            record["made_by"] = self.made_by
        if self.clipped_value is not None:  # a merged bracket's saturation
            record["clipped_value"] = float(f"{self.clipped_value:.7g}")
        return record
