"""Detection stages (thesis eqs 4.1–4.9) and the whole detect pipeline."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import RTOL, rtol
from synthetic import SyntheticLight, render_lights

from envlight import clipping, detect
from envlight.detect import DetectParams
from envlight.evaluate import brute_force_irradiance, fibonacci_normals, relative_rmse, rig_irradiance
from envlight.frame import angular_distance_deg, row_solid_angles

# --------------------------------------------------------------------------- stages


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_luminance_reference_values(dtype):
    # ITU-R BT.709-6 item 3.2: Y = 0.2126 R + 0.7152 G + 0.0722 B.
    rgb = np.array([[1, 1, 1], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0]], dtype=dtype)
    np.testing.assert_allclose(detect.luminance(rgb), [1.0, 0.2126, 0.7152, 0.0722, 0.0], rtol=rtol(dtype), atol=1e-7)
    assert detect.luminance(rgb).dtype == dtype


def test_luminance_propagates_nan_and_inf_without_raising():
    out = detect.luminance(np.array([[np.nan, 0, 0], [np.inf, 0, 0], [-1.0, 0, 0]]))
    assert np.isnan(out[0]) and np.isinf(out[1]) and out[2] == pytest.approx(-0.2126)


def test_contrast_is_affine_and_saturates():
    f = np.array([0.0, 100.0, 220.0, 255.0])
    np.testing.assert_allclose(detect.contrast(f, 2.0, 1.0), [1.0, 201.0, 441.0, 511.0])
    alpha, beta = detect.thesis_contrast_coefficients()
    # Levels reading of the thesis's (220, 255): 220 -> 0, 255 -> 255, linear between.
    np.testing.assert_allclose(detect.contrast(f, alpha, beta, 255.0), [0.0, 0.0, 0.0, 255.0], atol=1e-3)
    assert detect.contrast(np.array([237.5]), alpha, beta, 255.0)[0] == pytest.approx(127.5, rel=1e-5)


def test_normalise_maps_midrange_to_one_and_handles_zero_sum():
    np.testing.assert_allclose(detect.normalise(np.array([1.0, 2.0, 3.0])), [0.5, 1.0, 1.5], rtol=rtol(np.float32))
    zeros = np.zeros((4, 8), dtype=np.float32)
    assert np.array_equal(detect.normalise(zeros), zeros)  # min + max = 0: unscaled
    symmetric = np.array([-1.0, 0.0, 1.0], dtype=np.float32)
    assert np.array_equal(detect.normalise(symmetric), symmetric)
    assert detect.normalise(np.array([], dtype=np.float32)).size == 0


def test_threshold_relative_to_maximum():
    n = np.array([0.0, 0.89, 0.91, 1.0], dtype=np.float32)
    assert detect.threshold(n, 0.9).tolist() == [False, False, True, True]
    assert not detect.threshold(np.zeros(4, np.float32), 0.9).any()  # black: nothing bright
    assert not detect.threshold(np.full(4, -1.0, np.float32), 0.9).any()


def test_label_regions_joins_across_seam_and_over_poles():
    mask = np.zeros((8, 16), dtype=bool)
    mask[3:5, 0:2] = True  # left edge ...
    mask[3:5, 14:16] = True  # ... and right edge: one region across u = 0
    mask[0, 3] = mask[0, 11] = True  # two pixels of the top row: joined at the zenith
    mask[7, 5] = True  # alone at the nadir
    mask[5, 8] = True  # alone in the middle
    labels, count = detect.label_regions(mask)
    assert count == 4
    assert labels[3, 0] == labels[4, 15]
    assert labels[0, 3] == labels[0, 11]
    assert len({labels[3, 0], labels[0, 3], labels[7, 5], labels[5, 8]}) == 4
    assert detect.label_regions(np.zeros((4, 8), bool)) == (pytest.approx(np.zeros((4, 8))), 0)


def test_label_regions_diagonal_seam_neighbours():
    mask = np.zeros((6, 12), dtype=bool)
    mask[2, 0] = mask[3, 11] = True  # touch only diagonally across the seam
    _, count = detect.label_regions(mask)
    assert count == 1


def test_region_sizes_solid_angle_and_bbox():
    h, w = 16, 32
    whole = np.ones((h, w), dtype=np.int32)
    assert detect.region_sizes(whole, 1)[0] == pytest.approx(1.0, rel=RTOL)
    seam = np.zeros((h, w), dtype=np.int32)
    seam[4:6, [0, 1, w - 1]] = 1  # 3 columns wide across the seam, 2 rows
    assert detect.region_sizes(seam, 1, measure="bbox")[0] == pytest.approx(3 * 2 / (w * h))
    expected = 3 * row_solid_angles(h, w)[4:6].sum() / (4 * np.pi)
    assert detect.region_sizes(seam, 1)[0] == pytest.approx(expected, rel=RTOL)


def test_intensity_thesis_range():
    assert detect.intensity_thesis(5.0, 10.0) == 0.5
    assert detect.intensity_thesis(1.0, 0.0) == 0.0
    assert detect.intensity_thesis(20.0, 10.0) == 1.0


def test_params_validation_names_parameter_and_allowed_values():
    from envlight.errors import ParameterError

    with pytest.raises(ParameterError, match="size_measure='area' is not one of 'bbox', 'solid_angle'"):
        DetectParams(size_measure="area")
    with pytest.raises(ParameterError, match="threshold"):
        DetectParams(threshold=1.5)
    with pytest.raises(ParameterError, match="cct_method"):
        DetectParams(cct_method="mccamy")


# --------------------------------------------------------------------------- pipeline on synthetic scenes

SCENE = [
    SyntheticLight(azimuth_deg=40.0, elevation_deg=35.0, radius_deg=1.5, cct_kelvin=5500.0, radiance=4000.0),
    SyntheticLight(azimuth_deg=-120.0, elevation_deg=10.0, radius_deg=3.0, cct_kelvin=2700.0, radiance=300.0),
    SyntheticLight(azimuth_deg=179.5, elevation_deg=-5.0, radius_deg=2.0, cct_kelvin=10000.0, radiance=150.0),  # on the seam
    SyntheticLight(azimuth_deg=60.0, elevation_deg=86.0, radius_deg=2.0, cct_kelvin=4000.0, radiance=600.0),  # near the zenith
]


@pytest.fixture(scope="module")
def scene():
    image, truths = render_lights(SCENE)
    result = detect.detect(image, DetectParams())
    return image, truths, result


def _match(result, truth_direction):
    angles = [float(angular_distance_deg(light.direction, truth_direction)) for light in result.lights]
    best = int(np.argmin(angles))
    return result.lights[best], angles[best]


def test_every_synthetic_light_found_once_within_one_degree(scene):
    _, truths, result = scene
    assert len(result.lights) == len(SCENE)
    for light, truth in zip(SCENE, truths):
        found, angle = _match(result, truth["direction"])
        assert angle < 1.0, (light, angle)
        assert float(angular_distance_deg(found.direction, light.direction)) < 1.0


def test_synthetic_cct_within_three_percent(scene):
    _, truths, result = scene
    for light, truth in zip(SCENE, truths):
        found, _ = _match(result, truth["direction"])
        assert found.cct.kelvin == pytest.approx(light.cct_kelvin, rel=0.03), light
        assert abs(found.cct.duv) < 0.003


def test_synthetic_irradiance_within_two_percent(scene):
    _, truths, result = scene
    for light, truth in zip(SCENE, truths):
        found, _ = _match(result, truth["direction"])
        np.testing.assert_allclose(found.irradiance, truth["irradiance"], rtol=0.02, err_msg=str(light))


def test_seam_light_is_one_light_straddling_u0(scene):
    _, truths, result = scene
    found, angle = _match(result, truths[2]["direction"])
    assert angle < 1.0
    assert np.count_nonzero([np.any(result.labels[:, 0] == found.label), np.any(result.labels[:, -1] == found.label)]) == 2


def test_lights_plus_sh_reproduce_diffuse_irradiance(scene):
    from envlight.io import Panorama
    from envlight.rig import rig_document

    image, _, result = scene
    panorama = Panorama.from_array(image, path="synthetic")
    normals = fibonacci_normals(600)
    truth = brute_force_irradiance(image, normals)  # brute force over every pixel
    estimate = rig_irradiance(rig_document(result, panorama), normals)
    assert relative_rmse(estimate, truth, scale_invariant=False) < 0.03


def test_removed_regions_are_counted_once():
    image, _ = render_lights(SCENE[:1], 64, 128)
    result = detect.detect(image)
    lights_flux = sum(np.asarray(light.irradiance) for light in result.lights)
    c0 = 0.282095
    total = np.sum(image * row_solid_angles(64, 128)[:, None, None], axis=(0, 1))
    # The SH DC term holds the rest: ∫ L Y_0 = c0 · ∫ L, so lights + SH DC / c0 = total flux.
    np.testing.assert_allclose(lights_flux + result.ambient.sh[0] / c0, total, rtol=rtol(np.float32) * 10)


def test_max_lights_keeps_the_brightest():
    image, _ = render_lights(SCENE, 128, 256)
    result = detect.detect(image, DetectParams(max_lights=2))
    assert len(result.lights) == 2
    assert result.lights[0].irradiance_luminance >= result.lights[1].irradiance_luminance
    assert set(np.unique(result.labels)) == {0, 1, 2}


def test_black_constant_and_tiny_images_give_finite_empty_rigs():
    for image in (np.zeros((8, 16, 3), np.float32), np.full((8, 16, 3), 0.5, np.float32), np.zeros((1, 2, 3), np.float32)):
        result = detect.detect(image)
        assert result.lights == ()
        assert np.all(np.isfinite(result.ambient.sh))


def test_uniform_environment_sh_is_exact():
    image = np.full((64, 128, 3), 2.0, np.float32)
    result = detect.detect(image)
    # c_0 = ∫ L Y_0 dω = 2 · 0.282095 · 4π; every other coefficient vanishes by symmetry.
    np.testing.assert_allclose(result.ambient.sh[0], 2.0 * 0.282095 * 4 * np.pi, rtol=rtol(np.float32))
    # Midpoint quadrature over 64 rows leaves O(1/H²) ≈ 2e-4 · c_0 in the l = 2 zonal terms.
    np.testing.assert_allclose(result.ambient.sh[1:], 0.0, atol=2e-4 * result.ambient.sh[0, 0])
    assert result.ambient.mean_luminance == pytest.approx(2.0, rel=rtol(np.float32))


def test_rolling_columns_rotates_azimuths_only():
    image, _ = render_lights(SCENE[:2], 128, 256)
    a = detect.detect(image)
    b = detect.detect(np.roll(image, 32, axis=1))  # 32 of 256 columns = +45° of azimuth
    assert len(a.lights) == len(b.lights)
    for la, lb in zip(a.lights, b.lights):
        assert (lb.azimuth_deg - la.azimuth_deg - 45.0 + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-6)
        assert lb.elevation_deg == pytest.approx(la.elevation_deg, abs=1e-9)
        np.testing.assert_allclose(lb.irradiance, la.irradiance, rtol=1e-6)


def test_thesis_mode_runs_on_encoded_values():
    image, _ = render_lights(SCENE[:1], 64, 128)
    encoded = np.clip(image / 10.0, 0, 1) ** (1 / 2.2)
    result = detect.detect(encoded.astype(np.float32), DetectParams.for_thesis(), clip_level=1.0)
    assert len(result.lights) >= 1
    assert result.params.rounds == 1 and result.params.size_measure == "bbox"


def test_analysis_image_preserves_energy():
    image, _ = render_lights(SCENE[:1], 256, 512)
    small, clipped = clipping.analysis_image(image, 128)
    assert small.shape == (64, 128, 3) and clipped is None
    flux = lambda im: np.sum(im * row_solid_angles(*im.shape[:2])[:, None, None], axis=(0, 1))  # noqa: E731
    np.testing.assert_allclose(flux(small), flux(image), rtol=2e-3)
    # a saturation map given at full size (a merged bracket's, without a clip level) is
    # area-downsampled with the image: the clipped fraction of each analysis pixel
    mask = np.zeros((256, 512), np.float32)
    mask[10:14, 20:22] = 1.0
    small, clipped = clipping.analysis_image(image, 128, clipped=mask)
    assert clipped.shape == (64, 128) and clipped[2:4, 5].tolist() == [0.25, 0.25] and clipped.sum() == mask.sum() / 16


@pytest.mark.parametrize("azimuth, elevation", [(0.0, 30.0), (179.0, 5.0), (40.0, 80.0)])  # plain, on the seam, near the zenith
def test_clip_prior_scales_isolated_clipped_lamps_only(azimuth, elevation):
    h, w = 128, 256
    image = np.full((h, w, 3), 0.02, np.float32)  # a dark room ...
    lamp, _ = render_lights([SyntheticLight(azimuth, elevation, 3.0, 3000.0, 50.0)], h, w, background=image)
    ldr = np.clip(lamp, 0, 1)  # ... and a lamp clipped at the sensor's level
    plain = detect.detect(ldr, DetectParams(recover="none"), clip_level=1.0)
    prior = detect.detect(ldr, DetectParams(recover="clip-gain"), clip_level=1.0)
    (a,), (b,) = plain.lights, prior.lights
    assert b.irradiance_source == "clip-prior" and a.irradiance_source == "measured"
    expected = 1 + 9 * b.clipped_fraction
    np.testing.assert_allclose(np.array(b.irradiance) / np.array(a.irradiance), expected, rtol=1e-9)
    bright_room = np.clip(render_lights([SyntheticLight(azimuth, elevation, 3.0, 3000.0, 50.0)], h, w, background=image + 0.5)[0], 0, 1)
    (c,) = detect.detect(bright_room, DetectParams(recover="clip-gain"), clip_level=1.0).lights
    assert c.irradiance_source == "measured"  # bright surroundings: no evidence of a lamp
    hdr = detect.detect(lamp, DetectParams())  # HDR input: never scaled
    assert all(light.irradiance_source == "measured" for light in hdr.lights)
