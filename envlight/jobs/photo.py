"""One photo's detection: read it with its metadata, detect, decide the effects, write the set.

The per-input pipeline of ``envlight detect`` (and of ``run``'s detect stage; ``preview``
runs :func:`detect_panorama` on its own full read): :func:`read_for_detect` → :func:`detect_panorama` (partial-sphere canvas,
``--yaw``, the clipped-light estimate, detection, the sun step, the adaptive effects, the
compass) → :func:`envlight.jobs.artefacts.write_detect_artefacts`. :class:`DetectWork` is
the unit a batch maps over inputs. Work that needs no detection result — detection's
imports, the overlay's display image, the adaptive step's truth — runs meanwhile in threads
(:func:`meanwhile`): numpy and OpenCV release the GIL.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from envlight import io
from envlight.jobs.artefacts import write_detect_artefacts
from envlight.jobs.options import DetectJob
from envlight.jobs.sphere import place_sphere, sphere_limits, sphere_metadata

if TYPE_CHECKING:  # types only: effects and sun (and what only they use) load in prepare_detection's thread
    from envlight.detect import DetectResult
    from envlight.metadata import PhotoMetadata
    from envlight.scoring import Scorer
    from envlight.sun import SunParams


def meanwhile(function: Callable[..., Any], *args: Any, **kwargs: Any) -> Future[Any]:
    """Start ``function(*args, **kwargs)`` in a thread of its own and return its Future: for
    work that needs no detection result and runs in numpy/OpenCV, which release the GIL, so
    it proceeds beside detection (detection's imports, the overlay's display image, the
    adaptive step's truth)."""
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="envlight-meanwhile")
    future = pool.submit(function, *args, **kwargs)
    pool.shutdown(wait=False)
    return future


def _prepare_detection() -> None:
    """Import what detection uses and is not loaded yet (effects, scoring and sun: detect,
    recover, metadata and the rest come with ``envlight.jobs`` itself), build the CCT
    method's Planckian table, and run the clipped-light estimate once on a tiny photo (its
    first call pays OpenCV's and LAPACK's set-up, which would otherwise fall on the first
    real photo)."""
    from envlight import cct, effects, recover, sun  # noqa: F401 (effects brings scoring)

    cct.planckian_table()
    tiny = np.full((32, 64, 3), 0.3, np.float32)
    tiny[10:14, 20:26] = 1.0
    recover.recover_clipped(tiny, (tiny[:, :, 0] >= 1.0).astype(np.float32))


@functools.cache
def prepare_detection() -> Future[None]:
    """Start :func:`_prepare_detection` in a thread (:func:`meanwhile`), once per process,
    and return its Future.

    :func:`read_for_detect` starts it just before decoding (after the metadata, whose
    Python work would otherwise share the GIL with it): the decode releases the GIL, so the
    imports and the table are done meanwhile on the other core (docs/performance.md);
    :func:`detect_panorama` waits for it first. Safe because envlight's module-level imports
    form no cycle (concurrent imports of a cycle could deadlock).
    """
    return meanwhile(_prepare_detection)


@dataclass(frozen=True)
class Detection:
    """One photo's detection: ``image`` is the radiance the document was measured on (the
    estimated radiance of an LDR photo with clipped lights), ``as_loaded`` whether it is the
    panorama's own pixels unchanged (no pseudo-HDR, no canvas, no yaw, no downsampling, no
    estimate: the overlay's display image made early from them can be reused), ``scoring`` the adaptive
    step's truth of ``image`` in the making (None: the adaptive step prepares its own)."""

    image: np.ndarray
    result: DetectResult
    document: dict[str, Any]
    as_loaded: bool
    scoring: Future[Scorer] | None


def detect_panorama(panorama: io.Panorama, job: DetectJob, metadata: PhotoMetadata | None = None) -> tuple[np.ndarray, DetectResult, dict[str, Any]]:
    """Run detection on a loaded panorama; returns ``(analysis image, DetectResult, document)``.

    ``metadata``: the file's photo-sphere metadata (None: nothing known); see
    :func:`detect_photo` for what it adds.
    """
    detection = _detect_and_decide(panorama, job, metadata)
    return detection.image, detection.result, detection.document


