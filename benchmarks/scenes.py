"""The benchmarks' real scenes: the repository's 8 (``fixtures/corpus``) and the 20 of
``../shared/corpus-train`` (its README lists them) — 28 HDRs, 1024×512."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from envlight.capture import CaptureParams
from envlight.io import Panorama

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT / "fixtures" / "corpus"
TRAIN = ROOT.parent / "shared" / "corpus-train"
#: the sun scenes of the 28 (../shared/corpus-train/README.md)
SUN_SCENES = ("city", "sunrise", "sunset", "chinese_garden", "hilly_terrain_01", "narrow_moonlit_road", "noon_grass", "aristea_wreck_puresky")


def scene_paths() -> dict[str, Path]:
    """The 28 scenes by name: the repository's corpus, then ../shared/corpus-train if present."""
    paths = {p.stem: p for p in sorted(CORPUS.glob("*.exr"))}
    paths.update({p.stem: p for p in sorted(TRAIN.glob("*.hdr"))})
    return paths


def photo_file(truth: np.ndarray, params: CaptureParams, path: Path, *, analysis_width: int | None = None) -> Panorama:
    """``truth`` photographed by :func:`envlight.capture.photograph` under ``params``, written
    to ``path`` (its encoding: PNG, or the capture's own JPEG already in the codes) and read
    back as the CLI reads a photo (:func:`envlight.io.read_panorama`, at ``analysis_width``):
    every benchmark's phone photo of a scene."""
    from envlight import io
    from envlight.capture import photograph

    io.write_image(path, photograph(truth, params))
    return io.read_panorama(path, analysis_width=analysis_width)


def resampled(pixels: np.ndarray, width: int) -> np.ndarray:
    """``pixels`` at ``width × width / 2``: area average down (:func:`envlight.frame.area_downsample`),
    bilinear up (a scene photographed at another width: the photo clips at its own pixels)."""
    import cv2

    from envlight.frame import area_downsample

    if width < pixels.shape[1]:
        return area_downsample(pixels, width)
    return cv2.resize(pixels, (width, width // 2), interpolation=cv2.INTER_LINEAR)


def scene_names(parser: argparse.ArgumentParser, value: str, allowed: tuple[str, ...] | list[str], option: str = "--scenes") -> list[str]:
    """The ``option`` list (comma-separated names of ``allowed``; empty: all of them), or
    the parser's error naming the unknown ones and the allowed values."""
    names = [name for name in value.split(",") if name] or list(allowed)
    unknown = sorted(set(names) - set(allowed))
    if unknown:
        parser.error(f"unknown {option} {', '.join(unknown)}: scenes are {', '.join(allowed)}")
    return names


def capture_names(parser: argparse.ArgumentParser, value: str) -> list[str]:
    """The ``--captures`` list (comma-separated :data:`envlight.capture.ALL_CAPTURES` names),
    or the parser's error naming the unknown ones and the allowed values."""
    from envlight.capture import ALL_CAPTURES

    names = [name for name in value.split(",") if name]
    unknown = sorted(set(names) - set(ALL_CAPTURES))
    if unknown:
        parser.error(f"unknown --captures {', '.join(unknown)}: captures are {', '.join(ALL_CAPTURES)}")
    return names
