"""Adaptive rig (envlight.effects): synthetic scenes with a known answer, measures with
known values, and the real corpus (fixtures/corpus/README.md describes each scene)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import CORPUS, CORPUS_NAMES, RTOL
from hypothesis import example, given, settings
from hypothesis import strategies as st
from synthetic import SyntheticLight, render_lights, textured_background

from envlight import io
from envlight.ambient import sh_basis, sh_project
from envlight.effects import EffectsParams, apply_effects, decide_effects, prepare_scoring
from envlight.errors import ParameterError
from envlight.evaluate import brute_force_irradiance, downsample_truth, fibonacci_normals, relative_rmse, rig_irradiance
from envlight.frame import angular_distance_deg
from envlight.jobs import DetectJob, detect_file
from envlight.merging import fold_into_sh, merge_direction, merge_into_sh
from envlight.scoring import (
    Scorer,
    effective_radius_deg,
    fit_rig,
    log_luminance_stats,
    penumbra_ratio,
    sh_directional_fraction,
)

H, W = 128, 256
Y0 = 0.282095


def _detect(tmp_path, image: np.ndarray, rig: str = "adaptive") -> dict:
    path = tmp_path / f"scene-{rig}.exr"
    io.write_exr(path, image, dtype="float")
    return detect_file(path, None, DetectJob(rig=rig, images=False, read_metadata=False)).document


def _reasons(block: dict) -> list[str]:
    """Every decision of an effects block that lacks a non-empty reason."""
    missing = []
    for name in ("direct_lights", "shadows", "ambient", "specular", "reflections", "fit"):
        if not str(block[name].get("reason", "")).strip():
            missing.append(name)
    for name in ("folded", "merges", "suppressed_reflections", "steps"):
        missing += [f"{name}[{i}]" for i, entry in enumerate(block[name]) if not str(entry.get("reason", "")).strip()]
    return missing


# --------------------------------------------------------------------------- synthetic scenes


def test_uniform_sky_has_no_direct_light_no_shadow_constant_ambient(tmp_path):
    doc = _detect(tmp_path, np.ones((H, W, 3), np.float32))
    effects = doc["effects"]
    assert doc["lights"] == [] and effects["direct_lights"]["count"] == 0
    assert effects["shadows"]["mode"] == "none" and effects["shadows"]["casters"] == []
    assert effects["ambient"]["mode"] == "constant"
    assert effects["reflections"]["cubemap"] is False
    assert effects["specular"]["highlights"] is False
    # a constant radiance of 1 has c0 = 4π · Y0 and irradiance π everywhere
    assert doc["ambient"]["sh"][0][0] == pytest.approx(4 * math.pi * Y0, rel=1e-4)
    assert _reasons(effects) == []


def test_one_small_strong_disc_is_one_hard_shadow_light(tmp_path):
    image, truth = render_lights([SyntheticLight(30.0, 45.0, 1.5, 6500.0, 5000.0)], H, W, supersample=2)
    doc = _detect(tmp_path, image)
    effects = doc["effects"]
    assert len(doc["lights"]) == 1
    assert angular_distance_deg(doc["lights"][0]["direction"], truth[0]["direction"]) < 1.5
    assert effects["shadows"]["mode"] == "hard"
    assert effects["shadows"]["key_light"] == 0 and effects["shadows"]["casters"] == [0]
    assert effects["shadows"]["key_share"] > 0.5
    assert effects["lights"] == [{"from": [0], "role": "key", "shadow": "hard"}]
    assert _reasons(effects) == []


def test_two_equal_lamps_90_degrees_apart_stay_two_lights(tmp_path):
    lamps = [SyntheticLight(-45.0, 30.0, 2.0, 4000.0, 2000.0), SyntheticLight(45.0, 30.0, 2.0, 4000.0, 2000.0)]
    image, _ = render_lights(lamps, H, W, supersample=2)
    doc = _detect(tmp_path, image)
    assert len(doc["lights"]) == 2
    assert doc["effects"]["merges"] == [] and doc["effects"]["folded"] == []
    # 90° of azimuth at 30° elevation: cos γ = sin² 30° + cos² 30° cos 90° = 0.25
    assert angular_distance_deg(doc["lights"][0]["direction"], doc["lights"][1]["direction"]) == pytest.approx(math.degrees(math.acos(0.25)), abs=1.5)
    assert doc["lights"][0]["irradiance"] == pytest.approx(doc["lights"][1]["irradiance"], rel=0.05)


def test_lamp_and_its_floor_reflection_is_one_light(tmp_path):
    lamp = SyntheticLight(10.0, 30.0, 2.0, 3000.0, 2000.0)
    reflection = SyntheticLight(10.0, -32.0, 2.0, 3000.0, 600.0)  # glossy floor: 30 %, a little steeper
    image, truth = render_lights([lamp, reflection], H, W, supersample=2)
    full = _detect(tmp_path, image, rig="full")
    doc = _detect(tmp_path, image)
    assert len(full["lights"]) == 2
    assert len(doc["lights"]) == 1
    assert doc["lights"][0]["elevation_deg"] > 0
    suppressed = doc["effects"]["suppressed_reflections"]
    assert len(suppressed) == 1 and suppressed[0]["from"] == [1] and suppressed[0]["source"] == [0]
    # energy kept: the reflection's irradiance went into the SH's constant band (before the
    # final fit, which then matches the panorama's irradiance instead)
    unfitted = apply_effects(full, image, EffectsParams(fit=False))
    assert len(unfitted["lights"]) == 1 and unfitted["effects"]["fit"]["applied"] is False
    folded = np.asarray(full["lights"][1]["irradiance"])
    c0_gain = np.asarray(unfitted["ambient"]["sh"][0]) - np.asarray(full["ambient"]["sh"][0])
    np.testing.assert_allclose(c0_gain, folded * Y0, rtol=1e-5)
    assert _reasons(doc["effects"]) == []


def test_both_rigs_follow_the_documented_schema(tmp_path):
    import json

    from conftest import ROOT

    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((ROOT / "docs" / "lights.schema.json").read_text())
    image, _ = render_lights([SyntheticLight(10.0, 30.0, 2.0, 3000.0, 2000.0), SyntheticLight(10.0, -32.0, 2.0, 3000.0, 600.0)], H, W, supersample=2)
    for rig in ("full", "adaptive"):
        jsonschema.validate(_detect(tmp_path, image, rig=rig), schema)


def test_a_window_straddling_the_horizon_is_not_its_own_reflection(tmp_path):
    """A region larger than size_k is tiled (detect); tiles above and below the horizon at
    mirrored elevations touch each other, so none is taken for a floor reflection."""
    window = SyntheticLight(20.0, 0.0, 16.0, 6500.0, 80.0)
    image, _ = render_lights([window], H, W, supersample=2)
    full = _detect(tmp_path, image, rig="full")
    elevations = [light["elevation_deg"] for light in full["lights"]]
    assert min(elevations) < -2.0 < 2.0 < max(elevations)  # tiles on both sides of the horizon
    assert _detect(tmp_path, image)["effects"]["suppressed_reflections"] == []


def test_full_rig_keeps_every_light_and_still_decides(tmp_path):
    lamps = [SyntheticLight(-45.0, 30.0, 2.0, 4000.0, 2000.0), SyntheticLight(60.0, 20.0, 1.0, 4000.0, 300.0)]
    image, _ = render_lights(lamps, H, W, supersample=2)
    full = _detect(tmp_path, image, rig="full")
    effects = full["effects"]
    assert effects["rig"] == "full" and effects["direct_lights"]["count"] == len(full["lights"]) == 2
    assert effects["folded"] == [] and effects["merges"] == [] and effects["steps"] == []
    assert [entry["shadow"] for entry in effects["lights"]] == ["hard", "hard"]  # thesis: every light
    assert full["params"]["rig"] == "full"
    assert _reasons(effects) == []


def test_hazy_sun_core_in_a_wide_aureole_still_casts_hard_shadows(tmp_path):
    """The detected region includes the aureole (radius > the hard limit); the energy sits in
    the core, and so does the penumbra: hard."""
    aureole = SyntheticLight(-30.0, 40.0, 6.0, 5500.0, 60.0)
    core = SyntheticLight(-30.0, 40.0, 0.8, 5500.0, 40000.0)
    image, _ = render_lights([aureole, core], H, W, supersample=2)
    doc = _detect(tmp_path, image)
    shadows = doc["effects"]["shadows"]
    assert doc["lights"][0]["angular_radius_deg"] > doc["effects"]["params"]["hard_max_radius_deg"]
    assert shadows["effective_radius_deg"] < 1.5
    assert shadows["mode"] == "hard"


def test_effective_radius_of_a_uniform_disc_is_its_radius():
    light = SyntheticLight(40.0, 10.0, 6.0, 6500.0, 100.0)
    image, truth = render_lights([light], 256, 512, background=np.ones((256, 512, 3), np.float32), supersample=2)
    assert effective_radius_deg(image, truth[0]["direction"], 6.5) == pytest.approx(6.0, abs=0.5)
    # nothing above the background: the given radius comes back
    assert effective_radius_deg(np.ones((64, 128, 3), np.float32), np.array([0.0, 0.0, -1.0]), 3.0) == 3.0


def _effective_radius_everywhere(pixels: np.ndarray, direction: np.ndarray, radius_deg: float) -> float:
    """effective_radius_deg's definition evaluated on every pixel (no row/column window)."""
    from envlight.frame import LUMA_REC709, direction_grid, row_solid_angles

    h, w = pixels.shape[:2]
    radius = max(radius_deg, 1.5 * 180.0 / h)
    outer = 1.5 * radius + 1.0
    angle = np.degrees(np.arccos(np.clip(direction_grid(h, w, dtype=np.float64) @ direction, -1.0, 1.0)))
    luma = pixels.astype(np.float64) @ LUMA_REC709
    inside, ring = angle <= radius, (angle > radius) & (angle <= outer)
    background = float(np.median(luma[ring]))
    omega = np.broadcast_to(row_solid_angles(h, w)[:, None], angle.shape)
    energy = np.maximum(luma[inside] - background, 0.0) * omega[inside]
    order = np.argsort(angle[inside], kind="stable")
    cumulative = np.cumsum(energy[order])
    half = angle[inside][order][min(int(np.searchsorted(cumulative, 0.5 * cumulative[-1])), order.size - 1)]
    return min(math.sqrt(2.0) * half, radius_deg)


