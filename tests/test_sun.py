"""The sun: solar position against published values, the heading/compass convention, the
sun label on tagged photo spheres (seam, zenith, below horizon, hidden, no heading, --yaw),
clear-sky model values and the clipped-sun energy estimate."""

from __future__ import annotations

import math
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import SyntheticLight, render_lights, textured_background
from test_metadata import gpano_xmp, write_jpeg

from envlight.detect import Light
from envlight.errors import ParameterError
from envlight.frame import LUMA_REC709, angular_distance_deg, azimuth_elevation_to_direction
from envlight.jobs import DetectJob, detect_file
from envlight.solar import (
    METHODS,
    SolarPosition,
    _meeus1998,
    ineichen_perez,
    kasten_young_airmass,
    refraction_deg,
    solar_position,
)
from envlight.sun import SunParams, compass_azimuth_deg, panorama_direction, world_direction
from envlight.transfer import linear_to_srgb

# NREL SPA paper (Reda & Andreas 2008, "Solar position algorithm for solar radiation
# applications", NREL/TP-560-34302 rev., table A5.1): 2003-10-17 12:30:30 local, UTC-7,
# lat 39.742476, lon -105.1786, elevation 1830.14 m, 820 mbar, 11 °C ->
# topocentric zenith 50.11162°, azimuth 194.34024°.
SPA_TIME = datetime(2003, 10, 17, 12, 30, 30, tzinfo=timezone(timedelta(hours=-7)))
SPA_PLACE = (39.742476, -105.1786, 1830.14)
SPA_ZENITH, SPA_AZIMUTH = 50.11162, 194.34024


@pytest.mark.parametrize("method", sorted(METHODS))
def test_spa_paper_example(method: str) -> None:
    p = solar_position(SPA_TIME, SPA_PLACE[0], SPA_PLACE[1], altitude_m=SPA_PLACE[2], pressure_hpa=820.0, temperature_c=11.0, method=method)
    assert p.zenith_deg == pytest.approx(SPA_ZENITH, abs=0.01)
    assert p.azimuth_deg == pytest.approx(SPA_AZIMUTH, abs=0.01)
    assert p.above_horizon and p.method == method


def test_meeus_example_25a_declination_and_distance() -> None:
    # Meeus 1998, example 25.a: 1992 October 13.0 TD (JDE 2448908.5): δ = −7.78507°, R = 0.99766 au.
    declination, _, distance = _meeus1998(2448908.5, 0.0, 0.0)
    assert declination == pytest.approx(-7.78507, abs=2e-4)
    assert distance == pytest.approx(0.99766, abs=2e-5)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(min_value=788918400, max_value=2051222400),  # 1995-2035 (unix seconds)
    st.floats(min_value=-65, max_value=65),
    st.floats(min_value=-180, max_value=180),
)
def test_the_two_algorithms_agree(stamp: float, latitude: float, longitude: float) -> None:
    when = datetime.fromtimestamp(stamp, tz=timezone.utc)
    a = solar_position(when, latitude, longitude, method="meeus1998")
    b = solar_position(when, latitude, longitude, method="psa2001")
    assert abs(a.true_elevation_deg - b.true_elevation_deg) < 0.03
    if a.true_elevation_deg < 85:  # azimuth is ill-conditioned at the zenith
        delta = (a.azimuth_deg - b.azimuth_deg + 180) % 360 - 180
        assert abs(delta) * math.cos(math.radians(a.true_elevation_deg)) < 0.03
    assert 0.0 <= a.azimuth_deg < 360.0 and -90.0 <= a.elevation_deg <= 90.0


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -91.0, 91.0])
def test_bad_latitude_is_a_parameter_error(bad: float) -> None:
    with pytest.raises(ParameterError, match="latitude"):
        solar_position(SPA_TIME, bad, 0.0)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_bad_longitude_is_a_parameter_error(bad: float) -> None:
    with pytest.raises(ParameterError, match="longitude"):
        solar_position(SPA_TIME, 0.0, bad)


def test_naive_time_and_unknown_method_are_refused() -> None:
    with pytest.raises(ParameterError, match="UTC offset"):
        solar_position(datetime(2003, 10, 17, 12), 0.0, 0.0)
    with pytest.raises(ParameterError, match="meeus1998"):
        solar_position(SPA_TIME, 0.0, 0.0, method="spa")


def test_refraction_and_air_mass_reference_values() -> None:
    # SPA eq. 42 at e0 = 0, 1010 hPa, 10 °C: 1.02 / (60 tan(10.3/5.11 °)) = 0.48303°.
    assert refraction_deg(0.0) == pytest.approx(0.48303, abs=1e-5)
    assert refraction_deg(-1.0) == 0.0  # the whole disc is below the horizon
    assert refraction_deg(90.0) == pytest.approx(0.0, abs=1e-4)
    # Kasten & Young 1989: m(0°) = 0.99971, m(90°) = 37.92 from their formula.
    assert kasten_young_airmass(0.0) == pytest.approx(0.99971, abs=1e-5)
    assert kasten_young_airmass(90.0) == pytest.approx(37.92, abs=0.01)


