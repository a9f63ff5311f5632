"""Per-input work: options built once, one unit of work per command, artefacts all or nothing.

The layer between the pipeline stages (``envlight.detect``, ``cubemap``, ``hdr``…) and the
command line: a command parses its options, builds its job here, and maps the job's unit
of work over its inputs (directly, or through :mod:`envlight.batch`).

==================  =======================================================================
module              holds
==================  =======================================================================
``options``         :class:`DetectJob` (one options object), ``--quality`` presets,
                    :func:`detect_job` (a command's option values → job)
``photo``           one photo's detection: read with metadata, canvas, yaw, estimate,
                    detect, sun, effects; :class:`DetectWork`
``artefacts``       lights.json & co, written all or nothing
``sphere``          a partial photo sphere: its GPano crop checked, placed in its canvas
``cube``            :class:`CubemapWork`, :class:`EquirectWork`, cube-map files
``merge``           ``envlight hdr``'s :class:`MergeWork` (frames, times, the merge, its file)
``run``             ``envlight run``'s stages and manifest; :class:`RunWork`
==================  =======================================================================
"""

from envlight.jobs.artefacts import all_or_nothing, write_detect_artefacts
from envlight.jobs.cube import CubemapWork
from envlight.jobs.options import (
    DEFAULT_ANALYSIS_WIDTH,
    QUALITY_PRESETS,
    DetectJob,
    detect_job,
    quality_job,
    replace_params,
)
from envlight.jobs.photo import DetectWork, JobResult, detect_file, detect_panorama, read_for_detect
from envlight.jobs.run import RunWork

__all__ = [
    "DEFAULT_ANALYSIS_WIDTH", "QUALITY_PRESETS", "CubemapWork", "DetectJob", "DetectWork", "JobResult", "RunWork",
    "all_or_nothing", "detect_file", "detect_job", "detect_panorama", "quality_job", "read_for_detect", "replace_params",
    "write_detect_artefacts",
]