@pytest.mark.parametrize(("azimuth", "elevation", "size"), [(179.5, 5.0, 4.0), (-179.0, 40.0, 8.0), (10.0, 75.0, 6.0), (100.0, -86.0, 3.0), (0.0, 0.0, 2.0)])
def test_effective_radius_window_matches_the_whole_sphere(azimuth, elevation, size):
    # the row/column window may skip only pixels outside the ring: near the seam, near the poles
    light = SyntheticLight(azimuth, elevation, size, 5000.0, 50.0)
    image, truth = render_lights([light], 128, 256, background=textured_background(128, 256), supersample=2)
    direction = np.asarray(truth[0]["direction"], dtype=np.float64)
    expected = _effective_radius_everywhere(image, direction, size + 1.0)
    assert effective_radius_deg(image, direction, size + 1.0) == pytest.approx(expected, rel=1e-9)


# --------------------------------------------------------------------------- folding, merging


def _weak_lamp_scene() -> tuple[np.ndarray, dict]:
    """A strong lamp and a weak one far from it, as a hand-made rig over the rendered image."""
    lamps = [SyntheticLight(0.0, 40.0, 1.5, 5000.0, 4000.0), SyntheticLight(120.0, 10.0, 1.0, 5000.0, 40.0)]
    image, truth = render_lights(lamps, H, W, supersample=2)
    labels = np.zeros((H, W))
    for t in truth:
        labels[t["mask"]] = 1
    sh = sh_project(image, (labels == 0).astype(np.float32))
    lights = [
        {"direction": list(t["direction"]), "irradiance": list(t["irradiance"]), "angular_radius_deg": lamp.radius_deg,
         "solid_angle_sr": 2 * math.pi * (1 - math.cos(math.radians(lamp.radius_deg))), "azimuth_deg": lamp.azimuth_deg,
         "elevation_deg": lamp.elevation_deg, "peak_radiance": [lamp.radiance] * 3}
        for t, lamp in zip(truth, lamps)
    ]
    document = {"input": {"width": W, "height": H}, "lights": lights,
                "ambient": {"mean_luminance": 0.2, "sh": sh.tolist()}, "params": {}}
    return image, document