def _detect_and_decide(panorama: io.Panorama, job: DetectJob, metadata: PhotoMetadata | None) -> Detection:
    """:func:`detect_photo`, then the adaptive effects and the compass on its document."""
    prepare_detection().result()
    from envlight.effects import EffectsParams, apply_effects, prepare_scoring
    from envlight.sun import orient_lights

    effects = job.effects or EffectsParams()
    if job.pseudo_hdr:  # thesis §4.4 order: an LDR input becomes its pseudo-HDR first
        from envlight.hdr import pseudo_hdr_panorama

        panorama = pseudo_hdr_panorama(panorama)

    def score(pixels: np.ndarray) -> Future[Scorer]:
        return meanwhile(prepare_scoring, pixels, effects)

    detection = detect_photo(panorama, job, metadata, score=score)
    scoring = None if detection.scoring is None else detection.scoring.result()
    document = apply_effects(detection.document, detection.image, effects, rig=job.rig, scoring=scoring)
    # a pseudo-HDR input is not the loaded pixels, whatever detection did with it
    return dataclasses.replace(detection, document=orient_lights(document), as_loaded=detection.as_loaded and not job.pseudo_hdr)


def read_for_detect(path: str | Path, job: DetectJob, *, full_resolution: bool = False) -> tuple[io.Panorama, PhotoMetadata]:
    """Read a panorama and its photo-sphere metadata (a GPano-cropped partial panorama
    is accepted whatever its aspect ratio); ``full_resolution``: every pixel decoded (no
    reduced JPEG decode, no downsampling to the analysis width; ``preview`` renders them)."""
    from envlight.metadata import PhotoMetadata

    metadata = sphere_metadata(path, job.limits) if job.read_metadata else PhotoMetadata()
    job = dataclasses.replace(job, limits=sphere_limits(job.limits, metadata.crop))
    prepare_detection()  # meanwhile: the decode below releases the GIL
    if full_resolution:
        return io.read_panorama(path, linearise=not job.params.thesis, **job.limits.read_options()), metadata
    return read_for_job(path, job, reduced=metadata.crop is None), metadata


def detect_photo(panorama: io.Panorama, job: DetectJob, metadata: PhotoMetadata | None, *,
                 score: Callable[[np.ndarray], Future[Scorer]] | None = None) -> Detection:
    """Detection with the photo-sphere steps of docs/sun.md: a partial panorama is placed in
    its full canvas with an unknown-area mask, ``--yaw`` rolls whole columns, an LDR photo's
    clipped lights get their estimated energy (:func:`envlight.detect.recover_for_detect`;
    no blob is the sun where place and time put it below the horizon), and the sun step (:func:`envlight.sun.apply_sun`) labels the sun, estimates a clipped
    sun's energy and adds the sun and orientation blocks. ``score``: if given, starts the
    adaptive step's truth of the radiance detection measures (once the canvas, the yaw and the
    estimate have made it) beside detection."""
    from envlight.clipping import recover_for_detect
    from envlight.detect import detect
    from envlight.metadata import PhotoMetadata
    from envlight.rig import rig_document
    from envlight.sun import annotate_document, apply_sun

    metadata = PhotoMetadata() if metadata is None else metadata
    if job.photo is not None:
        metadata = job.photo.apply(metadata)
    image, clipped, valid, reference, as_loaded = _analysis_canvas(panorama, job, metadata)
    extra: dict[str, Any] = {}
    if job.yaw_deg:
        image, clipped, valid, metadata, extra["yaw_deg"] = _rolled(image, clipped, valid, metadata, job.yaw_deg)
        as_loaded = False
    clip_level = panorama.clip_level
    recovered = recover_for_detect(image, job.params, clip_level=clip_level, clipped=clipped, recover=job.recover, valid=valid,
                                   sun_above_horizon=_sun_above_horizon(metadata, job.sun_params()))
    estimated = recovered is not None and bool(recovered.estimates)
    scoring = None
    if score is not None:  # the truth: the radiance detection measures (estimated, unknown area zeroed)
        truth = image
        if estimated:
            truth = recovered.image if valid is None else np.where(valid[:, :, None], recovered.image, np.float32(0.0))
        scoring = score(truth)
    result = detect(image, job.params, clip_level=clip_level, clipped=clipped, valid=valid, recovered=recovered)
    document = rig_document(result, reference, extra_params=job.record())
    if metadata.crop is not None:  # the document's pixels are the canvas's; the input is the file
        document["input"] = panorama.input_record()
    sun = apply_sun(result.lights, result.labels, image, metadata, job.sun_params(), valid=valid,
                    clip_level=saturation_level(panorama), cct_method=job.params.cct_method,
                    merged=panorama.made_by == "bracket")
    document = annotate_document(document, sun, metadata, width=reference.source_width, height=reference.source_height, extra=extra)
    if result.radiance is not None:  # the adaptive step decides on the estimated radiance
        image = result.radiance
    return Detection(image, dataclasses.replace(result, lights=sun.lights), document, as_loaded and not estimated, scoring)


def _sun_above_horizon(metadata: PhotoMetadata, params: SunParams) -> bool | None:
    """Whether the photo's place and time put the sun above the horizon
    (:func:`envlight.sun.photo_solar_position`, as the sun step computes it); None without them."""
    from envlight.sun import photo_solar_position

    return photo_solar_position(metadata, params).above_horizon if metadata.has_place_and_time else None