def test_ineichen_perez_values_and_invariants() -> None:
    # Hand evaluation at z = 0, TL = 1, sea level (AM = 0.99971): GHI = 0.868 I0 e^{-0.0387 AM}
    # = 1140.77, DNI = min(0.827 I0, GHI (1 - (0.1 - 0.2/e)/0.982)) = 1110.08 W/m².
    ghi, dni, dhi = ineichen_perez(0.0, linke_turbidity=1.0)
    assert ghi == pytest.approx(1140.77, abs=0.01) and dni == pytest.approx(1110.08, abs=0.01)
    assert dhi == pytest.approx(ghi - dni, abs=1e-9)
    assert ineichen_perez(90.0) == (0.0, 0.0, 0.0) and ineichen_perez(120.0) == (0.0, 0.0, 0.0)
    ratios = [ineichen_perez(60.0, linke_turbidity=tl)[1] / ineichen_perez(60.0, linke_turbidity=tl)[2] for tl in (2, 3, 5, 7)]
    assert all(a > b for a, b in zip(ratios, ratios[1:], strict=False))  # haze lowers direct/diffuse
    for z in (0.0, 30.0, 60.0, 85.0, 89.5):
        g, n, d = ineichen_perez(z, altitude_m=1500.0)
        assert g == pytest.approx(d + n * math.cos(math.radians(z)), rel=1e-9) and min(g, n, d) >= 0.0


# --------------------------------------------------------------------------- heading convention


def test_ground_direct_ratio_inverts_a_lambertian_ground() -> None:
    """``L_g / L_s = ρ (1 + (DNI/DHI) sin e)`` (a Lambertian ground under a uniform sky and
    the sun's beam), solved for DNI/DHI; values worked by hand."""
    from envlight.solar import ground_direct_ratio

    assert ground_direct_ratio(0.1 * (1.0 + 4.0 * 0.5), 0.5, 0.1) == pytest.approx(4.0)  # 0.3 = 0.1 (1 + 4 · 0.5)
    assert ground_direct_ratio(0.45, 1.0, 0.09) == pytest.approx(4.0)  # the sun at the zenith: 0.45 / 0.09 − 1
    assert ground_direct_ratio(0.09, 0.7, 0.09) == 0.0  # the sky alone lights the ground that bright: no beam
    assert ground_direct_ratio(0.01, 0.7, 0.09) == 0.0  # darker still (shade, haze): never negative
    assert ground_direct_ratio(0.0, 0.7, 0.09) == 0.0
    low = math.sin(math.radians(0.5))
    assert ground_direct_ratio(0.2, 0.0, 0.1) == pytest.approx(1.0 / low)  # the elevation floored at 0.5°
    assert ground_direct_ratio(0.2, -0.3, 0.1) == pytest.approx(1.0 / low)
    assert math.isinf(ground_direct_ratio(math.inf, 0.5, 0.1))
    assert math.isnan(ground_direct_ratio(math.nan, 0.5, 0.1))
    assert math.isinf(ground_direct_ratio(0.2, 0.5, 0.0)) and ground_direct_ratio(0.0, 0.5, 0.0) == 0.0  # albedo 0


@settings(max_examples=60, deadline=None)
@given(st.floats(0.02, 0.5), st.floats(0.0, 30.0), st.floats(1.0, 89.0), st.floats(1.0, 4.0))
def test_ground_direct_ratio_round_trips_and_is_monotone(albedo: float, ratio: float, elevation: float, factor: float) -> None:
    from envlight.solar import ground_direct_ratio

    sin_e = math.sin(math.radians(elevation))
    ground = albedo * (1.0 + ratio * sin_e)
    assert ground_direct_ratio(ground, sin_e, albedo) == pytest.approx(ratio, rel=1e-9, abs=1e-9)
    assert ground_direct_ratio(ground * factor, sin_e, albedo) >= ground_direct_ratio(ground, sin_e, albedo)  # a brighter ground, more beam
    assert ground_direct_ratio(ground, sin_e, albedo * factor) <= ground_direct_ratio(ground, sin_e, albedo) + 1e-12  # a whiter ground, less


@pytest.mark.parametrize("field, bad", [("ground_albedo", -0.1), ("ground_albedo", 1.5), ("ground_albedo", math.nan),
                                        ("linke_turbidity", 0.5), ("min_clipped_fraction", 2.0), ("tolerance_deg", 0.0)])
def test_bad_sun_params_are_parameter_errors(field: str, bad: float) -> None:
    with pytest.raises(ParameterError, match=field):
        SunParams(**{field: bad})


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.5, 1.0), st.floats(-8.0, 3.0), st.floats(0.0, 0.6))
def test_sun_direct_ratios_bound_the_ground_by_the_clear_sky(sin_e: float, cue: float, albedo: float) -> None:
    from envlight.solar import ground_direct_ratio, ineichen_perez, sun_direct_ratios

    clear, ground = sun_direct_ratios(sin_e, cue, albedo=albedo)
    floored = min(max(sin_e, math.sin(math.radians(0.5))), 1.0)
    _, dni, dhi = ineichen_perez(90.0 - math.degrees(math.asin(floored)))
    assert clear == pytest.approx(dni / dhi, rel=1e-12)
    if albedo == 0.0 or cue == 0.0:
        assert ground is None  # nothing to read the beam from
    else:
        assert ground == pytest.approx(min(ground_direct_ratio(math.exp(cue), floored, albedo), clear), rel=1e-12)
        assert 0.0 <= ground <= clear