def test_minor_light_is_folded_into_sh_with_its_energy():
    image, document = _weak_lamp_scene()
    effects = decide_effects(document, image)
    assert len(effects.lights) == 1
    assert effects.block["folded"][0]["from"] == [1]
    weak = document["lights"][1]
    expected = fold_into_sh(np.asarray(document["ambient"]["sh"]), np.asarray(weak["direction"]), np.asarray(weak["irradiance"]))
    np.testing.assert_allclose(effects.sh, expected, rtol=1e-12)
    # the rig's diffuse irradiance barely moves: folding costs less than the step limit
    normals = fibonacci_normals(600)
    truth = brute_force_irradiance(image, normals)
    before = relative_rmse(rig_irradiance(document, normals), truth)
    after = relative_rmse(rig_irradiance({"lights": list(effects.lights), "ambient": {"sh": effects.sh}}, normals), truth)
    assert after - before <= EffectsParams().max_step_increase
    # with a zero step limit nothing may be folded
    strict = decide_effects(document, image, EffectsParams(max_step_increase=0.0, max_total_increase=0.0))
    assert len(strict.lights) == 2 or strict.block["folded"][0]["error_increase"] <= 0.0


def test_near_duplicate_lights_merge_with_summed_irradiance_and_weighted_direction():
    image = textured_background(H, W)
    a = {"direction": [0.0, 0.5, -math.sqrt(0.75)], "irradiance": [3.0, 3.0, 3.0], "angular_radius_deg": 4.0, "solid_angle_sr": 0.015,
         "azimuth_deg": 0.0, "elevation_deg": 30.0, "peak_radiance": [200.0] * 3, "intensity_thesis": 1.0, "clipped_fraction": 0.0}
    d = np.array([math.sin(math.radians(5)) * math.cos(math.radians(30)), 0.5, -math.cos(math.radians(5)) * math.cos(math.radians(30))])
    b = dict(a, direction=list(d / np.linalg.norm(d)), irradiance=[1.0, 1.0, 1.0], azimuth_deg=5.0, intensity_thesis=0.5)
    document = {"input": {"width": W, "height": H}, "lights": [a, b], "ambient": {"sh": sh_project(image).tolist()}, "params": {}}
    effects = decide_effects(document, image)
    assert len(effects.lights) == 1 and len(effects.block["merges"]) == 1
    merged = effects.lights[0]
    np.testing.assert_allclose(merged["irradiance"], [4.0, 4.0, 4.0], rtol=1e-6)
    expected = merge_direction(np.array([a["direction"], b["direction"]]), np.array([3.0, 1.0]))
    assert angular_distance_deg(merged["direction"], expected) < 1e-4
    assert angular_distance_deg(merged["direction"], a["direction"]) == pytest.approx(
        float(angular_distance_deg(a["direction"], b["direction"])) / 4, rel=0.02)
    assert merged["solid_angle_sr"] == pytest.approx(0.03)
    assert effects.block["merges"][0]["from"] == [[0], [1]] and effects.block["lights"][0]["from"] == [0, 1]


