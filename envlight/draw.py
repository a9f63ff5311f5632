"""Pictures for people: the labelled mask and the overlay of detected lights."""

from __future__ import annotations

from typing import Any

import numpy as np

from envlight.detect import luminance
from envlight.transfer import linear_to_srgb_8bit


def display_image(pixels: np.ndarray, *, linear: bool = True) -> np.ndarray:
    """Linear ``(H, W, 3)`` radiance → 8-bit sRGB for display.

    Exposure puts the mean luminance at 0.18, then Reinhard's global operator
    ``x / (1 + x)`` (Reinhard et al. 2002, eq. 3; times 2, :func:`linear_to_srgb_8bit`'s
    ``"reinhard2"`` curve) compresses highlights; encoded (thesis-mode) input is only
    clipped. Output ``(H, W, 3) uint8``.
    """
    image = np.asarray(pixels, dtype=np.float32)
    if linear:
        mean = float(np.mean(luminance(image)))
        return linear_to_srgb_8bit(image, exposure=0.18 / mean if mean > 0 else 1.0, curve="reinhard2")
    return (np.clip(image, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def overlay(pixels: np.ndarray, lights: list[dict[str, Any]], *, source_size: tuple[int, int] | None = None, linear: bool = True,
            shown: np.ndarray | None = None) -> np.ndarray:
    """The panorama with each light circled, numbered and its CCT written; ``(H, W, 3) uint8``.

    ``lights`` are the ``lights`` records of a rig document (what a renderer gets); their
    ``pixel`` is in the file's ``source_size`` (width, height), scaled here to ``pixels``.
    ``shown``: :func:`display_image` of ``pixels`` if already computed (it is drawn on a copy).
    """
    import cv2

    canvas = np.array(shown) if shown is not None else np.ascontiguousarray(display_image(pixels, linear=linear))
    h, w = canvas.shape[:2]
    sw, sh = source_size or (w, h)
    scale = max(w / 1024.0, 0.4)
    for number, light in enumerate(lights, start=1):
        u, v = light["pixel"]
        radius = max(int(light["angular_radius_deg"] / 360.0 * w) + 4, int(8 * scale))
        centre = (int(round((u + 0.5) * w / sw - 0.5)), int(round((v + 0.5) * h / sh - 0.5)))
        kelvin = light.get("cct_kelvin")
        label = f"{number}: " + ("CCT n/a" if kelvin is None else f"{kelvin:.0f} K") + (" sun" if light.get("kind") == "sun" else "")
        for colour, thickness in (((0, 0, 0), 4), ((255, 220, 0), 2)):
            cv2.circle(canvas, centre, radius, colour, max(1, int(thickness * scale)), cv2.LINE_AA)
            cv2.putText(canvas, label, (centre[0] + radius + 2, centre[1] + int(4 * scale)), cv2.FONT_HERSHEY_SIMPLEX,
                        0.5 * scale, colour, max(1, int(thickness * scale / 2)), cv2.LINE_AA)
    return canvas


def label_mask(labels: np.ndarray) -> np.ndarray:
    """The labelled regions as an 8-bit image: pixel value = light number (0 = none)."""
    return np.clip(labels, 0, 255).astype(np.uint8)