def test_sun_direct_ratios_of_nothing_read_nothing() -> None:
    from envlight.solar import sun_direct_ratios

    for sin_e, cue in ((math.nan, -1.0), (0.5, math.nan), (math.inf, -1.0), (0.5, -math.inf)):
        assert sun_direct_ratios(sin_e, cue) == (0.0, None)
    clear, ground = sun_direct_ratios(1.0, math.log(0.0886 * 5.0))  # a ground 5× what the sky alone lights, sun at the zenith
    assert ground == pytest.approx(4.0) and clear > ground


def test_sky_model_takes_the_lesser_of_the_clear_sky_and_the_ground() -> None:
    from envlight.solar import clear_sky_direct
    from envlight.sun import sky_model_irradiance

    clear, dni, dhi = clear_sky_direct(40.0, 2.0)
    assert sky_model_irradiance(0.5, 40.0, 2.0) == (pytest.approx(math.sqrt(0.5 * clear)), pytest.approx(clear), dni, dhi)
    hazy = sky_model_irradiance(0.5, 40.0, 2.0, ground_ratio=1.5)  # the ground reads DNI/DHI 1.5 of the clear sky's ~9
    assert hazy[1] == pytest.approx(3.0) and hazy[0] == pytest.approx(math.sqrt(1.5))
    assert sky_model_irradiance(0.5, 40.0, 2.0, ground_ratio=1e3)[1] == pytest.approx(clear)  # never above the clear sky
    # a ground the sky alone lights reads no beam: the sun keeps its clipped measure, no less
    assert sky_model_irradiance(0.5, 40.0, 2.0, ground_ratio=0.0)[:2] == (pytest.approx(0.5), pytest.approx(0.5))
    assert sky_model_irradiance(1.0, 40.0, 2.0, ground_ratio=0.01)[:2] == (pytest.approx(1.0), pytest.approx(1.0))
    assert sky_model_irradiance(0.5, 40.0, 0.0, ground_ratio=1.5)[:2] == (None, None)  # no sky to scale


def test_compass_convention_image_right_is_clockwise() -> None:
    """Heading 0 (north at the centre): the image's right (+X, azimuth +90°) is east."""
    east = azimuth_elevation_to_direction(math.radians(90.0), 0.0)
    np.testing.assert_allclose(east, [1.0, 0.0, 0.0], atol=1e-12)  # image right = +X
    assert compass_azimuth_deg(90.0, 0.0) == 90.0
    np.testing.assert_allclose(world_direction(90.0, 0.0, 0.0), [1.0, 0.0, 0.0], atol=1e-12)  # east
    np.testing.assert_allclose(world_direction(0.0, 0.0, 0.0), [0.0, 1.0, 0.0], atol=1e-12)  # north
    np.testing.assert_allclose(world_direction(-90.0, 0.0, 180.0), [1.0, 0.0, 0.0], atol=1e-12)  # facing south, left = east
    np.testing.assert_allclose(world_direction(12.0, 90.0, 77.0), [0.0, 0.0, 1.0], atol=1e-12)  # up
    assert compass_azimuth_deg(20.0, 350.0) == pytest.approx(10.0)
    assert compass_azimuth_deg(-170.0, 10.0) == pytest.approx(200.0)


@settings(max_examples=50, deadline=None)
@given(st.floats(0, 359.99), st.floats(-5, 89), st.floats(0, 359.99))
def test_panorama_direction_inverts_the_compass(azimuth: float, elevation: float, heading: float) -> None:
    from envlight.frame import direction_to_azimuth_elevation

    position = SolarPosition(azimuth, elevation, elevation, "meeus1998")
    phi, theta = direction_to_azimuth_elevation(panorama_direction(position, heading))
    compass = compass_azimuth_deg(float(np.degrees(phi)), heading)
    assert 0.0 <= compass < 360.0
    assert (compass - azimuth + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-6)
    assert float(np.degrees(theta)) == pytest.approx(elevation, abs=1e-9)


# --------------------------------------------------------------------------- tagged photo spheres

H, W = 256, 512