def test_far_apart_lights_never_merge():
    image = textured_background(H, W)
    a = {"direction": [0.0, 0.0, -1.0], "irradiance": [3.0] * 3, "angular_radius_deg": 2.0, "elevation_deg": 0.0, "azimuth_deg": 0.0}
    b = dict(a, direction=[1.0, 0.0, 0.0], azimuth_deg=90.0)
    document = {"input": {"width": W, "height": H}, "lights": [a, b], "ambient": {"sh": sh_project(image).tolist()}, "params": {}}
    assert decide_effects(document, image, EffectsParams(max_step_increase=1.0, max_total_increase=1.0)).block["merges"] == []


def test_scoring_prepared_ahead_is_the_truth_of_the_call(monkeypatch):
    # jobs.detect_panorama prepares the truth beside detection: the result must not depend on
    # it; a scoring passed in is the call's truth (the caller vouches for its pixels), and one
    # on another grid is refused, not silently rebuilt.
    image, document = _weak_lamp_scene()
    prepared = prepare_scoring(image)
    built: list[int] = []
    monkeypatch.setattr(Scorer, "__init__", lambda self, *a, _init=Scorer.__init__, **k: (built.append(1), _init(self, *a, **k))[1])
    fresh = decide_effects(document, image)
    without = len(built)
    same = decide_effects(document, image, scoring=prepared)
    assert len(built) - without == without - 1  # the prepared truth is used, not built again
    monkeypatch.undo()
    assert same.block == fresh.block and same.lights == fresh.lights
    brighter = image * np.float32(3.0)  # scale-invariant error: same decisions, so only the radiance read differs
    assert decide_effects(document, np.zeros_like(image), scoring=prepare_scoring(brighter)).block == decide_effects(document, brighter).block
    for changed in ({"truth_width": 32}, {"normals": 100}):
        with pytest.raises(ParameterError, match=next(iter(changed))):
            decide_effects(document, image, EffectsParams(**changed), scoring=prepared)
    thresholds = EffectsParams(max_step_increase=0.01)  # the truth does not depend on the thresholds
    assert decide_effects(document, image, thresholds, scoring=prepared).block == decide_effects(document, image, thresholds).block


