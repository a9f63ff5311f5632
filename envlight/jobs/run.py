"""``envlight run``: every stage on one input into its folder, with a manifest.

Stages, in the thesis's order: detect (lights.json & co), pseudo_hdr (hdr.exr, LDR input
only), cubemap (cubemap.exr of hdr.exr if present, else of the input). ``manifest.json``
lists each stage's parameters, artefacts and the input's SHA-256; a stage whose input and
parameters are unchanged and whose artefacts all exist is not recomputed.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from envlight import __version__, io
from envlight.cubemap import CubemapParams
from envlight.jobs.cube import cube_to_files, read_prepared
from envlight.jobs.options import DetectJob
from envlight.jobs.photo import detect_file
from envlight.limits import InputLimits
from envlight.rig import params_to_dict

MANIFEST_NAME = "manifest.json"
#: The pseudo-HDR artefact of ``envlight run`` (LDR inputs only), which the cube map uses.
PSEUDO_HDR_NAME = "hdr.exr"


@dataclass(frozen=True)
class Stage:
    """One stage of ``envlight run``: its name, the parameters that determine its
    artefacts, and ``execute(path, folder)`` writing them (returns the paths written)."""

    name: str
    params: dict[str, Any]
    execute: Callable[[str, Path], list[Path]]


def stage_up_to_date(entry: dict[str, Any] | None, input_sha256: str, params: dict[str, Any], folder: Path) -> bool:
    """True if a manifest entry was made from the same input bytes and parameters and all
    of its artefacts still exist."""
    if not entry:
        return False
    return (
        entry.get("input_sha256") == input_sha256
        and entry.get("params") == params
        and all((folder / name).exists() for name in entry.get("artefacts", []))
    )


def run_file(path: str | Path, folder: Path, stages: list[Stage]) -> tuple[dict[str, Any], list[str]]:
    """Run ``stages`` in order on one input into ``folder``, skipping any stage whose input
    hash and parameters match ``manifest.json``. Returns (manifest, names of stages actually
    run). The manifest is rewritten after each stage."""
    path = Path(path)
    io.read_image_size(path)  # fail early, with the usual message, on a bad input
    manifest_path = folder / MANIFEST_NAME
    try:
        manifest = io.read_json(manifest_path) if manifest_path.exists() else {}
    except io.InputError:
        manifest = {}
    digest = io.file_sha256(path)
    previous = manifest.get("stages", {}) if manifest.get("input", {}).get("sha256") == digest else {}
    manifest = {
        "schema": 1,
        "envlight_version": __version__,
        "input": {"path": str(path), "sha256": digest},
        "stages": dict(previous),
    }
    ran: list[str] = []
    for stage in stages:
        params = json.loads(io.dumps_json(stage.params))  # as stored, so the comparison is exact
        if stage_up_to_date(previous.get(stage.name), digest, params, folder):
            continue
        written = stage.execute(str(path), folder)
        manifest["stages"][stage.name] = {
            "input_sha256": digest,
            "params": params,
            "artefacts": sorted(str(Path(p).relative_to(folder)) for p in written),
        }
        io.write_json(manifest_path, manifest)
        ran.append(stage.name)
    if not ran and not manifest_path.exists():
        io.write_json(manifest_path, manifest)
    return manifest, ran


def detect_stage(job: DetectJob) -> Stage:
    """The detect stage: lights.json, mask.png, overlay.jpg (and the stages with ``keep_stages``)."""
    def execute(path: str, folder: Path) -> list[Path]:
        return [Path(p) for p in detect_file(path, folder, job).artefacts]

    params = params_to_dict(job.params) | job.record() | {"keep_stages": job.keep_stages, "images": job.images} | _stage_record("detect", job.limits)
    return Stage("detect", params, execute)


def pseudo_hdr_stage(limits: InputLimits = InputLimits()) -> Stage:
    """The thesis's §4.4 stage: an LDR input's pseudo-HDR as ``hdr.exr`` (float), written by
    :func:`envlight.io.write_merge` as ``envlight hdr`` writes it (the same header attributes;
    no mask); an HDR input is already HDR and gets no artefact."""
    from envlight.hdr import PseudoHDRParams  # here: not on every detect
    from envlight.jobs.merge import pseudo_hdr_of

    params = PseudoHDRParams()

    def execute(path: str, folder: Path) -> list[Path]:
        result = pseudo_hdr_of(path, params, limits)  # as envlight hdr makes it
        if result is None:
            (folder / PSEUDO_HDR_NAME).unlink(missing_ok=True)  # a stale one would feed the cube map
            return []
        target = folder / PSEUDO_HDR_NAME
        io.write_merge(target, result, [path], stage="pseudo-hdr (thesis 4.4)")
        return [target]

    return Stage("pseudo_hdr", params_to_dict(params) | _stage_record("pseudo_hdr", limits), execute)


def cubemap_stage(params: CubemapParams = CubemapParams(), *, dtype: str = "half", limits: InputLimits = InputLimits()) -> Stage:
    """The cube map stage: ``cubemap.exr`` (hcross by default) of ``hdr.exr`` (the pseudo-HDR
    stage's output, for an LDR input: the thesis's order) if present, else of the input."""

    def execute(path: str, folder: Path) -> list[Path]:
        hdr = folder / PSEUDO_HDR_NAME
        panorama = read_prepared(str(hdr) if hdr.exists() else path, params, limits)
        return cube_to_files(panorama, params, str(folder / "cubemap.exr"), "exr", dtype)

    record = {"face_size": params.face_size, "filter": params.filter, "layout": params.layout,
              "vcross_style": params.vcross_style, "dtype": dtype, "source": f"{PSEUDO_HDR_NAME} if present, else the input"} | _stage_record("cubemap", limits)
    return Stage("cubemap", record, execute)


#: Each stage's revision, raised whenever its outputs change for the same input and
#: parameters, so that a manifest written before re-runs that stage (CHANGES.md says which
#: change raised which). Revisions only rise: every stage started from the one revision all
#: stages shared before (3), so a manifest of then keeps the stages whose output has not changed.
STAGE_REVISIONS = {"detect": 6, "pseudo_hdr": 3, "cubemap": 3}


def _stage_record(stage: str, limits: InputLimits) -> dict[str, object]:
    """What a stage's output also depends on: its :data:`STAGE_REVISIONS` entry and the input
    limits (they decide how a partial photo sphere is read)."""
    return {"revision": STAGE_REVISIONS[stage]} | limits.read_options()


@dataclass(frozen=True)
class RunWork:
    """One input of ``envlight run``: the stages in the thesis's order (detect, pseudo_hdr,
    cubemap) into its folder; returns (manifest, names of the stages that ran)."""

    job: DetectJob = field(default_factory=DetectJob)

    def stages(self) -> list[Stage]:
        return [detect_stage(self.job), pseudo_hdr_stage(self.job.limits), cubemap_stage(limits=self.job.limits)]

    def __call__(self, path: str, folder: str) -> tuple[dict[str, Any], list[str]]:
        return run_file(path, Path(folder), self.stages())
