"""envlight.hdr: bracket merging, the thesis pseudo-HDR, stability, the CLI (issue 4)."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from envlight import align, hdr, io
from envlight.errors import ImageShapeError, ParameterError
from tests.clitools import run_cli as _run

LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
COMBOS = [(m, r) for m in sorted(hdr.METHODS) for r in hdr.RESPONSES]


def _ramp_scene(h: int = 32, w: int = 64) -> np.ndarray:
    """A smooth 2:1 radiance map spanning 1e-3 … 1e2 (5 decades), grey-ish with colour."""
    u = np.linspace(0.0, 1.0, w, dtype=np.float32)[None, :, None]
    v = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None, None]
    tint = np.array([1.0, 0.8, 0.6], dtype=np.float32)
    return (10.0 ** (-3.0 + 5.0 * u) * (0.6 + 0.4 * v) * tint).astype(np.float32)


def _luma(x: np.ndarray) -> np.ndarray:
    return x @ LUMA


# --------------------------------------------------------------------------- responses, weights, schedule


def test_srgb_response_reference_values():
    r = hdr.srgb_response()
    assert r.shape == (256, 3)
    assert r[0, 0] == 0.0 and r[255, 0] == pytest.approx(1.0, rel=1e-12)
    # IEC 61966-2-1: ((128/255 + 0.055) / 1.055) ** 2.4 = 0.2158605 (hand-computed)
    assert r[128, 1] == pytest.approx(0.2158605, rel=1e-6)
    assert r[10, 2] == pytest.approx(10 / 255 / 12.92, rel=1e-12)
    assert np.all(np.diff(r[:, 0]) > 0)


def test_hat_weights_zero_at_both_ends():
    w = hdr.hat_weights(250)
    assert w[0] == 0.0 and w[250] == 0.0 and w[255] == 0.0
    assert w.argmax() == 125 and w[100] == 100.0 and w[200] == 50.0
    full = hdr.hat_weights(255)
    np.testing.assert_array_equal(full[:128], np.arange(128))


def test_exposure_schedule_documented_defaults():
    schedule = hdr.exposure_schedule()
    assert [e.ev for e in schedule] == [-4.0, -2.0, 0.0, 2.0, 4.0]
    for e in schedule:
        assert e.beta == 0.0
        assert e.alpha == pytest.approx(2.0 ** (e.ev / 2.2), rel=1e-12)
        assert e.time == pytest.approx(2.0**e.ev, rel=1e-12)
    assert [round(e.alpha, 3) for e in schedule] == [0.284, 0.533, 1.0, 1.878, 3.526]
    assert [e.ev for e in hdr.exposure_schedule(hdr.PseudoHDRParams(exposures=1))] == [0.0]


def test_synthetic_exposures_are_eq_4_2_saturated():
    codes = np.array([[[0, 100, 255], [50, 200, 128]]], dtype=np.uint8)
    schedule = hdr.exposure_schedule(hdr.PseudoHDRParams(exposures=3, stops=2.2))  # α = 1/2, 1, 2
    low, mid, high = hdr.synthetic_exposures(codes, schedule)
    np.testing.assert_array_equal(mid, codes)
    np.testing.assert_array_equal(low, np.array([[[0, 50, 128], [25, 100, 64]]], dtype=np.uint8))  # round(z/2), half to even
    np.testing.assert_array_equal(high, np.array([[[0, 200, 255], [100, 255, 255]]], dtype=np.uint8))


@pytest.mark.parametrize("bad", [dict(exposures=0), dict(exposures=16), dict(stops=0.0), dict(stops=9.0), dict(gamma=0.5),
                                 dict(response="linear"), dict(method="robertson"), dict(saturation=100)])
def test_pseudo_params_are_validated(bad):
    with pytest.raises(ParameterError):
        hdr.PseudoHDRParams(**bad)


def test_unknown_method_lists_the_valid_ones():
    with pytest.raises(ParameterError, match="'debevec', 'opencv'"):
        hdr.MergeParams(method="mertens")


# --------------------------------------------------------------------------- times and frames


def test_exposure_times_validation():
    np.testing.assert_array_equal(hdr.exposure_times([1 / 100, 0.5], 2), [0.01, 0.5])
    for bad in ([0.0, 1.0], [-1.0, 1.0], [math.nan, 1.0], [math.inf, 1.0]):
        with pytest.raises(ParameterError, match="frame 1"):
            hdr.exposure_times(bad, 2)
    with pytest.raises(ParameterError, match="1 value"):
        hdr.exposure_times([1.0], 2)
    np.testing.assert_allclose(hdr.ev_times([-2, 0, 3]), [0.25, 1.0, 8.0])
    with pytest.raises(ParameterError):
        hdr.ev_times([math.nan])


def test_frames_must_share_size_and_be_8bit():
    a = np.zeros((8, 16, 3), np.uint8)
    with pytest.raises(ImageShapeError, match="frame 2 is 8x4 but frame 1 is 16x8"):
        hdr.merge_bracket([a, np.zeros((4, 8, 3), np.uint8)], [1, 2])
    with pytest.raises(ParameterError, match="uint8"):
        hdr.merge_bracket([a.astype(np.uint16)], [1])
    with pytest.raises(ParameterError, match="no frames"):
        hdr.merge_bracket([], [])


# --------------------------------------------------------------------------- merging


@pytest.mark.parametrize("method,response", COMBOS)
def test_noise_free_bracket_recovers_radiance(method, response):
    scene = _ramp_scene()
    frames, times = hdr.simulate_bracket(scene, [-8, -6, -4, -2, 0, 2], scale=0.5)
    result = hdr.merge_bracket(frames, times, hdr.MergeParams(method=method, response=response))
    assert result.radiance.dtype == np.float32 and np.isfinite(result.radiance).all()
    rel = np.abs(_luma(result.radiance) - _luma(scene * 0.5)) / _luma(scene * 0.5)
    # 8-bit quantisation only: the sRGB merge is within 1 %; a calibrated curve within 10 %.
    assert np.median(rel) < (0.01 if response == "srgb" else 0.10)
    assert not result.clipped.any()


def test_scaling_all_times_scales_radiance():
    frames, times = hdr.simulate_bracket(_ramp_scene(), [-4, 0, 4], scale=0.3)
    one = hdr.merge_bracket(frames, times).radiance
    tenth = hdr.merge_bracket(frames, times * 10.0).radiance
    np.testing.assert_allclose(tenth * 10.0, one, rtol=1e-4)


@settings(max_examples=15, deadline=None)
@given(st.permutations(range(4)))
def test_frame_order_does_not_matter(order):
    frames, times = hdr.simulate_bracket(_ramp_scene(8, 16), [-6, -2, 0, 2], scale=1.0)
    reference = hdr.merge_bracket(frames, times).radiance
    shuffled = hdr.merge_bracket([frames[i] for i in order], [times[i] for i in order]).radiance
    np.testing.assert_allclose(shuffled, reference, rtol=1e-5)


def _stability_cases():
    black = np.zeros((8, 16, 3), np.uint8)
    white = np.full((8, 16, 3), 255, np.uint8)
    rng = np.random.default_rng(4)
    noise = rng.integers(0, 256, (8, 16, 3), dtype=np.uint8)
    return {
        "all black": ([black, black], [0.01, 0.1]),
        "all white": ([white, white], [0.01, 0.1]),
        "single frame": ([noise], [1 / 60]),
        "single black": ([black], [1.0]),
        "single white": ([white], [0.5]),
        "duplicate times": ([noise, noise, noise], [0.1, 0.1, 0.1]),
        "black short, white long": ([black, white], [0.001, 1.0]),
        "white short, black long": ([white, black], [0.001, 1.0]),
        "noise": ([noise, rng.integers(0, 256, (8, 16, 3), dtype=np.uint8)], [1e-7, 1e4]),  # the physical extremes
    }


@pytest.mark.parametrize("case", list(_stability_cases()))
@pytest.mark.parametrize("method,response", COMBOS)
def test_no_nan_or_inf_on_hard_brackets(case, method, response):
    frames, times = _stability_cases()[case]
    result = hdr.merge_bracket(frames, times, hdr.MergeParams(method=method, response=response))
    assert np.isfinite(result.radiance).all() and (result.radiance >= 0).all()
    assert np.isfinite(result.response).all() and (result.response > 0)[1:].all()
    assert all(math.isfinite(v) for v in result.clipped_value)
    json.dumps(result.summary(), allow_nan=False)


@pytest.mark.parametrize("method", sorted(hdr.METHODS))
def test_clipped_in_every_frame_gets_saturated_over_shortest(method):
    frames, times = hdr.simulate_bracket(_ramp_scene(), [-2, 0, 2], scale=0.005)
    assert not (frames[0] >= 250).any()  # nothing else is clipped in the shortest frame
    for f in frames:
        f[3:5, 10:12] = 255  # a light clipped in every frame
    result = hdr.merge_bracket(frames, times, hdr.MergeParams(method=method))
    np.testing.assert_allclose(result.radiance[3:5, 10:12], 1.0 / 0.25, rtol=1e-6)  # R(255)/Δt_min, Δt_min = 2^-2
    assert result.clipped[3:5, 10:12].all() and result.clipped.sum() == 4
    assert result.clipped_value == pytest.approx((4.0, 4.0, 4.0))


def test_all_white_and_all_black_values():
    white = np.full((4, 8, 3), 255, np.uint8)
    black = np.zeros((4, 8, 3), np.uint8)
    w = hdr.merge_bracket([white, white], [0.01, 0.1])
    assert w.clipped.all() and np.allclose(w.radiance, 100.0)
    b = hdr.merge_bracket([black, black], [0.01, 0.1])
    assert b.underexposed.all() and not b.clipped.any() and (b.radiance == 0).all()


def test_saturated_pixel_is_not_trusted_in_longer_frames():
    # JPEG ringing: a pixel saturated at 1/100 s reads 240 at 1/10 s. Only the short frame counts.
    short = np.full((2, 4, 3), 128, np.uint8)
    short[0, 0] = (255, 200, 90)  # one channel saturated: the whole pixel is clipped here
    long = np.full((2, 4, 3), 200, np.uint8)
    long[0, 0] = 240
    result = hdr.merge_bracket([short, long], [0.01, 0.1])
    assert result.clipped[0, 0] and not result.clipped[1, 1]
    r = hdr.srgb_response()[:, 0]
    np.testing.assert_allclose(result.radiance[0, 0], [r[255] / 0.01, r[200] / 0.01, r[90] / 0.01], rtol=1e-5)


def test_opencv_nonfinite_output_is_replaced_and_counted(monkeypatch):
    frames, times = hdr.simulate_bracket(_ramp_scene(8, 16), [-2, 0], scale=1.0)

    class Broken:
        def process(self, images, t, response):
            out = np.ones(images[0].shape, np.float32)
            out[0, 0, 0], out[1, 1, 1], out[2, 2, 2] = np.nan, np.inf, -np.inf
            return out

    monkeypatch.setattr(cv2, "createMergeDebevec", lambda: Broken())
    result = hdr.merge_bracket(frames, times, hdr.MergeParams(method="opencv"))
    assert result.replaced_nonfinite == 3
    assert np.isfinite(result.radiance).all() and (result.radiance >= 0).all()


def test_calibration_close_to_srgb_and_degenerate_fallback():
    scene = _ramp_scene(64, 128)
    frames, times = hdr.simulate_bracket(scene, [-6, -4, -2, 0, 2, 4], scale=1.0)
    response, note = hdr.calibrate_response(frames, times)
    assert note is None
    srgb = hdr.srgb_response()
    assert response[128, 0] == pytest.approx(srgb[128, 0], rel=1e-9)  # anchored at code 128
    ratio = response[40:220] / srgb[40:220]
    assert np.all(np.abs(ratio - 1.0) < 0.15)
    flat = [np.full((16, 32, 3), 128, np.uint8)] * 3
    response, note = hdr.calibrate_response(flat, np.array([0.01, 0.1, 1.0]))
    assert note is not None and "sRGB" in note
    np.testing.assert_array_equal(response, srgb)
    result = hdr.merge_bracket(flat, [0.01, 0.1, 1.0], hdr.MergeParams(response="calibrate"))
    assert result.response_kind == "srgb" and result.notes


@pytest.mark.corpus
def test_shift_frame_wraps_azimuth_and_align_recovers_shift(corpus):
    scene = cv2.resize(corpus["forest"], (256, 128), interpolation=cv2.INTER_AREA)
    frames, times = hdr.simulate_bracket(scene, [-2, 0, 2], scale=hdr.mid_grey_scale(scene))
    moved = align.shift_frame(frames[2], 5, 3)
    np.testing.assert_array_equal(moved[10, 5:], frames[2][7, :-5])
    np.testing.assert_array_equal(moved[10, :5], frames[2][7, -5:])  # columns wrap
    np.testing.assert_array_equal(moved[:3], np.repeat(frames[2][:1], 3, axis=0))  # rows repeat the edge
    aligned, shifts = align.align_frames([frames[0], frames[1], moved], times)
    assert shifts == [(0, 0), (0, 0), (-5, -3)]
    np.testing.assert_array_equal(aligned[2][3:-3], frames[2][3:-3])
    early = align.shift_frame(frames[0], -7, 2)  # the shortest exposure, aligned through its neighbour
    assert align.align_frames([early, frames[1], frames[2]], times)[1] == [(7, -2), (0, 0), (0, 0)]
    merged = hdr.merge_bracket([early, frames[1], moved], times, hdr.MergeParams(align=True))
    assert merged.shifts == ((7, -2), (0, 0), (-5, -3))


# --------------------------------------------------------------------------- pseudo-HDR


@pytest.mark.parametrize("method,response", COMBOS)
def test_pseudo_hdr_recovers_nothing_above_the_clip(method, response):
    scene = _ramp_scene()
    frames, _ = hdr.simulate_bracket(scene, [0], scale=0.1)
    codes = frames[0]
    result = hdr.pseudo_hdr(codes, hdr.PseudoHDRParams(method=method, response=response))
    assert np.isfinite(result.radiance).all() and (result.radiance >= 0).all()
    np.testing.assert_array_equal(result.clipped, (codes >= 250).any(axis=2))
    assert result.clipped.any()
    linear = hdr.srgb_response()[:, 0][codes].astype(np.float32)
    mid = (codes > 30) & (codes < 220)
    ratio = result.radiance[mid] / linear[mid]
    assert np.median(ratio) == pytest.approx(1.0, abs=0.15)  # ≈ the LDR image decoded
    # the clipped pixels stay at about the clip level: no dynamic range is invented
    assert result.radiance[result.clipped].max() < 1.3 * result.radiance[~result.clipped].max()
    assert result.mode == "pseudo" and len(result.schedule) == 5


def test_pseudo_hdr_panorama_keeps_hdr_and_replaces_ldr():
    from envlight.transfer import srgb_decode_table

    codes = np.random.default_rng(1).integers(0, 256, (16, 32, 3), dtype=np.uint8)
    pixels = srgb_decode_table(8)[codes]
    ldr = io.Panorama.from_array(pixels, kind="ldr", path="x.png")
    np.testing.assert_array_equal(hdr.panorama_codes(ldr), codes)  # exact re-encoding of 8-bit input
    out = hdr.pseudo_hdr_panorama(ldr)
    assert out.clip_level is None and out.kind == "ldr" and out.pixels.shape == pixels.shape
    assert np.isfinite(out.pixels).all() and not np.array_equal(out.pixels, pixels)
    hdr_pano = io.Panorama.from_array(pixels, path="x.exr")
    assert hdr.pseudo_hdr_panorama(hdr_pano) is hdr_pano


# --------------------------------------------------------------------------- io


def test_read_ldr_frame_and_exposure_time(tmp_path):
    from PIL import Image
    from PIL.TiffImagePlugin import IFDRational

    codes = np.random.default_rng(2).integers(0, 256, (8, 16, 3), dtype=np.uint8)
    Image.fromarray(codes).save(tmp_path / "a.png")
    np.testing.assert_array_equal(io.read_ldr_frame(tmp_path / "a.png"), codes)
    assert io.read_exposure_time(tmp_path / "a.png") is None
    exif = Image.Exif()
    exif.get_ifd(0x8769)[0x829A] = IFDRational(1, 250)
    Image.fromarray(codes).save(tmp_path / "b.jpg", exif=exif)
    assert io.read_exposure_time(tmp_path / "b.jpg") == pytest.approx(0.004)
    cv2.imwrite(str(tmp_path / "c.png"), (codes.astype(np.uint16) * 257))
    with pytest.raises(ImageShapeError, match="16-bit"):
        io.read_ldr_frame(tmp_path / "c.png")
    io.write_exr(tmp_path / "d.exr", codes.astype(np.float32))
    with pytest.raises(ImageShapeError, match="HDR"):
        io.read_ldr_frame(tmp_path / "d.exr")


# --------------------------------------------------------------------------- CLI


@pytest.fixture()
def bracket_files(tmp_path):
    from PIL import Image
    from PIL.TiffImagePlugin import IFDRational

    frames, times = hdr.simulate_bracket(_ramp_scene(), [-4, -2, 0], scale=0.5, jpeg_quality=95)
    paths = []
    for i, (frame, t) in enumerate(zip(frames, times)):
        exif = Image.Exif()
        exif.get_ifd(0x8769)[0x829A] = IFDRational(int(round(t * 10000)), 10000)
        path = tmp_path / f"f{i}.jpg"
        Image.fromarray(frame).save(path, quality=95, exif=exif)
        paths.append(str(path))
    return paths


def test_cli_bracket_with_exif_times(tmp_path, bracket_files, capsys):
    out = tmp_path / "out" / "merged.exr"
    code, stdout, err = _run(["hdr", *bracket_files, "-o", str(out), "--json", "-"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["times_source"] == "EXIF ExposureTime" and summary["exposure_times_s"] == [0.0625, 0.25, 1.0]
    attributes = io.read_exr_attributes(out)
    assert "relative to exposure time 1 s" in attributes["envlight:units"]
    assert attributes["envlight:exposure_times_s"] == "0.0625,0.25,1"
    merged = io.read_panorama(out).pixels
    assert np.isfinite(merged).all()
    truth = _ramp_scene() * 0.5
    assert np.median(np.abs(_luma(merged) - _luma(truth)) / _luma(truth)) < 0.05
    mask = cv2.imread(str(tmp_path / "out" / "merged_clipped.png"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == merged.shape[:2] and set(np.unique(mask)) <= {0, 255}


def test_cli_explicit_times_and_ev_agree(tmp_path, bracket_files, capsys):
    a, b = tmp_path / "a.exr", tmp_path / "b.exr"
    assert _run(["hdr", *bracket_files, "-o", str(a), "--exposure-times", "1/16,1/4,1"], capsys)[0] == 0
    assert _run(["hdr", *bracket_files, "-o", str(b), "--ev=-4,-2,0", "--no-mask"], capsys)[0] == 0
    np.testing.assert_allclose(io.read_panorama(a).pixels, io.read_panorama(b).pixels, rtol=1e-6)
    assert not (tmp_path / "b_clipped.png").exists()


@pytest.mark.parametrize("times,message", [
    ("0,1/4,1", "must be within [1e-07, 10000] seconds"),
    ("-1/16,1/4,1", "must be within [1e-07, 10000] seconds"),
    ("1e-320,1/250,1/60", "must be within [1e-07, 10000] seconds"),  # issue 18: exited 0 with pixels near float32 max
    ("1/250,1/60,20000", "must be within [1e-07, 10000] seconds"),
    ("1/0,1/4,1", "not a number"),
    ("abc,1,2", "not a number"),
    ("1/16,1/4", "2 value(s) for 3 frame(s)"),
])
def test_cli_bad_exposure_times_exit_2(bracket_files, capsys, tmp_path, times, message):
    code, _, err = _run(["hdr", *bracket_files, "-o", str(tmp_path / "x.exr"), "--exposure-times", times], capsys)
    assert code == 2 and message in " ".join(err.split())
    assert not (tmp_path / "x.exr").exists()


@pytest.mark.parametrize("evs,message", [
    ("--ev=-24,0,2", "EV of frame 1 is -24.0"),  # 2^-24 s is under 1e-7 s
    ("--ev=-2,0,14", "EV of frame 3 is 14.0"),  # 2^14 s is over 1e4 s
    ("--ev=-2,0,60", "EV of frame 3 is 60.0"),  # was accepted (|EV| <= 60)
])
def test_cli_ev_outside_the_physical_range_exit_2(bracket_files, capsys, tmp_path, evs, message):
    code, _, err = _run(["hdr", *bracket_files, "-o", str(tmp_path / "x.exr"), evs], capsys)
    assert code == 2 and message in err and "[1e-07, 10000] s" in " ".join(err.split())
    assert not (tmp_path / "x.exr").exists()
    assert _run(["hdr", *bracket_files, "-o", str(tmp_path / "x.exr"), "--ev=-23.25,0,13.28", "--no-mask"], capsys)[0] == 0


def test_cli_exif_exposure_time_outside_the_physical_range_exit_2(bracket_files, capsys, tmp_path):
    from PIL import Image
    from PIL.TiffImagePlugin import IFDRational

    exif = Image.Exif()
    exif.get_ifd(0x8769)[0x829A] = IFDRational(1, 4_000_000_000)  # 2.5e-10 s
    odd = tmp_path / "odd.jpg"
    Image.open(bracket_files[0]).save(odd, exif=exif)
    code, _, err = _run(["hdr", str(odd), *bracket_files[1:], "-o", str(tmp_path / "x.exr")], capsys)
    assert code == 2 and "odd.jpg: EXIF ExposureTime is 2.5e-10" in " ".join(err.split()) and "override with --exposure-times" in err
    assert not (tmp_path / "x.exr").exists()


def test_cli_errors_name_the_files(tmp_path, bracket_files, capsys):
    from PIL import Image

    small = tmp_path / "small.jpg"
    Image.fromarray(np.zeros((16, 32, 3), np.uint8)).save(small)
    code, _, err = _run(["hdr", bracket_files[0], str(small), "-o", str(tmp_path / "x.exr"), "--ev=-2,0"], capsys)
    assert code == 1 and bracket_files[0] in err and str(small) in err and "differ in size" in err
    code, _, err = _run(["hdr", bracket_files[0], str(small.with_name("none.jpg")), "-o", str(tmp_path / "x.exr")], capsys)
    assert code == 1 and "none.jpg" in err
    plain = tmp_path / "plain.jpg"
    Image.fromarray(np.zeros((32, 64, 3), np.uint8)).save(plain)
    code, _, err = _run(["hdr", bracket_files[0], str(plain), "-o", str(tmp_path / "x.exr")], capsys)
    assert code == 2 and "no EXIF ExposureTime in" in err and "plain.jpg" in err
    code, _, err = _run(["hdr", *bracket_files, "--ev=0,1,2", "--exposure-times", "1,2,3", "-o", str(tmp_path / "x.exr")], capsys)
    assert code == 2 and "not both" in err


def test_run_and_hdr_write_the_same_header_and_pixels_for_one_photo(tmp_path, capsys):
    """``envlight run``'s hdr.exr and ``envlight hdr``'s pseudo-HDR of the same photo come from
    one writer: the same header attribute names (the photo's metadata carried by both) and
    the same pixels."""
    from test_metadata import gpano_xmp, write_jpeg

    codes = np.random.default_rng(2).integers(0, 256, (16, 32, 3), dtype=np.uint8)
    codes[2:4, 5:9] = 255  # clipped in the input
    photo = write_jpeg(tmp_path / "p.jpg", codes, xmp=gpano_xmp({"ProjectionType": "equirectangular", "PoseHeadingDegrees": 10.0}))
    code, _, err = _run(["run", str(photo), "-o", str(tmp_path / "run"), "--quality", "fast"], capsys)
    assert code == 0, err
    code, _, err = _run(["hdr", str(photo), "-o", str(tmp_path / "hdr.exr"), "--no-mask"], capsys)
    assert code == 0, err
    ran, made = io.read_exr_attributes(tmp_path / "run" / "p" / "hdr.exr"), io.read_exr_attributes(tmp_path / "hdr.exr")
    names = {name for name in made if name.startswith("envlight:")}
    assert {name for name in ran if name.startswith("envlight:")} == names
    assert {"envlight:stage", "envlight:clipped_value", "envlight:exposure_times_s", "envlight:xmp", "envlight:inputs"} <= names
    assert {name: ran[name] for name in names - {"envlight:stage"}} == {name: made[name] for name in names - {"envlight:stage"}}
    np.testing.assert_array_equal(io.read_panorama(tmp_path / "run" / "p" / "hdr.exr").pixels, io.read_panorama(tmp_path / "hdr.exr").pixels)


def test_cli_pseudo_hdr_and_detect_pseudo_flag(tmp_path, bracket_files, capsys):
    out = tmp_path / "p.exr"
    code, _, err = _run(["hdr", bracket_files[2], "-o", str(out)], capsys)
    assert code == 0 and "pseudo" in err
    assert io.read_exr_attributes(out)["envlight:hdr_mode"] == "pseudo"
    code, stdout, err = _run(["detect", bracket_files[2], "-o", str(tmp_path / "det"), "--pseudo-hdr", "--json", "-"], capsys)
    assert code == 0, err
    assert json.loads(stdout)["params"]["pseudo_hdr"] is True
    code, _, err = _run(["hdr", str(out), "-o", str(tmp_path / "again.exr")], capsys)
    assert code == 1 and "already HDR" in err


# --------------------------------------------------------------------------- corpus (item 5)

BRACKETS = {"-4..+4": [-4, -2, 0, 2, 4], "-8..+2": [-8, -6, -4, -2, 0, 2]}
CORPUS_NAMES = ("city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset")


def _well_exposed(frames: list[np.ndarray]) -> np.ndarray:
    """Pixels with every channel in [16, 239] in at least one frame."""
    mask = np.zeros(frames[0].shape[:2], dtype=bool)
    for f in frames:
        mask |= ((f >= 16) & (f <= 239)).all(axis=2)
    return mask


@pytest.mark.corpus
@pytest.mark.parametrize("bracket", list(BRACKETS))
def test_corpus_jpeg_brackets_radiance_within_10_percent(corpus, bracket):
    """Measured (JPEG q90, mid-grey EV 0): median relative error 0.6-2.1 % on all 8 scenes."""
    for name in CORPUS_NAMES:
        truth = corpus[name]
        scale = hdr.mid_grey_scale(truth)
        frames, times = hdr.simulate_bracket(truth, BRACKETS[bracket], scale=scale, jpeg_quality=90)
        result = hdr.merge_bracket(frames, times)
        assert np.isfinite(result.radiance).all()
        good = _well_exposed(frames)
        assert good.mean() > 0.9
        t, m = _luma(truth * np.float32(scale))[good], _luma(result.radiance)[good]
        error = float(np.median(np.abs(m - t) / np.maximum(t, 1e-12)))
        assert error < 0.10, (name, bracket, error)


def _hdr_panorama(pixels: np.ndarray) -> io.Panorama:
    return io.Panorama.from_array(pixels, path="merged.exr")


@pytest.mark.corpus
@pytest.mark.parametrize("name", ["courtyard", "studio"])
def test_corpus_lights_and_rig_on_the_merge(corpus, name):
    """−8…+2 EV JPEG brackets at unit exposure: the lights not clipped in the shortest frame
    carry the irradiance of the lights detected on the original HDR (measured within 1 %),
    and the rig's diffuse irradiance error is ≤ 0.08 (measured 0.023 courtyard, 0.008 studio)."""
    from envlight.evaluate import (
        brute_force_irradiance,
        downsample_truth,
        fibonacci_normals,
        relative_rmse,
        rig_irradiance,
    )
    from envlight.frame import angular_distance_deg
    from envlight.jobs import DetectJob, detect_panorama

    truth = corpus[name]
    frames, times = hdr.simulate_bracket(truth, BRACKETS["-8..+2"], scale=1.0, jpeg_quality=90)
    merged = hdr.merge_bracket(frames, times)
    job = DetectJob(read_metadata=False)
    _, truth_result, _ = detect_panorama(_hdr_panorama(truth), job)
    _, merged_result, document = detect_panorama(hdr.bracket_panorama(merged), job)
    compared = 0
    for light in truth_result.lights:
        region = truth_result.labels == light.label
        if merged.clipped[region].any():
            continue  # clipped even at -8 EV: only a lower bound is known
        matches = [m for m in merged_result.lights if angular_distance_deg(np.array(m.direction), np.array(light.direction)) < 2.0]
        assert matches, (name, light.direction)
        ratio = matches[0].irradiance_luminance / light.irradiance_luminance
        assert abs(ratio - 1.0) < 0.10, (name, light.direction, ratio)
        compared += 1
    assert compared >= 2
    normals = fibonacci_normals(400)
    error = relative_rmse(rig_irradiance(document, normals), brute_force_irradiance(downsample_truth(truth), normals))
    assert error <= 0.08, (name, error)


# --------------------------------------------------------------------------- the merge read back


def _write_merge(path, pixels, clipped_value, *, mode="bracket", dtype="float", extra=None):
    attributes = {io.CLIPPED_VALUE_ATTRIBUTE: ",".join(f"{v:.7g}" for v in clipped_value), "envlight:hdr_mode": mode}
    io.write_exr(path, pixels, dtype=dtype, attributes=attributes | (extra or {}))
    return path


def test_merged_exr_reads_back_its_clipped_pixels(tmp_path):
    pixels = np.full((8, 16, 3), 0.5, np.float32)
    value = (40.0, 50.0, 60.0)
    pixels[2, 3] = value  # clipped in every frame (all channels)
    pixels[4, 5] = (1.0, 50.0, 1.0)  # green alone at its clipped value
    pixels[6, 7] = (39.97, 49.97, 59.97)  # 0.07 % below (the test is >= 0.999 x value): clipped too
    pixels[1, 1] = (39.0, 48.0, 58.0)  # 2.5 % below: not clipped
    panorama = io.read_panorama(_write_merge(tmp_path / "m.exr", pixels, value))
    expected = np.zeros((8, 16), np.float32)
    expected[2, 3] = expected[4, 5] = expected[6, 7] = 1.0
    np.testing.assert_array_equal(panorama.clipped, expected)
    assert panorama.clipped_value == 60.0 and panorama.clip_level is None  # still HDR for detection
    assert panorama.input_record()["clipped_value"] == 60.0
    # analysis_width: the mask is area-downsampled with the pixels (fractions)
    small = io.read_panorama(tmp_path / "m.exr", analysis_width=8)
    assert small.clipped.shape == (4, 8) and small.clipped.sum() == pytest.approx(expected.sum() / 4)


def test_bracket_panorama_is_what_the_merged_exr_reads_back(tmp_path, capsys):
    frames, times = hdr.simulate_bracket(_ramp_scene() * 40.0, [-4, -2, 0], scale=1.0)
    merged = hdr.merge_bracket(frames, times)
    assert merged.clipped.any() and not merged.clipped.all()
    paths = []
    for i, frame in enumerate(frames):
        paths.append(str(tmp_path / f"f{i}.png"))
        io.write_image(paths[-1], frame)
    out = tmp_path / "m.exr"
    assert _run(["hdr", *paths, "-o", str(out), "--ev=-4,-2,0"], capsys)[0] == 0
    read, memory = io.read_panorama(out), hdr.bracket_panorama(merged)
    np.testing.assert_array_equal(read.clipped, memory.clipped)
    np.testing.assert_array_equal(memory.clipped, merged.clipped)  # the reader's rule finds the merge's own mask
    assert read.clipped_value == pytest.approx(memory.clipped_value, rel=1e-6)
    assert read.made_by == memory.made_by == "bracket" and read.input_record()["made_by"] == "bracket"
    # a pseudo-HDR is marked as made from one photo, without a saturation map
    pseudo = tmp_path / "p.exr"
    assert _run(["hdr", paths[2], "-o", str(pseudo)], capsys)[0] == 0
    back = io.read_panorama(pseudo)
    assert back.made_by == "pseudo-hdr" and back.clipped is None and back.clipped_value is None
    assert hdr.bracket_panorama(hdr.pseudo_hdr(frames[2])).made_by == "pseudo-hdr"


def test_merged_exr_saturation_edge_cases(tmp_path):
    pixels = np.full((8, 16, 3), 0.5, np.float32)
    pixels[2, 3] = 1e6
    # half output clamps to 65504: the clamped value still marks the pixel
    half = io.read_panorama(_write_merge(tmp_path / "h.exr", pixels, (1e6,) * 3, dtype="half"))
    assert half.clipped[2, 3] == 1.0 and half.clipped.sum() == 1.0 and half.clipped_value == 65504.0
    # a pseudo-HDR's clipped pixels are not at one value: no mask
    assert io.read_panorama(_write_merge(tmp_path / "p.exr", pixels, (1e6,) * 3, mode="pseudo")).clipped is None
    # malformed, non-finite, non-positive or missing values: an ordinary HDR
    for i, text in enumerate(("abc", "1,2", "nan,1,1", "0,1,1", "-5,1,1")):
        path = tmp_path / f"bad{i}.exr"
        io.write_exr(path, pixels, attributes={io.CLIPPED_VALUE_ATTRIBUTE: text, "envlight:hdr_mode": "bracket"})
        read = io.read_panorama(path)
        assert read.clipped is None and read.clipped_value is None, text
    io.write_exr(tmp_path / "plain.exr", pixels)
    assert io.read_panorama(tmp_path / "plain.exr").clipped is None
    # a merge with nothing clipped in every frame: no saturation (as hdr.bracket_panorama)
    calm = io.read_panorama(_write_merge(tmp_path / "calm.exr", np.full((8, 16, 3), 0.5, np.float32), (1e6,) * 3))
    assert calm.clipped is None and calm.clipped_value is None and calm.made_by == "bracket"


def test_photo_metadata_round_trips_through_exr_attributes(tmp_path):
    raw = io.RawPhotoMetadata(
        xmp=b'<x:xmpmeta xmlns:x="adobe:ns:meta/">\xc3\xa9</x:xmpmeta>',
        exif={"DateTimeOriginal": "2024:06:21 08:00:00", "OffsetTimeOriginal": "+02:00"},
        gps={"GPSLatitude": (48.0, 51.0, 23.76), "GPSLatitudeRef": "N", "GPSAltitudeRef": b"\x00", "GPSAltitude": 35.0,
             "GPSTimeStamp": (6.0, 0.0, float("nan"))},
    )
    attributes = io.photo_metadata_attributes(raw)
    assert set(attributes) == set(io.METADATA_ATTRIBUTES.values())
    path = tmp_path / "m.exr"
    io.write_exr(path, np.zeros((4, 8, 3), np.float32), attributes=attributes)
    back = io.read_photo_metadata(path)
    assert back.xmp == raw.xmp and back.exif == raw.exif and back.problems == ()
    assert {k: v for k, v in back.gps.items() if k != "GPSTimeStamp"} == {k: v for k, v in raw.gps.items() if k != "GPSTimeStamp"}
    assert back.gps["GPSTimeStamp"] == (6.0, 0.0, None)  # no non-finite number leaves the reader (issue 18)
    assert io.photo_metadata_attributes(io.RawPhotoMetadata(None, {}, {})) == {}
    # an EXR without them, and a garbled attribute: empty parts, never an exception
    io.write_exr(tmp_path / "none.exr", np.zeros((4, 8, 3), np.float32))
    assert io.read_photo_metadata(tmp_path / "none.exr") == io.RawPhotoMetadata(None, {}, {})
    io.write_exr(tmp_path / "bad.exr", np.zeros((4, 8, 3), np.float32), attributes={io.METADATA_ATTRIBUTES["gps"]: "{not json"})
    bad = io.read_photo_metadata(tmp_path / "bad.exr")
    assert bad.gps == {} and "envlight:gps" in bad.problems[0]


def test_cli_bracket_carries_the_photos_metadata(tmp_path, capsys):
    from test_metadata import GOLDEN_EXIF, GOLDEN_GPS, gpano_xmp, write_jpeg

    frames, times = hdr.simulate_bracket(_ramp_scene(), [-4, -2, 0], scale=0.5, jpeg_quality=95)
    xmp = gpano_xmp({"ProjectionType": "equirectangular", "PoseHeadingDegrees": 123.5})
    paths = [str(write_jpeg(tmp_path / "f0.jpg", frames[0]))]  # the first frame has no metadata: the next one's is used
    paths += [str(write_jpeg(tmp_path / f"f{i}.jpg", f, exif=GOLDEN_EXIF, gps=GOLDEN_GPS, xmp=xmp)) for i, f in enumerate(frames[1:], 1)]
    out = tmp_path / "merged.exr"
    code, stdout, err = _run(["hdr", *paths, "-o", str(out), "--ev=-4,-2,0", "--json", "-"], capsys)
    assert code == 0, err
    assert json.loads(stdout)["metadata_from"] == paths[1]
    assert io.read_exr_attributes(out)["envlight:metadata_from"] == "f1.jpg"
    assert io.read_photo_metadata(out) == io.read_photo_metadata(paths[1])
    from envlight.metadata import parse_metadata

    raw = io.read_photo_metadata(out)
    parsed = parse_metadata(raw.xmp, raw.exif, raw.gps, raw.problems)
    assert parsed.heading_deg == 123.5 and parsed.has_place_and_time
    assert parsed.latitude == pytest.approx(39.742476, abs=1e-5)


_TAG_VALUES = st.recursive(
    st.one_of(st.none(), st.text(max_size=12), st.integers(-10**6, 10**6), st.floats(allow_nan=False, allow_infinity=False), st.binary(max_size=8)),
    lambda inner: st.lists(inner, max_size=3).map(tuple),
    max_leaves=6,
)


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.text(min_size=1, max_size=10), _TAG_VALUES, max_size=4))
def test_exif_tags_round_trip_through_json_attributes(tags):
    # the shapes io.photo._plain gives EXIF values: str, int, finite float, None (a 0/0 rational), bytes and tuples of them
    assert io.photo._tags_from_json(io.photo._json_tags(tags)) == tags