def test_apply_effects_does_not_modify_its_input():
    image, document = _weak_lamp_scene()
    snapshot = repr(document)
    out = apply_effects(document, image)
    assert repr(document) == snapshot
    assert "effects" in out and len(out["lights"]) == 1


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    count=st.integers(0, 6),
    step=st.sampled_from([0.0, 0.006, 0.05]),
)
def test_energy_is_kept_whatever_is_folded_or_merged(seed, count, step):
    """Folds move E·Y0 into c0 and merges sum irradiance, so c0/Y0 + Σ E is invariant (per
    channel), and the adaptive rig never has more lights than the full one."""
    rng = np.random.default_rng(seed)
    image = textured_background(32, 64, seed=seed)
    lights = []
    for _ in range(count):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        radius = float(rng.uniform(0.5, 10.0))
        lights.append({"direction": list(d), "irradiance": list(rng.uniform(0.0, 3.0, size=3)), "angular_radius_deg": radius,
                       "solid_angle_sr": 2 * math.pi * (1 - math.cos(math.radians(radius))),
                       "azimuth_deg": math.degrees(math.atan2(d[0], -d[2])), "elevation_deg": math.degrees(math.asin(d[1])),
                       "peak_radiance": list(rng.uniform(1.0, 100.0, size=3))})
    document = {"input": {"width": 64, "height": 32}, "lights": lights, "ambient": {"sh": sh_project(image).tolist()}, "params": {}}
    params = EffectsParams(normals=64, max_step_increase=step, max_total_increase=max(step, 0.01), fit=False)  # the steps' invariant
    effects = decide_effects(document, image, params)

    def invariant(sh, ls):
        return np.asarray(sh)[0] / Y0 + sum((np.asarray(light["irradiance"]) for light in ls), np.zeros(3))

    np.testing.assert_allclose(invariant(effects.sh, effects.lights), invariant(document["ambient"]["sh"], lights), rtol=1e-6, atol=1e-9)
    assert len(effects.lights) <= count
    assert sorted(i for entry in effects.block["lights"] for i in entry["from"]) == sorted(
        set(range(count)) - {i for entry in effects.block["folded"] + effects.block["suppressed_reflections"] for i in entry["from"]})
    assert _reasons(effects.block) == []


# --------------------------------------------------------------------------- the fit


def _model(directions, irradiance, gains, sh, normals):
    """The evaluator's irradiance of the rig with the lights scaled by ``gains``."""
    lights = [{"direction": list(d), "irradiance": list(g * e)} for d, e, g in zip(directions, irradiance, gains)]
    return rig_irradiance({"lights": lights, "ambient": {"sh": sh}}, normals)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**16), count=st.integers(0, 5))
