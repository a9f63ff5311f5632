"""Clipped-light recovery (envlight.recover): synthetic skies with a known sun photographed by
envlight.capture, things that are not suns, invariants and hard cases."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import rtol
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import sunny_scene, textured_background

from envlight import io
from envlight.blobs import (
    BLUE_OVER_RED,
    LOG_FLOOR,
    MIN_MEASURED_SHARE,
    SKY_MIN_ELEVATION_DEG,
    blue_sky_share,
    clipped_blobs,
    ground_over_sky,
)
from envlight.capture import ALL_CAPTURES, CAPTURES, UNSEEN_CAPTURES, CaptureParams, exposure_scale, photograph
from envlight.clipping import at_clip_level
from envlight.detect import DetectParams, detect, luminance
from envlight.effects import apply_effects
from envlight.frame import (
    LUMA_REC709,
    angular_distance_deg,
    azimuth_elevation_to_direction,
    pixel_to_azimuth_elevation,
    pixel_to_direction,
    row_solid_angles,
    small_circle_centre,
)
from envlight.jobs import DetectJob, detect_panorama
from envlight.recover import PRIOR, RecoverParams, recover_clipped, sun_centre, sun_colour
from envlight.solar import ineichen_perez
from envlight.transfer import srgb_to_linear

MEAN, GEOMETRIC = CaptureParams("mean"), CaptureParams("geometric")


def photo_of(scene: np.ndarray, capture: CaptureParams) -> tuple[np.ndarray, np.ndarray]:
    """The linear photo (clip level 1) and its clipped map, as the loader decodes a capture."""
    linear = srgb_to_linear(photograph(scene, capture) / np.float32(255.0))
    return linear, at_clip_level(linear, 1.0).astype(np.float32)


def the_sun(scene: np.ndarray, capture: CaptureParams):
    photo, clipped = photo_of(scene, capture)
    suns = [e for e in recover_clipped(photo, clipped).estimates if e.kind == "sun"]
    assert len(suns) == 1, suns
    return suns[0], photo


# Sun cases and the largest angle from the true sun, measured 2026-12-18 (256×512 scenes,
# JPEG q 90, mean / geometric metering): plain 0.11° / 0.46°, near the zenith 0.22° / 0.31°,
# across the seam 0.13° / 2.37° (the same scene rolled to the seam gives 0.46°: JPEG's 4:2:0
# chroma blurs the white core's edge differently there), half behind a building 0.17° /
# 0.93°, at the horizon 0.50° / 0.28°, partly cloudy (40 % of the sky white cloud, none
# within 6° of the sun) 0.13° / 1.84° (under geometric metering the nearest clouds clip
# together with the aureole and bend its bright edge; 0.03° with a clear sky's sun).
SUNS = [
    ("plain", {}, MEAN, 1.0), ("plain", {}, GEOMETRIC, 1.0),
    ("near the zenith", {"sun_elevation_deg": 85.0}, MEAN, 1.0), ("near the zenith", {"sun_elevation_deg": 85.0}, GEOMETRIC, 1.0),
    ("across the seam", {"sun_azimuth_deg": 179.8}, MEAN, 1.0), ("across the seam", {"sun_azimuth_deg": 179.8}, GEOMETRIC, 3.0),
    ("half behind a building", {"building": (25.0, 10.0, 40.0), "sun_azimuth_deg": 35.0}, MEAN, 1.0),
    ("half behind a building", {"building": (25.0, 10.0, 40.0), "sun_azimuth_deg": 35.0}, GEOMETRIC, 1.5),
    ("at the horizon", {"sun_elevation_deg": 1.0}, MEAN, 1.0),
    ("at the horizon", {"sun_elevation_deg": 1.0}, GEOMETRIC, 1.0),
    ("partly cloudy", {"cloud_cover": 0.4}, MEAN, 1.0), ("partly cloudy", {"cloud_cover": 0.4}, GEOMETRIC, 2.0),
]


@pytest.mark.parametrize("label, scene_args, capture, tolerance_deg", SUNS, ids=[f"{s[0]}-{s[2].metering}" for s in SUNS])
def test_a_clipped_sun_is_found_with_its_energy_in_range(label: str, scene_args: dict, capture: CaptureParams, tolerance_deg: float) -> None:
    scene, truth = sunny_scene(**scene_args)
    sun, _ = the_sun(scene, capture)
    assert float(angular_distance_deg(np.asarray(sun_centre(sun.blob)), truth["direction"])) <= tolerance_deg
    # the truth: the scene's exposed radiance over the blob's pixels (disc + the aureole it hides)
    h, w = scene.shape[:2]
    omega = row_solid_angles(h, w)[sun.blob.rows]
    true = float(np.sum(luminance(scene)[sun.blob.rows, sun.blob.cols] * omega)) * exposure_scale(scene, capture)
    low, high = sun.irradiance_range
    assert low <= true <= high
    # within the prior's own held-out 1σ of the truth: the shipped estimate (prior, clear sky
    # and ground) measured 1.64× (near the zenith, mean metering) to 2.98× (half behind a
    # building, geometric), 2026-12-18 — it leans high for this synthetic sun, 4× the sky's
    # diffuse irradiance where a clear sky's is ~10, over a ground whiter (albedo 0.1–0.3)
    # than the fitted 0.0886, so the ground reads the clear sky's beam
    assert abs(math.log(sun.gain * low / true)) <= PRIOR.sigma


def clear_sky_ratio(elevation_deg: float) -> float:
    """The sun a clear blue sky has: its direct normal over the sky's diffuse horizontal
    irradiance, Ineichen–Perez (TL 3) at that elevation — 8.4 (85°) to 12.4 (1°)."""
    _, dni, dhi = ineichen_perez(90.0 - elevation_deg)
    return dni / dhi


@pytest.mark.parametrize("label, scene_args, capture, tolerance_deg", SUNS, ids=[f"{s[0]}-{s[2].metering}" for s in SUNS])
def test_a_clear_sky_sun_keeps_its_truth_in_range(label: str, scene_args: dict, capture: CaptureParams, tolerance_deg: float) -> None:
    """The same cases with the sun a clear sky has (:func:`clear_sky_ratio`, ~10× the
    diffuse irradiance): the estimate measured 0.62× (at the horizon, mean metering) to 2.66×
    (half behind a building, geometric) the truth, 2026-12-18: within the prior's 1σ, and the
    truth inside the range."""
    scene, _ = sunny_scene(**scene_args, sun_over_sky=clear_sky_ratio(scene_args.get("sun_elevation_deg", 40.0)))
    sun, _ = the_sun(scene, capture)
    h, w = scene.shape[:2]
    true = float(np.sum(luminance(scene)[sun.blob.rows, sun.blob.cols] * row_solid_angles(h, w)[sun.blob.rows])) * exposure_scale(scene, capture)
    low, high = sun.irradiance_range
    assert low <= true <= high
    assert abs(math.log(sun.gain * low / true)) <= PRIOR.sigma


def test_a_sunny_photo_gets_one_hard_shadow_sun_at_the_sun() -> None:
    scene, truth = sunny_scene()
    for capture in (MEAN, GEOMETRIC):
        photo, _ = photo_of(scene, capture)
        panorama = io.Panorama.from_array(photo, kind="ldr", path="<sunny>")
        _, _, document = detect_panorama(panorama, DetectJob(images=False, read_metadata=False))
        key = max(document["lights"], key=lambda light: np.dot(light["irradiance"], LUMA_REC709))
        assert key["kind"] == "sun" and key["irradiance_source"] == "estimated"
        assert float(angular_distance_deg(np.asarray(key["direction"]), truth["direction"])) <= 1.5
        low, high = key["irradiance_range"]
        assert low <= float(np.dot(key["irradiance"], LUMA_REC709)) <= high and set(key["cues"]) >= {"gain", "log_ring1"}
        assert document["effects"]["shadows"]["mode"] == "hard"
        today = detect_panorama(panorama, DetectJob(params=DetectParams(recover="clip-gain"), images=False, read_metadata=False))[2]
        assert not any(light.get("kind") == "sun" for light in today["lights"])  # before: a clipped blob, no sun


def _azimuth_elevation_deg(h: int = 256, w: int = 512) -> tuple[np.ndarray, np.ndarray]:
    azimuth, elevation = np.broadcast_arrays(*pixel_to_azimuth_elevation(np.arange(w)[None, :], np.arange(h)[:, None], w, h))
    return np.degrees(azimuth), np.degrees(elevation)


def _white_wall(half_width_deg: float = 25.0, low_deg: float = -20.0, top_deg: float = 25.0, level: float = 3.0) -> np.ndarray:
    """A sunlit white wall (centred at azimuth 60°, ±``half_width_deg``, from ``low_deg`` to
    ``top_deg`` elevation, radiance ``level``) in front of a textured, bluish scene."""
    az, el = _azimuth_elevation_deg()
    wall = (np.abs(az - 60.0) < half_width_deg) & (el > low_deg) & (el < top_deg)
    return np.where(wall[:, :, None], np.float32(level), textured_background(256, 512, level=0.3)).astype(np.float32)


def _window_onto_blue_sky() -> np.ndarray:
    """A 12° × 15° window onto a bright blue sky in a grey room with a slight blue cast."""
    az, el = _azimuth_elevation_deg()
    room = textured_background(256, 512, level=0.3).mean(axis=2, keepdims=True) * np.array([0.9, 1.0, 1.1], np.float32)
    window = (np.abs(az) < 6.0) & (el > 5.0) & (el < 20.0)
    return np.where(window[:, :, None], np.array([0.75, 0.9, 1.2], np.float32) * 20.0, room).astype(np.float32)


# The walls and the window at a smaller size were false hard-shadow suns through the sun
# test's flat-ring path before it asked for a compact blob with a bright ring (review of
# 2026-12-18: prior gains 112–222 there, ring falloffs 0.044–0.077).
NOT_SUNS = [
    ("overcast sky", lambda: sunny_scene(overcast=True)[0], [MEAN, GEOMETRIC]),
    ("snow field under an overcast sky", lambda: sunny_scene(overcast=True, ground_albedo=(0.85, 0.95))[0], [MEAN, GEOMETRIC]),
    ("white wall", _white_wall, [MEAN, GEOMETRIC, CaptureParams("mean", ev=1.0), CaptureParams("geometric", ev=1.0)]),
    ("a smaller white wall", lambda: _white_wall(12.0, -10.0, 12.0), [CaptureParams("geometric", ev=1.0)]),
    ("a smaller, brighter white wall", lambda: _white_wall(12.0, -10.0, 12.0, level=30.0), [UNSEEN_CAPTURES["geometric-filmic"]]),
    ("window onto a blue sky", _window_onto_blue_sky, [MEAN, GEOMETRIC, CAPTURES["mean-tonemapped"]]),
]


@pytest.mark.parametrize("label, make, captures", NOT_SUNS, ids=[n[0] for n in NOT_SUNS])
def test_what_is_not_a_sun_is_not_called_one(label: str, make, captures: list[CaptureParams]) -> None:
    scene = make()
    for capture in captures:
        photo, clipped = photo_of(scene, capture)
        assert not [e for e in recover_clipped(photo, clipped).estimates if e.kind == "sun"], (label, capture)


def test_a_clipped_lamp_in_a_dark_room_gets_more_than_its_clipped_energy() -> None:
    from synthetic import SyntheticLight, render_lights

    room = np.full((128, 256, 3), 0.02, np.float32)
    lamp, truths = render_lights([SyntheticLight(40.0, 30.0, 3.0, 3000.0, 50.0)], 128, 256, background=room)
    ldr = np.clip(lamp, 0.0, 1.0)
    (before,) = detect(ldr, DetectParams(recover="none"), clip_level=1.0).lights
    (after,) = detect(ldr, DetectParams(), clip_level=1.0).lights
    assert after.irradiance_source == "estimated" and after.kind is None  # a lamp in a room is not a sun
    true = float(truths[0]["irradiance"] @ LUMA_REC709)
    assert before.irradiance_luminance < after.irradiance_luminance <= after.irradiance_range[1]
    assert after.irradiance_range[0] == pytest.approx(before.irradiance_luminance, rel=rtol(np.float32))
    assert abs(math.log(after.irradiance_luminance / true)) < abs(math.log(before.irradiance_luminance / true))


def test_a_lamp_kept_at_its_clipped_measure_is_still_estimated() -> None:
    """An estimate of gain 1 (here forced by ``shrink``; a sunny photo's other blobs, by
    ``sun_others_max_gain``) adds no energy, yet the light says the estimate decided it:
    ``irradiance_source`` "estimated", its cues (gain 1), and a range from its clipped
    measure to the estimate's own factor of uncertainty, ``exp(2σ)``."""
    from synthetic import SyntheticLight, render_lights

    room = np.full((128, 256, 3), 0.02, np.float32)
    lamp, _ = render_lights([SyntheticLight(40.0, 30.0, 3.0, 3000.0, 50.0)], 128, 256, background=room)
    panorama = io.Panorama.from_array(np.clip(lamp, 0.0, 1.0), kind="ldr", path="<lamp>")
    job = DetectJob(rig="full", images=False, read_metadata=False, recover=RecoverParams(shrink=10.0))
    (light,) = [light for light in detect_panorama(panorama, job)[2]["lights"] if light["clipped_fraction"] > 0]
    low, high = light["irradiance_range"]
    assert light["irradiance_source"] == "estimated" and light["cues"]["gain"] == 1.0
    light_luminance = float(np.dot(light["irradiance"], LUMA_REC709))
    assert low == pytest.approx(light_luminance, rel=1e-3)
    assert high == pytest.approx(light_luminance * math.exp(RecoverParams().range_sigmas * PRIOR.sigma), rel=1e-3)


