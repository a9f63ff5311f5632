"""Property tests (hypothesis) over every stage and the ``detect`` command (issue 5).

Inputs are tiny (1x1 ... 64x32) adversarial panoramas from :mod:`hard_images`, pushed
through a real file and the loader. Properties: only envlight's documented errors escape;
no NaN/inf in any JSON or EXR; directions unit length; CCT finite or ``null`` with a
reason; SH finite; same input -> byte-identical lights.json; rolling the panorama by whole
columns rotates light azimuths by the matching angle and changes nothing else.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hard_images import KINDS, hdr_image, ldr_image, write_raw
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from envlight import ambient, cct, detect, evaluate, frame, io, transfer
from envlight.detect import DetectParams
from envlight.errors import EnvlightError, ParameterError
from envlight.jobs import DetectJob, detect_file, detect_panorama
from envlight.limits import InputLimits

#: ENVLIGHT_HYPOTHESIS_SCALE=10 runs ten times the examples (a deeper search, not for CI).
SCALE = float(os.environ.get("ENVLIGHT_HYPOTHESIS_SCALE", "1"))


def examples(n: int) -> settings:
    return settings(max_examples=max(1, int(n * SCALE)), deadline=None, suppress_health_check=[HealthCheck.too_slow])


SETTINGS = examples(40)
HDR_KINDS = [k for k in KINDS if k != "clipped_sun"]
LDR_KINDS = ["random", "constant", "black", "white", "hot_pixel", "seam_light", "pole_light", "clipped_sun"]
#: Parameter sets every image is run with: the defaults, the thesis literally, and the
#: alternatives a user can select (eq 4.8 CCT, bbox size, large regions to the ambient).
PARAM_SETS = {
    "default": DetectParams(),
    "thesis": DetectParams.for_thesis(),
    "cct_thesis": DetectParams(cct_method="thesis"),
    "bbox_ambient": DetectParams(size_measure="bbox", large="ambient", rounds=1),
}

heights = st.sampled_from([1, 2, 3, 4, 8, 16])
seeds = st.integers(0, 2**31 - 1)


def _finite_tree(value: object) -> bool:
    """True if every number in a JSON-like tree is finite."""
    if isinstance(value, dict):
        return all(_finite_tree(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite_tree(v) for v in value)
    if isinstance(value, float):
        return math.isfinite(value)
    return True


def check_document(doc: dict) -> None:
    """The output-contract invariants every lights.json must satisfy."""
    text = io.dumps_json(doc)  # allow_nan=False: raises on NaN/inf anywhere
    assert _finite_tree(json.loads(text))
    for light in doc["lights"]:
        assert np.linalg.norm(light["direction"]) == pytest.approx(1.0, abs=1e-6)
        assert -180.0 <= light["azimuth_deg"] <= 180.0 and -90.0 <= light["elevation_deg"] <= 90.0
        if light["cct_kelvin"] is None:
            assert light["duv"] is None and light["cct_reason"]
        else:
            assert 1000.0 <= light["cct_kelvin"] <= 100000.0
        assert min(light["irradiance"]) >= 0.0 and light["solid_angle_sr"] > 0.0
        assert 0.0 <= light["clipped_fraction"] <= 1.0 and 0.0 <= light["intensity_thesis"] <= 1.0
    assert len(doc["lights"]) <= doc["params"]["max_lights"]
    sh = np.asarray(doc["ambient"]["sh"])
    assert sh.shape == (9, 3) and np.isfinite(sh).all()
    assert doc["ambient"]["mean_luminance"] >= 0.0


def _detect_raw(raw: np.ndarray, suffix: str, params: DetectParams, *, keep_stages: bool = False) -> tuple[dict, Path]:
    folder = Path(tempfile.mkdtemp(prefix="envlight-prop-"))
    source = folder / f"pano{suffix}"
    write_raw(source, raw)
    job = DetectJob(params=params, limits=InputLimits(allow_aspect=True), keep_stages=keep_stages)
    result = detect_file(source, folder / "out" / source.stem, job)
    return result.document, folder


# --------------------------------------------------------------------------- whole pipeline


@SETTINGS
@given(kind=st.sampled_from(HDR_KINDS), h=heights, seed=seeds, params=st.sampled_from(sorted(PARAM_SETS)))
def test_hdr_detect_is_finite_and_well_formed(kind, h, seed, params):
    raw = hdr_image(kind, h, 2 * h, seed)
    if kind == "float16_overflow":
        raw = raw.astype(np.float16)  # the file stores half inf
    doc, _ = _detect_raw(raw, ".exr", PARAM_SETS[params])
    check_document(doc)
    expected_bad = int(np.count_nonzero(~np.isfinite(raw.astype(np.float32)).all(axis=2)))
    assert doc["input"]["nonfinite_pixels"] == expected_bad


@SETTINGS
@given(kind=st.sampled_from(LDR_KINDS), h=heights, seed=seeds, bits=st.sampled_from([8, 16]),
       channels=st.sampled_from([1, 3, 4]), suffix=st.sampled_from([".png", ".tif"]), params=st.sampled_from(sorted(PARAM_SETS)))
def test_ldr_detect_is_finite_and_well_formed(kind, h, seed, bits, channels, suffix, params):
    raw = ldr_image(kind, h, 2 * h, seed, bits=bits, channels=channels)
    doc, _ = _detect_raw(raw, suffix, PARAM_SETS[params])
    check_document(doc)
    assert doc["input"]["kind"] == "ldr" and doc["input"]["bit_depth"] == bits


@examples(15)
@given(kind=st.sampled_from(["random", "seam_light", "pole_light", "nonfinite"]), h=st.sampled_from([4, 8, 16]), seed=seeds)
def test_stage_exrs_are_finite(kind, h, seed):
    doc, folder = _detect_raw(hdr_image(kind, h, 2 * h, seed), ".exr", DetectParams(), keep_stages=True)
    out = folder / "out" / "pano"
    for name in ("luminance", "contrast", "normalised"):
        import OpenEXR

        with OpenEXR.File(str(out / f"{name}.exr")) as exr:
            plane = np.asarray(exr.channels()["Y"].pixels)
        assert np.isfinite(plane).all(), name
    assert _finite_tree(json.loads((out / "regions.json").read_text()))


@examples(10)
@given(shape=st.sampled_from([(1, 1), (1, 2), (3, 7), (7, 3), (2, 1), (5, 64)]), seed=seeds)
def test_odd_shapes_with_allow_aspect(shape, seed):
    h, w = shape
    doc, _ = _detect_raw(hdr_image("random", h, w, seed), ".exr", DetectParams())
    check_document(doc)
    assert (doc["input"]["width"], doc["input"]["height"]) == (w, h)


@examples(10)
@given(kind=st.sampled_from(["random", "seam_light", "pole_light"]), seed=seeds, params=st.sampled_from(sorted(PARAM_SETS)))
def test_same_input_gives_byte_identical_lights_json(kind, seed, params):
    raw = hdr_image(kind, 16, 32, seed)
    _, first = _detect_raw(raw, ".exr", PARAM_SETS[params])
    _, second = _detect_raw(raw, ".exr", PARAM_SETS[params])
    a = (first / "out/pano/lights.json").read_text().replace(str(first), "")
    b = (second / "out/pano/lights.json").read_text().replace(str(second), "")
    assert a == b


def _lights_and_ambient(image: np.ndarray, params: DetectParams) -> tuple[list, detect.Ambient]:
    pano = io.Panorama.from_array(image, path="x.exr")
    _, result, _ = detect_panorama(pano, DetectJob(params=params, limits=InputLimits(allow_aspect=True)))
    return list(result.lights), result.ambient


def _band_energy(sh: np.ndarray) -> np.ndarray:
    return np.array([np.sum(sh[0:1] ** 2, axis=0), np.sum(sh[1:4] ** 2, axis=0), np.sum(sh[4:9] ** 2, axis=0)])


@examples(25)
@given(kind=st.sampled_from(["random", "seam_light", "pole_light", "huge_range", "hot_pixel"]),
       h=st.sampled_from([8, 16, 32]), seed=seeds, shift=st.integers(1, 63), params=st.sampled_from(["default", "bbox_ambient"]))
def test_rolling_columns_rotates_azimuths_and_nothing_else(kind, h, seed, shift, params):
    w = 2 * h
    image = hdr_image(kind, h, w, seed)
    shift %= w
    rolled = np.ascontiguousarray(np.roll(image, shift, axis=1))
    before, amb_before = _lights_and_ambient(image, PARAM_SETS[params])
    after, amb_after = _lights_and_ambient(rolled, PARAM_SETS[params])
    assert len(after) == len(before)
    step = 360.0 * shift / w
    unmatched = list(after)
    for light in before:
        match = None
        for other in unmatched:
            same_power = np.allclose(other.irradiance, light.irradiance, rtol=1e-6, atol=0.0)
            if same_power and abs(other.elevation_deg - light.elevation_deg) < 1e-6:
                match = other
                break
        assert match is not None, f"no rotated counterpart for {light}"
        unmatched.remove(match)
        if math.cos(math.radians(light.elevation_deg)) > 1e-6:  # azimuth is undefined at a pole
            turned = (match.azimuth_deg - light.azimuth_deg - step + 180.0) % 360.0 - 180.0
            assert abs(turned) < 1e-6
        assert match.solid_angle_sr == pytest.approx(light.solid_angle_sr, rel=1e-9)
        assert match.cct.kelvin == pytest.approx(light.cct.kelvin, rel=1e-6) if light.cct.kelvin else match.cct.kelvin is None
    assert amb_after.mean_luminance == pytest.approx(amb_before.mean_luminance, rel=1e-6)
    # SH: Y0 and Y1 (the y = up axis) are invariant under rotation about y; each band's
    # energy is invariant under any rotation.
    scale = float(np.abs(amb_before.sh).max())  # sh_project sums in float32: ~1e-7 of the largest term
    np.testing.assert_allclose(amb_after.sh[:2], amb_before.sh[:2], rtol=1e-5, atol=1e-5 * scale)
    np.testing.assert_allclose(_band_energy(amb_after.sh), _band_energy(amb_before.sh), rtol=1e-4, atol=1e-9 * scale**2)


def _match_rolled(before: list[dict], after: list[dict], step: float) -> None:
    """Every light of ``before`` has a counterpart in ``after`` with the same power and
    elevation and its azimuth turned by ``step`` degrees (JSON values: 7 significant digits)."""
    assert len(after) == len(before)
    unmatched = list(after)
    for light in before:
        same = [o for o in unmatched if np.allclose(o["irradiance"], light["irradiance"], rtol=1e-5)
                and abs(o["elevation_deg"] - light["elevation_deg"]) < 1e-4]
        assert same, f"no rotated counterpart for {light}"
        unmatched.remove(same[0])
        if abs(light["elevation_deg"]) < 89.99:  # azimuth is undefined at a pole
            turned = (same[0]["azimuth_deg"] - light["azimuth_deg"] - step + 180.0) % 360.0 - 180.0
            assert abs(turned) < 1e-3


@examples(12)
@given(kind=st.sampled_from(["random", "seam_light", "pole_light"]), h=st.sampled_from([16, 32]), seed=seeds,
       shift=st.integers(1, 63))
def test_rolling_columns_rotates_the_lights_json(kind, h, seed, shift):
    """The same property on the final lights.json (adaptive rig, effects), file to file."""
    w = 2 * h
    shift %= w
    image = hdr_image(kind, h, w, seed)
    before, _ = _detect_raw(image, ".exr", DetectParams())
    after, _ = _detect_raw(np.ascontiguousarray(np.roll(image, shift, axis=1)), ".exr", DetectParams())
    _match_rolled(before["lights"], after["lights"], 360.0 * shift / w)
    assert after["ambient"]["mean_luminance"] == pytest.approx(before["ambient"]["mean_luminance"], rel=1e-5)
    sh_a, sh_b = np.asarray(after["ambient"]["sh"]), np.asarray(before["ambient"]["sh"])
    # the adaptive rig's fit solves in float32 quadrature: a band holding 1e-3 of the energy
    # can move by 1 % of itself (kind=random, h=16, seed=205, shift=1), so each band is held
    # to 1e-3 of itself or 1e-5 of the whole SH energy
    bands_a, bands_b = _band_energy(sh_a), _band_energy(sh_b)
    np.testing.assert_allclose(bands_a, bands_b, rtol=1e-3, atol=1e-5 * float(np.sum(bands_b)) + 1e-9 * float(np.abs(sh_b).max()) ** 2)


_SEED_FILES: dict[str, bytes] = {}


def _seed_file(suffix: str) -> bytes:
    """A small valid file of each type, made once, for the corruption property."""
    if suffix not in _SEED_FILES:
        folder = Path(tempfile.mkdtemp(prefix="envlight-seed-"))
        raw = hdr_image("random", 16, 32, 1) if suffix in (".exr", ".hdr") else ldr_image("random", 16, 32, 1)
        if suffix == ".hdr":
            import cv2

            assert cv2.imwrite(str(folder / "s.hdr"), raw[:, :, ::-1])
        else:
            write_raw(folder / f"s{suffix}", raw)
        _SEED_FILES[suffix] = (folder / f"s{suffix}").read_bytes()
    return _SEED_FILES[suffix]


@examples(60)
@given(suffix=st.sampled_from([".jpg", ".png", ".tif", ".hdr", ".exr"]), op=st.sampled_from(["flip", "cut", "insert"]),
       where=st.floats(0.0, 1.0, exclude_max=True), data=st.binary(min_size=1, max_size=16))
def test_corrupted_files_fail_only_with_envlight_errors(suffix, op, where, data):
    """A corrupted file either still decodes to a finite, well-formed rig or raises one of
    envlight's documented errors (exit 1), never anything else (exit 4)."""
    blob = bytearray(_seed_file(suffix))
    at = int(where * len(blob))
    if op == "flip":
        blob[at : at + len(data)] = data[: len(blob) - at]
    elif op == "cut":
        blob = blob[:at]
    else:
        blob[at:at] = data
    folder = Path(tempfile.mkdtemp(prefix="envlight-fuzz-"))
    path = folder / f"fuzz{suffix}"
    path.write_bytes(bytes(blob))
    try:
        doc = detect_file(path, None, DetectJob(limits=InputLimits(allow_aspect=True))).document
    except EnvlightError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
        return
    check_document(doc)


