"""Upper bounds of every size and count a user can ask for (docs/robustness.md#limits).

Constants and :class:`InputLimits` (nothing imported but the package's own constant),
so the command line can use them at start-up. A value past
its bound is a parameter error (exit 2) before any input is read. The memory each costs
at its bound is measured in docs/robustness.md; ``--max-pixels`` bounds what an *input*
can make envlight allocate (the decoded image, a GPano canvas, a cube map of its size).
"""

from __future__ import annotations

from dataclasses import dataclass

from envlight import DEFAULT_MAX_PIXELS

#: Largest ``--max-pixels`` (65536 × 65536): the limit itself needs a limit.
MAX_MAX_PIXELS = 1 << 32
#: ``envlight cubemap --face-size`` N (the default, width/4, is capped at it: an 8K
#: panorama's); the six faces' 6·N² texels must also be within ``--max-pixels``; time and
#: memory grow with N² (their cost at the bound: docs/robustness.md#limits, as for every bound).
MAX_FACE_SIZE = 2048
#: ``envlight equirect --width`` W (height W/2; the default, 4 × the face size, is capped
#: at it); W·W/2 must also be within ``--max-pixels``; the mapping and the EXR's compression
#: grow with W².
MAX_EQUIRECT_WIDTH = 8192
#: ``envlight detect --analysis-width`` (wider than the input means the input's own width).
MAX_ANALYSIS_WIDTH = 65536
#: ``envlight preview --width`` (of each half) and ``--height``, and their product: the
#: ray caster's time and memory grow with the pixels of each half.
MAX_PREVIEW_SIDE = 4096
MAX_PREVIEW_PIXELS = 2048 * 1024
#: Lights × pixels of one half that ``envlight preview`` shades (each light's shadow is
#: traced over the floor: the time grows with lights × pixels).
MAX_PREVIEW_LIGHT_PIXELS = 64 * 1024 * 1024
#: ``envlight eval --normals`` and ``--truth-width``: the diffuse comparison costs
#: normals × truth pixels, the shadow matte grows faster than the truth's pixels.
MAX_EVAL_NORMALS = 5000
MAX_TRUTH_WIDTH = 1024
#: ``envlight detect --max-lights`` and ``--rounds``; a lights.json read back (eval,
#: preview, export) has at most ``MAX_LIGHTS`` lights too.
MAX_LIGHTS = 256
MAX_ROUNDS = 64
#: ``envlight detect --alpha`` and ``--beta`` (eq 4.2, ``g = α f + β``): pixels reach
#: 1e30 (``io.FLOAT_CEILING``) × 255 on the levels scale, so a larger gain overflowed
#: float32 (numpy RuntimeWarnings on stderr); the thesis uses α = 7.2857, β = −1602.86.
MAX_CONTRAST_GAIN = 1e4
MAX_CONTRAST_OFFSET = 1e9
#: ``-j/--jobs`` worker processes (each holds one image at a time).
MAX_JOBS = 64
#: Frames of one ``envlight hdr`` bracket (all are held in memory as 8-bit codes).
MAX_BRACKET_FRAMES = 16
#: Physical range of an exposure time in seconds (``--exposure-times``, ``--ev`` as
#: 2^EV s, EXIF ExposureTime): 100 ns to about 2.8 hours.
MIN_EXPOSURE_TIME = 1e-7
MAX_EXPOSURE_TIME = 1e4
#: ``envlight export --scale``.
MAX_EXPORT_SCALE = 1e12
#: Largest magnitude of a number in a lights.json read back (irradiance, SH, direction):
#: as ``io.FLOAT_CEILING`` for pixels. Sums of squares of such values stay finite in
#: float64, and times ``MAX_EXPORT_SCALE`` they stay finite.
RIG_VALUE_CEILING = 1e30


@dataclass(frozen=True)
class InputLimits:
    """What an input may be: ``allow_aspect`` accepts images that are not 2:1; ``max_pixels``
    refuses images with more pixels (checked from the header, before decoding); the command
    line accepts it within [1, :data:`MAX_MAX_PIXELS`]. Every command's job carries one (``--allow-aspect``,
    ``--max-pixels``)."""

    allow_aspect: bool = False
    max_pixels: int = DEFAULT_MAX_PIXELS

    def read_options(self) -> dict[str, bool | int]:
        """As the keyword arguments of :func:`envlight.io.read_panorama`."""
        return {"allow_aspect": self.allow_aspect, "max_pixels": self.max_pixels}
