"""The per-input layer (envlight.jobs): options built once, units of work, artefact sets."""

from __future__ import annotations

import json
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from envlight import io
from envlight.errors import (
    INTERNAL_ERROR_EXIT_CODE,
    ImageShapeError,
    InputError,
    OutputError,
    ParameterError,
    describe_failure,
)
from envlight.jobs import CubemapWork, DetectJob, DetectWork, RunWork, all_or_nothing, detect_job
from envlight.limits import InputLimits
from tests.clitools import run_cli as _run


def _pano(path: Path, height: int = 32) -> Path:
    """A small HDR panorama with one bright lamp (a light to detect)."""
    pixels = np.full((height, 2 * height, 3), 0.2, np.float32)
    pixels[height // 4 : height // 4 + 2, height // 2 : height // 2 + 2] = 50.0
    io.write_exr(path, pixels, dtype="float")
    return path


# --------------------------------------------------------------------------- options


def test_detect_job_resolves_the_presets_and_lets_explicit_options_win() -> None:
    assert detect_job({}).analysis_width == 2048 and detect_job({}).quality == "balanced"
    assert detect_job({"quality": "fast"}).analysis_width == 512
    best = detect_job({"quality": "best"})
    assert best.analysis_width is None and best.params.max_lights == 16 and best.effects is not None
    assert detect_job({"quality": "fast", "analysis_width": 300}).analysis_width == 300
    assert detect_job({"quality": "best", "max_lights": 3}).params.max_lights == 3
    assert detect_job({"thesis": True}).rig == "full" and detect_job({"thesis": True}).params.thesis
    assert detect_job({"thesis": True, "rig": "adaptive"}).rig == "adaptive"


def test_detect_job_carries_one_limits_object_and_the_photo_options() -> None:
    job = detect_job({"allow_aspect": True, "max_pixels": 1000, "yaw": 90.0, "lat": 52.0, "lon": 5.0,
                      "capture_time": "2024-06-21T12:00:00+02:00", "sun_tolerance": 4.0, "no_metadata": True})
    assert job.limits == InputLimits(allow_aspect=True, max_pixels=1000)
    assert job.record()["allow_aspect"] is True and job.record()["max_pixels"] == 1000
    assert job.yaw_deg == 90.0 and not job.read_metadata and job.sun is not None and job.sun.tolerance_deg == 4.0
    assert job.photo is not None and job.photo.latitude == 52.0 and job.photo.time is not None
    assert detect_job({}).photo is None and detect_job({}).limits == InputLimits()


@pytest.mark.parametrize("options,name", [({"yaw": 400.0}, "yaw"), ({"yaw": float("nan")}, "yaw"), ({"quality": "ultra"}, "quality"),
                                          ({"capture_time": "yesterday"}, "time"), ({"utc_offset": "+25:00"}, "offset")])
def test_detect_job_refuses_bad_values_naming_them(options, name) -> None:
    with pytest.raises(ParameterError, match=name):
        detect_job(options)


def test_units_of_work_pickle(tmp_path: Path) -> None:
    """Pools and Dask workers receive the work by pickle."""
    for work in (DetectWork(detect_job({"quality": "fast"})), CubemapWork.for_quality("best", face_size=8), RunWork(DetectJob())):
        assert pickle.loads(pickle.dumps(work)) == work


def test_cubemap_work_presets() -> None:
    assert CubemapWork.for_quality("fast").params.filter == "bilinear" and CubemapWork.for_quality("fast").dtype == "half"
    best = CubemapWork.for_quality("best", filter="nearest", layout="strip", limits=InputLimits(True, 99))
    assert (best.params.filter, best.dtype, best.params.layout, best.limits.max_pixels) == ("nearest", "float", "strip", 99)
    with pytest.raises(ParameterError, match="quality"):
        CubemapWork.for_quality("ultra")


# --------------------------------------------------------------------------- artefacts and failures


def test_all_or_nothing_removes_what_it_wrote_and_the_folders_it_made(tmp_path: Path) -> None:
    folder = tmp_path / "a" / "b"

    def write(written: list[Path]) -> None:
        io.write_json(folder / "one.json", {"x": 1})
        written.append(folder / "one.json")
        raise OutputError("disk full")

    with pytest.raises(OutputError):
        all_or_nothing(folder, write)
    assert not (tmp_path / "a").exists()
    assert all_or_nothing(folder, lambda written: written.append(folder)) == [folder]


@pytest.mark.parametrize("exc,code,internal", [(InputError("x.jpg: truncated"), 1, False), (ImageShapeError("bad shape"), 1, False),
                                               (ParameterError("--alpha=nan"), 2, False), (OutputError("read-only"), 3, False),
                                               (MemoryError("Unable to allocate 9 GiB"), 1, False),
                                               (RuntimeError("boom"), INTERNAL_ERROR_EXIT_CODE, True), (KeyError(), INTERNAL_ERROR_EXIT_CODE, True)])
def test_describe_failure_is_one_line_naming_the_input(exc, code, internal) -> None:
    message, exit_code, is_internal = describe_failure(exc, "x.jpg")
    assert (exit_code, is_internal) == (code, internal) and "\n" not in message
    assert message.count("x.jpg") == 1  # named once, even when the exception already names it
    assert message.startswith(type(exc).__name__) == internal


def test_cli_and_batch_report_a_failure_alike(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"not a jpeg")
    summary = tmp_path / "summary.jsonl"
    code, _, err = _run(["detect", str(bad), "-o", str(tmp_path / "out"), "--summary", str(summary)], capsys)
    record = json.loads(summary.read_text().splitlines()[0])
    assert code == 1 and record["exit_code"] == 1
    assert f"envlight: error: {record['error']}" in err


# --------------------------------------------------------------------------- commands


def test_preview_resolves_the_quality_preset(tmp_path: Path, capsys, monkeypatch) -> None:
    import envlight.jobs

    seen = []
    real = envlight.jobs.detect_panorama

    def spy(panorama, job, metadata=None):
        seen.append(job)
        return real(panorama, job, metadata)

    monkeypatch.setattr(envlight.jobs, "detect_panorama", spy)
    pano = _pano(tmp_path / "lamp.exr")
    for quality, width in (("fast", 512), ("best", None)):
        code, _, err = _run(["preview", str(pano), "-o", str(tmp_path / f"{quality}.png"), "--width", "32", "--height", "18", "--quality", quality], capsys)
        assert code == 0, err
        assert seen[-1].analysis_width == width and seen[-1].quality == quality and not seen[-1].images


def test_run_takes_folders_with_the_batch_folder_rule(tmp_path: Path, capsys) -> None:
    photos = tmp_path / "photos"
    photos.mkdir()
    _pano(photos / "a.exr")
    _pano(photos / "b.exr", height=16)
    other = _pano(tmp_path / "a.exr")  # the stem of a different file: a.exr's own folder
    code, _, err = _run(["run", str(photos), str(other), "-o", str(tmp_path / "out")], capsys)
    assert code == 0, err
    for name, source in (("a", photos / "a.exr"), ("b", photos / "b.exr"), ("a.exr", other)):
        manifest = json.loads((tmp_path / "out" / name / "manifest.json").read_text())
        assert manifest["input"]["path"] == str(source) and set(manifest["stages"]) == {"detect", "pseudo_hdr", "cubemap"}
    assert json.loads((tmp_path / "out" / "a" / "lights.json").read_text())["lights"]


@pytest.mark.parametrize("text,option,fractions,fragment", [("1/0", "--exposure-times", True, "not a number or a fraction"),
                                                             ("nan", "--ev", False, "not finite"), ("inf,1", "--ev", False, "not finite"),
                                                             ("1/250", "--ev", False, "not a number")])
def test_number_lists_name_the_option_and_the_item(text, option, fractions, fragment) -> None:
    from envlight.jobs.merge import parse_number_list

    with pytest.raises(ParameterError, match=option) as info:
        parse_number_list(text, option, fractions=fractions)
    assert fragment in str(info.value)


def test_frame_times_from_options() -> None:
    from envlight.jobs.merge import frame_times

    paths = ("a.jpg", "b.jpg")
    assert frame_times(paths, "1/1000, 0.004", None) == ([0.001, 0.004], "--exposure-times")
    times, source = frame_times(paths, None, "-1,1")
    assert np.allclose(times, [0.5, 2.0]) and source.startswith("--ev")
    for exposure_times, ev, fragment in (("1,2", "0,1", "not both"), ("1", None, "1 value(s) for 2"), ("1,1e9", None, "within"), (None, "0", "1 value(s)")):
        with pytest.raises(ParameterError, match=re.escape(fragment)):
            frame_times(paths, exposure_times, ev)


def test_the_command_lines_choices_are_the_librarys() -> None:
    """cli/cubemap keeps light copies of the choices (no numpy at start-up): they must agree."""
    from envlight import io
    from envlight.cli import cubemap as cli_cubemap
    from envlight.jobs import cube

    assert cli_cubemap.FORMATS == cube.FORMATS
    assert set(cli_cubemap.COMPRESSIONS) == set(io.EXR_COMPRESSIONS)
    assert cli_cubemap.EXR_COMPRESSION == cube.EXR_COMPRESSION


def test_ldr_codes_reads_a_16_bit_image_once_to_the_codes_its_decode_gives(tmp_path, monkeypatch):
    """A 16-bit PNG's 8-bit codes straight from the decoder (``rint(c / 257)``) equal the
    codes of its linearised panorama re-encoded (the path it replaced, two decodes); an
    8-bit PNG's are its own; an EXR has none."""
    import cv2

    from envlight.hdr import panorama_codes
    from envlight.jobs.merge import ldr_codes
    from envlight.limits import InputLimits

    rng = np.random.default_rng(1)
    raw = rng.integers(0, 65536, (64, 128, 3), dtype=np.uint16)
    raw[0, :3] = [[0, 0, 0], [65535, 65535, 65535], [128, 385, 386]]  # the ends and rounding edges
    path = tmp_path / "deep.png"
    cv2.imwrite(str(path), raw[:, :, ::-1])
    import envlight.io.read

    decodes = []
    decode = envlight.io.read._read_with_cv2
    monkeypatch.setattr(envlight.io.read, "_read_with_cv2", lambda p, **kw: decodes.append(p) or decode(p, **kw))
    codes, crop = ldr_codes(str(path), InputLimits())
    assert len(decodes) == 1  # once, straight from the decoder
    assert crop is None and codes.dtype == np.uint8 and np.array_equal(codes, panorama_codes(io.read_panorama(path)))
    eight = tmp_path / "eight.png"
    cv2.imwrite(str(eight), codes[:, :, ::-1])
    assert np.array_equal(ldr_codes(str(eight), InputLimits())[0], codes)
    assert ldr_codes(str(tmp_path / "x.exr"), InputLimits()) is None


def test_the_sun_step_takes_the_estimates_ground_albedo() -> None:
    """One albedo for the image's sun estimate and the sun step's ground bound: without sun
    parameters of its own a job's sun step takes ``recover``'s; given, they win."""
    from envlight.jobs import DetectJob
    from envlight.recover import RecoverParams
    from envlight.sun import SunParams

    assert DetectJob().sun_params() == SunParams()
    assert DetectJob(recover=RecoverParams(sun_ground_albedo=0.2)).sun_params().ground_albedo == 0.2
    assert DetectJob(recover=RecoverParams(sun_linke_turbidity=5.0)).sun_params().linke_turbidity == 5.0
    assert DetectJob(recover=RecoverParams(sun_ground_albedo=0.2), sun=SunParams(ground_albedo=0.3)).sun_params().ground_albedo == 0.3
    # --sun-tolerance changes the tolerance only: recover's albedo and turbidity stay the sun step's
    from envlight.jobs.options import _with_photo_options

    tolerant = _with_photo_options(DetectJob(recover=RecoverParams(sun_ground_albedo=0.2, sun_linke_turbidity=5.0)), {"sun_tolerance": 5.0}).sun_params()
    assert (tolerant.tolerance_deg, tolerant.ground_albedo, tolerant.linke_turbidity) == (5.0, 0.2, 5.0)
    # and detection uses them: a photo with place and time records the sun step's parameters
    from datetime import datetime, timezone

    from synthetic import sunny_scene

    from envlight.capture import CaptureParams, photograph
    from envlight.jobs import detect_panorama
    from envlight.metadata import PhotoMetadata
    from envlight.transfer import srgb_to_linear

    photo = srgb_to_linear(photograph(sunny_scene()[0], CaptureParams("mean")) / np.float32(255.0))
    metadata = PhotoMetadata(latitude=52.09, longitude=5.12, time_utc=datetime(2023, 6, 21, 8, 0, tzinfo=timezone.utc),
                             sources={"latitude": "override", "longitude": "override", "time_utc": "override"})
    job = DetectJob(images=False, read_metadata=False, recover=RecoverParams(sun_ground_albedo=0.2, sun_linke_turbidity=5.0))
    block = detect_panorama(io.Panorama.from_array(photo, kind="ldr", path="<sunny>"), job, metadata)[2]["sun"]
    assert block["params"]["ground_albedo"] == 0.2 and block["params"]["linke_turbidity"] == 5.0
