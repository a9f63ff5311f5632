"""Per-file jobs: read one input, run a stage, write its artefacts.

These are the units the CLI (and batch runners) map over inputs. Each takes a path, an
output folder and a frozen options dataclass, does its file I/O through
:mod:`envlight.io`, and returns a small picklable record of what it wrote.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from envlight import io
from envlight.detect import DetectParams

#: Default analysis width: detection runs on the panorama area-downsampled to this many
#: columns (0.18° per pixel), or at full size if smaller. See docs/performance.md.
DEFAULT_ANALYSIS_WIDTH = 2048


@dataclass(frozen=True)
class DetectJob:
    """Everything a ``detect`` run needs beyond the input path."""

    params: DetectParams = field(default_factory=DetectParams)
    analysis_width: int | None = DEFAULT_ANALYSIS_WIDTH
    allow_aspect: bool = False
    max_pixels: int = io.DEFAULT_MAX_PIXELS
    keep_stages: bool = False
    images: bool = True  # write mask.png and overlay.jpg
    #: decode JPEGs at 1/2, 1/4 or 1/8 size in the DCT domain, as far as the result is
    #: still ≥ analysis_width wide (see :func:`decode_reduction`, io.read_panorama's bias
    #: note): on by default (an 8K JPEG decoded at 2048 columns: a quarter of
    #: the decode's time and none of its 96 MB; no error added, docs/accuracy.md);
    #: ``analysis_width=None`` (``--quality best``) decodes every pixel
    fast_decode: bool = True
    #: Photo-sphere metadata and the sun (docs/sun.md): read the file's GPano XMP / EXIF,
    #: command-line overrides (envlight.metadata.PhotoOverrides), ``--yaw`` in degrees,
    #: and envlight.sun.SunParams (None = defaults). Recorded in the ``metadata``/``sun``
    #: blocks, not in ``params``.
    read_metadata: bool = True
    photo: Any = None
    yaw_deg: float = 0.0
    sun: Any = None
    #: "adaptive" (default): only the effects the scene calls for (envlight.effects);
    #: "full": every detected light (thesis behaviour). Both get the ``effects`` block.
    rig: str = "adaptive"
    #: envlight.effects.EffectsParams of the adaptive step (None = defaults).
    effects: Any = None
    #: envlight.recover.RecoverParams of the clipped-light estimate (None = defaults).
    recover: Any = None
    #: thesis §4.4 order: replace an LDR input by its pseudo-HDR (envlight.hdr) before detection.
    pseudo_hdr: bool = False
    #: the ``--quality`` preset this job was built from (:data:`QUALITY_PRESETS`), or None.
    quality: str | None = None

    def record(self) -> dict[str, Any]:
        """The job's settings beyond ``params`` for the JSON ``params`` block."""
        return {
            "analysis_width": self.analysis_width,
            "allow_aspect": self.allow_aspect,
            "max_pixels": self.max_pixels,
            "fast_decode": self.fast_decode,
            "rig": self.rig,
            "pseudo_hdr": self.pseudo_hdr,
            "quality": self.quality,
        }


#: ``--quality`` presets: DetectJob / DetectParams fields, chosen from the measured
#: Pareto front of benchmarks/accuracy.py (figures in docs/accuracy.md). ``balanced`` is
#: the default and equals the plain defaults; explicit options override a preset.
QUALITY_PRESETS: dict[str, dict[str, Any]] = {
    # JPEG decoded at 1/2-1/8 size in the DCT domain (as every preset with an analysis
    # width), analysed at 512 columns (0.7°/px)
    "fast": {"analysis_width": 512},
    "balanced": {"analysis_width": DEFAULT_ANALYSIS_WIDTH},
    # every input pixel analysed, up to 16 lights, none folded (the adaptive step only
    # merges and suppresses what lowers the error, then fits the HDR rig: docs/effects.md),
    # extra threshold rounds down to 5 × the mean luminance (finds the dimmer lamps of a
    # clipped photo: corpus phone-photo mean error 0.2244 -> 0.2192; HDR unchanged)
    "best": {"analysis_width": None, "max_lights": 16, "stop_ratio": 5.0,
             "effects": {"max_step_increase": 0.0, "max_total_increase": 0.0}},
}