def _analysis_canvas(panorama: io.Panorama, job: DetectJob, metadata: PhotoMetadata) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, io.Panorama, bool]:
    """The image detection analyses: ``(image, clipped, valid, reference, as_loaded)``.

    A partial panorama (``metadata.crop``) is placed in its full canvas with its clip map
    and a ``valid`` mask; ``reference`` is what the document's pixel coordinates refer to
    (the canvas then); ``as_loaded``: ``image`` is ``panorama.pixels`` itself."""
    from envlight.clipping import analysis_image, at_clip_level

    clip_level = panorama.clip_level
    if metadata.crop is None:
        image, clipped = analysis_image(panorama.pixels, job.analysis_width, clip_level=clip_level, clipped=panorama.clipped)
        as_loaded = job.analysis_width is None or job.analysis_width >= panorama.pixels.shape[1]
        return image, clipped, None, panorama, as_loaded
    planes = panorama.pixels
    at_clip = panorama.clipped  # a merged bracket's (full size: a crop is read unreduced)
    if at_clip is None and clip_level is not None:
        at_clip = at_clip_level(planes, clip_level)
    if at_clip is not None:
        planes = np.concatenate([planes, at_clip[:, :, None]], axis=2)
    canvas, valid = place_sphere(planes, metadata.crop, job.analysis_width)
    image = np.ascontiguousarray(canvas[:, :, :3])
    clipped = np.ascontiguousarray(canvas[:, :, 3]) if at_clip is not None else None
    full = np.broadcast_to(np.zeros((1, 1, 3), np.float32), (metadata.crop.full_height, metadata.crop.full_width, 3))
    reference = dataclasses.replace(panorama, pixels=full, source_size=None, reduce=1)
    return image, clipped, valid, reference, False


def _rolled(image: np.ndarray, clipped: np.ndarray | None, valid: np.ndarray | None, metadata: PhotoMetadata,
            yaw_deg: float) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, PhotoMetadata, float]:
    """``--yaw``: every plane rolled by whole columns so azimuth ``yaw_deg`` becomes the
    centre; the heading follows. Returns the planes, the metadata and the yaw applied."""
    from envlight.metadata import wrap_degrees

    width = image.shape[1]
    shift = int(round(yaw_deg / 360.0 * width))
    applied = shift * 360.0 / width
    image = np.roll(image, -shift, axis=1)
    clipped = None if clipped is None else np.roll(clipped, -shift, axis=1)
    valid = None if valid is None else np.roll(valid, -shift, axis=1)
    if metadata.heading_deg is not None:
        metadata = dataclasses.replace(metadata, heading_deg=wrap_degrees(metadata.heading_deg + applied))
    return image, clipped, valid, metadata, applied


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
    return io.read_panorama(path, linearise=not job.params.thesis, **job.limits.read_options(),
                            reduce=decode_reduction(path, job), analysis_width=job.analysis_width if reduced else None)


@dataclass(frozen=True)
class JobResult:
    """What a job did: its input, the JSON document and every file written."""

    path: str
    document: dict[str, Any]
    artefacts: tuple[str, ...]


def detect_file(path: str | Path, folder: Path | None, job: DetectJob) -> JobResult:
    """Detect lights in one panorama file and write ``folder``/lights.json & co
    (:func:`envlight.jobs.artefacts.write_detect_artefacts`); ``folder=None`` writes nothing
    (the document is still returned)."""
    panorama, metadata = read_for_detect(path, job)
    shown = None
    if folder is not None and job.images and not (job.pseudo_hdr or job.yaw_deg or metadata.crop):  # else not the pixels analysed
        from envlight.draw import display_image

        shown = meanwhile(display_image, panorama.pixels, linear=not job.params.thesis)
    detection = _detect_and_decide(panorama, job, metadata)
    if folder is None:
        return JobResult(str(path), detection.document, ())
    # the early display image is of the loaded pixels: used if detection analysed those very
    # pixels (not a yaw-rolled, cropped-canvas, estimated or pseudo-HDR copy)
    display = shown.result() if shown is not None and detection.as_loaded else None
    written = write_detect_artefacts(folder, detection.image, detection.result, detection.document, job, shown=display)
    return JobResult(str(path), detection.document, tuple(str(p) for p in written))


@dataclass(frozen=True)
class DetectWork:
    """``envlight detect`` for one file, as a batch maps it (:func:`envlight.batch.run_batch`):
    picklable, so pools and Dask workers can run it."""

    job: DetectJob

    def __call__(self, path: str, folder: str) -> tuple[dict[str, Any], tuple[str, ...]]:
        result = detect_file(path, Path(folder), self.job)
        return result.document, result.artefacts