# --------------------------------------------------------------------------- stage functions

finite_images = st.builds(
    lambda kind, h, seed: np.nan_to_num(hdr_image(kind, h, 2 * h, seed), nan=0.0, posinf=0.0, neginf=0.0).clip(0.0, None),
    st.sampled_from(HDR_KINDS), heights, seeds,
)


@SETTINGS
@given(image=finite_images, t=st.floats(0.01, 0.99), thesis=st.booleans())
def test_threshold_stages_finite_and_bounded(image, t, thesis):
    y = detect.luminance(image)
    assert y.shape == image.shape[:2] and np.isfinite(y).all() and (y >= 0).all()
    params = DetectParams.for_thesis() if thesis else DetectParams()
    g = detect.contrast(y * (255.0 if thesis else 1.0), params.alpha, params.beta, params.saturate)
    n = detect.normalise(g)
    assert np.isfinite(g).all() and np.isfinite(n).all()
    mask = detect.threshold(n, t)
    assert mask.dtype == bool and mask.shape == y.shape
    if n.max() > 0:
        assert mask[np.unravel_index(np.argmax(n), n.shape)]  # the maximum is always bright (t < 1)
    assert not detect.threshold(n, 1.0).any()  # strict '>': nothing exceeds the maximum itself


@SETTINGS
@given(h=st.integers(1, 12), wmul=st.sampled_from([1, 2, 3]), seed=seeds, density=st.floats(0.0, 0.6), shift=st.integers(0, 40))
def test_label_regions_cover_mask_and_ignore_the_seam_position(h, wmul, seed, density, shift):
    w = max(1, h * wmul)
    mask = _rng_mask(h, w, seed, density)
    labels, count = detect.label_regions(mask)
    assert labels.dtype == np.int32 and labels.shape == mask.shape
    assert ((labels > 0) == mask).all()
    assert set(np.unique(labels[mask]).tolist()) == set(range(1, count + 1))
    rolled_labels, rolled_count = detect.label_regions(np.roll(mask, shift % w, axis=1))
    assert rolled_count == count  # the seam is not a boundary
    for measure in ("solid_angle", "bbox"):
        sizes = detect.region_sizes(labels, count, measure=measure)
        assert sizes.shape == (count,) and np.all(sizes > 0) and np.all(sizes <= 1.0 + 1e-12)
        if measure == "solid_angle":
            assert sizes.sum() <= 1.0 + 1e-12