def quality_job(quality: str = "balanced", *, params: dict[str, Any] | None = None, thesis: bool = False, **fields: Any) -> DetectJob:
    """A :class:`DetectJob` for a ``--quality`` preset; ``params`` (DetectParams fields) and
    ``fields`` (DetectJob fields) given explicitly override the preset's values.

    Raises ParameterError for an unknown preset, listing the valid ones.
    """
    from envlight.errors import check_choice

    check_choice("quality", quality, QUALITY_PRESETS)
    param_names = {f.name for f in dataclasses.fields(DetectParams)}
    preset = QUALITY_PRESETS[quality]
    chosen_params = {k: v for k, v in preset.items() if k in param_names} | dict(params or {})
    chosen_fields = {k: v for k, v in preset.items() if k not in param_names} | fields
    if isinstance(chosen_fields.get("effects"), dict):  # a preset's thresholds (effects imported only here)
        from envlight.effects import EffectsParams

        chosen_fields["effects"] = EffectsParams(**chosen_fields["effects"])
    detect_params = DetectParams.for_thesis(**chosen_params) if thesis else DetectParams(**chosen_params)
    return DetectJob(params=detect_params, quality=quality, **chosen_fields)


@dataclass(frozen=True)
class JobResult:
    """What a job did: its input, the JSON document and every file written."""

    path: str
    document: dict[str, Any]
    artefacts: tuple[str, ...]


def output_folder(outdir: str | Path, path: str | Path) -> Path:
    """``OUTDIR/<stem>``: the per-input artefact folder."""
    return Path(outdir) / Path(path).stem


def output_folders(outdir: str | Path, paths: list[str] | tuple[str, ...]) -> dict[str, Path]:
    """The artefact folder of every input of one call, never shared by two files.

    ``OUTDIR/<stem>`` as :func:`output_folder`; when a later input has the stem of an
    earlier, different file (``pano.jpg pano.exr``, or ``a/pano.jpg b/pano.jpg``) it gets
    ``OUTDIR/<name>`` (``pano.exr``), then ``OUTDIR/<stem>-2``, ``-3``... in argument order,
    so no input overwrites another's artefacts. The same file given twice keeps one folder.
    """
    folders: dict[str, Path] = {}
    owners: dict[Path, Path] = {}  # folder -> resolved input that owns it
    for path in paths:
        if path in folders:
            continue
        source = Path(path).resolve()
        candidates = [output_folder(outdir, path), Path(outdir) / Path(path).name]
        candidates += [Path(outdir) / f"{Path(path).stem}-{n}" for n in range(2, len(paths) + 2)]
        for folder in candidates:
            if owners.setdefault(folder, source) == source:
                folders[path] = folder
                break
    return folders


def _prepare_detection() -> None:
    """Import what detection uses, build the CCT method's Planckian table, and run the
    clipped-light estimate once on a tiny photo (its first call pays OpenCV's and LAPACK's
    set-up, 15–40 ms, which would otherwise fall on the first real photo)."""
    import numpy as np

    from envlight import cct, draw, effects, metadata, recover, rig, sun  # noqa: F401

    cct.planckian_table()
    tiny = np.full((32, 64, 3), 0.3, np.float32)
    tiny[10:14, 20:26] = 1.0
    recover.recover_clipped(tiny, (tiny[:, :, 0] >= 1.0).astype(np.float32))


@functools.cache
def prepare_detection() -> Any:
    """Start :func:`_prepare_detection` in a thread (:func:`_meanwhile`), once per process,
    and return its Future.

    :func:`read_for_detect` starts it just before decoding (after the metadata, whose
    Python work would otherwise share the GIL with it): the decode releases the GIL, so the
    imports and the table (≈ 0.08 s) are done meanwhile on the other core;
    :func:`detect_panorama` waits for it first. Safe because envlight's module-level imports
    form no cycle (concurrent imports of a cycle could deadlock).
    """
    return _meanwhile(_prepare_detection)