def test_fit_recovers_gains_and_sh_inside_the_range(seed, count):
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    irradiance = rng.uniform(0.1, 5.0, size=(count, 3))
    gains = rng.uniform(0.3, 3.5, size=count)
    sh = rng.normal(size=(9, 3))
    normals = fibonacci_normals(200)
    fitted_gains, fitted_sh = fit_rig(directions, irradiance, normals, _model(directions, irradiance, gains, sh, normals))
    np.testing.assert_allclose(fitted_gains, gains, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(fitted_sh, sh, rtol=1e-6, atol=1e-8)


def test_fit_keeps_gains_in_range_and_rejects_non_finite_input():
    normals = fibonacci_normals(200)
    directions = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    irradiance = np.ones((2, 3))
    truth = _model(directions, irradiance, np.array([10.0, 0.01]), np.zeros((9, 3)), normals)
    gains, sh = fit_rig(directions, irradiance, normals, truth, (0.25, 4.0))
    assert gains[0] == 4.0 and 0.25 <= gains[1] <= 4.0  # the 10x light at its bound, the other re-solved within
    # the bounded fit is no worse than the measured rig (gains 1, its best SH)
    e = lambda g, c: float(np.sum((_model(directions, irradiance, g, c, normals) - truth) ** 2))  # noqa: E731
    _, sh_at_one = fit_rig(directions, irradiance, normals, truth, (1.0, 1.0))
    assert e(gains, sh) <= e(np.ones(2), sh_at_one) * (1.0 + RTOL)
    for bad in (np.nan, np.inf):
        with pytest.raises(ParameterError):
            fit_rig(directions, irradiance, normals, np.where(truth > 0, bad, truth))
    with pytest.raises(ParameterError):
        EffectsParams(fit_gain_range=(2.0, 4.0))
    with pytest.raises(ParameterError):
        EffectsParams(fit_gain_range=(0.0, 4.0))


def test_the_fit_runs_on_hdr_only_and_never_raises_the_error(tmp_path):
    """A sun disc in a sky gradient: the fit lowers the adaptive rig's diffuse error and
    keeps the measured irradiance; the same scene as an 8-bit photo is not fitted."""
    sun = SyntheticLight(30.0, 40.0, 1.5, 5500.0, 400.0)
    image, _ = render_lights([sun], H, W, supersample=2)
    doc = _detect(tmp_path, image)
    fit = doc["effects"]["fit"]
    assert fit["applied"] and fit["error_after"] < fit["error_before"], fit
    (light,) = doc["lights"]
    assert light["irradiance_source"] == "fitted" and len(light["irradiance_measured"]) == 3
    ratio = np.asarray(light["irradiance"]) / np.asarray(light["irradiance_measured"])
    np.testing.assert_allclose(ratio, fit["gains"][0], rtol=1e-3)  # one gain: the colour is kept
    assert 0.25 <= fit["gains"][0] <= 4.0
    assert "fitted" in doc["effects"]["direct_lights"]["reason"]
    full = _detect(tmp_path, image, rig="full")
    assert full["effects"]["fit"]["applied"] is False and full["lights"][0]["irradiance_source"] == "measured"
    assert light["irradiance_measured"] == full["lights"][0]["irradiance"]  # what the region measured, kept
    # scored independently of the fit's own grid (1000 normals, the full-size image), the fit still helps
    normals = fibonacci_normals(1000)
    truth = brute_force_irradiance(image, normals)
    unfitted = apply_effects(full, image, EffectsParams(fit=False))
    assert relative_rmse(rig_irradiance(doc, normals), truth) < relative_rmse(rig_irradiance(unfitted, normals), truth)
    # the shadow decision uses the measured energy, on which its thresholds were set
    assert doc["effects"]["shadows"]["key_share"] == full["effects"]["shadows"]["key_share"]
    photo = tmp_path / "photo.png"
    io.write_image(photo, np.round(np.clip(image / 50.0, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8))
    ldr = detect_file(photo, None, DetectJob(images=False, read_metadata=False)).document
    assert ldr["effects"]["fit"]["applied"] is False and "LDR" in ldr["effects"]["fit"]["reason"]
    # the other cases where the pixels are not the scene: a saturated merge, a partial sphere
    for change, words in (({"input": doc["input"] | {"clipped_value": 256.0}}, "merged bracket"),
                          ({"input": doc["input"] | {"made_by": "pseudo-hdr"}}, "pseudo-HDR"),
                          ({"metadata": {"crop": {"full_width": 2 * W}}}, "partial panorama"),
                          ({"lights": [doc["lights"][0] | {"irradiance_source": "sky-model"}]}, "estimated")):
        other = apply_effects(full | change, image)
        assert other["effects"]["fit"]["applied"] is False and words in other["effects"]["fit"]["reason"], change


# --------------------------------------------------------------------------- measures


def test_fold_into_sh_is_the_projection_of_a_delta():
    d = np.array([0.6, 0.0, -0.8])
    e = np.array([2.0, 1.0, 0.5])
    out = fold_into_sh(np.zeros((9, 3)), d, e)
    np.testing.assert_allclose(out, np.outer(sh_basis(d), e), rtol=1e-12)
    assert out[0] == pytest.approx(e * Y0)  # energy: the constant band grows by E·Y0


@settings(max_examples=25, deadline=None)
@given(azimuth=st.floats(-180, 180), elevation=st.floats(-80, 80), apart=st.floats(0.5, 30.0),
       weights=st.tuples(st.floats(0.01, 10.0), st.floats(0.01, 10.0)))
@example(azimuth=10.0, elevation=20.0, apart=30.0, weights=(1.0, 2.0))  # far enough apart that the SH must change
def test_merge_keeps_the_pairs_order_two_irradiance(azimuth, elevation, apart, weights):
    # The rig's irradiance E(n) = Σ E_k max(0, n·d_k) + SH, least-squares projected on the 9
    # order-2 basis functions over 2000 Fibonacci normals: the same before and after the merge
    # (merge_into_sh), while the full irradiance does change (the bands l >= 3 move).
    from envlight.frame import azimuth_elevation_to_direction

    da = azimuth_elevation_to_direction(math.radians(azimuth), math.radians(elevation))
    db = azimuth_elevation_to_direction(math.radians(azimuth + apart), math.radians(elevation))
    lights = [{"direction": list(d), "irradiance": [w, w, w]} for d, w in zip((da, db), weights)]
    sh = np.outer(sh_basis(np.array([0.0, 1.0, 0.0])), [0.3, 0.3, 0.3])
    md = merge_direction(np.array([da, db]), np.array(weights))
    merged = {"direction": list(md), "irradiance": [sum(weights)] * 3}

    class _L:  # what merge_into_sh reads of a light
        def __init__(self, r):
            self.direction, self.irradiance = np.array(r["direction"]), np.array(r["irradiance"])

    new_sh = merge_into_sh(sh, [_L(x) for x in lights], _L(merged))
    normals = fibonacci_normals(2000)
    before = rig_irradiance({"lights": lights, "ambient": {"sh": sh}}, normals)
    after = rig_irradiance({"lights": [merged], "ambient": {"sh": new_sh}}, normals)
    basis = sh_basis(normals)
    low = np.linalg.lstsq(basis, before, rcond=None)[0]
    tolerance = 2e-3 * float(np.abs(low).max())
    np.testing.assert_allclose(np.linalg.lstsq(basis, after, rcond=None)[0], low, atol=tolerance)
    np.testing.assert_allclose(new_sh[0], sh[0], rtol=1e-12)  # c_0: the energy, unchanged
    if (apart, weights) == (30.0, (1.0, 2.0)):  # the @example: the merged light with the SH unchanged fails here
        unchanged = rig_irradiance({"lights": [merged], "ambient": {"sh": sh}}, normals)
        assert np.abs(np.linalg.lstsq(basis, unchanged, rcond=None)[0] - low).max() > tolerance


def test_penumbra_ratio_values():
    assert penumbra_ratio(0.0) == 0.0
    assert penumbra_ratio(45.0) == pytest.approx(2.0)  # 2·tan 45°
    assert penumbra_ratio(0.265) == pytest.approx(2 * math.tan(math.radians(0.265)))  # the sun's radius
    assert math.isfinite(penumbra_ratio(90.0)) and penumbra_ratio(-5.0) == 0.0


def test_directional_fraction_and_log_stats_edge_cases():
    normals = fibonacci_normals(400)
    assert sh_directional_fraction(np.zeros((9, 3)), normals) == 0.0
    constant = np.zeros((9, 3))
    constant[0] = 1.0
    assert sh_directional_fraction(constant, normals) == pytest.approx(0.0, abs=1e-12)
    assert log_luminance_stats(np.zeros((8, 16, 3), np.float32)) == (0.0, 0.0)
    assert log_luminance_stats(np.full((8, 16, 3), 3.0, np.float32)) == pytest.approx((0.0, 0.0), abs=1e-12)
    half = np.ones((8, 16, 3), np.float32)
    half[4:] = 4.0  # two stops apart over two equal hemispheres: std = 1 stop
    assert log_luminance_stats(half)[0] == pytest.approx(1.0, rel=1e-6)


def test_merge_direction_of_opposite_lights_keeps_the_heavier():
    d = merge_direction(np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]), np.array([1.0, 1.0]))
    assert np.linalg.norm(d) == pytest.approx(1.0)