def tagged_photo(tmp_path: Path, *, sun_azimuth: float | None, sun_elevation: float, heading: float | None,
                 local: datetime = SPA_TIME, place: tuple[float, float, float] = SPA_PLACE, name: str = "sun.jpg") -> Path:
    """An LDR photo sphere with a clipped 1° sun at (sun_azimuth, sun_elevation) in the
    panorama frame (None: no sun), tagged with EXIF GPS/time/offset and GPano heading."""
    background = textured_background(H, W, level=0.3)
    lights = [] if sun_azimuth is None else [SyntheticLight(sun_azimuth, sun_elevation, 1.0, 5800.0, 3000.0)]
    image, _ = render_lights(lights, H, W, background=background, supersample=2)
    rgb = np.round(linear_to_srgb(np.clip(image, 0.0, 1.0)) * 255).astype(np.uint8)
    lat, lon, alt = place
    dms = lambda v: (float(int(v)), float(int(v * 60 % 60)), round(v * 3600 % 60, 6))  # noqa: E731
    gps = {1: "N" if lat >= 0 else "S", 2: dms(abs(lat)), 3: "E" if lon >= 0 else "W", 4: dms(abs(lon)), 5: b"\x00", 6: alt}
    offset = local.utcoffset() or timedelta(0)
    minutes = int(offset.total_seconds() // 60)
    exif = {0x9003: local.strftime("%Y:%m:%d %H:%M:%S"), 0x9011: f"{'+' if minutes >= 0 else '-'}{abs(minutes) // 60:02d}:{abs(minutes) % 60:02d}"}
    xmp = gpano_xmp({"ProjectionType": "equirectangular"} | ({} if heading is None else {"PoseHeadingDegrees": heading}))
    return write_jpeg(tmp_path / name, rgb, exif=exif, gps=gps, xmp=xmp)


def spa_sun(heading: float) -> tuple[float, float, SolarPosition]:
    """The Golden, CO sun of the SPA example, in the panorama frame for ``heading``."""
    p = solar_position(SPA_TIME, SPA_PLACE[0], SPA_PLACE[1], altitude_m=SPA_PLACE[2])
    return (p.azimuth_deg - heading + 180.0) % 360.0 - 180.0, p.elevation_deg, p


def suns(document: dict) -> list[dict]:
    return [light for light in document["lights"] if light.get("kind") == "sun"]


@pytest.mark.parametrize(("heading", "where"), [(150.0, "right of centre"), (SPA_AZIMUTH - 180.0, "on the seam"), (SPA_AZIMUTH - 179.7, "just past the seam")])
def test_sun_is_labelled_with_compass_azimuth(tmp_path: Path, heading: float, where: str) -> None:
    azimuth, elevation, position = spa_sun(heading)
    path = tagged_photo(tmp_path, sun_azimuth=azimuth, sun_elevation=elevation, heading=heading)
    document = detect_file(path, None, DetectJob(rig="full")).document
    found = suns(document)
    assert len(found) == 1, where
    sun = found[0]
    truth = azimuth_elevation_to_direction(math.radians(azimuth), math.radians(elevation))
    assert float(angular_distance_deg(np.asarray(sun["direction"]), truth)) < 1.0
    assert (sun["compass_azimuth_deg"] - SPA_AZIMUTH + 180) % 360 - 180 == pytest.approx(0.0, abs=1.0)
    assert sun["sun_match_deg"] < 2.0  # the rendered disc's centroid agrees with the prediction
    assert document["orientation"]["heading_source"] == "metadata"
    assert all("compass_azimuth_deg" in light and "world_direction_enu" in light for light in document["lights"])
    # clipped in the LDR photo -> energy from the clear-sky bound, between the two bounds
    model = document["sun"]["sky_model"]
    assert sun["irradiance_source"] == "sky-model"
    assert model["clipped_irradiance"] < float(np.dot(sun["irradiance"], [0.2126, 0.7152, 0.0722])) < model["clear_sky_irradiance"]
    assert document["sun"]["predicted"]["compass_azimuth_deg"] == pytest.approx(position.azimuth_deg, abs=1e-4)


def test_detected_direction_option_keeps_the_centroid(tmp_path: Path) -> None:
    azimuth, elevation, _ = spa_sun(150.0)
    path = tagged_photo(tmp_path, sun_azimuth=azimuth + 3.0, sun_elevation=elevation, heading=150.0)  # a 3° compass error
    predicted = detect_file(path, None, DetectJob(rig="full")).document
    detected = detect_file(path, None, DetectJob(rig="full", sun=SunParams(direction="detected"))).document
    assert suns(predicted)[0]["azimuth_deg"] == pytest.approx(azimuth, abs=0.01)
    assert suns(detected)[0]["azimuth_deg"] == pytest.approx(azimuth + 3.0, abs=0.5)
    assert suns(detected)[0]["sun_match_deg"] == pytest.approx(3.0 * math.cos(math.radians(elevation)), abs=0.5)


def test_clipped_sun_beyond_max_lights_is_still_the_sun(tmp_path: Path) -> None:
    from envlight.jobs import replace_params

    azimuth, elevation, _ = spa_sun(150.0)
    path = tagged_photo(tmp_path, sun_azimuth=azimuth, sun_elevation=elevation, heading=150.0)
    document = detect_file(path, None, replace_params(DetectJob(rig="full"), max_lights=0)).document
    (sun,) = suns(document)
    assert document["sun"]["match"] == "clipped at the prediction" and len(document["lights"]) == 1
    assert sun["irradiance_source"] == "sky-model" and sun["compass_azimuth_deg"] == pytest.approx(SPA_AZIMUTH, abs=0.5)


def test_sun_at_the_zenith(tmp_path: Path) -> None:
    # Choose the place under the sun: latitude = declination, longitude cancelling the hour angle.
    when = datetime(2024, 3, 20, 12, 0, tzinfo=timezone.utc)
    from envlight.solar import julian_day

    declination, hour_angle, _ = _meeus1998(julian_day(when), 0.0, 0.0)
    place = (declination, ((-hour_angle + 180.0) % 360.0) - 180.0, 0.0)
    position = solar_position(when, place[0], place[1])
    assert position.elevation_deg > 89.9
    path = tagged_photo(tmp_path, sun_azimuth=0.0, sun_elevation=90.0, heading=77.0, local=when, place=place)
    document = detect_file(path, None, DetectJob(rig="full")).document
    found = suns(document)
    assert len(found) == 1 and found[0]["elevation_deg"] > 89.0
    assert np.all(np.isfinite(found[0]["world_direction_enu"])) and found[0]["world_direction_enu"][2] > 0.999


def test_sun_below_the_horizon_adds_no_sun(tmp_path: Path) -> None:
    night = SPA_TIME.replace(hour=1)
    path = tagged_photo(tmp_path, sun_azimuth=10.0, sun_elevation=20.0, heading=150.0, local=night)  # a lamp, at night
    document = detect_file(path, None, DetectJob(rig="full")).document
    assert document["sun"]["status"] == "below horizon" and not suns(document)
    assert document["lights"]  # the lamp is still a light


def test_hidden_sun_adds_no_sun(tmp_path: Path) -> None:
    azimuth, elevation, _ = spa_sun(150.0)
    path = tagged_photo(tmp_path, sun_azimuth=azimuth - 180.0, sun_elevation=elevation, heading=150.0)  # bright thing behind you
    document = detect_file(path, None, DetectJob(rig="full")).document
    assert not suns(document) and document["sun"]["status"].startswith("not found")
    assert document["sun"]["nearest_light_angle_deg"] > 90


def test_without_heading_the_elevation_finds_the_sun_and_the_heading(tmp_path: Path) -> None:
    azimuth, elevation, _ = spa_sun(150.0)
    path = tagged_photo(tmp_path, sun_azimuth=azimuth, sun_elevation=elevation, heading=None)
    document = detect_file(path, None, DetectJob(rig="full")).document
    assert len(suns(document)) == 1
    assert document["orientation"]["heading_source"] == "sun"
    assert (document["orientation"]["heading_deg"] - 150.0 + 180) % 360 - 180 == pytest.approx(0.0, abs=1.0)


def test_yaw_rolls_columns_and_the_heading_follows(tmp_path: Path) -> None:
    azimuth, elevation, _ = spa_sun(150.0)
    path = tagged_photo(tmp_path, sun_azimuth=azimuth, sun_elevation=elevation, heading=150.0)
    plain = suns(detect_file(path, None, DetectJob(rig="full")).document)[0]
    document = detect_file(path, None, DetectJob(rig="full", yaw_deg=90.0)).document
    rolled = suns(document)[0]
    assert document["metadata"]["yaw_deg"] == pytest.approx(90.0)  # 128 of 512 columns
    assert rolled["azimuth_deg"] == pytest.approx(plain["azimuth_deg"] - 90.0, abs=0.01)
    assert rolled["compass_azimuth_deg"] == pytest.approx(plain["compass_azimuth_deg"], abs=0.01)
    assert document["orientation"]["heading_deg"] == pytest.approx(240.0)


def test_overrides_supply_missing_metadata(tmp_path: Path) -> None:
    from envlight.metadata import PhotoOverrides

    azimuth, elevation, _ = spa_sun(150.0)
    path = tagged_photo(tmp_path, sun_azimuth=azimuth, sun_elevation=elevation, heading=None)
    job = DetectJob(rig="full", read_metadata=False, photo=PhotoOverrides(
        latitude=SPA_PLACE[0], longitude=SPA_PLACE[1], time=SPA_TIME.replace(tzinfo=None), heading_deg=150.0, utc_offset_minutes=-420))
    document = detect_file(path, None, job).document
    assert len(suns(document)) == 1 and document["metadata"]["sources"]["heading_deg"] == "override"
    assert document["metadata"]["time_utc"] == "2003-10-17T19:30:30+00:00"


def test_without_metadata_only_a_not_found_block_is_added(tmp_path: Path) -> None:
    background = textured_background(H, W, level=0.3)
    image, _ = render_lights([SyntheticLight(30.0, 40.0, 1.0, 5800.0, 3000.0)], H, W, background=background, supersample=2)
    rgb = np.round(linear_to_srgb(np.clip(image, 0.0, 1.0)) * 255).astype(np.uint8)
    path = write_jpeg(tmp_path / "plain.jpg", rgb)
    document = detect_file(path, None, DetectJob(rig="full")).document
    assert "sun" not in document and "orientation" not in document
    assert document["metadata"]["found"] is False and document["metadata"]["sun"] == "no place and time"
    for light in document["lights"]:
        assert not {"kind", "compass_azimuth_deg", "world_direction_enu", "sun_match_deg"} & set(light)
        assert light.get("irradiance_source", "measured") != "sky-model"


def test_cli_options(tmp_path: Path) -> None:
    import json

    from click.testing import CliRunner

    from envlight.cli import cli

    azimuth, elevation, _ = spa_sun(150.0)
    path = tagged_photo(tmp_path, sun_azimuth=azimuth, sun_elevation=elevation, heading=None)
    args = ["detect", str(path), "-o", str(tmp_path / "out"), "--no-images", "--json", "-", "--no-metadata", "--rig", "full",
            "--lat", str(SPA_PLACE[0]), "--lon", str(SPA_PLACE[1]), "--time", "2003-10-17T12:30:30", "--utc-offset", "-07:00",
            "--heading", "150"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    assert len(suns(json.loads(result.stdout))) == 1
    bad = CliRunner().invoke(cli, [*args[:-2], "--time", "soon"])
    assert bad.exit_code == 2 and "ISO 8601" in bad.output


# --------------------------------------------------------------------------- corpus


def _tagged_corpus_sun(hdr: np.ndarray, name: str) -> tuple[Light, datetime, SolarPosition, float, tuple[float, float, float]]:
    """For a corpus sun HDR (scene ``name``): its detected sun, and the capture time, solar
    position, heading and place that benchmarks/sun_accuracy.py invents to put the sun there."""
    import sys

    from envlight.detect import detect

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from sun_accuracy import place_and_time

    true_sun = detect(hdr).lights[0]
    place, when = place_and_time(true_sun.elevation_deg, name)
    position = solar_position(when, place[0], place[1], altitude_m=place[2])
    return true_sun, when, position, (position.azimuth_deg - true_sun.azimuth_deg) % 360.0, place


def _errors_with_and_without_metadata(path: Path, hdr: np.ndarray) -> tuple[dict, float, float]:
    """Detect ``path`` with and without its metadata; both diffuse-irradiance errors
    against ``hdr`` (256 normals) and the tagged document."""
    from envlight.evaluate import (
        brute_force_irradiance,
        downsample_truth,
        fibonacci_normals,
        relative_rmse,
        rig_irradiance,
    )

    normals = fibonacci_normals(256)
    truth = brute_force_irradiance(downsample_truth(hdr), normals)
    tagged = detect_file(path, None, DetectJob()).document
    plain = detect_file(path, None, DetectJob(read_metadata=False)).document
    return tagged, relative_rmse(rig_irradiance(tagged, normals), truth), relative_rmse(rig_irradiance(plain, normals), truth)


@pytest.mark.corpus
def test_clipped_sun_energy_cuts_the_sunrise_error(tmp_path: Path, corpus: dict[str, np.ndarray]) -> None:
    """The corpus sunrise as a tagged, auto-exposed, clipped sRGB JPEG: the sun is labelled
    within 2° of the HDR sun and its compass from the metadata; its energy is the image's
    estimate, the sky model's recorded beside it, and the metadata cost the rig nothing (to 0.005). With the shipped prior, fitted
    on scenes that include this one (in-sample; held-out figures: docs/accuracy.md "Sun and
    metadata")."""
    hdr = corpus["sunrise"]
    true_sun, when, position, heading, place = _tagged_corpus_sun(hdr, "sunrise")
    from sun_accuracy import phone_photo, write_tagged_jpeg  # on the path from _tagged_corpus_sun
    path = tmp_path / "sunrise.jpg"
    write_tagged_jpeg(path, phone_photo(hdr), when, heading, place)
    tagged, with_metadata, without = _errors_with_and_without_metadata(path, hdr)
    (sun,) = suns(tagged)
    assert float(angular_distance_deg(np.asarray(sun["direction"]), np.asarray(true_sun.direction))) < 2.0
    assert (sun["compass_azimuth_deg"] - position.azimuth_deg + 180) % 360 - 180 == pytest.approx(0.0, abs=2.0)
    # measured 0.1183 without and 0.1150 with metadata (256 normals, the shipped prior, so
    # in-sample; clipped measure alone: 0.40; the sky model and the estimate combined in
    # log space, before 2026-12-18: 0.1167): the metadata costs nothing
    assert without < 0.2 and with_metadata < 0.2
    assert with_metadata <= without + 0.005
    check = tagged["sun"]["cross_check"]
    low, high = check["prior_range"]
    assert low <= check["prior_irradiance"] <= high and check["sky_model_irradiance"] > 0
    # the image's estimate holds its own sky's beam (the sun's cues carry its gains) and is
    # kept: the light's energy is the one it carried, the sky model's only recorded
    light = tagged["lights"][tagged["sun"]["light_index"]]
    assert "clear_sky_gain" in light["cues"] and light["irradiance_source"] == "estimated"
    assert check["irradiance"] == pytest.approx(check["prior_irradiance"], rel=1e-9) and check["used"] == "the image's estimate"
    assert check["prior_irradiance"] == pytest.approx(float(np.dot(light["irradiance"], LUMA_REC709)), rel=1e-3)
    assert check["agree"] == (low <= check["sky_model_irradiance"] <= high)
    # the ground, read at the true elevation (8°), allows more beam than the clear sky (13.7
    # against 11.8, measured): the clear sky bounds it
    from envlight.solar import GROUND_ALBEDO, ground_direct_ratio

    model = tagged["sun"]["sky_model"]
    sky_y = float(np.dot(model["sky_horizontal_irradiance"], LUMA_REC709))
    cue = tagged["lights"][tagged["sun"]["light_index"]]["cues"]["log_ground_over_sky"]
    assert ground_direct_ratio(math.exp(cue), math.sin(math.radians(position.elevation_deg)), GROUND_ALBEDO) > model["dni_over_dhi"]
    assert model["ground_dni_over_dhi"] == pytest.approx(model["dni_over_dhi"], rel=1e-4)
    assert model["clear_sky_irradiance"] == pytest.approx(model["dni_over_dhi"] * sky_y, rel=1e-3)


# --------------------------------------------------------------------------- merged brackets


def test_bracket_merge_keeps_the_sun_and_its_clipped_energy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A tagged −8…+2 EV bracket whose sun core (0.8°, radiance 3000) clips even in the
    shortest frame (at 256) inside an unclipped 4° aureole, merged by ``envlight hdr``:
    detection on the EXR labels the sun from the metadata the merge carried and, its core
    clipped in every frame, gives it the sky-model energy between the two bounds — although
    only a few per cent of its (grown) region is clipped, far below the LDR rule's 50 %.
    The same EXR without metadata keeps the measured lower bound and labels no sun."""
    from envlight import hdr, io
    from tests.clitools import run_cli

    azimuth, elevation, _ = spa_sun(150.0)
    sun = [SyntheticLight(azimuth, elevation, 4.0, 5800.0, 40.0), SyntheticLight(azimuth, elevation, 0.8, 5800.0, 3000.0)]
    scene, _ = render_lights(sun, H, W, background=textured_background(H, W, level=0.3), supersample=2)
    frames, times = hdr.simulate_bracket(scene, [-8, -6, -4, -2, 0, 2], jpeg_quality=95)
    lat, lon, alt = SPA_PLACE
    dms = lambda v: (float(int(v)), float(int(v * 60 % 60)), round(v * 3600 % 60, 6))  # noqa: E731
    gps = {1: "N", 2: dms(lat), 3: "W", 4: dms(abs(lon)), 5: b"\x00", 6: alt}
    exif = {0x9003: SPA_TIME.strftime("%Y:%m:%d %H:%M:%S"), 0x9011: "-07:00"}
    xmp = gpano_xmp({"ProjectionType": "equirectangular", "PoseHeadingDegrees": 150.0})
    paths = [str(write_jpeg(tmp_path / f"f{i}.jpg", frame, exif=exif, gps=gps, xmp=xmp)) for i, frame in enumerate(frames)]
    merged = tmp_path / "merged.exr"
    code, _, err = run_cli(["hdr", *paths, "-o", str(merged), "--exposure-times", ",".join(f"{t:.9g}" for t in times)], capsys)
    assert code == 0, err
    assert io.read_panorama(merged).clipped_value == pytest.approx(256.0, rel=1e-3)
    tagged = detect_file(merged, None, DetectJob(rig="full")).document
    (found,) = suns(tagged)
    assert 0.0 < found["clipped_fraction"] < 0.2
    assert found["irradiance_source"] == "sky-model"
    model = tagged["sun"]["sky_model"]
    luma = float(np.dot(found["irradiance"], [0.2126, 0.7152, 0.0722]))
    assert model["clipped_irradiance"] < luma < model["clear_sky_irradiance"]
    assert luma == pytest.approx(math.sqrt(model["clipped_irradiance"] * model["clear_sky_irradiance"]), rel=1e-3)
    assert tagged["input"]["clipped_value"] == pytest.approx(256.0, rel=1e-3)
    import json

    import jsonschema

    jsonschema.validate(json.loads(json.dumps(tagged)), json.loads((Path(__file__).resolve().parent.parent / "docs" / "lights.schema.json").read_text()))
    plain = detect_file(merged, None, DetectJob(rig="full", read_metadata=False)).document
    assert suns(plain) == [] and tagged["sun"]["status"] == "found"
    assert float(np.dot(plain["lights"][0]["irradiance"], [0.2126, 0.7152, 0.0722])) == pytest.approx(model["clipped_irradiance"], rel=1e-3)


@pytest.mark.corpus
def test_tagged_bracket_of_the_city_gets_its_sun_energy(tmp_path: Path, corpus: dict[str, np.ndarray], capsys: pytest.CaptureFixture[str]) -> None:
    """The corpus city as a tagged −8…+2 EV JPEG bracket (median → 0.18 at EV 0) merged by
    ``envlight hdr``: its sun stays clipped at −8 EV; with the metadata the merge carried the
    diffuse-irradiance error drops (measured 0.132 → 0.044, docs/sun.md "Merged brackets")."""
    from envlight import hdr
    from tests.clitools import run_cli

    truth = corpus["city"]
    _, when, _, heading, place = _tagged_corpus_sun(truth, "city")
    from sun_accuracy import write_tagged_jpeg  # on the path from _tagged_corpus_sun

    frames, times = hdr.simulate_bracket(truth, [-8, -6, -4, -2, 0, 2], scale=hdr.mid_grey_scale(truth))
    paths = []
    for i, frame in enumerate(frames):
        paths.append(str(tmp_path / f"city{i}.jpg"))
        write_tagged_jpeg(Path(paths[-1]), frame, when, heading, place)
    merged = tmp_path / "city.exr"
    code, _, err = run_cli(["hdr", *paths, "-o", str(merged), "--exposure-times", ",".join(f"{t:.9g}" for t in times)], capsys)
    assert code == 0, err
    tagged, with_metadata, without = _errors_with_and_without_metadata(merged, truth)
    (sun,) = suns(tagged)
    assert sun["irradiance_source"] == "sky-model" and sun["clipped_fraction"] > 0.0
    assert with_metadata < 0.6 * without, (with_metadata, without)


def test_an_estimated_sun_keeps_the_images_energy_with_place_and_time() -> None:
    """The sunny scene's photo with place and time putting the sun up: the sun light keeps
    the energy the image's estimate gave it (the same as without metadata, to rounding) and
    ``irradiance_source`` "estimated"; the sun step's own value only goes into
    ``sun.cross_check``, beside the estimate and its range (``sun._sun_energy``)."""
    from synthetic import sunny_scene
    from test_recover import MEAN, photo_of

    from envlight import io
    from envlight.jobs import detect_panorama
    from envlight.metadata import PhotoMetadata

    scene, _ = sunny_scene()
    photo, _ = photo_of(scene, MEAN)
    panorama = io.Panorama.from_array(photo, kind="ldr", path="<sunny>")
    job = DetectJob(images=False, read_metadata=False)
    metadata = PhotoMetadata(latitude=52.09, longitude=5.12, time_utc=datetime(2023, 6, 21, 8, 0, tzinfo=timezone.utc),
                             sources={"latitude": "override", "longitude": "override", "time_utc": "override"})
    tagged, plain = (detect_panorama(panorama, job, m)[2] for m in (metadata, None))
    assert tagged["sun"]["status"] == "found"
    sun = tagged["lights"][tagged["sun"]["light_index"]]
    (before,) = [light for light in plain["lights"] if light.get("kind") == "sun"]
    assert sun["kind"] == "sun" and sun["irradiance_source"] == "estimated" and "irradiance_measured" not in sun
    assert sun["irradiance"] == pytest.approx(before["irradiance"], rel=1e-4)
    check = tagged["sun"]["cross_check"]
    energy = float(np.dot(sun["irradiance"], LUMA_REC709))
    assert check["used"] == "the image's estimate" and check["irradiance"] == pytest.approx(energy, rel=1e-3)
    assert check["prior_range"] == pytest.approx(sun["irradiance_range"], rel=1e-3)
    assert check["sky_model_irradiance"] != pytest.approx(energy, rel=0.05)  # a value of its own, recorded
    assert check["sky_model_over_prior"] == pytest.approx(check["sky_model_irradiance"] / check["prior_irradiance"], rel=1e-3)


def test_a_hazy_ground_bounds_the_sun_step_below_the_clear_sky() -> None:
    """The sunny scene with its ground at a fifth (the beam hazed away) and place and time:
    the sun step's upper bound is the ground's reading, ``ground_dni_over_dhi · E_sky,h``,
    far below the clear sky's, and the sky model's value is ``sqrt(E_clip · bound)`` — the
    clear sky alone would give ``sqrt(E_clip · E_clear)``."""
    from synthetic import sunny_scene
    from test_recover import MEAN, photo_of

    from envlight import io
    from envlight.jobs import detect_panorama
    from envlight.metadata import PhotoMetadata

    scene, _ = sunny_scene()
    scene = scene.copy()
    scene[scene.shape[0] // 2:] *= np.float32(0.2)
    photo, _ = photo_of(scene, MEAN)
    metadata = PhotoMetadata(latitude=52.09, longitude=5.12, time_utc=datetime(2023, 6, 21, 8, 0, tzinfo=timezone.utc),
                             sources={"latitude": "override", "longitude": "override", "time_utc": "override"})
    block = detect_panorama(io.Panorama.from_array(photo, kind="ldr", path="<hazy>"), DetectJob(images=False, read_metadata=False), metadata)[2]["sun"]
    assert block["status"] == "found"
    model = block["sky_model"]
    sky_y = float(np.dot(model["sky_horizontal_irradiance"], LUMA_REC709))
    assert model["ground_dni_over_dhi"] < 0.5 * model["dni_over_dhi"]
    assert model["upper_irradiance"] == pytest.approx(max(model["ground_dni_over_dhi"] * sky_y, model["clipped_irradiance"]), rel=1e-3)
    assert model["upper_irradiance"] < 0.5 * model["clear_sky_irradiance"]
    check = block["cross_check"]
    assert check["sky_model_irradiance"] == pytest.approx(math.sqrt(model["clipped_irradiance"] * model["upper_irradiance"]), rel=1e-3)
