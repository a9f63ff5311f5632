"""The decoder libraries as envlight uses them: OpenCV (imported lazily, its log silenced),
Pillow with its decompression-bomb limit replaced by envlight's own (:data:`_PIL_LOCK`),
and what C libraries print on the process's stdout/stderr folded into one-line errors."""

from __future__ import annotations

import contextlib
import io as _io
import os
import sys
import tempfile
import threading
import warnings
from collections.abc import Iterator
from typing import Any


def _cv2() -> Any:
    os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")
    import cv2

    # Decoder failures are reported by envlight in one line; OpenCV's own log lines
    # ("[ERROR:0@0.02] global loadsave.cpp ...") would only add noise on stderr.
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    return cv2


#: Pillow's own decompression-bomb limit is replaced by ``max_pixels`` while envlight reads
#: a header (one thread at a time, since Pillow keeps the limit in a module global).
_PIL_LOCK = threading.RLock()


@contextlib.contextmanager
def _pillow_unguarded() -> Iterator[Any]:
    """``PIL.Image`` with its decompression-bomb limit off and its warnings silenced.

    envlight applies ``max_pixels`` itself (from the header); Pillow's own check would warn
    (an error under ``-W error``) or raise on a valid large panorama, and a cut TIFF's
    "Corrupt EXIF data" UserWarning would add lines to the one-line error report.
    """
    from PIL import Image

    with _PIL_LOCK, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        limit = Image.MAX_IMAGE_PIXELS
        Image.MAX_IMAGE_PIXELS = None
        try:
            yield Image
        finally:
            Image.MAX_IMAGE_PIXELS = limit


@contextlib.contextmanager
def _native_stderr() -> Iterator[list[str]]:
    """Capture what C libraries print on file descriptors 1 and 2 meanwhile.

    libjpeg and OpenEXR write complaints straight to the process's stderr (OpenEXR's
    Python binding even to stdout, which would corrupt ``--json -``). Yields a list that
    receives the captured lines on exit, so a decoder's complaint can be folded into
    envlight's one-line message instead of spilling onto the terminal.
    """
    lines: list[str] = []
    saved: list[tuple[int, int]] = []
    if threading.current_thread() is not threading.main_thread():
        yield lines  # fds are process-wide: only the main thread may swap them
        return
    with tempfile.TemporaryFile() as sink:
        try:
            for stream, fd in ((sys.stdout, 1), (sys.stderr, 2)):
                if stream is not None:
                    stream.flush()
                saved.append((fd, os.dup(fd)))
                os.dup2(sink.fileno(), fd)
        except (OSError, ValueError):  # no usable fd (embedded interpreter): capture less
            pass
        python_level = _io.StringIO()  # bindings that print through sys.stdout (pybind11)
        try:
            with contextlib.redirect_stdout(python_level), contextlib.redirect_stderr(python_level):
                yield lines
        finally:
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)
            sink.seek(0)
            text = sink.read(65536).decode("utf-8", "replace") + python_level.getvalue()
            lines.extend(line.strip() for line in text.splitlines() if line.strip())


def _short(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:160]