def test_energy_goes_where_the_estimate_says() -> None:
    """Each blob's Σ L Ω becomes g × its clipped measure (fully clipped pixels), in all: the
    added energy is Σ (g − 1) E_clip over the estimates, wherever in the blob it goes."""
    scene, _ = sunny_scene()
    photo, clipped = photo_of(scene, MEAN)
    result = recover_clipped(photo, clipped)
    h, w = clipped.shape
    omega = row_solid_angles(h, w)[:, None]
    added = float(np.sum((luminance(result.image) - luminance(photo)) * omega))
    expected = sum((e.gain - 1.0) * e.irradiance_range[0] for e in result.estimates)
    assert added == pytest.approx(expected, rel=0.02)  # partly clipped edge pixels get their fraction


def test_nothing_clipped_nothing_changes() -> None:
    image = textured_background(64, 128, level=0.2)
    result = recover_clipped(image, np.zeros((64, 128), np.float32))
    assert result.image is image and result.estimates == ()
    a = detect(image, DetectParams(), clip_level=1.0)
    b = detect(image, DetectParams(recover="none"), clip_level=1.0)
    assert a.lights == b.lights and np.array_equal(a.ambient.sh, b.ambient.sh) and a.radiance is None


def test_hdr_input_is_never_recovered() -> None:
    scene, _ = sunny_scene()
    result = detect(scene, DetectParams())
    assert result.radiance is None and all(light.irradiance_source == "measured" for light in result.lights)


@pytest.mark.parametrize("fill", [0.0, 1.0])
def test_black_or_white_photo(fill: float) -> None:
    """All black: nothing clipped. All white: one blob wider than a hemisphere, the scene itself,
    with no surroundings to read: left as it is."""
    image = np.full((32, 64, 3), fill, np.float32)
    result = recover_clipped(image, at_clip_level(image, 1.0).astype(np.float32))
    assert result.estimates == () and np.array_equal(result.image, image)


@pytest.mark.parametrize("values", list(itertools.product([np.nan, np.inf, 0.0, 1.0], repeat=2)))
def test_nan_recover_never_crashes_or_makes_non_finite_pixels(values: tuple[float, float]) -> None:
    scene, _ = sunny_scene(64, 128)
    photo, clipped = photo_of(scene, MEAN)
    photo = photo.copy()
    photo[3, 3], photo[40, 7] = values
    photo = np.maximum(np.nan_to_num(photo, nan=0.0, posinf=0.0), 0.0)  # the loader's rule for non-finite pixels
    result = recover_clipped(photo, clipped)
    assert np.isfinite(result.image).all() and all(math.isfinite(e.gain) for e in result.estimates)


def test_bad_parameters_name_themselves() -> None:
    from envlight.errors import ParameterError

    for bad in ({"method": "magic"}, {"max_gain": 0.5}, {"shrink": -1.0}, {"sun_core_deg": 0.0}, {"range_sigmas": math.nan},
                {"sun_min_blue_sky": 1.5}, {"sun_sky_weight": -0.1}, {"sun_sky_weight": math.nan}, {"sun_linke_turbidity": 0.5},
                {"sun_ground_albedo": -0.1}, {"sun_ground_albedo": 1.5}, {"sun_ground_albedo": math.nan},
                {"sun_others_max_gain": 0.5}, {"sun_others_max_gain": math.nan}, {"sun_flat_min_gain": 0.5},
                {"sun_flat_min_gain": math.inf}, {"sun_flat_max_radius_deg": -1.0}, {"sun_flat_min_ring": 1.5},
                {"sun_small_min_share": 1.5}, {"sun_small_min_share": math.nan}, {"sun_small_min_elevation_deg": 100.0}):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            RecoverParams(**bad)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="recover"):
        DetectParams(recover="guess")


@settings(max_examples=40, deadline=None)
@given(st.floats(-80.0, 80.0), st.floats(-180.0, 180.0), st.floats(1.0, 40.0), st.integers(8, 60))
def test_small_circle_centre_recovers_the_circle(elevation: float, azimuth: float, radius: float, count: int) -> None:
    centre = azimuth_elevation_to_direction(math.radians(azimuth), math.radians(elevation))
    helper = np.array([0.0, 0.0, 1.0]) if abs(centre[1]) > 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(centre, helper)
    u /= np.linalg.norm(u)
    v = np.cross(centre, u)
    angles = np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
    r = math.radians(radius)
    points = math.cos(r) * centre + math.sin(r) * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v)
    found = small_circle_centre(points, np.ones(count))
    assert found is not None and float(angular_distance_deg(found, centre)) < 1e-6


def test_small_circle_centre_refuses_too_few_or_degenerate_points() -> None:
    assert small_circle_centre(np.array([[0.0, 1.0, 0.0]] * 4), np.ones(4)) is None
    great = np.stack([np.cos(np.linspace(0, 6.0, 20)), np.zeros(20), np.sin(np.linspace(0, 6.0, 20))], axis=1)
    assert small_circle_centre(great, np.ones(20)) is None  # a great circle: no centre on either side