def test_an_oversized_xmp_packet_is_ignored_in_photos_and_exrs(tmp_path, monkeypatch):
    from test_metadata import gpano_xmp, write_jpeg

    packet = gpano_xmp({"ProjectionType": "equirectangular", "PoseHeadingDegrees": 10.0})
    photo = write_jpeg(tmp_path / "p.jpg", np.zeros((16, 32, 3), np.uint8), xmp=packet)
    exr = tmp_path / "m.exr"
    io.write_exr(exr, np.zeros((4, 8, 3), np.float32), attributes=io.photo_metadata_attributes(io.read_photo_metadata(photo)))
    assert io.read_photo_metadata(exr).xmp == io.read_photo_metadata(photo).xmp == packet
    monkeypatch.setattr(io.photo, "MAX_XMP_BYTES", len(packet) - 1)  # one rule for both containers
    for path in (photo, exr):
        raw = io.read_photo_metadata(path)
        assert raw.xmp is None and f"XMP packet of {len(packet)} bytes ignored" in raw.problems[-1], path


def test_merge_in_strips_gives_the_values_of_one_call(monkeypatch) -> None:
    """The merge runs in strips of rows (bounded memory at 8K): the same radiance and masks
    as one call on the whole frames, for both methods."""
    from envlight import hdr

    rng = np.random.default_rng(3)
    scene = (rng.random((37, 64, 3)) ** 3 * 40).astype(np.float32)
    frames, times = hdr.simulate_bracket(scene, [-2.0, 0.0, 2.0])
    for method in hdr.METHODS:
        params = hdr.MergeParams(method=method, response="srgb")
        whole = hdr.METHODS[method](list(frames), times, hdr.srgb_response(), params)
        monkeypatch.setattr(hdr, "MERGE_ROWS", 5)  # 8 strips, the last one short
        strips = hdr._merge_in_strips(list(frames), times, hdr.srgb_response(), params)
        monkeypatch.undo()
        for a, b in zip(whole[:3], strips[:3], strict=True):
            np.testing.assert_array_equal(a, b)
        assert whole[3] == strips[3]


def test_a_float_tiff_is_already_hdr_for_hdr_and_for_run(tmp_path, capsys) -> None:
    """The pseudo-HDR expands 8-bit codes; a float TIFF (linear values, kind "hdr") has none:
    `envlight hdr` refuses it and `envlight run` writes no hdr.exr, as for an EXR (the file's
    suffix does not tell: its contents do)."""
    pixels = np.full((32, 64, 3), 0.5, np.float32)
    pixels[8:10, 20:22] = 5.0
    tiff = tmp_path / "linear.tif"
    assert cv2.imwrite(str(tiff), pixels)
    assert io.read_panorama(tiff).kind == "hdr"
    code, _, err = _run(["hdr", str(tiff), "-o", str(tmp_path / "x.exr")], capsys)
    assert code == 1 and "already HDR" in err and not (tmp_path / "x.exr").exists()
    code, _, err = _run(["run", str(tiff), "-o", str(tmp_path / "out")], capsys)
    assert code == 0, err
    assert not (tmp_path / "out" / "linear" / "hdr.exr").exists()
