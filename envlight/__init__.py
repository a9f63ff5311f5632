"""envlight: lighting rigs (lights, ambient SH, HDR, cubemaps) from 360° panoramas.

The array convention and the direction frame are defined once, in :mod:`envlight.frame`.
Importing the package is cheap; heavy libraries load inside the functions that need them.
"""

__version__ = "0.1.0"

#: Default guard against decompression bombs: a 16K x 8K panorama (``--max-pixels``; here, not
#: in :mod:`envlight.io`, so the command line can show it without loading numpy).
DEFAULT_MAX_PIXELS = 16384 * 8192