def _rng_mask(h: int, w: int, seed: int, density: float) -> np.ndarray:
    return np.random.default_rng(seed).random((h, w)) < density


@SETTINGS
@given(image=finite_images, seed=seeds, method=st.sampled_from(sorted(cct.METHODS)))
def test_light_properties_unit_directions_and_finite(image, seed, method):
    h, w = image.shape[:2]
    labels, count = detect.label_regions(_rng_mask(h, w, seed, 0.3))
    lights = detect.light_properties(image, detect.luminance(image), labels, count, cct_method=method)
    assert len(lights) == count
    for light in lights:
        assert np.linalg.norm(light.direction) == pytest.approx(1.0, abs=1e-9)
        values = [*light.direction, *light.color_rgb, *light.irradiance, *light.peak_radiance, light.azimuth_deg,
                  light.elevation_deg, light.solid_angle_sr, light.angular_radius_deg, light.intensity_thesis, *light.pixel]
        assert np.isfinite(values).all()
        assert (light.cct.kelvin is None) == (light.cct.reason is not None)


special = st.sampled_from([0.0, 1.0, -1.0, 1e-30, 1e30, 65504.0, np.inf, -np.inf, np.nan])
rgb_values = st.tuples(*(st.one_of(special, st.floats(-10, 1e6, allow_nan=False)) for _ in range(3)))