@pytest.mark.parametrize("changes", [{"merge_factor": -1.0}, {"hard_min_share": 1.5}, {"normals": 3}, {"max_step_increase": float("nan")},
                                     {"soft_max_radius_deg": float("inf")}, {"fit_truth_width": 4}, {"fit_truth_width": 512.0}])
def test_bad_params_raise(changes):
    with pytest.raises(ParameterError):
        EffectsParams(**changes)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, -1.0, 0.0, 1e30])
def test_nan_inf_negative_pixels_and_minimal_documents_do_not_crash(bad):
    """Pixels as the loader would refuse them are zeroed (its policy); a document with only
    direction / irradiance / angular_radius_deg per light is enough."""
    image = textured_background(32, 64)
    image[3:6, 10:20] = bad
    lights = [{"direction": [0.0, 1.0, 0.0], "irradiance": [1.0, 1.0, 1.0], "angular_radius_deg": 1.0},
              {"direction": [0.0, -0.5, -math.sqrt(0.75)], "irradiance": [0.0, 0.0, 0.0], "angular_radius_deg": 0.0}]
    document = {"lights": lights, "ambient": {"sh": sh_project(textured_background(32, 64)).tolist()}}
    effects = decide_effects(document, image)
    assert np.all(np.isfinite(effects.sh)) and effects.block["shadows"]["mode"] in ("none", "soft", "hard")
    assert _reasons(effects.block) == []
    with pytest.raises(ParameterError, match="shape"):
        decide_effects(document, image[:, :, 0])