def detect_panorama(panorama: io.Panorama, job: DetectJob, metadata: Any = None) -> tuple[Any, Any, dict[str, Any]]:
    """Run detection on a loaded panorama; returns ``(analysis image, DetectResult, document)``.

    ``metadata``: the file's :class:`envlight.metadata.PhotoMetadata` (None: nothing known);
    see :func:`_detect_photo` for what it adds.
    """
    prepare_detection().result()
    from envlight.effects import EffectsParams, apply_effects, prepare_scoring
    from envlight.sun import orient_lights

    effects = job.effects or EffectsParams()

    if job.pseudo_hdr:  # thesis §4.4 order: an LDR input becomes its pseudo-HDR first
        from envlight.hdr import pseudo_hdr_panorama

        panorama = pseudo_hdr_panorama(panorama)
    # the adaptive step's truth, beside detection; used if detection analysed these very
    # pixels, not a yaw-rolled or cropped-canvas copy (decide_effects checks). An LDR photo's
    # truth is its estimated radiance, known once the clipped lights are estimated.
    def score(pixels: Any) -> Any:
        return _meanwhile(prepare_scoring, pixels, effects)

    from envlight.detect import estimates_clipped

    scoring = None if estimates_clipped(job.params, panorama.clip_level) else score(panorama.pixels)
    image, result, document, scoring = _detect_photo(panorama, job, metadata, scoring=scoring, score=score)
    return image, result, orient_lights(apply_effects(document, image, effects, rig=job.rig, scoring=scoring.result()))


def read_for_detect(path: str | Path, job: DetectJob) -> tuple[io.Panorama, Any]:
    """Read a panorama and its photo-sphere metadata (a GPano-cropped partial panorama
    is accepted whatever its aspect ratio)."""
    from envlight.metadata import PhotoMetadata, bound_canvas, parse_metadata

    metadata = PhotoMetadata()
    if job.read_metadata:
        raw = io.read_photo_metadata(path)
        metadata = bound_canvas(parse_metadata(raw.xmp, raw.exif, raw.gps, raw.problems), job.max_pixels)
    if metadata.crop is not None and not job.allow_aspect:
        job = dataclasses.replace(job, allow_aspect=True)
    prepare_detection()  # meanwhile: the decode below releases the GIL
    return read_for_job(path, job, reduced=metadata.crop is None), metadata