@examples(150)
@given(rgb=rgb_values, method=st.sampled_from(sorted(cct.METHODS)))
def test_cct_is_finite_or_none_with_a_reason(rgb, method):
    result = cct.correlated_colour_temperature(np.array(rgb), method=method)
    if result.kelvin is None:
        assert result.reason and result.duv is None
    else:
        assert math.isfinite(result.kelvin) and result.reason is None
        low, high = cct.OHNO_RANGE_K if method == "ohno2013" else cct.MCCAMY_RANGE_K
        assert low <= result.kelvin <= high
        if method == "ohno2013":
            assert abs(result.duv) <= cct.DUV_LIMIT


@SETTINGS
@given(image=finite_images, seed=seeds)
def test_ambient_sh_and_mean_finite(image, seed):
    weight = (np.random.default_rng(seed).random(image.shape[:2]) < 0.7).astype(np.float32)
    for w in (None, weight):
        sh = ambient.sh_project(image, w)
        assert sh.shape == (9, 3) and np.isfinite(sh).all()
    y = detect.luminance(image)
    for solid in (True, False):
        m = ambient.mean_luminance(y, solid_angle=solid)
        assert math.isfinite(m) and m >= 0.0
    normals = evaluate.fibonacci_normals(17)
    assert np.isfinite(ambient.sh_irradiance(sh, normals)).all()


