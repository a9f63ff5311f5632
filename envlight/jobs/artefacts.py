"""Writing one input's artefact set: all of it, or none of it.

``lights.json`` is written last, so its presence means the set is complete (the batch
runner's ``--skip-existing`` relies on it); if any write fails, the files already written
are removed again, and the folders the call created if they are left empty.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from envlight import io
from envlight.draw import label_mask, overlay
from envlight.rig import params_to_dict

if TYPE_CHECKING:
    from envlight.detect import DetectResult
    from envlight.jobs.options import DetectJob


def all_or_nothing(folder: Path, write: Callable[[list[Path]], None]) -> list[Path]:
    """Run ``write(written)`` (which appends each path it writes to ``written``) and return
    the paths; if it raises, remove what it wrote and the folders this call created (deepest
    first, while empty), then re-raise."""
    written: list[Path] = []
    created = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        write(written)
    except BaseException:
        for target in written:
            target.unlink(missing_ok=True)
        for directory in created:  # deepest first
            try:
                directory.rmdir()
            except OSError:
                break
        raise
    return written


def write_detect_artefacts(folder: Path, image: np.ndarray, result: DetectResult, document: dict[str, Any], job: DetectJob, *,
                           shown: np.ndarray | None = None) -> list[Path]:
    """Write lights.json (last) and, as ``job`` asks, the stages (luminance/contrast/
    normalised.exr, regions.json) and the images (mask.png, overlay.jpg), all or nothing
    (:func:`all_or_nothing`). ``shown``: the display image of ``image`` if already computed
    (:func:`envlight.draw.overlay`)."""
    def write(written: list[Path]) -> None:
        if job.keep_stages:
            stages = result.stages
            for name, array in (("luminance", stages.luminance), ("contrast", stages.contrast), ("normalised", stages.normalised)):
                target = folder / f"{name}.exr"
                io.write_exr(target, array, dtype="float", channels="Y", attributes={"envlight:stage": name})
                written.append(target)
            io.write_json(folder / "regions.json", {"params": params_to_dict(result.params), "regions": list(stages.regions)})
            written.append(folder / "regions.json")
        if job.images:
            io.write_image(folder / "mask.png", label_mask(result.labels))
            written.append(folder / "mask.png")
            crop = (document.get("metadata") or {}).get("crop")  # pixels of a partial sphere are in its full canvas
            size = (int(crop["full_width"]), int(crop["full_height"])) if crop else (int(document["input"]["width"]), int(document["input"]["height"]))
            io.write_image(folder / "overlay.jpg", overlay(image, document["lights"], source_size=size, linear=not result.params.thesis, shown=shown))
            written.append(folder / "overlay.jpg")
        io.write_json(folder / "lights.json", document)
        written.append(folder / "lights.json")

    return all_or_nothing(folder, write)