def _detect_photo(panorama: io.Panorama, job: DetectJob, metadata: Any, *, scoring: Any, score: Callable[[Any], Any]) -> tuple[Any, Any, dict[str, Any], Any]:
    """Detection with the photo-sphere steps of docs/sun.md: a partial panorama is placed in
    its full canvas with an unknown-area mask, ``--yaw`` rolls whole columns, an LDR photo's
    clipped lights get their estimated energy (:func:`envlight.detect.recover_for_detect`),
    and the sun step (:func:`envlight.sun.apply_sun`) labels the sun, estimates a clipped
    sun's energy and adds world directions when a heading is known. ``scoring``: the
    adaptive step's truth in the making, or None to start it (``score``) on the radiance
    detection measures; returned with the rest."""
    import numpy as np

    from envlight.detect import analysis_image, at_clip_level, detect, recover_for_detect
    from envlight.metadata import PhotoMetadata, place_in_canvas, wrap_degrees
    from envlight.rig import rig_document
    from envlight.sun import SunParams, annotate_document, apply_sun

    metadata = PhotoMetadata() if metadata is None else metadata
    if job.photo is not None:
        metadata = job.photo.apply(metadata)
    clip_level = panorama.clip_level
    valid = None
    reference = panorama  # what pixel coordinates in the document refer to
    if metadata.crop is not None:
        planes = panorama.pixels
        at_clip = panorama.clipped  # a merged bracket's (full size: a crop is read unreduced)
        if at_clip is None and clip_level is not None:
            at_clip = at_clip_level(planes, clip_level)
        if at_clip is not None:
            planes = np.concatenate([planes, at_clip[:, :, None]], axis=2)
        canvas, valid = place_in_canvas(planes, metadata.crop, max_width=canvas_width(metadata.crop, planes.shape[:2], job.analysis_width))
        image = np.ascontiguousarray(canvas[:, :, :3])
        clipped = np.ascontiguousarray(canvas[:, :, 3]) if at_clip is not None else None
        full = np.broadcast_to(np.zeros((1, 1, 3), np.float32), (metadata.crop.full_height, metadata.crop.full_width, 3))
        reference = dataclasses.replace(panorama, pixels=full, source_size=None, reduce=1)
    else:
        image, clipped = analysis_image(panorama.pixels, job.analysis_width, clip_level=clip_level, clipped=panorama.clipped)
    extra: dict[str, Any] = {}
    if job.yaw_deg:
        width = image.shape[1]
        shift = int(round(job.yaw_deg / 360.0 * width))
        applied = shift * 360.0 / width
        image = np.roll(image, -shift, axis=1)
        clipped = None if clipped is None else np.roll(clipped, -shift, axis=1)
        valid = None if valid is None else np.roll(valid, -shift, axis=1)
        if metadata.heading_deg is not None:
            metadata = dataclasses.replace(metadata, heading_deg=wrap_degrees(metadata.heading_deg + applied))
        extra["yaw_deg"] = applied
    recovered = recover_for_detect(image, job.params, clip_level=clip_level, clipped=clipped, recover=job.recover, valid=valid)
    if scoring is None:
        scoring = score(image if recovered is None else recovered.image)
    result = detect(image, job.params, clip_level=clip_level, clipped=clipped, valid=valid, recovered=recovered)
    document = rig_document(result, reference, extra_params=job.record())
    if reference is not panorama:
        document["input"] = panorama.input_record()
    sun = apply_sun(result.lights, result.labels, image, metadata, job.sun or SunParams(), valid=valid,
                    clip_level=saturation_level(panorama), cct_method=job.params.cct_method,
                    merged=panorama.made_by == "bracket")
    width = int(getattr(reference, "source_width", reference.width))
    height = int(getattr(reference, "source_height", reference.height))
    document = annotate_document(document, sun, metadata, width=width, height=height, extra=extra)
    if result.radiance is not None:  # the adaptive step decides on the estimated radiance
        image = result.radiance
    return image, dataclasses.replace(result, lights=sun.lights), document, scoring


#: A partial panorama's canvas is analysed at no more than this many times the stored
#: image's pixels (or :data:`DEFAULT_ANALYSIS_WIDTH` × half of it, if that is more): the
#: unknown area carries no information, and a 100 KB JPEG whose GPano claims a 16000×8000
#: canvas around a 512×256 crop took 10 GB and 31 s with ``--quality best`` (no cap).
CANVAS_FACTOR = 16


