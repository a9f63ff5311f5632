"""The capture simulation (envlight.capture): metering, exposure compensation, tone curve, JPEG."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from conftest import rtol
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import textured_background

from envlight.capture import (
    ACES_WHITE,
    ALL_CAPTURES,
    CAPTURES,
    UNSEEN_CAPTURES,
    CaptureParams,
    aces_filmic,
    exposure_scale,
    photograph,
    reinhard_extended,
)
from envlight.detect import luminance
from envlight.errors import ParameterError
from envlight.transfer import srgb_to_linear


def test_mean_metering_brings_the_pixel_mean_luminance_to_the_key() -> None:
    image = textured_background(32, 64, level=3.0)
    for ev in (-1.0, 0.0, 1.0):
        k = exposure_scale(image, CaptureParams("mean", ev=ev))
        assert float(np.mean(luminance(image * np.float32(k)), dtype=np.float64)) == pytest.approx(0.18 * 2.0**ev, rel=rtol(np.float32))


def test_geometric_metering_brings_the_log_mean_to_the_key() -> None:
    image = textured_background(32, 64, level=3.0)
    k = exposure_scale(image, CaptureParams("geometric"))
    log_mean = np.exp(np.mean(np.log(luminance(image * np.float32(k)).astype(np.float64))))
    assert log_mean == pytest.approx(0.18, rel=1e-4)  # ε = 1e-6 of the mean luminance moves it by less
    # one bright pixel moves the arithmetic mean a lot, the geometric mean barely
    bright = image.copy()
    bright[0, 0] = 1e5
    assert exposure_scale(bright, CaptureParams("mean")) < 0.1 * exposure_scale(image, CaptureParams("mean"))
    assert exposure_scale(bright, CaptureParams("geometric")) == pytest.approx(exposure_scale(image, CaptureParams("geometric")), rel=0.01)


def test_photograph_clips_and_encodes_srgb() -> None:
    image = textured_background(16, 32, level=1.0)
    image[4, 4] = 1e6  # a light far above the clip
    codes = photograph(image, CaptureParams("mean", jpeg_quality=None))
    assert codes.dtype == np.uint8 and codes.shape == image.shape
    assert codes[4, 4].tolist() == [255, 255, 255]
    k = exposure_scale(image, CaptureParams("mean"))
    linear = srgb_to_linear(codes / np.float32(255.0))
    unclipped = (image * k < 0.9).all(axis=2)
    # 8-bit sRGB quantisation: at most half a code step, largest near black (12.92 slope)
    np.testing.assert_allclose(linear[unclipped], (image * np.float32(k))[unclipped], atol=0.5 / 255 / 12.92 + 2e-3)


def test_tone_curve_keeps_highlights_up_to_its_white_point() -> None:
    x = np.array([0.0, 0.5, 1.0, 2.0, 4.0], dtype=np.float32)
    t = reinhard_extended(x, 4.0)
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.0, rel=rtol(np.float32))  # white maps to 1
    assert np.all(np.diff(t) > 0)  # monotonic: no two radiances swap
    assert reinhard_extended(np.array([np.nan, -1.0, np.inf]), 4.0)[:2].tolist() == [0.0, 0.0]
    image = np.full((8, 16, 3), 0.1, np.float32)
    image[2, 3] = 3.0 / exposure_scale(image, CaptureParams("mean", tone="reinhard"))  # 3× the clip point
    toned = photograph(image, CaptureParams("mean", tone="reinhard", jpeg_quality=None))
    plain = photograph(image, CaptureParams("mean", jpeg_quality=None))
    assert plain[2, 3].tolist() == [255, 255, 255] and toned[2, 3].max() < 255  # survives, compressed


def test_filmic_curve_is_narkowiczs_fit_of_aces() -> None:
    # reference: t(x) = x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14) (Narkowicz 2016),
    # evaluated by hand: t(0.18) = 0.086724 / 0.324932 = 0.26690; t(1) = 2.54 / 3.16 = 0.80380
    x = np.array([0.0, 0.18, 1.0, ACES_WHITE, 100.0], dtype=np.float32)
    t = aces_filmic(x)
    np.testing.assert_allclose(t[:3], [0.0, 0.26690, 0.80380], rtol=1e-4)
    assert t[3] == pytest.approx(1.0, rel=rtol(np.float32))  # its white point maps to 1
    assert np.all(np.diff(t) > 0) and t[-1] < 2.51 / 2.43  # monotonic, below its asymptote
    assert aces_filmic(np.array([np.nan, -1.0, np.inf], np.float32))[:2].tolist() == [0.0, 0.0]
    # through a photo: a pixel between Reinhard's white point (4× the clip point) and ACES's
    # (7.24×) keeps a code under 255 only with ACES; one past ACES's clips. The median
    # metering keeps the exposure from moving with the two bright pixels.
    image = np.full((8, 16, 3), 0.1, np.float32)
    params = CaptureParams("median", tone="aces", jpeg_quality=None)
    k = exposure_scale(image, params)
    image[2, 3], image[2, 5] = 6.0 / k, 2.0 * ACES_WHITE / k
    assert exposure_scale(image, params) == k
    toned = photograph(image, params)
    assert toned[2, 3].max() < 255 and toned[2, 5].tolist() == [255, 255, 255]
    assert photograph(image, dataclasses.replace(params, tone="reinhard"))[2, 3].tolist() == [255, 255, 255]


def test_unseen_captures_are_outside_the_fitted_family() -> None:
    """The captures nothing was fitted on differ from every fitted one (a tone curve, a
    metering or a JPEG quality of their own)."""
    assert not set(UNSEEN_CAPTURES) & set(CAPTURES)
    seen = {(p.tone, p.metering, p.jpeg_quality) for p in CAPTURES.values()}
    tones, meterings, qualities = (set(values) for values in zip(*seen, strict=True))
    assert all(p.tone not in tones or p.metering not in meterings or p.jpeg_quality not in qualities for p in UNSEEN_CAPTURES.values())


def test_median_metering_puts_the_median_at_the_key() -> None:
    # three quarters of the pixels at 0.1 and a quarter at 10: median 0.1 → k = 1.8, where
    # the mean (2.575) gives 0.0699; more than half black: the mean's
    image = np.full((4, 8, 3), 0.1, np.float32)
    image[:1] = 10.0
    assert exposure_scale(image, CaptureParams("median")) == pytest.approx(1.8, rel=rtol(np.float32))
    assert exposure_scale(image, CaptureParams("mean")) == pytest.approx(0.18 / 2.575, rel=rtol(np.float32))
    image[:3] = 0.0
    assert exposure_scale(image, CaptureParams("median")) == pytest.approx(exposure_scale(image, CaptureParams("mean")))
    image[:3] = 1e-30  # more than half the pixels next to black: the mean's, no overflow
    assert exposure_scale(image, CaptureParams("median")) == pytest.approx(exposure_scale(image, CaptureParams("mean")))
    assert np.array_equal(photograph(image, CaptureParams("median")), photograph(image, CaptureParams("mean")))


@pytest.mark.parametrize("values", list(itertools.product([np.nan, np.inf, -np.inf, -1.0, 0.0, 1.0], repeat=2)))
def test_nan_photograph_never_crashes(values: tuple[float, float]) -> None:
    image = np.zeros((4, 8, 3), np.float32)
    image[0, 0], image[1, 1] = values
    for params in ALL_CAPTURES.values():
        codes = photograph(image, params)
        assert codes.dtype == np.uint8 and codes.shape == image.shape
        assert np.isfinite(exposure_scale(np.maximum(np.nan_to_num(image, posinf=0.0), 0.0), params))


def test_black_image_is_exposed_by_one() -> None:
    assert exposure_scale(np.zeros((4, 8, 3), np.float32), CaptureParams("geometric")) == 1.0
    assert photograph(np.zeros((4, 8, 3), np.float32)).max() <= 1  # JPEG may ring by a code


@pytest.mark.parametrize("bad", [{"metering": "spot"}, {"ev": float("nan")}, {"tone": "filmic"}, {"white": 0.5}, {"jpeg_quality": 0}, {"key": 0.0}])
def test_bad_parameters_name_themselves(bad: dict[str, object]) -> None:
    with pytest.raises(ParameterError, match=next(iter(bad))):
        CaptureParams(**bad)  # type: ignore[arg-type]


@settings(max_examples=25, deadline=None)
@given(st.floats(0.01, 100.0), st.sampled_from(sorted(ALL_CAPTURES)))
def test_exposure_is_scale_invariant(scale: float, name: str) -> None:
    """Auto-exposure: photographing a scene 100× brighter gives the same photo."""
    image = textured_background(8, 16, level=1.0)
    image[2, 2] = 500.0
    params = dataclasses.replace(ALL_CAPTURES[name], jpeg_quality=None)  # codes at a rounding edge may move by one
    diff = photograph(image * np.float32(scale), params).astype(int) - photograph(image, params)
    assert np.abs(diff).max() <= 1
