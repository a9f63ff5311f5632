"""Tests of envlight.evaluate: the accuracy metrics on cases with known answers."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from envlight.ambient import sh_project
from envlight.errors import ImageShapeError, InputError, ParameterError
from envlight.evaluate import (
    EvalParams,
    brute_force_irradiance,
    constant_environment_matte,
    evaluate_rig,
    fibonacci_normals,
    floor_points,
    prepare_truth,
    relative_rmse,
    score_rig,
    sphere_occludes,
)
from envlight.frame import azimuth_elevation_to_direction, direction_grid
from envlight.io import dumps_json
from tests.synthetic import SyntheticLight, render_lights


def rig(lights: list[tuple[np.ndarray, np.ndarray]], sh: np.ndarray | None = None) -> dict:
    """A minimal lights.json document: (direction, irradiance) pairs + SH."""
    return {
        "frame": "envlight-v1",
        "lights": [{"direction": list(map(float, d)), "irradiance": list(map(float, e))} for d, e in lights],
        "ambient": {"sh": (np.zeros((9, 3)) if sh is None else np.asarray(sh)).tolist()},
    }


# A sun-like disc (radius 1.5°, 5000 K) at azimuth 30°, elevation 40°, on black.
SUN = SyntheticLight(azimuth_deg=30.0, elevation_deg=40.0, radius_deg=1.5, cct_kelvin=5000.0, radiance=2000.0)


@pytest.fixture(scope="module")
def sun_scene() -> tuple[np.ndarray, dict]:
    image, truths = render_lights([SUN], 256, 512, background=np.zeros((256, 512, 3), np.float32))
    return image, truths[0]


# --------------------------------------------------------------------------- building blocks


def test_fibonacci_normals_are_unit_and_balanced() -> None:
    n = fibonacci_normals(1000)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-12)
    # a uniform point set has its centroid at the origin (O(1/N) for the lattice)
    assert np.linalg.norm(n.mean(axis=0)) < 2e-3


def test_constant_environment_irradiance_is_pi_L() -> None:
    # E(n) = ∫ L max(0, n·ω) dω = π L for a constant L (the cosine lobe integrates to π).
    radiance = np.array([0.5, 1.0, 2.0])
    truth = np.broadcast_to(radiance, (128, 256, 3)).astype(np.float32)
    e = brute_force_irradiance(truth, fibonacci_normals(500))
    np.testing.assert_allclose(e, np.broadcast_to(np.pi * radiance, e.shape), rtol=2e-3)


def test_brute_force_float32_blocks_match_a_float64_sum(monkeypatch) -> None:
    # Reference: the quadrature written out in float64, E(n) = Σ L Ω max(0, n·ω); the float32
    # block sums must agree to float32 precision, with one block or many (block of 1000 px).
    from conftest import rtol

    from envlight.evaluate import QUADRATURE_BLOCK
    from envlight.frame import row_solid_angles

    rng = np.random.default_rng(5)
    radiance = (rng.random((64, 128, 3)) ** 8 * 100).astype(np.float32)  # a few bright pixels
    normals = fibonacci_normals(40)
    dirs = direction_grid(64, 128, dtype=np.float64).reshape(-1, 3)
    weighted = (radiance.astype(np.float64) * row_solid_angles(64, 128)[:, None, None]).reshape(-1, 3)
    expected = np.maximum(normals @ dirs.T, 0.0) @ weighted
    np.testing.assert_allclose(brute_force_irradiance(radiance, normals), expected, rtol=rtol(np.float32))
    assert QUADRATURE_BLOCK > dirs.shape[0]
    monkeypatch.setattr("envlight.evaluate.QUADRATURE_BLOCK", 1000)
    np.testing.assert_allclose(brute_force_irradiance(radiance, normals, chunk=7), expected, rtol=rtol(np.float32))


def test_sphere_occludes_known_rays() -> None:
    points = np.array([[2.0, 0.0, 0.0]])
    toward_centre = np.array([-2.0, 1.0, 0.0]) / np.sqrt(5.0)
    away = -toward_centre
    straight_up = np.array([0.0, 1.0, 0.0])
    grazing = np.array([-1.0, 0.0, 0.0])  # along the floor: tangent at the contact point
    hit = sphere_occludes(points, np.stack([toward_centre, away, straight_up, grazing]))
    assert hit.tolist() == [[True, False, False, False]]


def test_truth_matte_matches_constant_environment_form_factor() -> None:
    # Constant sky: M(r) = 1 − (1 + r²)^(−3/2) exactly (point-to-sphere form factor).
    truth = np.ones((256, 512, 3), np.float32)
    params = EvalParams(truth_width=512)
    reference = prepare_truth(truth, params)
    r = np.hypot(reference.points[:, 0], reference.points[:, 2])
    np.testing.assert_allclose(reference.matte, constant_environment_matte(r), atol=6e-3)
    assert reference.matte.min() < 0.1 and reference.matte.max() > 0.9  # the test spans the shadow


# --------------------------------------------------------------------------- known answers


def test_constant_environment_with_dc_rig_scores_zero() -> None:
    truth = np.full((128, 256, 3), 0.7, np.float32)
    result = evaluate_rig(rig([], sh_project(truth)), truth)
    assert result.irradiance_rmse_si < 1e-3
    assert result.irradiance_rmse < 1e-3
    assert result.shadow_mae < 1e-5  # same radiance, grid and occlusion; SH constants have 6 digits
    assert result.key_light_angle_deg is None and "key_light" in result.reasons  # no compact source


def test_band_limited_truth_with_its_own_sh_is_perfect() -> None:
    # L = 1 + 0.5 y + 0.3 x z is exactly order 2, so its SH projection reproduces it.
    d = direction_grid(128, 256, dtype=np.float64)
    value = 1.0 + 0.5 * d[..., 1] + 0.3 * d[..., 0] * d[..., 2]
    truth = (value[:, :, None] * np.array([1.0, 0.8, 0.6])).astype(np.float32)
    result = evaluate_rig(rig([], sh_project(truth)), truth)
    assert result.irradiance_rmse_si < 1e-3 and result.irradiance_rmse < 1e-3
    assert result.shadow_mae < 1e-3
    assert abs(result.irradiance_scale - 1.0) < 1e-3


def test_single_light_rig_matches_rendered_disc(sun_scene) -> None:
    image, truth = sun_scene
    result = evaluate_rig(rig([(truth["direction"], truth["irradiance"])]), image)
    # A 1.5° disc differs from a point only for normals within 1.5° of its terminator.
    assert result.irradiance_rmse_si < 5e-3 and result.irradiance_rmse < 5e-3
    assert result.shadow_mae < 0.02  # only the disc's penumbra differs
    assert result.key_light_angle_deg < 0.5
    assert result.key_light["truth_share"] > 0.99  # the only light in the scene


def test_single_light_errors_grow_when_the_rig_is_wrong(sun_scene) -> None:
    image, truth = sun_scene
    reference = prepare_truth(image)
    good = score_rig(rig([(truth["direction"], truth["irradiance"])]), reference)
    doubled = score_rig(rig([(truth["direction"], 2.0 * truth["irradiance"])]), reference)
    # twice the light: scale-invariant error unchanged, plain error 100 %, best scale ½
    assert doubled.irradiance_rmse_si == pytest.approx(good.irradiance_rmse_si, abs=1e-9)
    assert doubled.irradiance_rmse == pytest.approx(1.0, abs=0.01)
    assert doubled.irradiance_scale == pytest.approx(0.5, rel=0.01)
    wrong = azimuth_elevation_to_direction(np.radians(SUN.azimuth_deg + 90.0), np.radians(SUN.elevation_deg))
    moved = score_rig(rig([(wrong, truth["irradiance"])]), reference)
    expected_angle = np.degrees(np.arccos(np.sin(np.radians(40.0)) ** 2))  # 90° apart in azimuth at 40° elevation
    assert moved.key_light_angle_deg == pytest.approx(expected_angle, abs=0.5)
    assert moved.irradiance_rmse_si > 0.5
    assert moved.shadow_mae > 10 * good.shadow_mae


def test_rotation_by_whole_columns_leaves_the_score_unchanged() -> None:
    # 192 columns: 8 columns = 15°, a symmetry of the 24-azimuth floor grid.
    lamp = SyntheticLight(azimuth_deg=30.0, elevation_deg=40.0, radius_deg=3.0, cct_kelvin=5000.0, radiance=50.0)
    image, truths = render_lights([lamp], 96, 192)
    mask = truths[0]["mask"]
    light = (truths[0]["direction"], 0.5 * truths[0]["irradiance"])  # half the lamp: scores well above noise

    def ambient(panorama: np.ndarray, light_mask: np.ndarray) -> np.ndarray:
        return sh_project(panorama, (~light_mask).astype(np.float32))

    base = evaluate_rig(rig([light], ambient(image, mask)), image)
    shift = 8 * 3  # 45°
    turned = np.roll(image, shift, axis=1)
    angle = 2.0 * np.pi * shift / 192
    c, s = np.cos(angle), np.sin(angle)
    # +k columns = +Δφ azimuth: (x, z) = (sin φ, −cos φ) rotates by Δφ about y
    rotation = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
    rotated = evaluate_rig(rig([(rotation @ light[0], light[1])], ambient(turned, np.roll(mask, shift, axis=1))), turned)
    assert base.irradiance_rmse_si > 0.01 and base.shadow_mae > 0.001
    assert rotated.shadow_mae == pytest.approx(base.shadow_mae, rel=1e-6)  # floor grid maps onto itself (float32 SH)
    assert rotated.key_light_angle_deg == pytest.approx(base.key_light_angle_deg, abs=1e-3)
    # the Fibonacci normals are not rotation-symmetric: equal up to normal-sampling noise
    assert rotated.irradiance_rmse_si == pytest.approx(base.irradiance_rmse_si, rel=0.03)
    assert rotated.irradiance_rmse == pytest.approx(base.irradiance_rmse, rel=0.03)
    # ... while rotating the truth alone is heavily penalised
    unturned = evaluate_rig(rig([light], ambient(image, mask)), turned)
    assert unturned.irradiance_rmse_si > 1.3 * base.irradiance_rmse_si
    el = np.radians(40.0)  # 45° apart in azimuth at 40° elevation (spherical law of cosines)
    assert unturned.key_light_angle_deg == pytest.approx(np.degrees(np.arccos(np.sin(el) ** 2 + np.cos(el) ** 2 * np.cos(np.radians(45.0)))), abs=0.5)


# --------------------------------------------------------------------------- NaN / inf / zero


def test_nonfinite_and_negative_truth_pixels_are_zeroed_and_counted() -> None:
    truth = np.full((64, 128, 3), 0.5, np.float32)
    truth[0, 0] = np.nan
    truth[1, 1, 0] = np.inf
    truth[2, 2, 2] = -np.inf
    truth[3, 3, 1] = -1.0
    result = evaluate_rig(rig([], sh_project(np.full((64, 128, 3), 0.5, np.float32))), truth)
    assert result.truth["nonfinite_pixels"] == 3 and result.truth["negative_pixels"] == 1
    assert np.isfinite(result.irradiance_rmse_si) and result.irradiance_rmse_si < 0.01


def test_black_truth_gives_null_metrics_with_reasons() -> None:
    result = evaluate_rig(rig([(np.array([0.0, 1.0, 0.0]), np.ones(3))]), np.zeros((32, 64, 3), np.float32))
    assert result.irradiance_rmse_si is None and result.shadow_mae is None and result.key_light_angle_deg is None
    assert set(result.reasons) == {"irradiance", "shadow", "key_light"}
    json.loads(dumps_json(result.to_dict()))  # still valid JSON (no NaN)
    assert "n/a" in result.summary()


def test_empty_rig_against_a_lit_truth_scores_one(sun_scene) -> None:
    image, _ = sun_scene
    result = evaluate_rig(rig([]), image)
    assert result.irradiance_rmse_si == pytest.approx(1.0) and result.irradiance_rmse == pytest.approx(1.0)
    assert result.reasons["key_light"] == "rig has no lights"
    assert "shadow" in result.reasons and result.shadow_mae > 0.0


@pytest.mark.parametrize(
    "document, fragment",
    [
        ({"lights": []}, "missing field ambient.sh"),
        ({"lights": [], "ambient": {"sh": [[0, 0, 0]] * 8}}, "9 ×"),
        ({"lights": [{"direction": [0, 1, 0], "irradiance": [float("nan"), 0, 0]}], "ambient": {"sh": [[0, 0, 0]] * 9}}, r"lights\[0\].irradiance\[0\]=nan is not a finite number"),
        ({"lights": [{"direction": [0, 0, 0], "irradiance": [1, 1, 1]}], "ambient": {"sh": [[0, 0, 0]] * 9}}, r"lights\[0\].direction is a zero vector"),
        ({"frame": "other", "lights": [], "ambient": {"sh": [[0, 0, 0]] * 9}}, "frame"),
        # issue 18: finite but huge values overflowed the arithmetic (exit 4); wrong types
        ({"lights": [{"direction": [0, 1, 0], "irradiance": [1e300] * 3}], "ambient": {"sh": [[0, 0, 0]] * 9}}, r"lights\[0\].irradiance\[0\]=1e\+300 is not a finite number within ±1e\+30"),
        ({"lights": [], "ambient": {"sh": [[1e300] * 3] * 9}}, r"ambient.sh\[0\]\[0\]=1e\+300"),
        ({"lights": [{"direction": [0, 1, 0], "irradiance": ["1", 0, 0]}], "ambient": {"sh": [[0, 0, 0]] * 9}}, r"irradiance\[0\] must be a number"),
        ({"lights": [{"direction": [0, 1, 0], "irradiance": [True, 0, 0]}], "ambient": {"sh": [[0, 0, 0]] * 9}}, r"irradiance\[0\] must be a number"),
        ({"lights": [{"direction": [0, 1, 0], "irradiance": [1, 1, 1, 1, 1, 1]}], "ambient": {"sh": [[0, 0, 0]] * 9}}, "list of 3 numbers"),
        ({"lights": [{"direction": [0, 1, 0]}], "ambient": {"sh": [[0, 0, 0]] * 9}}, r"missing field lights\[0\].irradiance"),
        ({"lights": [{"direction": [0, 1, 0], "irradiance": [1, 1, 1], "angular_radius_deg": -1}], "ambient": {"sh": [[0, 0, 0]] * 9}}, "angular_radius_deg"),
        ({"lights": {"a": 1}, "ambient": {"sh": [[0, 0, 0]] * 9}}, "lights must be a list"),
        ({"lights": [5], "ambient": {"sh": [[0, 0, 0]] * 9}}, r"lights\[0\] must be an object"),
        ({"lights": [], "ambient": {"sh": [[10**400, 0, 0]] + [[0, 0, 0]] * 8}}, "too large"),
    ],
)
def test_bad_rigs_raise_input_errors(document: dict, fragment: str) -> None:
    with pytest.raises(InputError, match=fragment):
        evaluate_rig(document, np.ones((16, 32, 3), np.float32))


def test_bad_truth_and_params_raise() -> None:
    with pytest.raises(ImageShapeError):
        evaluate_rig(rig([]), np.ones((16, 32), np.float32))
    with pytest.raises(ParameterError, match="normals"):
        EvalParams(normals=0)
    with pytest.raises(ParameterError, match="key_share"):
        EvalParams(key_share=float("nan"))


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6),
    st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6),
    st.floats(1e-3, 1e3),
)
def test_relative_rmse_properties(estimate: list[float], truth: list[float], k: float) -> None:
    est, tru = np.array(estimate), np.array(truth)
    si = relative_rmse(est, tru)
    if np.any(tru):
        # the best scale can always fall back to 0, so the scale-invariant error is ≤ 1
        assert 0.0 <= si <= 1.0 + 1e-12
        assert relative_rmse(k * est, tru) == pytest.approx(si, abs=1e-9)
    else:
        assert si in (0.0, float("inf"))


def test_floor_points_layout() -> None:
    points = floor_points(EvalParams(floor_rings=4, floor_azimuths=6, floor_radius=2.0))
    assert points.shape == (24, 3) and np.all(points[:, 1] == 0.0)
    np.testing.assert_allclose(sorted(set(np.round(np.hypot(points[:, 0], points[:, 2]), 9))), [0.5, 1.0, 1.5, 2.0])


# --------------------------------------------------------------------------- CLI and corpus


def test_cli_eval_prints_json_to_stdout_and_summary_to_stderr(tmp_path, sun_scene) -> None:
    from click.testing import CliRunner

    from envlight.cli import cli
    from envlight.io import write_exr, write_json

    image, truth = sun_scene
    write_exr(tmp_path / "truth.exr", image)
    write_json(tmp_path / "lights.json", rig([(truth["direction"], truth["irradiance"])]))
    result = CliRunner().invoke(cli, ["eval", str(tmp_path / "lights.json"), "--truth", str(tmp_path / "truth.exr")])
    assert result.exit_code == 0, result.output
    document = json.loads(result.stdout)
    assert document["irradiance"]["rmse_scale_invariant"] < 5e-3
    assert "scale-invariant" in result.stderr and "\n" not in result.stderr.strip()
    missing = CliRunner().invoke(cli, ["eval", str(tmp_path / "lights.json"), "--truth", str(tmp_path / "none.exr")])
    assert missing.exit_code != 0


@pytest.mark.corpus
def test_corpus_detect_beats_sh_only_on_hdr(corpus) -> None:
    from envlight.detect import detect

    for name in ("studio", "sunrise"):
        image = corpus[name]
        reference = prepare_truth(image)
        result = detect(image)
        lights = [(light.direction, light.irradiance) for light in result.lights]
        full = score_rig(rig(lights, result.ambient.sh), reference)
        sh_only = score_rig(rig([], sh_project(image)), reference)
        assert full.irradiance_rmse_si < 0.03 < sh_only.irradiance_rmse_si  # issue 2: ≤ 0.03, SH alone ≈ 0.08
        assert full.shadow_mae < sh_only.shadow_mae
        assert full.key_light_angle_deg is not None and full.key_light_angle_deg < 1.0


def test_score_environment_of_the_truth_pixels_is_perfect(sun_scene) -> None:
    # The truth's own quadrature samples, given as an "environment", reproduce the truth.
    from envlight.evaluate import downsample_truth, score_environment
    from envlight.frame import row_solid_angles

    image, _ = sun_scene
    coarse = downsample_truth(image, 256)
    h, w = coarse.shape[:2]
    omega = np.broadcast_to(row_solid_angles(h, w)[:, None], (h, w))
    reference = prepare_truth(image)
    result = score_environment(direction_grid(h, w, dtype=np.float64), coarse, omega, reference)
    assert result.irradiance_rmse_si < 1e-6 and result.shadow_mae < 1e-9
    blurred = score_environment(direction_grid(h, w, dtype=np.float64), np.broadcast_to(coarse.mean(axis=(0, 1)), coarse.shape), omega, reference)
    assert blurred.irradiance_rmse_si > 0.3 and blurred.shadow_mae > 0.1  # a flat map loses the sun's shading and shadow
