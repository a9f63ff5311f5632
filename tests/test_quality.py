"""Tests of the --quality presets (envlight.jobs) and the reduced JPEG decode (envlight.io)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from envlight import io
from envlight.errors import ParameterError
from envlight.jobs import DEFAULT_ANALYSIS_WIDTH, QUALITY_PRESETS, DetectJob, quality_job
from envlight.jobs.photo import decode_reduction


def jpeg(path, codes: np.ndarray, quality: int = 100):
    io.write_image(path, codes, quality=quality)
    return path


def test_presets_map_to_job_fields() -> None:
    assert set(QUALITY_PRESETS) == {"fast", "balanced", "best"}
    fast, balanced, best = (quality_job(q) for q in ("fast", "balanced", "best"))
    assert fast.fast_decode and fast.analysis_width == 512
    # balanced is the plain default job, so the default output does not change
    assert balanced.analysis_width == DEFAULT_ANALYSIS_WIDTH == DetectJob().analysis_width
    assert balanced.params == DetectJob().params and balanced.rig == DetectJob().rig
    assert best.analysis_width is None and best.params.max_lights == 16 and best.rig == "adaptive" and best.params.stop_ratio == 5.0
    assert best.effects.max_step_increase == 0.0 and best.effects.max_total_increase == 0.0  # nothing folded
    assert fast.effects is None and balanced.effects is None
    assert [j.record()["quality"] for j in (fast, balanced, best)] == ["fast", "balanced", "best"]


def test_explicit_values_override_the_preset() -> None:
    job = quality_job("best", params={"max_lights": 2}, analysis_width=300, rig="adaptive")
    assert job.params.max_lights == 2 and job.analysis_width == 300 and job.rig == "adaptive"
    assert quality_job("fast", thesis=True).params.thesis


def test_unknown_preset_lists_the_valid_ones() -> None:
    with pytest.raises(ParameterError, match="'balanced', 'best', 'fast'"):
        quality_job("ultra")


def test_reduced_decode_size_and_input_record(tmp_path) -> None:
    codes = np.full((128, 256, 3), 120, np.uint8)
    path = jpeg(tmp_path / "flat.jpg", codes)
    full = io.read_panorama(path)
    for factor in (2, 4, 8):
        small = io.read_panorama(path, reduce=factor)
        assert small.pixels.shape == (128 // factor, 256 // factor, 3)
        record = small.input_record()
        assert (record["width"], record["height"], record["decode_reduce"]) == (256, 128, factor)
        # a flat image decodes to the same value at any scale
        np.testing.assert_allclose(small.pixels, full.pixels[: 128 // factor, : 256 // factor], atol=1e-6)
    assert "decode_reduce" not in full.input_record()


def test_reduced_decode_averages_encoded_values_so_texture_darkens(tmp_path) -> None:
    # 1-pixel checkerboard of codes 40 / 240: the DCT-domain reduction averages the codes
    # (≈ 140 → 0.26 linear) where an area average of the linear values gives ≈ 0.44.
    yy, xx = np.mgrid[0:128, 0:256]
    codes = np.where((yy + xx) % 2 == 0, 40, 240).astype(np.uint8)[:, :, None].repeat(3, axis=2)
    path = jpeg(tmp_path / "checker.jpg", codes)
    linear_mean = float(io.read_panorama(path).pixels.mean())
    reduced_mean = float(io.read_panorama(path, reduce=8).pixels.mean())
    assert reduced_mean < 0.8 * linear_mean


def test_reduce_is_refused_where_it_does_not_apply(tmp_path) -> None:
    path = jpeg(tmp_path / "a.jpg", np.zeros((16, 32, 3), np.uint8))
    with pytest.raises(ParameterError, match="reduce=3"):
        io.read_panorama(path, reduce=3)
    exr = tmp_path / "a.exr"
    io.write_exr(exr, np.zeros((16, 32, 3), np.float32))
    with pytest.raises(ParameterError, match="JPEG input only"):
        io.read_panorama(exr, reduce=2)


def test_decode_reduction_keeps_the_analysis_width(tmp_path) -> None:
    path = jpeg(tmp_path / "b.jpg", np.zeros((128, 256, 3), np.uint8))
    fast = DetectJob(fast_decode=True, analysis_width=64)
    assert decode_reduction(path, fast) == 4  # 256/4 = 64 ≥ 64, 256/8 = 32 < 64
    assert decode_reduction(path, DetectJob(fast_decode=True, analysis_width=512)) == 1
    assert decode_reduction(path, DetectJob(fast_decode=False, analysis_width=64)) == 1
    assert decode_reduction(path, DetectJob(fast_decode=True, analysis_width=None)) == 1


def test_cli_quality_presets_and_overrides(tmp_path) -> None:
    from click.testing import CliRunner

    from envlight.cli import cli

    codes = np.full((256, 512, 3), 60, np.uint8)
    codes[40:48, 100:108] = 255  # a small clipped lamp
    path = jpeg(tmp_path / "pano.jpg", codes, quality=90)
    runner = CliRunner()

    def run(*args: str) -> dict:
        result = runner.invoke(cli, ["detect", str(path), "-o", str(tmp_path / "out"), "--json", "-", "--no-images", *args])
        assert result.exit_code == 0, result.output
        return json.loads(result.stdout)

    default = run()
    assert default["params"]["quality"] == "balanced" and default["params"]["analysis_width"] == DEFAULT_ANALYSIS_WIDTH
    fast = run("--quality", "fast", "--analysis-width", "128")
    assert fast["params"]["quality"] == "fast" and fast["params"]["analysis_width"] == 128
    assert fast["input"]["width"] == 512 and fast["input"]["decode_reduce"] == 4
    assert all(0 <= light["pixel"][0] < 512 for light in fast["lights"])  # file pixels, not decoded ones
    best = run("--quality", "best", "--max-lights", "3", "--rig", "full")
    assert best["params"]["max_lights"] == 3 and best["params"]["rig"] == "full" and best["params"]["analysis_width"] is None
    best = run("--quality", "best")
    assert best["effects"]["params"]["max_step_increase"] == 0.0 and best["effects"]["folded"] == []
    bad = runner.invoke(cli, ["detect", str(path), "--quality", "ultra"])
    assert bad.exit_code == 2