def canvas_width(crop: Any, image_shape: tuple[int, int], analysis_width: int | None) -> int | None:
    """The canvas width :func:`envlight.metadata.place_in_canvas` may use for ``crop``:
    ``analysis_width``, capped so the canvas has at most ``CANVAS_FACTOR ×`` the stored
    image's pixels (``image_shape`` (H, W)) or ``DEFAULT_ANALYSIS_WIDTH² / 2``, whichever is more."""
    import math

    budget = max(CANVAS_FACTOR * image_shape[0] * image_shape[1], DEFAULT_ANALYSIS_WIDTH * DEFAULT_ANALYSIS_WIDTH // 2)
    cap = crop.full_width if crop.full_width * crop.full_height <= budget else max(2, int(math.sqrt(2 * budget)))
    return cap if analysis_width is None else min(analysis_width, cap)


def saturation_level(panorama: io.Panorama) -> float | None:
    """The value at which ``panorama``'s linear pixels saturate, for the sun step's
    clipped-sun energy (docs/sun.md): an LDR photo's clip level, a merged bracket's value of
    pixels clipped in every frame (docs/hdr.md), None for other HDRs and ``--thesis`` runs
    (encoded values). Detection itself treats a merged bracket as HDR (its growth, no LDR
    clip prior)."""
    if not panorama.linearised:
        return None
    return panorama.clip_level if panorama.clip_level is not None else panorama.clipped_value


def decode_reduction(path: str | Path, job: DetectJob) -> int:
    """The JPEG decode reduction for ``job``: 1, or with ``fast_decode`` the largest of
    8, 4, 2 that still leaves at least ``analysis_width`` columns (only for JPEG input)."""
    if not job.fast_decode or job.analysis_width is None or Path(path).suffix.lower() not in (".jpg", ".jpeg"):
        return 1
    width, _ = io.read_image_size(path)
    for factor in (8, 4, 2):
        if -(-width // factor) >= job.analysis_width:
            return factor
    return 1


def read_for_job(path: str | Path, job: DetectJob, *, reduced: bool = True) -> io.Panorama:
    """Read an input the way ``job`` asks (linearised or not, reduced JPEG decode or not);
    with ``reduced`` the loader already area-downsamples to ``analysis_width``."""
    return io.read_panorama(
        path,
        linearise=not job.params.thesis,
        allow_aspect=job.allow_aspect,
        max_pixels=job.max_pixels,
        reduce=decode_reduction(path, job),
        max_width=job.analysis_width if reduced else None,
    )


def detect_file(path: str | Path, outdir: str | Path | None, job: DetectJob, *, folder: Path | None = None) -> JobResult:
    """Detect lights in one panorama file and write ``OUTDIR/<stem>/lights.json`` & co.

    ``outdir=None`` writes nothing (the document is still returned); ``folder`` overrides
    ``OUTDIR/<stem>`` (see :func:`output_folders`).
    """
    panorama, metadata = read_for_detect(path, job)
    if outdir is not None and job.images:
        from envlight.draw import display_image

        shown = _meanwhile(display_image, panorama.pixels, linear=not job.params.thesis)
    else:
        shown = None
    image, result, document = detect_panorama(panorama, job, metadata)
    if outdir is None:
        return JobResult(str(path), document, ())
    folder = output_folder(outdir, path) if folder is None else folder
    # the early display image is of the loaded pixels: used if detection analysed those very
    # pixels (not a yaw-rolled, cropped-canvas or pseudo-HDR copy)
    display = shown.result() if shown is not None and image is panorama.pixels else None
    written = write_detect_artefacts(folder, image, result, document, job, shown=display)
    return JobResult(str(path), document, tuple(str(p) for p in written))


def _meanwhile(function: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Start ``function(*args, **kwargs)`` in a thread of its own and return its Future: for
    work that needs no detection result and runs in numpy/OpenCV, which release the GIL, so
    it proceeds beside detection (detection's imports, the overlay's display image, the
    adaptive step's truth)."""
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="envlight-meanwhile")
    future = pool.submit(function, *args, **kwargs)
    pool.shutdown(wait=False)
    return future


def write_detect_artefacts(folder: Path, image: Any, result: Any, document: dict[str, Any], job: DetectJob, *,
                           shown: Any = None) -> list[Path]:
    """Write lights.json (last, so its presence means the set is complete) and the rest.

    If any write fails, the files this call already wrote are removed again (and the
    folder, if this call created it and it is left empty), so no half set remains.
    ``shown``: the display image of ``image`` if already computed (:func:`envlight.draw.overlay`).
    """
    written: list[Path] = []
    created = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        _write_detect_artefacts(folder, image, result, document, job, written, shown)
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


def _write_detect_artefacts(folder: Path, image: Any, result: Any, document: dict[str, Any], job: DetectJob, written: list[Path],
                            shown: Any = None) -> None:
    from envlight.draw import label_mask, overlay
    from envlight.rig import params_to_dict

    if job.keep_stages:
        stages = result.stages
        for name, array in (("luminance", stages.luminance), ("contrast", stages.contrast), ("normalised", stages.normalised)):
            target = folder / f"{name}.exr"
            io.write_exr(target, array, dtype="float", channels="Y", attributes={"envlight:stage": name})
            written.append(target)
        regions = {"params": params_to_dict(result.params), "regions": list(stages.regions)}
        io.write_json(folder / "regions.json", regions)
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


def replace_params(job: DetectJob, **changes: Any) -> DetectJob:
    """A copy of ``job`` with some detection parameters changed."""
    return dataclasses.replace(job, params=dataclasses.replace(job.params, **changes))


# --------------------------------------------------------------------------- run (chained)

MANIFEST_NAME = "manifest.json"


@dataclass(frozen=True)
class StageRun:
    """One stage of ``envlight run``: its name, the parameters that determine its
    artefacts, and a callable writing them into a folder (returns the paths written)."""

    name: str
    params: dict[str, Any]
    execute: Any  # Callable[[str, Path], list[Path]]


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


def run_file(path: str | Path, outdir: str | Path, stages: list[StageRun], *, folder: Path | None = None) -> tuple[dict[str, Any], list[str]]:
    """Run ``stages`` in order on one input into ``OUTDIR/<stem>/`` (or ``folder``), skipping
    any stage whose input hash and parameters match ``manifest.json``. Returns (manifest,
    names of stages actually run). The manifest is rewritten after each stage."""
    from envlight import __version__

    path = Path(path)
    io.read_image_size(path)  # fail early, with the usual message, on a bad input
    folder = output_folder(outdir, path) if folder is None else folder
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
        params = _jsonable(stage.params)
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


def _jsonable(value: Any) -> Any:
    """Round-trip through JSON so comparisons with a stored manifest are exact."""
    import json

    return json.loads(io.dumps_json(value))


def detect_stage(job: DetectJob) -> StageRun:
    """The detect stage of ``envlight run``."""
    from envlight.rig import params_to_dict

    def execute(path: str, folder: Path) -> list[Path]:
        panorama, metadata = read_for_detect(path, job)
        image, result, document = detect_panorama(panorama, job, metadata)
        return write_detect_artefacts(folder, image, result, document, job)

    params = params_to_dict(job.params) | job.record() | {"keep_stages": job.keep_stages, "images": job.images}
    return StageRun("detect", params, execute)


#: The pseudo-HDR artefact of ``envlight run`` (LDR inputs only), which the cube map uses.
PSEUDO_HDR_NAME = "hdr.exr"


def pseudo_hdr_stage(*, allow_aspect: bool = False, max_pixels: int = io.DEFAULT_MAX_PIXELS) -> StageRun:
    """The thesis's §4.4 stage of ``envlight run``: an LDR input's pseudo-HDR as
    ``OUTDIR/<stem>/hdr.exr`` (float), written by :func:`envlight.io.write_merge` as
    ``envlight hdr`` writes it (the same header attributes; no mask); an HDR input is
    already HDR and gets no artefact."""
    from envlight.hdr import PseudoHDRParams, panorama_codes, pseudo_hdr
    from envlight.rig import params_to_dict

    params = PseudoHDRParams()

    def execute(path: str, folder: Path) -> list[Path]:
        panorama = io.read_panorama(path, allow_aspect=allow_aspect, max_pixels=max_pixels)
        if panorama.kind != "ldr":
            (folder / PSEUDO_HDR_NAME).unlink(missing_ok=True)  # a stale one would feed the cube map
            return []
        target = folder / PSEUDO_HDR_NAME
        io.write_merge(target, pseudo_hdr(panorama_codes(panorama), params), [path], stage="pseudo-hdr (thesis 4.4)")
        return [target]

    return StageRun("pseudo_hdr", params_to_dict(params), execute)