def test_small_circle_centre_of_a_circle_wider_than_a_hemisphere_is_its_antipode() -> None:
    """A circle of radius 120° about ``c`` is the circle of radius 60° about ``−c``: the
    centre returned is ``−c``, the side where it is smaller than a hemisphere."""
    centre = azimuth_elevation_to_direction(math.radians(30.0), math.radians(40.0))
    u = np.cross(centre, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(centre, u)
    angles = np.linspace(0.0, 2.0 * math.pi, 24, endpoint=False)
    r = math.radians(120.0)
    points = math.cos(r) * centre + math.sin(r) * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v)
    found = small_circle_centre(points, np.ones(24))
    assert found is not None and float(angular_distance_deg(found, -centre)) < 1e-6


def test_blob_cues_are_rotation_equivariant() -> None:
    """Rolling the panorama by whole columns turns the sun's direction with it and leaves every
    cue unchanged (the ring distances are measured on a strip rolled to the blob's centre)."""
    scene, _ = sunny_scene(128, 256)
    photo, clipped = photo_of(scene, MEAN)
    (a, *_), (b, *_) = clipped_blobs(photo, clipped), clipped_blobs(np.roll(photo, 64, axis=1), np.roll(clipped, 64, axis=1))
    assert a.cues == pytest.approx(b.cues, rel=1e-9, abs=1e-12)
    azimuth_a = math.degrees(math.atan2(a.direction[0], -a.direction[2]))
    azimuth_b = math.degrees(math.atan2(b.direction[0], -b.direction[2]))
    assert (azimuth_b - azimuth_a - 90.0 + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-6)


def test_apply_effects_decides_on_the_estimated_energy() -> None:
    """The adaptive rig's shares come from the estimated radiance: the sun keeps its light and
    its hard shadow (with the clipped photo as the truth it would look weak)."""
    scene, _ = sunny_scene()
    photo, _ = photo_of(scene, MEAN)
    result = detect(photo, DetectParams(), clip_level=1.0)
    from envlight.rig import rig_document

    panorama = io.Panorama.from_array(photo, kind="ldr", path="<p>")
    document = rig_document(result, panorama)
    assert apply_effects(document, result.radiance)["effects"]["shadows"]["mode"] == "hard"


def test_exports_carry_the_estimated_sun() -> None:
    """glTF: the sun is the brightest directional light, with the estimated energy and its
    provenance in the light's extras."""
    from envlight.export import ExportParams, export_gltf

    scene, _ = sunny_scene()
    photo, _ = photo_of(scene, MEAN)
    panorama = io.Panorama.from_array(photo, kind="ldr", path="<sunny>")
    document = detect_panorama(panorama, DetectJob(images=False, read_metadata=False))[2]
    lights = export_gltf(document, ExportParams())["extensions"]["KHR_lights_punctual"]["lights"]
    key = max(lights, key=lambda light: light["intensity"])
    (sun,) = [light for light in document["lights"] if light.get("kind") == "sun"]
    assert key["extras"] == {"irradiance_source": "estimated", "kind": "sun", "irradiance_range": sun["irradiance_range"],
                             "direction_uncertainty_deg": sun["direction_uncertainty_deg"]}
    assert key["intensity"] == pytest.approx(float(np.dot(sun["irradiance"], LUMA_REC709)), rel=1e-6)


@settings(max_examples=50, deadline=None)
@given(st.floats(-12.0, 12.0), st.floats(1e-6, 0.9))
def test_share_to_log_gain_raises_the_blob_to_the_share(logit: float, measured: float) -> None:
    from envlight.recover import share_to_log_gain

    g = math.exp(float(share_to_log_gain(logit, math.log(measured))))
    share = g * measured / (1.0 - measured + g * measured)  # the blob raised by g, the rest as measured
    assert share == pytest.approx(1.0 / (1.0 + math.exp(-logit)), rel=1e-9, abs=1e-12)


def test_a_clipped_light_no_cue_reaches_keeps_a_lower_bound_only() -> None:
    """A clipped glint holding < 0.1 % of the photo's energy is not estimated: its light says
    its irradiance is a lower bound, ``irradiance_range`` [E, null]."""
    image = textured_background(64, 128, level=0.4)
    image[20, 40] = 1.0  # one clipped pixel
    (light,) = [light for light in detect(image, DetectParams(), clip_level=1.0).lights if light.clipped_fraction > 0]
    assert light.irradiance_source == "measured" and light.irradiance_range == (light.irradiance_luminance, None)
    from envlight.rig import light_to_dict

    assert light_to_dict(light)["irradiance_range"][1] is None


def test_unknown_pixels_of_a_partial_sphere_are_not_read_as_dark_surroundings() -> None:
    """A photo sphere covering part of the canvas: its unknown pixels (zeros) next to the sun
    must not read as a dark surround — the cues with ``valid`` match those of the whole sky."""
    scene, _ = sunny_scene(128, 256, sun_azimuth_deg=30.0, sun_elevation_deg=40.0)
    photo, clipped = photo_of(scene, MEAN)
    h, w = clipped.shape
    azimuth = (np.arange(w) + 0.5) / w * 360.0 - 180.0
    valid = np.broadcast_to(azimuth[None, :] < 33.0, (h, w))  # the canvas ends 3° past the sun
    cut = np.where(valid[:, :, None], photo, 0.0).astype(np.float32)
    whole = clipped_blobs(photo, clipped)[0].cues["log_ring1"]
    blind = clipped_blobs(cut, np.where(valid, clipped, 0.0))[0].cues["log_ring1"]
    seen = clipped_blobs(cut, np.where(valid, clipped, 0.0), valid=valid)[0].cues["log_ring1"]
    assert blind < whole - 0.2  # the zeros pull the surround down ...
    assert abs(seen - whole) < 0.1  # ... unless they are known to be unknown


def test_ground_over_sky_reads_the_ground_against_the_sky() -> None:
    h, w = 64, 128
    el = 90.0 - (np.arange(h) + 0.5) * 180.0 / h
    luma = np.where((el < 0.0)[:, None], 0.4, 0.1).astype(np.float32) * np.ones((1, w), np.float32)
    none = np.zeros((h, w), np.float32)
    assert ground_over_sky(luma, none) == pytest.approx(math.log(4.0))  # a sunlit ground, four times the sky
    assert ground_over_sky(luma[::-1], none) == pytest.approx(math.log(0.25))
    clipped = none.copy()
    clipped[(el > 10.0)] = 1.0  # the whole sky clipped: nothing to compare with
    assert ground_over_sky(luma, clipped) == 0.0
    valid = np.ones((h, w), bool)
    valid[el < -10.0] = False  # a partial sphere without its ground
    assert ground_over_sky(luma, none, valid) == 0.0
    black = np.zeros((h, w), np.float32)
    assert ground_over_sky(black, none) == 0.0  # both floored at LOG_FLOOR
    assert ground_over_sky(luma * 0 + np.float32(LOG_FLOOR / 10), none) == 0.0
    holes = luma.copy()
    holes[50, 5], holes[3, 3], holes[4, 4] = np.nan, np.inf, -np.inf  # non-finite pixels are left out
    assert ground_over_sky(holes, none) == pytest.approx(math.log(4.0))
    assert ground_over_sky(np.full((h, w), np.nan, np.float32), none) == 0.0


def test_ground_over_sky_is_a_scene_cue_of_every_blob() -> None:
    scene, _ = sunny_scene()
    photo, clipped = photo_of(scene, MEAN)
    blobs = clipped_blobs(photo, clipped)
    assert blobs and len({b.cues["log_ground_over_sky"] for b in blobs}) == 1
    assert blobs[0].cues["log_ground_over_sky"] == ground_over_sky(luminance(photo), clipped)


def _grey_sky(scene: np.ndarray) -> np.ndarray:
    """``scene`` with every pixel above the horizon at its own luminance in grey (R = G = B):
    the same light, a sky that is not blue."""
    h = scene.shape[0]
    up = (np.arange(h) + 0.5 < h / 2)[:, None, None]
    return np.where(up, luminance(scene)[:, :, None] * np.ones(3, np.float32), scene).astype(np.float32)