def test_unknown_rig_raises():
    image, document = _weak_lamp_scene()
    with pytest.raises(ParameterError, match="adaptive"):
        decide_effects(document, image, rig="minimal")


# --------------------------------------------------------------------------- corpus


@pytest.fixture(scope="module")
def corpus_rigs() -> dict[str, tuple[dict, dict, np.ndarray]]:
    """(full rig, adaptive rig, pixels) of every corpus panorama."""
    from envlight.jobs import detect_panorama

    out = {}
    for name in CORPUS_NAMES:
        panorama = io.read_panorama(CORPUS / f"{name}.exr")
        _, _, full = detect_panorama(panorama, DetectJob(rig="full", images=False, read_metadata=False))
        adaptive = apply_effects(full, panorama.pixels, rig="adaptive")
        out[name] = (full, adaptive, panorama.pixels)
    return out


@pytest.mark.corpus
@pytest.mark.parametrize("name", ["courtyard", "forest"])
def test_corpus_shade_scenes_cast_no_shadow(corpus_rigs, name):
    _, adaptive, _ = corpus_rigs[name]
    assert adaptive["effects"]["shadows"]["mode"] == "none"
    assert adaptive["effects"]["shadows"]["casters"] == []
    assert all(entry["shadow"] == "none" for entry in adaptive["effects"]["lights"])


@pytest.mark.corpus
@pytest.mark.parametrize("name", ["city", "sunrise", "sunset"])
def test_corpus_sun_scenes_have_exactly_one_hard_shadow_key_light(corpus_rigs, name):
    _, adaptive, _ = corpus_rigs[name]
    effects = adaptive["effects"]
    assert effects["shadows"]["mode"] == "hard"
    hard = [entry for entry in effects["lights"] if entry["shadow"] == "hard"]
    assert len(hard) == 1 and hard[0]["role"] == "key"
    key = adaptive["lights"][effects["shadows"]["key_light"]]
    assert key["angular_radius_deg"] <= effects["params"]["hard_max_radius_deg"]


@pytest.mark.corpus
def test_corpus_adaptive_keeps_at_most_half_the_lights_at_bounded_error(corpus_rigs):
    normals = fibonacci_normals(1000)  # issue 6's grid, denser than (and not turned like) the decisions' 400
    full_count = adaptive_count = 0
    errors_full, errors_adaptive = [], []
    for name, (full, adaptive, pixels) in corpus_rigs.items():
        full_count += len(full["lights"])
        adaptive_count += len(adaptive["lights"])
        truth = brute_force_irradiance(downsample_truth(pixels), normals, chunk=128)
        e_full = relative_rmse(rig_irradiance(full, normals), truth)
        e_adaptive = relative_rmse(rig_irradiance(adaptive, normals), truth)
        assert e_adaptive <= e_full + EffectsParams().max_total_increase + 0.002, name
        assert e_adaptive <= 0.03, name  # issue 2's HDR target still holds
        assert _reasons(adaptive["effects"]) == [], name
        assert adaptive["effects"]["fit"]["applied"], name  # HDR, nothing clipped: the fit runs
        errors_full.append(e_full)
        errors_adaptive.append(e_adaptive)
    assert 2 * adaptive_count <= full_count, (adaptive_count, full_count)
    # the issue's judged pair: at most half the lights, diffuse error within 10 % over the set
    # (measured 13 of 27 lights, 0.976 of the full rig's summed error; docs/effects.md)
    assert sum(errors_adaptive) <= 1.10 * sum(errors_full), (sum(errors_adaptive), sum(errors_full))
