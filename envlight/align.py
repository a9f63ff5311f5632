"""Aligning hand-held exposure brackets: translation by median threshold bitmaps (Ward 2003,
``cv2.createAlignMTB``), wrapping in azimuth, for :func:`envlight.hdr.merge_bracket`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from envlight.errors import ImageShapeError


def shift_frame(frame: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """Translate a panorama by ``(dx, dy)`` pixels: columns wrap (azimuth is periodic),
    rows repeat the edge row (``new[y, x] = old[y − dy, x − dx]``)."""
    out = np.roll(frame, int(dx), axis=1) if dx else frame
    if dy:
        rows = np.clip(np.arange(frame.shape[0]) - int(dy), 0, frame.shape[0] - 1)
        out = out[rows]
    return np.ascontiguousarray(out)


def align_frames(frames: Sequence[np.ndarray], times: np.ndarray, *, max_bits: int = 6) -> tuple[list[np.ndarray], list[tuple[int, int]]]:
    """Align frames by median threshold bitmaps (Ward 2003, ``cv2.createAlignMTB``).

    Each frame is aligned to its neighbour in exposure order, shifts accumulating outward
    from the middle exposure (MTBs of exposures many stops apart share too little
    structure to compare directly). Translation only; returns (frames, shifts).
    """
    import cv2

    order = [int(i) for i in np.argsort(times, kind="stable")]
    grey = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
    # OpenCV's pyramid needs 2^max_bits pixels on the shorter side: smaller frames failed
    # an assertion, or crashed the process (1×1), so fewer levels are used for them.
    side = min(grey[0].shape[:2])
    if side < 2:
        raise ImageShapeError(f"frames of {grey[0].shape[1]}x{grey[0].shape[0]} are too small to align (2 pixels a side at least)")
    mtb = cv2.createAlignMTB(max_bits=min(max_bits, side.bit_length() - 1), exclude_range=4, cut=True)
    shifts: dict[int, tuple[int, int]] = {}
    middle = len(order) // 2
    shifts[order[middle]] = (0, 0)
    for step in (1, -1):
        k = middle + step
        while 0 <= k < len(order):
            previous, current = order[k - step], order[k]
            dx, dy = (int(v) for v in mtb.calculateShift(grey[previous], grey[current]))
            px, py = shifts[previous]
            shifts[current] = (px + dx, py + dy)
            k += step
    aligned = [shift_frame(f, *shifts[i]) for i, f in enumerate(frames)]
    return aligned, [shifts[i] for i in range(len(frames))]
