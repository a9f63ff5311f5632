"""Named regression tests, one per hard case of issue 5 (see docs/robustness.md).

Each pins what envlight does with the case, with reference values derived by hand where
there is one (the derivation is in the comment), so a change of behaviour is a visible
decision, not an accident.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hard_images import hdr_image, ldr_image, write_raw

from envlight import detect, io
from envlight.cct import THESIS_SENSOR_MATRIX, cct_ohno2013, cct_thesis
from envlight.cli import main
from envlight.detect import DetectParams
from envlight.errors import ImageShapeError
from envlight.frame import pixel_to_direction, row_solid_angles
from envlight.jobs import DetectJob, detect_file, detect_panorama
from envlight.limits import InputLimits

#: Y0 = 0.282095 integrated over the sphere: c0 of a constant radiance L is L·0.282095·4π.
C0_PER_UNIT_RADIANCE = 0.282095 * 4.0 * math.pi


def _doc(tmp_path, raw, suffix=".exr", **job):
    path = tmp_path / f"case{suffix}"
    write_raw(path, raw)
    return detect_file(path, tmp_path / "out" / path.stem, DetectJob(**job)).document


def _text(doc) -> str:
    return io.dumps_json(doc)  # raises on NaN/inf anywhere


def test_constant_image_max_equals_min(tmp_path):
    # Every pixel passes eq 4.4 (n = max), the region is the whole sphere, far over size_k
    # and split_max: no light, everything in the ambient.
    doc = _doc(tmp_path, np.full((16, 32, 3), 2.5, np.float32))
    assert doc["lights"] == []
    assert doc["ambient"]["mean_luminance"] == pytest.approx(2.5, rel=1e-6)
    sh = np.array(doc["ambient"]["sh"])
    np.testing.assert_allclose(sh[0], 2.5 * C0_PER_UNIT_RADIANCE, rtol=1e-5)
    # A constant has no higher harmonics; what remains is the midpoint-rule error of the
    # 16-row quadrature in elevation (O(1/H^2)), well under 1 % of c0.
    assert np.abs(sh[1:]).max() < 0.01 * sh[0].max()


def test_black_image_min_plus_max_zero(tmp_path):
    assert np.array_equal(detect.normalise(np.zeros((2, 4))), np.zeros((2, 4)))  # eq 4.3 undefined: unscaled
    symmetric = np.array([[-1.0, 0.5, 1.0]])
    assert np.array_equal(detect.normalise(symmetric), symmetric.astype(np.float32))
    doc = _doc(tmp_path, np.zeros((16, 32, 3), np.float32))
    assert doc["lights"] == [] and doc["ambient"]["mean_luminance"] == 0.0
    assert np.array(doc["ambient"]["sh"]).tolist() == [[0.0, 0.0, 0.0]] * 9


def test_white_ldr_image_all_clipped(tmp_path):
    doc = _doc(tmp_path, ldr_image("white", 16, 32), ".png")
    assert doc["lights"] == [] and doc["input"]["kind"] == "ldr"
    np.testing.assert_allclose(np.array(doc["ambient"]["sh"])[0], C0_PER_UNIT_RADIANCE, rtol=1e-5)  # code 255 = 1.0


def test_single_hot_pixel_is_one_light_with_its_exact_irradiance(tmp_path):
    image = np.zeros((16, 32, 3), np.float32)
    image[5, 9] = (1000.0, 500.0, 250.0)
    doc = _doc(tmp_path, image)
    assert len(doc["lights"]) == 1
    light = doc["lights"][0]
    omega = row_solid_angles(16, 32)[5]  # the pixel's exact solid angle
    np.testing.assert_allclose(light["irradiance"], np.array([1000.0, 500.0, 250.0]) * omega, rtol=1e-6)
    np.testing.assert_allclose(light["direction"], pixel_to_direction(9, 5, 32, 16), atol=1e-6)
    assert light["pixel"] == [9.0, 5.0] and light["intensity_thesis"] == 1.0


@pytest.mark.parametrize("shape", [(1, 1), (1, 2), (3, 7)])
def test_tiny_images(tmp_path, shape):
    h, w = shape
    raw = hdr_image("random", h, w, seed=5)
    path = tmp_path / "tiny.exr"
    write_raw(path, raw)
    if w != 2 * h:
        with pytest.raises(ImageShapeError, match="2:1"):
            io.read_panorama(path)
    doc = detect_file(path, tmp_path / "out" / path.stem, DetectJob(limits=InputLimits(allow_aspect=True))).document
    _text(doc)
    assert (doc["input"]["width"], doc["input"]["height"]) == (w, h)
    for light in doc["lights"]:
        assert np.linalg.norm(light["direction"]) == pytest.approx(1.0, abs=1e-6)


def test_huge_dynamic_range_1e_minus8_to_1e8(tmp_path):
    image = (10.0 ** np.random.default_rng(1).uniform(-8.0, 4.0, (32, 64, 3))).astype(np.float32)
    image[10, 20] = 1e8
    doc = _doc(tmp_path, image)
    _text(doc)
    brightest = max(doc["lights"], key=lambda light: light["peak_radiance"][1])
    assert brightest["peak_radiance"] == [1e8, 1e8, 1e8]
    measured = brightest.get("irradiance_measured", brightest["irradiance"])  # before the adaptive rig's fit
    assert measured[0] >= 1e8 * row_solid_angles(32, 64)[10] * (1 - 1e-6)
    assert all(math.isfinite(c) and c > 0 for c in brightest["irradiance"])


def test_nan_inf_negative_pixels_zeroed_and_counted(tmp_path):
    image = np.full((8, 16, 3), 0.5, np.float32)
    image[0, 0] = np.nan
    image[1, 1, 2] = np.inf
    image[2, 2, 0] = -np.inf
    image[3, 3] = (-0.1, 0.2, 0.2)
    image[4, 4, 1] = -5.0
    doc = _doc(tmp_path, image)
    assert doc["input"]["nonfinite_pixels"] == 3 and doc["input"]["negative_pixels"] == 2
    _text(doc)
    pano = io.read_panorama(tmp_path / "case.exr")
    assert np.isfinite(pano.pixels).all() and pano.pixels.min() == 0.0
    assert pano.pixels[0, 0].tolist() == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(pano.pixels[3, 3], [0.0, 0.2, 0.2])  # only the negative channel is clipped


def test_float16_overflow_in_half_exr(tmp_path):
    half = np.full((8, 16, 3), 1.0, np.float16)
    with np.errstate(over="ignore"):
        half[2, 3] = np.float16(70000.0)  # > 65504: rounds to +inf in half
    assert np.isinf(half[2, 3]).all()
    doc = _doc(tmp_path, half)
    assert doc["input"]["nonfinite_pixels"] == 1
    _text(doc)


def test_float32_values_beyond_the_ceiling_are_non_finite(tmp_path):
    # 3e38 is finite float32, but a row sum (SH projection) or eq 4.2 on the 0-255 scale
    # overflows to inf: such samples are treated like inf (io.FLOAT_CEILING = 1e30).
    image = np.full((8, 16, 3), 0.25, np.float32)
    image[1:3] = 3e38
    for params in (DetectParams(), DetectParams.for_thesis()):
        doc = _doc(tmp_path, image, params=params)  # filterwarnings=error: no overflow warning either
        assert doc["input"]["nonfinite_pixels"] == 32
        _text(doc)


def test_16bit_grey_and_rgba_inputs_decode_to_rgb(tmp_path):
    grey = ldr_image("random", 8, 16, seed=2, bits=16, channels=1)
    rgba = ldr_image("random", 8, 16, seed=2, channels=4)
    rgba[..., 3] = 0  # fully transparent: alpha is dropped, colour kept
    write_raw(tmp_path / "g.png", grey)
    write_raw(tmp_path / "a.png", rgba)
    g = io.read_panorama(tmp_path / "g.png")
    a = io.read_panorama(tmp_path / "a.png")
    assert g.bit_depth == 16 and g.pixels.shape == (8, 16, 3)
    assert np.array_equal(g.pixels[..., 0], g.pixels[..., 2])
    assert a.pixels.shape == (8, 16, 3) and a.pixels.max() > 0.0
    # IEC 61966-2-1: code 65535 -> 1.0 exactly, code 0 -> 0.
    white = np.full((8, 16), 65535, np.uint16)
    write_raw(tmp_path / "w.png", white)
    assert io.read_panorama(tmp_path / "w.png").pixels.min() == 1.0


def test_light_straddling_the_seam_is_one_light(tmp_path):
    image = np.full((32, 64, 3), 0.1, np.float32)
    image[15:17, :1] = 500.0  # 2 x 2 pixels = 0.3 % of the sphere, under size_k
    image[15:17, -1:] = 500.0
    doc = _doc(tmp_path, image)
    assert len(doc["lights"]) == 1
    light = doc["lights"][0]
    assert abs(abs(light["azimuth_deg"]) - 180.0) < 1e-3  # centred on the seam
    assert light["elevation_deg"] == pytest.approx(0.0, abs=1e-4)


def test_lights_at_the_poles(tmp_path):
    image = np.full((64, 128, 3), 0.1, np.float32)
    image[0] = 800.0  # a ring of the whole top row: the zenith
    image[-1, 10:40] = 700.0  # part of the bottom row, near the nadir
    doc = _doc(tmp_path, image, rig="full")  # detection itself (adaptive folds the nadir light as the zenith's floor reflection)
    _text(doc)
    adaptive = _doc(tmp_path, image)
    assert [light["elevation_deg"] for light in adaptive["lights"]] == [max(light["elevation_deg"] for light in doc["lights"])]
    assert adaptive["effects"]["suppressed_reflections"]
    elevations = sorted(light["elevation_deg"] for light in doc["lights"])
    assert len(elevations) == 2 and elevations[0] < -88.0 and elevations[1] > 89.9
    zenith = max(doc["lights"], key=lambda light: light["elevation_deg"])
    # The ring's exact solid angle is that of the top row: W · Ω_row0.
    assert zenith["solid_angle_sr"] == pytest.approx(128 * row_solid_angles(64, 128)[0], rel=1e-6)
    assert zenith["irradiance"][0] == pytest.approx(800.0 * zenith["solid_angle_sr"], rel=1e-6)


def test_split_tiles_turn_with_the_panorama():
    # Regression: the size_k split grid was anchored at column 0, so rolling the image
    # changed the tiling (and the light count). It is now centred on the region's azimuth.
    image = hdr_image("random", 16, 32, seed=7) * np.float32(0.01)
    image[6:9, 4:10] = (300.0 + np.arange(6, dtype=np.float32))[None, :, None]  # 5 % of the sphere: split
    results = []
    for shift in (0, 5, 17):
        rolled = np.ascontiguousarray(np.roll(image, shift, axis=1))
        pano = io.Panorama.from_array(rolled, path="x.exr")
        _, result, _ = detect_panorama(pano, DetectJob(limits=InputLimits(allow_aspect=True)))
        results.append(sorted(round(light.irradiance_luminance, 6) for light in result.lights))
    assert len(results[0]) > 1  # the region was split into tiles
    assert results[0] == results[1] == results[2]


def test_region_sizes_with_an_empty_label():
    # Regression: bbox sizes indexed an empty region (a label dropped as unseeded).
    labels = np.zeros((4, 8), np.int32)
    labels[1, 2] = 2
    sizes = detect.region_sizes(labels, 2, measure="bbox")
    assert sizes.tolist() == [0.0, 1 / 32]


def test_thesis_cct_reference_values_and_undefined_cases():
    # Eq 4.7 on (1, 1, 1): XYZ = the row sums of the sensor matrix = (0.45001, 0.52180, 0.65203);
    # x = 0.277127, y = 0.321337; eq 4.8: n = (x - 0.3320)/(0.1858 - y) = 0.404835,
    # CCT = 449 n^3 + 3525 n^2 + 6823.3 n + 5520.33 = 8890.35 K (by hand; not 6504 K: the
    # matrix is a colour sensor's, not sRGB's).
    assert cct_thesis(np.ones(3)).kelvin == pytest.approx(8890.35, abs=0.05)
    red = cct_thesis(np.array([1.0, 0.0, 0.0]))
    assert red.kelvin is None and "outside" in red.reason
    # y = 0.1858 exactly: eq 4.8's denominator is zero.
    on_pole = np.linalg.solve(THESIS_SENSOR_MATRIX, np.array([0.4, 0.1858, 0.4142]))
    assert cct_thesis(on_pole).reason == "McCamy denominator 0.1858 - y is zero in eq 4.8"
    # X + Y + Z = 0: rgb orthogonal to the column sums of the matrix.
    null = np.cross(THESIS_SENSOR_MATRIX.sum(axis=0), [0.0, 0.0, 1.0])
    assert cct_thesis(np.abs(null) * np.sign(null[0])).reason == "X + Y + Z is zero in eq 4.7"
    for bad in ([0.0, 0.0, 0.0], [np.nan, 1.0, 1.0], [np.inf, 1.0, 1.0]):
        assert cct_thesis(np.array(bad)).kelvin is None and cct_ohno2013(np.array(bad)).kelvin is None


def test_ohno_cct_reference_and_out_of_gamut():
    # Linear sRGB white is D65, whose CCT is 6504 K (CIE 15:2004, Table T.1: 6504 K).
    assert cct_ohno2013(np.ones(3)).kelvin == pytest.approx(6504.0, abs=2.0)
    assert "negative XYZ" in cct_ohno2013(np.array([1.0, -1.0, 0.0])).reason
    assert "Planckian" in cct_ohno2013(np.array([0.0, 1.0, 0.0])).reason


def test_thesis_mode_json_has_cct_reason_when_undefined(tmp_path):
    image = np.full((16, 32, 3), 0.05, np.float32)
    image[6:8, 6:8] = (40.0, 0.0, 0.0)  # a pure red lamp: eq 4.8 gives no valid temperature
    doc = _doc(tmp_path, image, params=DetectParams(cct_method="thesis"))
    lamp = doc["lights"][0]
    assert lamp["cct_kelvin"] is None and lamp["duv"] is None and "outside" in lamp["cct_reason"]
    _text(doc)


def test_jpeg_structure_check():
    import cv2

    ok, jpeg = cv2.imencode(".jpg", ldr_image("random", 32, 64)[:, :, ::-1])
    data = jpeg.tobytes()
    complete = np.frombuffer(data, np.uint8)
    assert io.decode._jpeg_complete(complete)
    assert io.decode._jpeg_complete(np.frombuffer(data + b"motion-photo trailer \xff\xd8\x00", np.uint8))  # bytes after EOI
    assert not io.decode._jpeg_complete(np.frombuffer(data[:-2], np.uint8))
    ok, thumb = cv2.imencode(".jpg", ldr_image("random", 8, 16)[:, :, ::-1])
    app1 = b"\xff\xe1" + (len(thumb.tobytes()) + 8).to_bytes(2, "big") + b"Exif\x00\x00" + thumb.tobytes()
    with_thumb = data[:2] + app1 + data[2:]
    assert io.decode._jpeg_complete(np.frombuffer(with_thumb, np.uint8))
    assert not io.decode._jpeg_complete(np.frombuffer(with_thumb[: len(app1) + 200], np.uint8))  # thumbnail EOI only


def test_exit_code_is_not_swallowed(tmp_path, capsys):
    # Regression: click's standalone_mode=False *returns* a command's exit code; main()
    # used to ignore it and exit 0 after a failed input.
    with pytest.raises(SystemExit) as exit_info:
        main(["detect", str(tmp_path / "missing.jpg"), "-o", str(tmp_path / "out")])
    assert exit_info.value.code == 1
    assert capsys.readouterr().err.count("\n") == 1


def test_inputs_sharing_a_stem_get_their_own_folders(tmp_path, capsys):
    write_raw(tmp_path / "pano.exr", hdr_image("random", 8, 16, seed=1))
    write_raw(tmp_path / "pano.png", ldr_image("random", 8, 16, seed=2))
    (tmp_path / "sub").mkdir()
    write_raw(tmp_path / "sub" / "pano.exr", hdr_image("random", 8, 16, seed=3))
    args = ["-q", "detect", str(tmp_path / "pano.exr"), str(tmp_path / "pano.png"), str(tmp_path / "sub" / "pano.exr"),
            str(tmp_path / "pano.exr"), "-o", str(tmp_path / "out")]
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 0, capsys.readouterr().err
    sources = {}
    for lights in (tmp_path / "out").rglob("lights.json"):
        sources[lights.parent.name] = json.loads(lights.read_text())["input"]["path"]
    assert len(sources) == 3 and len(set(sources.values())) == 3
    assert sources["pano"] == str(tmp_path / "pano.exr")


def test_json_stdout_stays_clean_when_a_decoder_complains(tmp_path, capsys):
    write_raw(tmp_path / "good.exr", hdr_image("random", 8, 16, seed=1))
    write_raw(tmp_path / "cut.exr", hdr_image("random", 16, 32, seed=1))
    data = (tmp_path / "cut.exr").read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[: len(data) * 3 // 4])  # OpenEXR prints a warning on stdout
    with pytest.raises(SystemExit):
        main(["-q", "detect", str(tmp_path / "cut.exr"), str(tmp_path / "good.exr"), "-o", str(tmp_path / "o"), "--json", "-"])
    out = capsys.readouterr().out
    assert [json.loads(line)["input"]["path"] for line in out.splitlines()] == [str(tmp_path / "good.exr")]


def test_float_tiff_is_read_as_hdr(tmp_path):
    # Pillow cannot open a float32 RGB TIFF; its size now comes from the TIFF header itself.
    import cv2

    image = hdr_image("random", 16, 32, seed=4)
    cv2.imwrite(str(tmp_path / "f.tif"), image[:, :, ::-1])
    assert io.read_image_size(tmp_path / "f.tif") == (32, 16)
    pano = io.read_panorama(tmp_path / "f.tif")
    assert pano.kind == "hdr"
    np.testing.assert_allclose(pano.pixels, image, rtol=1e-6)


def test_exr_with_subsampled_channels_is_a_clear_error(tmp_path, monkeypatch):
    import OpenEXR

    path = tmp_path / "sub.exr"
    io.write_exr(path, np.ones((8, 16, 3), np.float32))

    class Channel:
        def __init__(self, sampling):
            self.xSampling = self.ySampling = sampling
            self.type = "FLOAT"

    class FakeInputFile:  # what OpenEXR reports for a file with 2x2-subsampled chroma planes
        def __init__(self, *args, **kwargs):
            pass

        closed = False

        def header(self):
            return {"channels": {"R": Channel(1), "G": Channel(2), "B": Channel(1)}}

        def close(self):
            FakeInputFile.closed = True

    monkeypatch.setattr(OpenEXR, "InputFile", FakeInputFile)
    with pytest.raises(ImageShapeError, match="subsampled"):
        io.read_panorama(path)
    assert FakeInputFile.closed  # the reader closes the file on its error path too


def test_header_fallback_parsers(tmp_path):
    # Used when Pillow refuses a file, so that --max-pixels can still refuse a bomb by name.
    import cv2

    image = ldr_image("random", 8, 16)
    for suffix, parse in ((".jpg", io.headers._jpeg_header_size), (".png", io.headers._png_header_size), (".tif", io.headers._tiff_header_size)):
        path = tmp_path / f"x{suffix}"
        cv2.imwrite(str(path), image)
        assert parse(path) == (16, 8), suffix
        (tmp_path / f"t{suffix}").write_bytes(b"plain text, not an image")
        assert parse(tmp_path / f"t{suffix}") is None


def test_scanning_a_folder_skips_envlight_own_output(tmp_path, capsys):
    # `envlight detect FOLDER --recursive -o FOLDER/out` twice: the second run must not take
    # the first run's mask.png/overlay.jpg (2:1 images!) as panoramas.
    write_raw(tmp_path / "pano.exr", hdr_image("seam_light", 8, 16, seed=2))
    for _ in range(2):
        with pytest.raises(SystemExit) as exit_info:
            main(["-q", "detect", str(tmp_path), "--recursive", "-o", str(tmp_path / "out")])
        assert exit_info.value.code == 0, capsys.readouterr().err
    assert [p.parent.name for p in (tmp_path / "out").rglob("lights.json")] == ["pano"]
