"""Preview renderer (envlight.preview): geometry with known answers, a constant environment,
shadows where the rig says, and the CLI writing a non-blank PNG. Renders are 160×90."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic import SyntheticLight, render_lights

from envlight import io
from envlight.ambient import sh_project
from envlight.errors import ParameterError
from envlight.frame import row_solid_angles
from envlight.preview import (
    DIFFUSE_CENTRE,
    PreviewParams,
    cast,
    environment_samples,
    lookup,
    occluded,
    ray_sphere,
    render_preview,
    render_reference,
    render_rig,
)
from tests.clitools import run_cli as _run

SMALL = PreviewParams(width=160, height=90)


def _constant_rig(level: float = 1.0) -> dict:
    sh = np.zeros((9, 3))
    sh[0] = 4.0 * math.pi * 0.282095 * level  # c0 of a constant radiance
    return {"lights": [], "ambient": {"sh": sh.tolist()}}


def test_ray_sphere_known_distances():
    d = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    t = ray_sphere(np.array([0.0, 0.0, 5.0]), d, np.zeros(3), 1.0)
    assert t[0] == pytest.approx(4.0) and np.isinf(t[1])
    assert np.isinf(ray_sphere(np.array([0.0, 0.0, 5.0]), np.array([[0.0, 0.0, 1.0]]), np.zeros(3), 1.0)[0])  # behind


def test_occluded_by_the_sphere_above_a_floor_point():
    below = DIFFUSE_CENTRE * np.array([1.0, 0.0, 1.0]) + np.array([0.0, 0.0, 0.01])
    dirs = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    blocked = occluded(below[None, :], dirs)[0]
    assert blocked.tolist() == [True, False, False]
    far = np.array([[50.0, 0.0, 50.0]])
    assert not occluded(far, dirs).any()


def test_cast_sees_both_spheres_floor_and_background():
    hits = cast(SMALL)
    kinds = set(np.unique(hits.kind).tolist())
    assert kinds == {0, 1, 2, 3}
    left, right = hits.kind[:, : SMALL.width // 2], hits.kind[:, SMALL.width // 2:]
    assert (left == 1).sum() > 500 and (right == 2).sum() > 500  # diffuse left, mirror right
    n = hits.normals[hits.kind == 1]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-9)
    assert np.all(hits.points[hits.kind == 3][:, 1] == pytest.approx(0.0, abs=1e-9))


def test_environment_samples_keep_the_panorama_energy():
    image, _ = render_lights([SyntheticLight(20.0, 40.0, 1.0, 5500.0, 20000.0)], 128, 256, supersample=2)
    directions, weights = environment_samples(image, PreviewParams(fine_width=256, coarse_width=32))
    total = np.sum(image.astype(np.float64) * row_solid_angles(128, 256)[:, None, None], axis=(0, 1))
    np.testing.assert_allclose(weights.sum(axis=0), total, rtol=2e-3)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, rtol=1e-9)


def test_constant_environment_gives_albedo_on_both_sides():
    """A white furnace: L = 1 everywhere gives E = π, so the diffuse sphere shows albedo·L,
    the mirror mirror_reflectance·L and the floor no shadow on the rig side."""
    pixels = np.ones((64, 128, 3), np.float32)
    hits = cast(SMALL)
    rig = render_rig(_constant_rig(), pixels, SMALL, hits=hits)
    ref = render_reference(pixels, SMALL, hits=hits)
    np.testing.assert_allclose(rig[hits.kind == 1], SMALL.albedo, rtol=1e-4)
    np.testing.assert_allclose(ref[hits.kind == 1], SMALL.albedo, rtol=1e-2)
    np.testing.assert_allclose(rig[hits.kind == 2], SMALL.mirror_reflectance, rtol=1e-6)
    np.testing.assert_allclose(rig[hits.kind == 3], 1.0, rtol=1e-6)
    # the reference floor has ambient occlusion under the spheres, never brighter than unoccluded
    floor = ref[hits.kind == 3]
    assert floor.max() <= 1.0 + 1e-6 and floor.min() < 0.8


def _sun_scene() -> tuple[np.ndarray, dict]:
    image, truth = render_lights([SyntheticLight(0.0, 50.0, 1.0, 5500.0, 30000.0)], 128, 256, supersample=2)
    labels = truth[0]["mask"]
    sh = sh_project(image, (~labels).astype(np.float32))
    light = {"direction": list(truth[0]["direction"]), "irradiance": list(truth[0]["irradiance"]), "angular_radius_deg": 1.0}
    return image, {"lights": [light], "ambient": {"sh": sh.tolist()}}


@pytest.mark.parametrize("mode", ["hard", "soft"])
def test_key_light_shadow_darkens_the_floor_only_when_it_casts(mode):
    image, rig = _sun_scene()
    hits = cast(SMALL)
    casting = dict(rig, effects={"lights": [{"shadow": mode}], "reflections": {"cubemap": True}})
    silent = dict(rig, effects={"lights": [{"shadow": "none"}], "reflections": {"cubemap": True}})
    with_shadow = render_rig(casting, image, SMALL, hits=hits)[hits.kind == 3]
    without = render_rig(silent, image, SMALL, hits=hits)[hits.kind == 3]
    background = lookup(image, hits.directions)[hits.kind == 3]
    np.testing.assert_allclose(without, background, rtol=1e-5)  # no caster: the floor is the panorama
    darkened = np.mean(with_shadow, axis=1) < 0.7 * np.mean(background, axis=1)
    assert darkened.sum() > 20  # a shadow appears
    ref = render_reference(image, SMALL, hits=hits)[hits.kind == 3]
    assert (np.mean(ref, axis=1) < 0.7 * np.mean(background, axis=1)).sum() > 20  # and in the reference


def test_rig_without_effects_casts_every_light_thesis_style():
    image, rig = _sun_scene()
    hits = cast(SMALL)
    floor = render_rig(rig, image, SMALL, hits=hits)[hits.kind == 3]
    assert (floor < lookup(image, hits.directions)[hits.kind == 3] * 0.7).any()


def test_render_preview_is_side_by_side_and_not_blank():
    image, rig = _sun_scene()
    preview = render_preview(rig, image, SMALL)
    assert preview.image.shape == (90, 2 * 160 + SMALL.gap, 3) and preview.image.dtype == np.uint8
    assert preview.rig.shape == preview.reference.shape == (90, 160, 3)
    assert np.all(np.isfinite(preview.rig)) and np.all(np.isfinite(preview.reference))
    assert preview.image.std() > 20 and len(np.unique(preview.image.reshape(-1, 3), axis=0)) > 500


@pytest.mark.parametrize("bad", [np.nan, np.inf, -1.0])
def test_non_finite_pixels_render_finite(bad):
    image, rig = _sun_scene()
    image[10:20, 30:60] = bad
    preview = render_preview(rig, image, PreviewParams(width=64, height=36))
    assert np.all(np.isfinite(preview.rig)) and np.all(np.isfinite(preview.reference))


def test_black_panorama_renders_black_without_nan():
    pixels = np.zeros((32, 64, 3), np.float32)
    preview = render_preview({"lights": [], "ambient": {"sh": np.zeros((9, 3)).tolist()}}, pixels, SMALL)
    assert np.all(np.isfinite(preview.rig)) and np.all(preview.reference == 0)


@pytest.mark.parametrize("changes", [{"width": 0}, {"fov_deg": 180.0}, {"albedo": 1.5}, {"gap": -1}])
def test_bad_preview_params_raise(changes):
    with pytest.raises(ParameterError):
        PreviewParams(**changes)


def test_wrong_shape_raises():
    with pytest.raises(ParameterError, match="shape"):
        render_preview(_constant_rig(), np.ones((8, 16), np.float32), SMALL)


def test_cli_preview_writes_a_non_blank_png(tmp_path, capsys):
    image, _ = _sun_scene()
    pano = tmp_path / "sun.exr"
    io.write_exr(pano, image, dtype="float")
    out = tmp_path / "preview.png"
    code, _, err = _run(["preview", str(pano), "-o", str(out), "--width", "160", "--height", "90"], capsys)
    assert code == 0, err
    import cv2

    png = cv2.imread(str(out))
    assert png.shape == (90, 2 * 160 + 4, 3) and png.std() > 10


def test_cli_preview_with_a_lights_json_and_a_bad_one(tmp_path, capsys):
    image, rig = _sun_scene()
    pano = tmp_path / "sun.exr"
    io.write_exr(pano, image, dtype="float")
    io.write_json(tmp_path / "lights.json", rig)
    out = tmp_path / "p.png"
    code, _, err = _run(["preview", str(pano), "--lights", str(tmp_path / "lights.json"), "-o", str(out), "--width", "64", "--height", "36"], capsys)
    assert code == 0 and out.exists(), err
    for bad in ([1, 2], {"lights": [{"direction": [0, 1, 0]}], "ambient": {"sh": [[0, 0, 0]] * 9}}, {"lights": []}):
        io.write_json(tmp_path / "bad.json", bad)
        code, _, err = _run(["preview", str(pano), "--lights", str(tmp_path / "bad.json"), "-o", str(out)], capsys)
        assert code == 2 and "bad.json" in err and "Traceback" not in err


def test_cli_detect_rig_full_and_adaptive(tmp_path, capsys):
    lamp = SyntheticLight(10.0, 30.0, 2.0, 3000.0, 2000.0)
    reflection = SyntheticLight(10.0, -32.0, 2.0, 3000.0, 600.0)
    image, _ = render_lights([lamp, reflection], 128, 256, supersample=2)
    pano = tmp_path / "lamp.exr"
    io.write_exr(pano, image, dtype="float")
    counts = {}
    for rig in ("full", "adaptive"):
        code, _, err = _run(["detect", str(pano), "-o", str(tmp_path / rig), "--no-images", "--rig", rig], capsys)
        assert code == 0, err
        document = io.read_json(tmp_path / rig / "lamp" / "lights.json")
        assert document["effects"]["rig"] == rig and document["params"]["rig"] == rig
        counts[rig] = len(document["lights"])
    assert counts == {"full": 2, "adaptive": 1}
    from envlight.jobs import detect_job

    base = {"analysis_width": 2048, "allow_aspect": False, "max_pixels": 10**9}
    assert detect_job(base).rig == "adaptive"
    assert detect_job(base | {"thesis": True}).rig == "full"  # --thesis reproduces the thesis: every light
    assert detect_job(base | {"thesis": True, "rig": "adaptive"}).rig == "adaptive"
    code, _, err = _run(["detect", str(pano), "-o", str(tmp_path / "x"), "--rig", "some"], capsys)
    assert code == 2


def test_preview_renders_from_the_full_resolution_decode(tmp_path, capsys, monkeypatch):
    """``--quality fast`` analyses at 512 columns, but the image-based half is rendered from
    every pixel of the panorama (1024 columns here), as before partial spheres came in."""
    import envlight.preview

    path = tmp_path / "pano.png"
    io.write_image(path, np.full((512, 1024, 3), 120, np.uint8))
    shown: list[np.ndarray] = []
    render = envlight.preview.render_preview
    monkeypatch.setattr(envlight.preview, "render_preview", lambda doc, pixels, params: shown.append(pixels) or render(doc, pixels, params))
    code, _, err = _run(["preview", str(path), "-o", str(tmp_path / "p.png"), "--quality", "fast", "--width", "32", "--height", "24"], capsys)
    assert code == 0, err
    assert shown[0].shape == (512, 1024, 3)
