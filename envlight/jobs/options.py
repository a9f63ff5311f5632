"""The options of a ``detect`` job, built once: presets, thesis mode, photo-sphere overrides.

:class:`DetectJob` is everything detection needs beyond the input path; :func:`detect_job`
builds it from a command line's values (``envlight detect``, ``run`` and ``preview`` all
call it), :func:`quality_job` from a ``--quality`` preset and explicit fields.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from envlight.detect import DetectParams
from envlight.errors import check_choice, check_range
from envlight.limits import InputLimits

if TYPE_CHECKING:  # types only: effects and sun (and what only they use) load in prepare_detection's thread
    from envlight.effects import EffectsParams
    from envlight.metadata import PhotoOverrides
    from envlight.recover import RecoverParams
    from envlight.sun import SunParams

#: Default analysis width: detection runs on the panorama area-downsampled to this many
#: columns (0.18° per pixel), or at full size if smaller. See docs/performance.md.
DEFAULT_ANALYSIS_WIDTH = 2048


@dataclass(frozen=True)
class DetectJob:
    """Everything a ``detect`` run needs beyond the input path."""

    params: DetectParams = field(default_factory=DetectParams)
    #: detect on the panorama area-downsampled to this many columns (None: full size)
    analysis_width: int | None = DEFAULT_ANALYSIS_WIDTH
    limits: InputLimits = field(default_factory=InputLimits)
    keep_stages: bool = False
    images: bool = True  # write mask.png and overlay.jpg
    #: decode JPEGs at 1/2, 1/4 or 1/8 size in the DCT domain, as far as the result is
    #: still ≥ analysis_width wide (see :func:`envlight.jobs.photo.decode_reduction`,
    #: io.read_panorama's bias note): on by default (a fraction of the decode's time and
    #: memory, no error added: docs/performance.md, docs/accuracy.md);
    #: ``analysis_width=None`` (``--quality best``) decodes every pixel
    fast_decode: bool = True
    #: Photo-sphere metadata and the sun (docs/sun.md): read the file's GPano XMP / EXIF,
    #: command-line overrides, ``--yaw`` in degrees, and the sun step's parameters (None =
    #: defaults). Recorded in the ``metadata``/``sun`` blocks, not in ``params``.
    read_metadata: bool = True
    photo: PhotoOverrides | None = None
    yaw_deg: float = 0.0
    sun: SunParams | None = None
    #: "adaptive" (default): only the effects the scene calls for (envlight.effects);
    #: "full": every detected light (thesis behaviour). Both get the ``effects`` block.
    rig: str = "adaptive"
    #: the adaptive step's thresholds (None = defaults).
    effects: EffectsParams | None = None
    #: the clipped-light estimate's parameters (None = defaults).
    recover: RecoverParams | None = None
    #: thesis §4.4 order: replace an LDR input by its pseudo-HDR (envlight.hdr) before detection.
    pseudo_hdr: bool = False
    #: the ``--quality`` preset this job was built from (:data:`QUALITY_PRESETS`), or None.
    quality: str | None = None

    def sun_params(self) -> SunParams:
        """The sun step's parameters: ``sun`` as given, else the defaults with ``recover``'s
        ground albedo and clear-sky turbidity — one sky and ground for the image's own sun
        estimate and the sun step's bound (a ``sun`` built from this one, as ``--sun-tolerance``
        does, keeps them)."""
        from envlight.recover import RecoverParams
        from envlight.sun import SunParams

        if self.sun is not None:
            return self.sun
        recover = self.recover or RecoverParams()
        return SunParams(ground_albedo=recover.sun_ground_albedo, linke_turbidity=recover.sun_linke_turbidity)

    def record(self) -> dict[str, Any]:
        """The job's settings beyond ``params`` for the JSON ``params`` block."""
        return {
            "analysis_width": self.analysis_width,
            "allow_aspect": self.limits.allow_aspect,
            "max_pixels": self.limits.max_pixels,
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


#: Command-line options that are DetectParams fields (``cct_method`` is ``--cct``).
PARAM_OPTIONS = ("alpha", "beta", "threshold", "grow", "rounds", "size_k", "size_measure", "large", "max_lights", "recover", "cct_method")


def detect_job(options: Mapping[str, Any]) -> DetectJob:
    """The :class:`DetectJob` of a command's option values (None or absent = not given).

    Keys: the :data:`PARAM_OPTIONS`; ``quality`` (a :data:`QUALITY_PRESETS` name, default
    "balanced"), ``thesis``, ``analysis_width``, ``rig``, ``pseudo_hdr``, ``keep_stages``,
    ``images`` (default True), ``allow_aspect``, ``max_pixels``; and the photo-sphere
    options ``lat``, ``lon``, ``capture_time`` (ISO 8601 or EXIF text), ``utc_offset``
    ("±HH:MM"), ``heading``, ``yaw`` (degrees in [-360, 360]), ``sun_tolerance``,
    ``no_metadata``. Explicit values override the preset's; ``--thesis`` implies the full
    rig unless ``rig`` is given. Raises ParameterError naming the option for a bad value.
    """
    explicit: dict[str, Any] = {}
    if options.get("analysis_width") is not None:
        explicit["analysis_width"] = options["analysis_width"]
    if options.get("rig") or options.get("thesis"):  # else the preset's, else DetectJob's "adaptive"
        explicit["rig"] = options.get("rig") or "full"
    job = quality_job(
        options.get("quality") or "balanced",
        params={name: options[name] for name in PARAM_OPTIONS if options.get(name) is not None},
        thesis=bool(options.get("thesis")),
        limits=InputLimits(bool(options.get("allow_aspect")), options.get("max_pixels") or InputLimits().max_pixels),
        keep_stages=bool(options.get("keep_stages")),
        images=options.get("images", True),
        pseudo_hdr=bool(options.get("pseudo_hdr")),
        **explicit,
    )
    return _with_photo_options(job, options)


def _with_photo_options(job: DetectJob, options: Mapping[str, Any]) -> DetectJob:
    """``job`` with the photo-sphere options of :func:`detect_job` applied."""
    from envlight.metadata import PhotoOverrides, parse_offset_option, parse_time_option

    yaw = float(options.get("yaw") or 0.0)
    check_range("yaw", yaw, -360.0, 360.0)
    overrides = PhotoOverrides(
        latitude=options.get("lat"),
        longitude=options.get("lon"),
        time=parse_time_option(options["capture_time"]) if options.get("capture_time") else None,
        heading_deg=options.get("heading"),
        utc_offset_minutes=parse_offset_option(options["utc_offset"]) if options.get("utc_offset") else None,
    )
    # the job's own sun step with the tolerance changed: recover's albedo and turbidity kept
    sun = dataclasses.replace(job.sun_params(), tolerance_deg=options["sun_tolerance"]) if options.get("sun_tolerance") else None
    return dataclasses.replace(job, photo=overrides if overrides != PhotoOverrides() else None, yaw_deg=yaw,
                               sun=sun, read_metadata=not options.get("no_metadata"))


def replace_params(job: DetectJob, **changes: Any) -> DetectJob:
    """A copy of ``job`` with some detection parameters changed."""
    return dataclasses.replace(job, params=dataclasses.replace(job.params, **changes))