@SETTINGS
@given(values=st.lists(st.one_of(special, st.floats(-2, 2)), min_size=1, max_size=40))
def test_transfer_functions_stay_in_range(values):
    v = np.array(values, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        linear = transfer.srgb_to_linear(v)
    finite = ~np.isnan(v)
    assert ((linear[finite] >= 0) & (linear[finite] <= 1)).all()
    encoded = transfer.linear_to_srgb(v)
    assert np.isfinite(encoded).all() and ((encoded >= 0) & (encoded <= 1)).all()
    inside = np.clip(np.nan_to_num(v), 0, 1)
    np.testing.assert_allclose(transfer.srgb_to_linear(transfer.linear_to_srgb(inside)), inside, atol=2e-6)
    codes = transfer.linear_to_srgb_8bit(v)  # the display table: within one code of the exact encoding
    assert codes.dtype == np.uint8 and codes.shape == v.shape
    exact = np.floor(encoded * np.float32(255.0) + np.float32(0.5))
    assert np.abs(codes.astype(np.float32) - exact).max() <= 1.0
    # the display curve: x = clip(exposure · L, 0, 1), codes of sRGB(2x / (1 + x)) (Reinhard ×2)
    x = np.clip(np.nan_to_num(v.astype(np.float64) * 3.0, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    toned = np.floor(transfer.linear_to_srgb(2.0 * x / (1.0 + x)) * np.float32(255.0) + np.float32(0.5))
    codes = transfer.linear_to_srgb_8bit(v, exposure=3.0, curve="reinhard2")
    assert codes.shape == v.shape and np.abs(codes.astype(np.float32) - toned).max() <= 1.0


def test_display_tone_curve_must_be_one_of_the_listed():
    with pytest.raises(ParameterError, match="curve"):
        transfer.linear_to_srgb_8bit(np.zeros(3), curve="filmic")


@SETTINGS
@given(h=st.integers(1, 64), azimuth=st.floats(-math.pi, math.pi), elevation=st.floats(-math.pi / 2, math.pi / 2),
       angle=st.floats(0.0, math.pi))
def test_cone_window_holds_every_pixel_of_the_cone(h, azimuth, elevation, angle):
    w = 2 * h
    direction = frame.azimuth_elevation_to_direction(azimuth, elevation)
    rows, cols = frame.cone_window(direction, angle, h, w)
    inside = frame.direction_grid(h, w, dtype=np.float64) @ direction >= math.cos(angle)
    window = np.zeros((h, w), dtype=bool)
    window[np.ix_(rows, cols)] = True
    assert not (inside & ~window).any()
    # cone_cosines: the same window, and the cosine to each of its pixel directions
    rows2, cols2, cosine = frame.cone_cosines(direction, angle, h, w)
    assert np.array_equal(rows2, rows) and np.array_equal(cols2, cols)
    np.testing.assert_allclose(cosine, (frame.direction_grid(h, w, dtype=np.float64) @ direction)[np.ix_(rows, cols)], atol=1e-12)


@SETTINGS
@given(h=st.integers(1, 40), w=st.integers(1, 80), u=st.floats(-0.5, 0.999), v=st.floats(0.0, 1.0))
def test_frame_pixel_direction_round_trip(h, w, u, v):
    uu, vv = u * w, v * (h - 0.5) if h > 1 else 0.0
    d = frame.pixel_to_direction(uu, vv, w, h)
    assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-12)
    u2, v2 = frame.direction_to_pixel(d, w, h)
    assert abs(((u2 - uu) + w / 2) % w - w / 2) < 1e-6 * max(1, w)
    assert v2 == pytest.approx(vv, abs=1e-6 * max(1, h))
    assert frame.row_solid_angles(h, w).sum() * w == pytest.approx(4 * np.pi, rel=1e-12)
    assert np.allclose(np.linalg.norm(frame.direction_grid(h, w, np.float64), axis=2), 1.0)


@SETTINGS
@given(image=finite_images, n=st.integers(1, 30))
def test_evaluate_functions_finite(image, n):
    normals = evaluate.fibonacci_normals(n)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    truth = evaluate.brute_force_irradiance(evaluate.downsample_truth(image, 16), normals)
    assert np.isfinite(truth).all() and (truth >= -1e-9 * max(1.0, float(np.abs(truth).max()))).all()
    rig = {"ambient": {"sh": ambient.sh_project(image).tolist()},
           "lights": [{"direction": [0.0, 1.0, 0.0], "irradiance": [1.0, 2.0, 3.0]}]}
    estimate = evaluate.rig_irradiance(rig, normals)
    assert np.isfinite(estimate).all()
    error = evaluate.relative_rmse(estimate, truth)
    assert math.isfinite(error) or (error == math.inf and not truth.any())


@examples(30)
@given(values=st.dictionaries(st.sampled_from(["alpha", "beta", "threshold", "grow", "size_k", "stop_ratio", "split_max"]),
                              st.one_of(special, st.floats(-5, 5)), max_size=3))
def test_bad_parameters_raise_parameter_error_only(values):
    try:
        DetectParams(**values)
    except ParameterError as exc:
        assert any(name in str(exc) for name in values)


def test_detect_rejects_a_wrong_shape_with_a_parameter_error():
    with pytest.raises(ParameterError):
        detect.detect(np.zeros((4, 8), np.float32))
    with pytest.raises(EnvlightError):
        detect.detect(np.zeros((4, 8, 4), np.float32))


@examples(40)
@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 2**31 - 1), st.floats(0.0, 1.0))
def test_nonzero_flat_is_flatnonzero(h, w, seed, density):
    """frame.nonzero_flat scans only the rows holding a nonzero value: the same indices in the
    same order as np.flatnonzero, for scattered rows, one band, or none."""
    from envlight.frame import nonzero_flat

    rng = np.random.default_rng(seed)
    labels = (rng.random((h, w)) < density * rng.random((h, 1))).astype(np.int32) * rng.integers(1, 5, (h, w))
    np.testing.assert_array_equal(nonzero_flat(labels), np.flatnonzero(labels))
