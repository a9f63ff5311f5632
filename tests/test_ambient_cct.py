"""SH ambient (Ramamoorthi & Hanrahan 2001) and colour temperature (Ohno 2013, thesis eq 4.8)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import rtol
from hypothesis import example, given, settings
from hypothesis import strategies as st

from envlight import ambient, cct
from envlight.evaluate import brute_force_irradiance, fibonacci_normals
from envlight.frame import direction_grid, row_solid_angles


def _random_panorama(seed: int, h: int = 32, w: int = 64) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0, 1, size=(h, w, 3)).astype(np.float32)


def test_sh_basis_matches_threejs_constants_at_axes():
    # three.js SphericalHarmonics3.getBasisAt: Y_i at +Y = (0,1,0): [c0, c1, 0, 0, 0, 0, -c3, 0, -c4].
    basis = ambient.sh_basis(np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(basis, [0.282095, 0.488603, 0, 0, 0, 0, -0.315392, 0, -0.546274], atol=1e-12)


def test_separable_projection_equals_direct_quadrature():
    image = _random_panorama(1)
    h, w = image.shape[:2]
    dirs = direction_grid(h, w, dtype=np.float64).reshape(-1, 3)
    weights = (image.astype(np.float64) * row_solid_angles(h, w)[:, None, None]).reshape(-1, 3)
    direct = ambient.sh_basis(dirs).T @ weights
    np.testing.assert_allclose(ambient.sh_project(image), direct, rtol=rtol(np.float32), atol=1e-6)


def test_sh_irradiance_of_constant_environment_is_pi_l():
    image = np.full((64, 128, 3), 3.0, np.float32)
    normals = fibonacci_normals(50)
    # E(n) = ∫ L max(0, n·ω) dω = π L for a constant environment.
    np.testing.assert_allclose(ambient.sh_irradiance(ambient.sh_project(image), normals), 3.0 * np.pi, rtol=1e-3)


def test_sh_irradiance_close_to_brute_force_for_smooth_light():
    h, w = 64, 128
    dirs = direction_grid(h, w)
    image = np.repeat((1.0 + dirs[..., 1:2]) ** 2, 3, axis=2).astype(np.float32)  # band-limited, order 2
    normals = fibonacci_normals(200)
    sh = ambient.sh_irradiance(ambient.sh_project(image), normals)
    np.testing.assert_allclose(sh, brute_force_irradiance(image, normals), rtol=0.02)


def test_rolling_columns_rotates_sh_irradiance():
    image = _random_panorama(2)
    rolled = np.roll(image, 16, axis=1)  # +90° azimuth: rotation about +y
    normals = fibonacci_normals(100)
    angle = np.pi / 2
    rot = np.array([[np.cos(angle), 0, -np.sin(angle)], [0, 1, 0], [np.sin(angle), 0, np.cos(angle)]])
    # azimuth φ → φ + 90°: direction (sin φ, ·, −cos φ) → (cos φ, ·, sin φ)
    rotated_normals = normals @ rot.T
    a = ambient.sh_irradiance(ambient.sh_project(image), normals)
    b = ambient.sh_irradiance(ambient.sh_project(rolled), rotated_normals)
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


def test_weight_removes_pixels():
    image = _random_panorama(3)
    weight = np.ones(image.shape[:2], np.float32)
    weight[:, :32] = 0
    half = image.copy()
    half[:, :32] = 0
    np.testing.assert_allclose(ambient.sh_project(image, weight), ambient.sh_project(half), rtol=1e-6)


def test_mean_luminance_solid_angle_and_pixel_mean():
    luma = np.zeros((4, 8))
    luma[0] = 1.0  # the top row: small solid angle
    assert ambient.mean_luminance(luma, solid_angle=False) == pytest.approx(0.25)
    top = row_solid_angles(4, 8)[0] * 8 / (4 * np.pi)
    assert ambient.mean_luminance(luma) == pytest.approx(top)


# --------------------------------------------------------------------------- CCT


def test_ohno2013_reference_values():
    # Linear sRGB white is D65: CIE 15:2004 gives CCT 6504 K for D65.
    white = cct.correlated_colour_temperature(np.ones(3))
    assert white.kelvin == pytest.approx(6504, abs=5)
    assert abs(white.duv) < 0.004
    assert cct.correlated_colour_temperature(np.ones(3) * 1e6).kelvin == pytest.approx(white.kelvin)  # scale-free


def test_thesis_eq48_values_for_white_and_primaries():
    # Eqs 4.7–4.8 by hand for RGB (1,1,1): XYZ = (0.45001, 0.5218, 0.65203), x = 0.277127,
    # y = 0.321337, n = 0.404856 → 449n³ + 3525n² + 6823.3n + 5520.33 = 8890.35 K — not sRGB
    # white's 6504 K, because the matrix is a colour sensor's, not sRGB's.
    white = cct.correlated_colour_temperature(np.ones(3), method="thesis")
    assert white.kelvin == pytest.approx(8890.35, abs=0.05)
    assert white.duv is None
    red = cct.correlated_colour_temperature(np.array([1.0, 0, 0]), method="thesis")
    # n = 2.1499 → 40943 K, beyond McCamy's range: undefined, with the value in the reason.
    assert red.kelvin is None and "40943" in red.reason


def test_thesis_zero_denominator_and_zero_sum_are_undefined():
    inverse = np.linalg.inv(cct.THESIS_SENSOR_MATRIX)
    on_pole = inverse @ np.array([0.5, 0.1858, 0.3142])  # sensor y = 0.1858: n = ±inf
    result = cct.cct_thesis(on_pole)
    assert result.kelvin is None and "denominator" in result.reason
    zero_sum = inverse @ np.array([1.0, -0.5, -0.5])  # X + Y + Z = 0
    result = cct.cct_thesis(zero_sum)
    assert result.kelvin is None and "zero" in result.reason


@pytest.mark.parametrize("method", sorted(cct.METHODS))
def test_nan_inf_and_black_never_crash(method):
    values = [np.nan, np.inf, -np.inf, -1.0, 0.0, 1.0]
    for rgb in itertools.product(values, repeat=3):
        result = cct.correlated_colour_temperature(np.array(rgb), method=method)
        assert (result.kelvin is None) == (result.reason is not None)
        if result.kelvin is not None:
            assert np.isfinite(result.kelvin)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 1e6, allow_nan=False), min_size=3, max_size=3))
@example([5e-324, 0.0, 0.0])  # denormal: XYZ underflowed to 0 and the chromaticity divided 0 by 0 (found by hypothesis)
def test_cct_finite_or_null_with_reason(rgb):
    for method in cct.METHODS:
        result = cct.correlated_colour_temperature(np.array(rgb), method=method)
        assert (result.kelvin is None and result.reason) or np.isfinite(result.kelvin)


def test_unknown_method_lists_the_valid_ones():
    from envlight.errors import ParameterError

    with pytest.raises(ParameterError, match="'ohno2013', 'thesis'"):
        cct.correlated_colour_temperature(np.ones(3), method="robertson")


def test_ohno2013_matches_colour_science():
    # Reference: colour-science 0.4.7 uv_to_CCT_Ohno2013 with its default CIE 1931 2° table.
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from colour.temperature import CCT_to_uv_Ohno2013, uv_to_CCT_Ohno2013
    rng = np.random.default_rng(7)
    for kelvin, duv in zip(rng.uniform(1200, 90000, 40), rng.uniform(-0.04, 0.04, 40)):
        uv = CCT_to_uv_Ohno2013(np.array([kelvin, duv]))
        ours = cct.uv_to_cct_ohno2013(uv)
        theirs = uv_to_CCT_Ohno2013(uv)
        assert ours[0] == pytest.approx(theirs[0], rel=1e-7)
        assert ours[1] == pytest.approx(theirs[1], abs=1e-8)


def test_detect_path_does_not_import_colour_science():
    import subprocess
    import sys

    code = "import sys, numpy as np\nfrom envlight import cct\ncct.cct_ohno2013(np.ones(3))\nprint('colour' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "False"