def test_blue_sky_share_reads_the_upper_sky_only() -> None:
    h, w = 64, 128
    el = 90.0 - (np.arange(h) + 0.5) * 180.0 / h
    none = np.zeros((h, w), np.float32)
    blue_sky = np.where((el > 0.0)[:, None, None], np.array([0.4, 0.6, 1.0], np.float32), np.array([0.3, 0.3, 0.3], np.float32))
    blue_sky = (blue_sky * np.ones((h, w, 1), np.float32)).astype(np.float32)
    assert blue_sky_share(blue_sky, none) == 1.0
    grey = np.full((h, w, 3), 0.5, np.float32)
    assert blue_sky_share(grey, none) == 0.0
    assert blue_sky_share(np.zeros((h, w, 3), np.float32), none) == 0.0  # black is not blue
    half = blue_sky.copy()
    half[:, : w // 2] = 0.5  # half the columns grey: every row holds equal solid angles of each
    assert blue_sky_share(half, none) == pytest.approx(0.5, rel=rtol(np.float64))
    valid = np.zeros((h, w), bool)
    valid[:, w // 2:] = True  # a partial sphere that only saw the blue half
    assert blue_sky_share(half, none, valid) == 1.0
    low_blue = grey.copy()
    low_blue[(el < SKY_MIN_ELEVATION_DEG)] = (0.2, 0.4, 1.0)  # blue below 15°: a lake, a low band of sky
    assert blue_sky_share(low_blue, none) == 0.0
    barely = np.full((h, w, 3), 0.5, np.float32)
    barely[..., 2] = 0.5 * BLUE_OVER_RED * 0.999  # just under the factor
    assert blue_sky_share(barely, none) == 0.0
    clipped = none.copy()
    clipped[el > SKY_MIN_ELEVATION_DEG - 5.0] = 1.0  # the whole upper sky clipped: nothing to judge
    assert math.isnan(blue_sky_share(blue_sky, clipped))
    assert math.isnan(blue_sky_share(blue_sky, none, np.zeros((h, w), bool)))
    holes = blue_sky.copy()
    holes[2, :] = np.nan  # non-finite pixels count as not blue
    holes[3, :, 2] = np.inf  # ... an infinite blue is still bluer than red
    for level in (0.0, 0.2):
        share = blue_sky_share(holes, none, min_level=level)
        assert 0.0 < share < 1.0 and math.isfinite(share)
    # a dark blue sky over a bright ground: blue, but not bright enough at a level of the mean
    dark = np.where((el > 0.0)[:, None, None], np.array([0.004, 0.006, 0.01], np.float32), np.array([0.5, 0.5, 0.5], np.float32))
    dark = (dark * np.ones((h, w, 1), np.float32)).astype(np.float32)
    assert blue_sky_share(dark, none) == 1.0
    assert blue_sky_share(dark, none, min_level=0.2) == 0.0  # sky 0.0058 < 0.2 × mean 0.25
    assert blue_sky_share(blue_sky, none, min_level=0.2) == 1.0
    # the mean is over solid angle, and over the known pixels only
    dim = np.where((el > 0.0)[:, None, None], np.array([0.04, 0.06, 0.1], np.float32), np.array([0.1, 0.1, 0.1], np.float32))
    dim = (dim * np.ones((h, w, 1), np.float32)).astype(np.float32)
    dim[-1] = 30.0  # the nadir row: 1/64 of the rows, 0.06 % of the sphere
    assert blue_sky_share(dim, none, min_level=0.2) == 1.0  # mean 0.097 by solid angle (0.55 by rows)
    dim[h // 2 + 4: h // 2 + 8] = 100.0  # a bright band the partial sphere did not see
    unseen = np.ones((h, w), bool)
    unseen[h // 2 + 4: h // 2 + 8] = False
    assert blue_sky_share(dim, none, unseen, min_level=0.2) == 1.0 and blue_sky_share(dim, none, min_level=0.2) == 0.0


def test_a_sun_needs_a_blue_sky() -> None:
    """The sunny scene with its sky turned grey keeps every other cue of a sun (the same
    luminance everywhere) but is not called one."""
    scene, _ = sunny_scene()
    for capture in (MEAN, GEOMETRIC):
        sun, photo = the_sun(scene, capture)
        assert sun.blob.cues["blue_sky_share"] > 0.9  # the synthetic sky: B/R = 1.6
        assert blue_sky_share(photo, at_clip_level(photo, 1.0).astype(np.float32), min_level=RecoverParams().sun_min_sky_level) > 0.9
        grey_photo, grey_clipped = photo_of(_grey_sky(scene), capture)
        assert blue_sky_share(grey_photo, grey_clipped) < 0.05  # JPEG chroma noise only
        assert blue_sky_share(grey_photo, grey_clipped, min_level=RecoverParams().sun_min_sky_level) < 0.05
        estimates = recover_clipped(grey_photo, grey_clipped).estimates
        assert not [e for e in estimates if e.kind == "sun"]
        assert all(e.blob.cues["blue_sky_share"] == blue_sky_share(grey_photo, grey_clipped) for e in estimates)  # a scene cue
        # the blob at the sun keeps a sun's shape and surroundings; only its sky fails
        params = RecoverParams()
        at_sun = min(estimates, key=lambda e: float(angular_distance_deg(np.asarray(e.blob.direction), np.asarray(sun.blob.direction))))
        cues = at_sun.blob.cues
        assert math.exp(cues["log_ring1"]) >= params.sun_min_ring and cues["log_falloff"] >= params.sun_min_falloff
        assert at_sun.blob.elevation_deg >= params.sun_min_elevation_deg and cues["blue_sky_share"] < params.sun_min_blue_sky


def test_a_sun_with_a_sharp_edged_core_is_a_sun() -> None:
    """The sunny scene with everything within 2° of the sun ten times brighter: the clipped
    core ends where the light drops tenfold, its ring reads about 0.2 of the clip — as a real
    sun's photographed 2048 wide can (chinese_garden under geometric metering, 0.249) — and
    it is still a sun; the ring's bound (``sun_min_ring`` 0.1) keeps only blobs in dark
    surroundings out."""
    scene, truth = sunny_scene()
    h, w = scene.shape[:2]
    d = pixel_to_direction(np.arange(w)[None, :] + 0.5, np.arange(h)[:, None] + 0.5, w, h)
    near = np.degrees(np.arccos(np.clip(d @ np.asarray(truth["direction"]), -1.0, 1.0))) <= 2.0
    photo, clipped = photo_of(np.where(near[:, :, None], scene * np.float32(10.0), scene).astype(np.float32), MEAN)
    sun, = [e for e in recover_clipped(photo, clipped).estimates if e.kind == "sun"]
    ring = math.exp(sun.blob.cues["log_ring1"])
    assert RecoverParams().sun_min_ring <= ring < 0.25
    assert float(angular_distance_deg(np.asarray(sun_centre(sun.blob)), np.asarray(truth["direction"]))) < 1.0


def test_a_lamp_in_a_dark_bluish_room_is_not_called_a_sun() -> None:
    """The sunny scene's sun and aureole in a dark room (every sky pixel farther than 30°
    from the sun at 1 %, its blue tint kept — a studio's dark ceiling, bluish in a phone's
    white balance): its upper pixels are blue but not bright, and only the sky's level
    (``sun_min_sky_level``) tells it from a sky — without it, the room's light is a sun."""
    scene, truth = sunny_scene()
    h, w = scene.shape[:2]
    d = pixel_to_direction(np.arange(w)[None, :] + 0.5, np.arange(h)[:, None] + 0.5, w, h)
    far = (np.degrees(np.arccos(np.clip(d @ np.asarray(truth["direction"]), -1.0, 1.0))) > 30.0) & (d[..., 1] > 0.0)
    photo, clipped = photo_of(np.where(far[:, :, None], scene * np.float32(0.01), scene).astype(np.float32), MEAN)
    params = RecoverParams()
    assert blue_sky_share(photo, clipped) >= params.sun_min_blue_sky > blue_sky_share(photo, clipped, min_level=params.sun_min_sky_level)
    assert not [e for e in recover_clipped(photo, clipped, params).estimates if e.kind == "sun"]
    assert [e for e in recover_clipped(photo, clipped, replace(params, sun_min_sky_level=0.0)).estimates if e.kind == "sun"]


def test_an_interior_skylight_is_not_called_a_sun() -> None:
    """A bright, aureoled light overhead in a warm, sky-less room (the sunny scene's light in
    grey, under a warm cast): its energy is still estimated, but as a clipped light, not a sun
    (this one is compact and strong, so it may still cast a hard shadow)."""
    scene, _ = sunny_scene(sun_elevation_deg=70.0)
    room = (_grey_sky(scene) * np.array([1.0, 0.85, 0.65], np.float32)).astype(np.float32)
    photo, _ = photo_of(room, MEAN)
    panorama = io.Panorama.from_array(photo, kind="ldr", path="<room>")
    _, _, document = detect_panorama(panorama, DetectJob(images=False, read_metadata=False))
    assert not any(light.get("kind") == "sun" for light in document["lights"])
    assert any(light.get("irradiance_source") == "estimated" for light in document["lights"])
    sunny, _ = photo_of(scene, MEAN)
    _, _, outdoors = detect_panorama(io.Panorama.from_array(sunny, kind="ldr", path="<sunny>"), DetectJob(images=False, read_metadata=False))
    key = next(light for light in outdoors["lights"] if light.get("kind") == "sun")
    assert key["cues"]["blue_sky_share"] > 0.9


def test_the_blue_sky_cue_is_zero_without_a_sky_in_view() -> None:
    """Every blob carries the photo's blue-sky share as a cue; a photo whose upper sky is
    all clipped shows no sky to judge: the cue is 0 (the function says NaN) and no sun."""
    scene, _ = sunny_scene()
    photo, clipped = photo_of(scene, MEAN)
    h = photo.shape[0]
    above = (90.0 - (np.arange(h) + 0.5) * 180.0 / h > SKY_MIN_ELEVATION_DEG - 5.0)[:, None]
    burnt = np.where(above[:, :, None], np.float32(1.0), photo).astype(np.float32)
    burnt_clipped = np.where(above, np.float32(1.0), clipped).astype(np.float32)
    assert math.isnan(blue_sky_share(burnt, burnt_clipped))
    blobs = clipped_blobs(burnt, burnt_clipped)
    assert blobs and all(b.cues["blue_sky_share"] == 0.0 for b in blobs)
    assert not [e for e in recover_clipped(burnt, burnt_clipped).estimates if e.kind == "sun"]
    # a partial sphere that saw nothing above 14°, its sun at 5°: nothing to judge; the sky
    # test set to 0 asks for no sky, and the share it cannot judge reads 0 and passes
    low, _ = sunny_scene(sun_elevation_deg=5.0)
    low_photo, low_clipped = photo_of(low, MEAN)
    seen = np.broadcast_to((90.0 - (np.arange(h) + 0.5) * 180.0 / h < 14.0)[:, None], low_clipped.shape)
    assert math.isnan(blue_sky_share(low_photo, low_clipped, seen))
    for sky, suns in ((0.0, 1), (RecoverParams().sun_min_blue_sky, 0)):
        found = recover_clipped(low_photo, low_clipped, RecoverParams(sun_min_blue_sky=sky), valid=seen).estimates
        assert len([e for e in found if e.kind == "sun"]) == suns


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(-6, 6), st.integers(0, 63))
def test_blue_sky_share_ignores_exposure_and_heading(seed: int, stops: int, roll: int) -> None:
    """The share is a ratio of colours over solid angles: the same at any exposure that
    clips nothing more (whole stops, exact in float) and any heading (a roll of the
    columns), and always in [0, 1]."""
    scale = 2.0**stops
    rng = np.random.default_rng(seed)
    image = rng.uniform(0.0, 0.5, (32, 64, 3)).astype(np.float32)
    clipped = (rng.uniform(size=(32, 64)) < 0.2).astype(np.float32)
    for level in (0.0, 0.2, 1.0):
        share = blue_sky_share(image, clipped, min_level=level)
        assert 0.0 <= share <= 1.0
        assert blue_sky_share(image * np.float32(scale), clipped, min_level=level) == pytest.approx(share, abs=1e-12)
        assert blue_sky_share(np.roll(image, roll, axis=1), np.roll(clipped, roll, axis=1), min_level=level) == pytest.approx(share, rel=rtol(np.float64))
    assert blue_sky_share(image, clipped, min_level=1.0) <= blue_sky_share(image, clipped, min_level=0.2) <= blue_sky_share(image, clipped)
    # the mean the caller already has (the blobs' log_scene_mean) gives the same share
    omega = row_solid_angles(32, 64)[:, None] * np.ones((1, 64))
    mean = float(np.sum((image.astype(np.float64) @ LUMA_REC709) * omega) / np.sum(omega))
    assert blue_sky_share(image, clipped, min_level=0.2, mean=mean) == blue_sky_share(image, clipped, min_level=0.2)


def test_sun_sky_gains_scale_the_sky_by_the_clear_sky_and_the_ground() -> None:
    """``g = 1 + (DNI/DHI) · E_sky,h / E_clip``: under a uniform sky of radiance 1 the
    diffuse horizontal irradiance is π (∫ cos θ dω over the hemisphere) less the blob's
    part; the clear sky's ratio is Ineichen–Perez's at the blob's elevation, the ground's
    ``(G / (ρ · 1) − 1) / sin e`` for a ground of radiance ``G`` (at most the clear sky's)."""
    from envlight.recover import sun_sky_gains
    from envlight.solar import ineichen_perez

    h, w = 128, 256
    upper = (np.arange(h) < h // 2)[:, None, None]
    clipped = np.zeros((h, w), np.float32)
    clipped[20:23, 100:103] = 1.0  # a small clipped blob at about 60° elevation
    measured, albedo = 0.01, 0.1

    def gains(ground: float, **kwargs: float) -> tuple[dict[str, float], np.ndarray, object]:
        image = np.where(upper, np.float32(1.0), np.float32(ground)) * np.ones((h, w, 3), np.float32)
        (blob,) = clipped_blobs(image, clipped, min_share=0.0)
        return sun_sky_gains(image, blob, measured, **kwargs), image, blob

    found, sky, blob = gains(0.0, ground_albedo=0.0)
    sin_e = sun_centre(blob)[1]
    _, dni, dhi = ineichen_perez(90.0 - math.degrees(math.asin(sin_e)))
    clear = 1.0 + dni / dhi * math.pi / measured
    assert found == {"clear_sky_gain": pytest.approx(clear, rel=1e-2)}  # the blob's 9 pixels: < 1 % of π; albedo 0: no ground gain
    assert sun_sky_gains(sky, blob, 0.0) == {}
    assert sun_sky_gains(np.zeros_like(sky), blob, measured) == {}  # no sky to scale
    holes = sky.copy()
    holes[5, 5] = np.nan
    assert sun_sky_gains(holes, blob, measured) == {}  # a non-finite sky says nothing
    assert sun_sky_gains(sky, blob, measured, linke_turbidity=6.0)["clear_sky_gain"] < found["clear_sky_gain"]  # haze lowers the beam
    # a ground lit by a beam of DNI/DHI = 2: G = ρ (1 + 2 sin e)
    hazy, _, _ = gains(albedo * (1.0 + 2.0 * sin_e), ground_albedo=albedo)
    assert hazy["ground_gain"] == pytest.approx(1.0 + 2.0 * math.pi / measured, rel=1e-2)
    assert hazy["clear_sky_gain"] == pytest.approx(clear, rel=1e-2)
    bright, _, _ = gains(albedo * (1.0 + 1e3 * sin_e), ground_albedo=albedo)
    assert bright["ground_gain"] == pytest.approx(bright["clear_sky_gain"], rel=rtol(np.float64))  # the clear sky bounds it
    dark, _, _ = gains(0.5 * albedo, ground_albedo=albedo)
    assert dark["ground_gain"] == 1.0  # a ground the sky alone lights: no direct beam
    assert "ground_gain" not in gains(albedo, ground_albedo=0.0)[0]


def test_a_sunny_photo_keeps_its_other_clipped_areas_measured() -> None:
    """The sunny scene 1 EV over geometric metering clips, besides the sun, two patches of
    its bright horizon and ground (measured: the prior gives them 56–63×, the truth 1.1–2×).
    With the sun recognised they keep their clipped measure (gain 1); without the cap they
    get the prior's gain; the sun's own gain is the same either way."""
    scene, truth = sunny_scene(sun_elevation_deg=40.0)
    capture = CaptureParams("geometric", ev=1.0)
    photo, clipped = photo_of(scene, capture)
    capped, free = (recover_clipped(photo, clipped, params) for params in (RecoverParams(), RecoverParams(sun_others_max_gain=1e4)))
    kinds = [e.kind for e in capped.estimates]
    assert kinds.count("sun") == 1 and len(kinds) >= 2
    h, w = clipped.shape
    omega = row_solid_angles(h, w)
    exposed = luminance(scene) * np.float32(exposure_scale(scene, capture))
    for kept, prior in zip(capped.estimates, free.estimates, strict=True):
        if kept.kind == "sun":
            assert float(angular_distance_deg(np.asarray(sun_centre(kept.blob)), truth["direction"])) <= 1.0
            assert kept.gain == pytest.approx(prior.gain, rel=rtol(np.float64))
            continue
        rows, cols = kept.blob.rows, kept.blob.cols
        true_gain = float(np.sum(exposed[rows, cols] * omega[rows]) / np.sum(luminance(photo)[rows, cols] * omega[rows]))
        assert kept.gain == 1.0 and prior.gain > 10.0 and true_gain < 4.0  # 1 is nearer the truth than the prior
        assert np.array_equal(capped.image[rows, cols], photo[rows, cols])  # its pixels as the photo has them


@pytest.mark.parametrize("elevation", [30.0, 40.0])
def test_a_suns_disc_holds_at_least_its_skys_direct_beam(elevation: float) -> None:
    """The sun's disc (``sun_core_deg`` around :func:`sun_centre`) receives at least the
    sky's direct beam, ``(g_sky − 1) E_clip`` (or all the excess when the sun's gain is below
    its sky's), beyond the geometric share ``(10° / r)²``, with place and time as without; with the sky's weight 0 that
    share only. Geometric metering +1 EV: a
    blob of 22° / 14° radius (measured), whose geometric share alone, 0.20 / 0.51, would leave
    most of the beam spread."""
    from envlight.recover import _core_disc, sun_sky_gains

    scene, _ = sunny_scene(sun_elevation_deg=elevation)
    photo, clipped = photo_of(scene, CaptureParams("geometric", ev=1.0))
    h, w = clipped.shape
    omega = row_solid_angles(h, w)

    def disc_excess(params: RecoverParams, sun_above_horizon: bool | None = None) -> tuple[float, object]:
        result = recover_clipped(photo, clipped, params, sun_above_horizon=sun_above_horizon)
        (sun,) = [e for e in result.estimates if e.kind == "sun"]
        rows, cols = _core_disc(sun_centre(sun.blob), params.sun_core_deg, h, w)
        added = luminance(result.image)[rows, cols].astype(np.float64) - luminance(photo)[rows, cols]
        return float(np.sum(added * omega[rows])), sun

    excess, sun = disc_excess(RecoverParams())
    low = sun.irradiance_range[0]
    sky = sun_sky_gains(photo, sun.blob, low, ground_albedo=RecoverParams().sun_ground_albedo)
    beam = sky.get("ground_gain", sky["clear_sky_gain"]) - 1.0
    assert sun.gain > 1.0 and excess >= 0.95 * min(beam, sun.gain - 1.0) * low
    geometric, alone = disc_excess(RecoverParams(sun_sky_weight=0.0))
    share = min(1.0, (RecoverParams().sun_disc_radius_deg / alone.blob.radius_deg) ** 2)
    assert share < 0.6 and min(beam, sun.gain - 1.0) > 1.5 * share * (sun.gain - 1.0)  # the beam is more than that share
    assert geometric == pytest.approx(share * (alone.gain - 1.0) * low, rel=0.1) and not alone.sky_gains
    placed, sun_placed = disc_excess(RecoverParams(), sun_above_horizon=True)
    assert placed == pytest.approx(excess, rel=rtol(np.float32)) and sun_placed.sky_gains == sun.sky_gains


def test_a_hazy_sun_gets_its_gain_from_the_ground() -> None:
    """The sunny scene with its ground darkened fivefold (a beam the haze took): the sun's
    gain follows the ground down; with the ground's albedo 0 it is the clear sky's."""
    scene, _ = sunny_scene()
    sunlit = recover_clipped(*photo_of(scene, MEAN))
    hazy_scene = scene.copy()
    hazy_scene[scene.shape[0] // 2:] *= np.float32(0.2)
    photo, clipped = photo_of(hazy_scene, MEAN)
    ((hazy,), (clear,), (bright,)) = ([e for e in r.estimates if e.kind == "sun"]
                                      for r in (recover_clipped(photo, clipped), recover_clipped(photo, clipped, RecoverParams(sun_ground_albedo=0.0)), sunlit))
    assert hazy.sky_gains["ground_gain"] < 0.5 * hazy.sky_gains["clear_sky_gain"]
    assert hazy.gain < 0.7 * clear.gain and "ground_gain" not in clear.sky_gains
    assert bright.sky_gains["ground_gain"] > 2.0 * hazy.sky_gains["ground_gain"]


def test_a_ground_that_reads_no_beam_leaves_the_sun_the_priors_gain() -> None:
    """The sunny scene with its ground darkened fiftyfold (the sky alone would light it
    brighter at the fitted albedo: a shaded ground, or one a tone curve's toe darkened): the
    ground's reading, gain 1, says nothing of the beam, so the sun keeps the prior's gain
    rather than collapsing towards 1 (the ACES-curve photos of hilly_terrain_01 and city,
    docs/detect.md)."""
    from envlight.recover import _prior_gain, sun_sky_gains

    scene, _ = sunny_scene()
    scene[scene.shape[0] // 2:] *= np.float32(0.02)
    photo, clipped = photo_of(scene, MEAN)
    (sun,) = [e for e in recover_clipped(photo, clipped).estimates if e.kind == "sun"]
    assert sun_sky_gains(photo, sun.blob, 1.0)["ground_gain"] == 1.0
    assert sun.gain == pytest.approx(_prior_gain(sun.blob, RecoverParams())) and sun.sky_gains == {}


def test_a_sun_combines_the_prior_and_its_sky_in_log_space() -> None:
    scene, _ = sunny_scene()
    photo, clipped = photo_of(scene, MEAN)
    (sun,) = [e for e in recover_clipped(photo, clipped).estimates if e.kind == "sun"]
    prior_gain, clear = sun.sky_gains["prior_gain"], sun.sky_gains["clear_sky_gain"]
    sky, weight = sun.sky_gains.get("ground_gain", clear), RecoverParams().sun_sky_weight
    assert sky <= clear
    assert sun.gain == pytest.approx(prior_gain ** (1.0 - weight) * sky**weight, rel=rtol(np.float64))
    (alone,) = [e for e in recover_clipped(photo, clipped, RecoverParams(sun_sky_weight=0.0)).estimates if e.kind == "sun"]
    assert not alone.sky_gains and alone.gain == pytest.approx(prior_gain, rel=rtol(np.float64))
    (placed,) = [e for e in recover_clipped(photo, clipped, sun_above_horizon=True).estimates if e.kind == "sun"]  # the sun step keeps it
    assert placed.sky_gains == sun.sky_gains and placed.gain == pytest.approx(sun.gain, rel=rtol(np.float64))
    assert all(not e.sky_gains for e in recover_clipped(photo, clipped).estimates if e.kind != "sun")
    panorama = io.Panorama.from_array(photo, kind="ldr", path="<sunny>")
    key = next(light for light in detect_panorama(panorama, DetectJob(images=False, read_metadata=False))[2]["lights"] if light.get("kind") == "sun")
    assert key["cues"]["prior_gain"] == pytest.approx(prior_gain, rel=1e-3) and key["cues"]["clear_sky_gain"] == pytest.approx(clear, rel=1e-3)
    assert key["cues"].get("ground_gain") == (pytest.approx(sun.sky_gains["ground_gain"], rel=1e-3) if "ground_gain" in sun.sky_gains else None)


def test_a_sun_below_the_horizon_by_place_and_time_is_no_sun_in_the_photo() -> None:
    """The sunny scene's photo with place and time: at 11:00 UTC (the sun 60° up) its sun is still a
    sun; at 23:00 UTC (the sun 14° below the horizon in Utrecht at midsummer) no blob is —
    the bright disc is a lamp or the moon — yet it keeps its estimated energy."""
    from datetime import datetime, timezone

    from envlight.metadata import PhotoMetadata

    scene, _ = sunny_scene()
    photo, clipped = photo_of(scene, MEAN)
    assert [e for e in recover_clipped(photo, clipped, sun_above_horizon=True).estimates if e.kind == "sun"]
    night = recover_clipped(photo, clipped, sun_above_horizon=False).estimates
    assert not [e for e in night if e.kind == "sun"] and max(e.gain for e in night) > 1.0
    panorama = io.Panorama.from_array(photo, kind="ldr", path="<sunny>")
    job = DetectJob(images=False, read_metadata=False)
    for hour, kind in ((11, "sun"), (23, None)):
        metadata = PhotoMetadata(latitude=52.09, longitude=5.12, time_utc=datetime(2023, 6, 21, hour, 0, tzinfo=timezone.utc))
        lights = detect_panorama(panorama, job, metadata)[2]["lights"]
        assert any(light.get("kind") == "sun" for light in lights) == (kind == "sun")
        assert any(light.get("irradiance_source") in ("estimated", "sky-model") for light in lights)


@pytest.mark.parametrize("label, scene_args, capture, tolerance_deg", SUNS, ids=[f"{s[0]}-{s[2].metering}" for s in SUNS])
def test_a_recognised_sun_states_how_well_its_direction_is_known(label: str, scene_args: dict, capture: CaptureParams, tolerance_deg: float) -> None:
    """The sun light's ``direction_uncertainty_deg`` is its blob's equivalent radius, and the
    true sun lies within it."""
    scene, truth = sunny_scene(**scene_args)
    sun, photo = the_sun(scene, capture)
    document = detect_panorama(io.Panorama.from_array(photo, kind="ldr", path="<sunny>"), DetectJob(images=False, read_metadata=False))[2]
    (key,) = [light for light in document["lights"] if light.get("kind") == "sun"]
    assert key["direction_uncertainty_deg"] == pytest.approx(sun.blob.radius_deg, rel=1e-2)
    assert float(angular_distance_deg(np.asarray(key["direction"]), truth["direction"])) <= key["direction_uncertainty_deg"]


def _sunny_with_a_lamp(lamp_azimuth_deg: float, lamp_elevation_deg: float) -> np.ndarray:
    """The sunny scene (sun at azimuth 30°, 40° up) photographed under mean metering, with a
    small clipped lamp (1° radius, radiance 6: too little energy for an estimate of its own)
    at the given place."""
    scene, _ = sunny_scene()
    h, w = scene.shape[:2]
    lamp = azimuth_elevation_to_direction(math.radians(lamp_azimuth_deg), math.radians(lamp_elevation_deg))
    scene[pixel_to_direction(np.arange(w)[None, :], np.arange(h)[:, None], w, h) @ np.asarray(lamp) >= math.cos(math.radians(1.0))] = 6.0
    return photo_of(scene, MEAN)[0]


def test_the_sun_step_keeps_the_uncertainty_only_where_the_image_still_places_the_sun() -> None:
    """With place and time (Utrecht, 08:00 UTC at midsummer: the sun 40° up, as in the scene)
    and the default ``SunParams(direction="predicted")``: without a heading the sun light
    takes the solar elevation but keeps the image's azimuth (the heading is estimated from
    it), so its uncertainty stays; with the heading that puts the solar position on the
    image's sun, the light takes that position and drops it; with a heading that puts the
    sun on a lamp, the image's sun is given up and loses it with its ``kind``."""
    from datetime import datetime, timezone

    from envlight.metadata import PhotoMetadata
    from envlight.solar import solar_position

    when = datetime(2023, 6, 21, 8, 0, tzinfo=timezone.utc)
    position = solar_position(when, 52.09, 5.12)
    photo = _sunny_with_a_lamp(-120.0, position.elevation_deg)
    panorama = io.Panorama.from_array(photo, kind="ldr", path="<sunny>")
    job = DetectJob(images=False, read_metadata=False)
    cases = (  # heading, the sun light's azimuth, whether it states an uncertainty
        (None, 30.0, True), ((position.azimuth_deg - 30.0) % 360.0, 30.0, False), ((position.azimuth_deg + 120.0) % 360.0, -120.0, False))
    for heading, azimuth, stated in cases:
        metadata = PhotoMetadata(latitude=52.09, longitude=5.12, time_utc=when, heading_deg=heading)
        document = detect_panorama(panorama, job, metadata)[2]
        status = document["sun"]["status"] if "sun" in document else document["metadata"]["sun"]
        assert status == "found", (heading, status)
        (key,) = [light for light in document["lights"] if light.get("kind") == "sun"]
        assert abs((key["azimuth_deg"] - azimuth + 180.0) % 360.0 - 180.0) < 3.0, (heading, key["azimuth_deg"])
        assert ("direction_uncertainty_deg" in key) == stated, heading
        assert all("direction_uncertainty_deg" not in light for light in document["lights"] if light.get("kind") != "sun"), heading


def test_a_sun_whose_surroundings_do_not_fall_off_is_one_only_with_a_large_gain() -> None:
    """The falloff test's alternative: with the falloff bound out of reach, the sunny
    photo's sun (prior gain in the hundreds, radius 2.7°, ring near the clip) is still a sun
    while each of its three bounds — ``sun_flat_min_gain``, ``sun_flat_max_radius_deg``,
    ``sun_flat_min_ring`` — lets it through, and not once any one of them is past it."""
    scene, _ = sunny_scene()
    photo, clipped = photo_of(scene, MEAN)
    flat = RecoverParams(sun_min_falloff=10.0, sun_sky_weight=0.0)  # the prior's gain alone
    (top,) = [e for e in recover_clipped(photo, clipped, replace(flat, sun_flat_min_gain=1.0)).estimates if e.kind == "sun"]
    assert top.gain > RecoverParams().sun_flat_min_gain
    radius, ring = top.blob.radius_deg, math.exp(top.blob.cues["log_ring1"])
    assert radius <= RecoverParams().sun_flat_max_radius_deg and ring >= RecoverParams().sun_flat_min_ring
    cases = [({"sun_flat_min_gain": 0.5 * top.gain}, True), ({"sun_flat_min_gain": 2.0 * top.gain}, False),
             ({"sun_flat_max_radius_deg": 2.0 * radius}, True), ({"sun_flat_max_radius_deg": 0.5 * radius}, False),
             ({"sun_flat_min_ring": 0.9 * ring}, True), ({"sun_flat_min_ring": min(1.1 * ring, 1.0)}, False)]
    for bound, is_sun in cases:
        params = replace(flat, **({"sun_flat_min_gain": 1.0} | bound))
        found = [e for e in recover_clipped(photo, clipped, params).estimates if e.kind == "sun"]
        assert bool(found) == is_sun, bound


@pytest.mark.corpus
def test_a_tone_mapped_sun_is_still_a_sun() -> None:
    """The corpus sunrise through a phone's tone curve (Reinhard's extended, white 4×,
    mean metering, JPEG q 90): the curve flattens the aureole (``log_falloff`` 0.077 < the
    0.1 bound, measured 2026-12-18 on this path), yet its compact clipped core's gain (110
    with the shipped prior) and bright ring make it a sun: one hard-shadow key light within
    3° of the HDR's sun (1.6° measured)."""
    from conftest import CORPUS

    from envlight.evaluate import EvalParams, dominant_source

    truth = io.read_panorama(CORPUS / "sunrise.exr").pixels
    key, _, _ = dominant_source(truth, EvalParams())
    linear = srgb_to_linear(photograph(truth, CAPTURES["mean-tonemapped"]) / np.float32(255.0))
    document = detect_panorama(io.Panorama.from_array(linear, kind="ldr", path="<sunrise>"), DetectJob(images=False, read_metadata=False))[2]
    (sun,) = [light for light in document["lights"] if light.get("kind") == "sun"]
    assert sun["cues"]["log_falloff"] < RecoverParams().sun_min_falloff <= sun["cues"]["log_falloff"] + 0.1
    assert float(angular_distance_deg(np.asarray(sun["direction"]), key)) <= 3.0
    assert document["effects"]["shadows"]["mode"] == "hard"


# A clear sun photographed through a tone curve clips only its core: 0.03-0.1 % of the
# photo's energy, under the 0.1 % the prior is fitted on (MIN_MEASURED_SHARE). Measured
# 2026-12-18 on these 256x512 skies, in the order below: shares 9.6e-4, 5.2e-4, 4.8e-4,
# 3.4e-4 (6-43 pixels); placed 0.22°, 0.18°, 0.10°, 0.10° off; estimate over truth 2.26,
# 1.49, 1.95, 2.43 (the prior's held-out 1σ is e^1.47 = 4.3).
SMALL_CORE_SUNS = [(25.0, "mean-filmic"), (55.0, "mean-tonemapped"), (55.0, "mean-filmic"), (80.0, "geometric-filmic")]


@pytest.mark.parametrize("elevation, capture", SMALL_CORE_SUNS, ids=[f"{e:g}-{c}" for e, c in SMALL_CORE_SUNS])
def test_a_tone_mapped_suns_small_core_is_still_a_sun(elevation: float, capture: str) -> None:
    """The sun's clipped core is smaller than the prior's blobs, yet it is the sun, placed
    within 1° with its energy within the prior's 1σ of the truth (the scene's exposed
    radiance over the core) — and without ``sun_small_min_share`` the photo has no sun."""
    scene, truth = sunny_scene(sun_elevation_deg=elevation)
    photo, clipped = photo_of(scene, ALL_CAPTURES[capture])
    (sun,) = [e for e in recover_clipped(photo, clipped).estimates if e.kind == "sun"]
    assert sun.blob.cues["log_energy_share"] < math.log(MIN_MEASURED_SHARE)
    assert float(angular_distance_deg(np.asarray(sun_centre(sun.blob)), truth["direction"])) <= 1.0
    h, w = scene.shape[:2]
    true = float(np.sum(luminance(scene)[sun.blob.rows, sun.blob.cols] * row_solid_angles(h, w)[sun.blob.rows]))
    true *= exposure_scale(scene, ALL_CAPTURES[capture])
    assert abs(math.log(sun.gain * sun.irradiance_range[0] / true)) <= PRIOR.sigma
    without = recover_clipped(photo, clipped, RecoverParams(sun_small_min_share=MIN_MEASURED_SHARE))
    assert not [e for e in without.estimates if e.kind == "sun"]


def test_a_small_core_beside_a_prior_sized_blob_is_the_sun_and_caps_the_other() -> None:
    """A clipped patch on the ground (-20°, the prior's size, no sun below -3°) and the sun's
    small core: the core is appended as the sun, the patch keeps its clipped measure
    (``sun_others_max_gain``), and the sun's added energy lands in its disc, not on the patch.
    ``sun_min_share`` is 0 here: the prior gives the patch 450× (a flat clipped blob in a
    tone-mapped photo), which would outweigh the sun."""
    scene, truth = sunny_scene(sun_elevation_deg=55.0)
    capture = ALL_CAPTURES["mean-tonemapped"]
    azimuth, elevation = _azimuth_elevation_deg()
    patch = (np.abs(azimuth + 90.0) < 1.5) & (np.abs(elevation + 20.0) < 1.5)
    scene[patch] = 6.0 / exposure_scale(scene, capture)  # 1.5× the tone curve's white point
    photo, clipped = photo_of(scene, capture)
    result = recover_clipped(photo, clipped, RecoverParams(sun_min_share=0.0))
    kinds = [e.kind for e in result.estimates]
    assert kinds == ["clipped", "sun"], kinds
    other, sun = result.estimates
    assert other.blob.cues["log_energy_share"] >= math.log(MIN_MEASURED_SHARE) > sun.blob.cues["log_energy_share"]
    assert float(angular_distance_deg(np.asarray(sun_centre(sun.blob)), truth["direction"])) <= 1.0
    assert other.gain == RecoverParams().sun_others_max_gain
    np.testing.assert_array_equal(result.image[patch], photo[patch])  # the patch kept as measured
    assert int(np.sum(result.owner == 1)) == int(np.sum(clipped[patch] >= 0.5))


def test_the_brightest_small_core_that_passes_is_the_sun() -> None:
    """A second small clipped spot on the sky (1.3e-4 of the energy, whose prior gain, 7900,
    is seven times the sun core's: the prior was not fitted that small) does not take the
    sun's place: the cores take the sun test brightest measured first. With a place and time
    that put the sun below the horizon neither is a sun."""
    scene, truth = sunny_scene(sun_elevation_deg=55.0)
    capture = ALL_CAPTURES["mean-tonemapped"]
    azimuth, elevation = _azimuth_elevation_deg()
    spot = (np.abs(azimuth - 120.0) < 0.5) & (np.abs(elevation - 30.0) < 0.5)
    scene[spot] = 5.0 / exposure_scale(scene, capture)
    photo, clipped = photo_of(scene, capture)
    (sun,) = [e for e in recover_clipped(photo, clipped).estimates if e.kind == "sun"]
    assert float(angular_distance_deg(np.asarray(sun_centre(sun.blob)), truth["direction"])) <= 1.0
    assert not [e for e in recover_clipped(photo, clipped, sun_above_horizon=False).estimates if e.kind == "sun"]


def test_a_small_core_near_the_horizon_keeps_its_clipped_measure() -> None:
    """Below ``sun_small_min_elevation_deg`` (8°) a small core's energy would rest on a
    beam-to-sky ratio the turbidity swings ninefold or more, so a sun at 5°, photographed
    through the filmic curve (core 9.8e-4 of the photo's energy, measured 2026-12-18), is
    left as it is; with the bound lowered the same core is the sun, within 1°."""
    scene, truth = sunny_scene(sun_elevation_deg=5.0)
    photo, clipped = photo_of(scene, ALL_CAPTURES["mean-filmic"])
    assert recover_clipped(photo, clipped).estimates == ()
    (sun,) = [e for e in recover_clipped(photo, clipped, RecoverParams(sun_small_min_elevation_deg=-3.0)).estimates if e.kind == "sun"]
    assert float(angular_distance_deg(np.asarray(sun_centre(sun.blob)), truth["direction"])) <= 1.0
    _, dni_3, dhi_3 = ineichen_perez(90.0 - RecoverParams().sun_small_min_elevation_deg, linke_turbidity=3.0)
    _, dni_7, dhi_7 = ineichen_perez(90.0 - RecoverParams().sun_small_min_elevation_deg, linke_turbidity=7.0)
    assert (dni_3 / dhi_3) / (dni_7 / dhi_7) > 8.0  # the bound's reason, at the bound (a check of the docs' figure)


@pytest.mark.corpus
def test_the_corpus_city_tone_mapped_gets_its_sun() -> None:
    """The corpus city through Reinhard's curve under mean metering clips its sun to a core
    of 7.1e-4 of the photo's energy (measured 2026-12-18): one hard-shadow key light within
    3° of the HDR's sun (0.3° measured), where without the small-core path it had no sun."""
    from conftest import CORPUS

    from envlight.evaluate import EvalParams, dominant_source

    truth = io.read_panorama(CORPUS / "city.exr").pixels
    key, _, _ = dominant_source(truth, EvalParams())
    linear = srgb_to_linear(photograph(truth, CAPTURES["mean-tonemapped"]) / np.float32(255.0))
    panorama = io.Panorama.from_array(linear, kind="ldr", path="<city>")
    document = detect_panorama(panorama, DetectJob(images=False, read_metadata=False))[2]
    (sun,) = [light for light in document["lights"] if light.get("kind") == "sun"]
    assert float(angular_distance_deg(np.asarray(sun["direction"]), key)) <= 3.0
    assert document["effects"]["shadows"]["mode"] == "hard"
    without = DetectJob(images=False, read_metadata=False, recover=RecoverParams(sun_small_min_share=MIN_MEASURED_SHARE))
    assert not [light for light in detect_panorama(panorama, without)[2]["lights"] if light.get("kind") == "sun"]


def test_a_suns_added_energy_takes_the_colour_of_its_blob_where_it_is_not_blue_sky() -> None:
    """Under geometric metering +1 EV the synthetic sun's blob (13.9° radius) is clipped
    blue sky around the sun: its measured colour reads blue / red 1.15 (2026-12-18), the
    sun disc's is 0.92 (tests/synthetic.py). The energy added into the disc takes the colour
    of the blob's pixels that are not blue, blended to neutral by their share (1.02
    measured), nearer the sun's."""
    from envlight.recover import _core_disc

    scene, _ = sunny_scene()
    photo, clipped = photo_of(scene, CaptureParams("geometric", ev=1.0))
    result = recover_clipped(photo, clipped)
    (index,) = [i for i, e in enumerate(result.estimates) if e.kind == "sun"]
    h, w = photo.shape[:2]
    omega = row_solid_angles(h, w)[:, None, None]
    blob = np.sum((photo * omega)[result.owner == index + 1], axis=0)
    rows, cols = _core_disc(sun_centre(result.estimates[index].blob), RecoverParams().sun_core_deg, h, w)
    added = np.sum(((result.image - photo) * omega)[rows, cols], axis=0)
    assert blob[2] / blob[0] > 1.1 and added[2] / added[0] < 1.05
    assert abs(added[2] / added[0] - 0.92) < 0.5 * abs(blob[2] / blob[0] - 0.92)


def test_sun_colour_weighs_the_not_blue_part_by_its_share_and_keeps_the_luminance() -> None:
    """Reference by hand: two warm pixels (not blue) and two of clipped blue sky (blue 1.67 ×
    red), rows of unequal solid angle; the result is ``q c + (1 − q)`` white at the blob's
    luminance, ``c`` the warm part's colour at luminance 1, ``q`` its share."""
    rows, cols = np.array([0, 1, 2, 3]), np.zeros(4, dtype=np.int64)
    omega_rows = np.array([1.0, 2.0, 3.0, 4.0])
    warm, blue = np.array([1.0, 0.8, 0.5]), np.array([0.6, 0.9, 1.0])
    image = np.array([warm, warm, blue, blue], dtype=np.float32)[:, None, :]
    y = np.array(LUMA_REC709)
    measured = warm * 3.0 + blue * 7.0
    q = (warm @ y) * 3.0 / (measured @ y)
    expected = (q * warm / (warm @ y) + (1.0 - q)) * (measured @ y)
    colour = sun_colour(image, rows, cols, omega_rows, measured)
    np.testing.assert_allclose(colour, expected, rtol=rtol(np.float32))
    assert float(colour @ y) == pytest.approx(float(measured @ y), rel=rtol(np.float32))
    # every pixel blue: neutral at the blob's luminance; a warm speck weighs only its share
    image[:] = blue
    np.testing.assert_allclose(sun_colour(image, rows, cols, omega_rows, blue * 10.0), np.full(3, float(blue @ y) * 10.0), rtol=rtol(np.float32))
    image[0, 0] = warm * 0.01
    speck = sun_colour(image, rows, cols, omega_rows, blue * 9.0 + warm * 0.01)
    assert speck[2] / speck[0] > 0.99  # near neutral, not the speck's orange (0.5)
    # the criterion's edge (blue 1.14 × red is not blue sky, 1.16 × is) and a negative value (as 0)
    edge = np.array([[1.0, 1.0, 1.14], [1.0, 1.0, 1.16], [1.0, 1.0, -0.5], [0.6, 0.9, 1.0]], dtype=np.float32)[:, None, :]
    rest = edge[0, 0].astype(np.float64) * 1.0 + np.array([1.0, 1.0, 0.0]) * 3.0  # rows 0 and 2 (at 0)
    measured = np.sum(np.maximum(edge[:, 0].astype(np.float64), 0.0) * omega_rows[:, None], axis=0)
    q = (rest @ y) / (measured @ y)
    np.testing.assert_allclose(sun_colour(edge, rows, cols, omega_rows, measured), (q * rest / (rest @ y) + (1.0 - q)) * (measured @ y),
                               rtol=rtol(np.float32))
    # nothing with luminance, or not finite: the measure itself
    for measured in (np.zeros(3), np.array([math.nan, 1.0, 1.0])):
        np.testing.assert_array_equal(sun_colour(image, rows, cols, omega_rows, measured), measured)


def test_a_suns_blob_cut_into_several_lights_is_one_sun() -> None:
    """A sun estimate whose spread part detection cuts into a second light (here a patch of
    the sunny photo's sky, 60° from the sun, given to the sun's estimate by hand): only the
    light holding most of the sun's added energy, its disc, is ``kind: "sun"``; the other is
    estimated light. Before this, each light the sun's estimate owned was a sun (the corpus
    sunset as a tagged q 75 photo had three)."""
    from envlight.frame import direction_to_pixel

    scene, true_direction = sunny_scene()
    photo, clipped = photo_of(scene, MEAN)
    recovered = recover_clipped(photo, clipped)
    ((index, sun),) = [(i, e) for i, e in enumerate(recovered.estimates) if e.kind == "sun"]
    h, w = clipped.shape
    u, v = direction_to_pixel(np.asarray(sun_centre(sun.blob)), w, h)
    rows, cols = slice(int(v) - 3, int(v) + 3), np.arange(int(u) + w // 6, int(u) + w // 6 + 6) % w  # 60° round in azimuth
    image, owner = recovered.image.copy(), recovered.owner.copy()
    image[rows, cols] = np.float32(20.0)
    owner[rows, cols] = index + 1
    result = detect(photo, DetectParams(), clip_level=1.0, clipped=clipped, recovered=replace(recovered, image=image, owner=owner))
    owned = [light for light in result.lights if light.irradiance_source == "estimated"]
    assert len(owned) >= 2  # the patch is a light of its own, holding the sun's estimate
    (key,) = [light for light in result.lights if light.kind == "sun"]
    assert angular_distance_deg(np.asarray(key.direction), np.asarray(sun_centre(sun.blob))) < 2.0
    assert key.irradiance_luminance == max(light.irradiance_luminance for light in owned)


def test_a_sun_that_added_nothing_is_the_light_covering_it() -> None:
    """A recognised sun of gain 1 (possible with ``sun_min_gain`` = 1: its estimate kept the
    clipped measure) adds no energy anywhere: the light covering most of its pixels is the
    sun (``clipping._main_label``'s fallback), not whichever light comes first."""
    scene, _ = sunny_scene()
    photo, clipped = photo_of(scene, MEAN)
    recovered = recover_clipped(photo, clipped)
    ((index, sun),) = [(i, e) for i, e in enumerate(recovered.estimates) if e.kind == "sun"]
    kept = replace(sun, gain=1.0, irradiance_range=(sun.irradiance_range[0], sun.irradiance_range[0]))
    estimates = tuple(kept if i == index else e for i, e in enumerate(recovered.estimates))
    owner = np.where(recovered.owner == index + 1, index + 1, 0).astype(np.int32)  # the sun's pixels only
    photo = photo.copy()
    photo[2:22, 300:340] = np.float32(0.95)  # a brighter, unclipped light near the zenith: label 1
    result = detect(photo, DetectParams(), clip_level=1.0, clipped=clipped, recovered=replace(recovered, image=photo, estimates=estimates, owner=owner))
    assert result.lights[0].kind is None and result.lights[0].elevation_deg > 70.0
    (key,) = [light for light in result.lights if light.kind == "sun"]
    assert angular_distance_deg(np.asarray(key.direction), np.asarray(sun_centre(sun.blob))) < 3.0
