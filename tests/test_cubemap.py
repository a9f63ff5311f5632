"""Cube map export and its inverse (issue 3): conventions, filters, energy, files, CLI."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from envlight import cubeface as cf
from envlight import cubemap as cm
from envlight import io
from envlight.errors import ImageShapeError, ParameterError
from envlight.frame import row_solid_angles
from tests.clitools import run_cli as _run

# --------------------------------------------------------------------------- independent geometry
# Written from the issue's formulas, not from envlight.cubemap / envlight.frame:
# texel (i, j), a = 2(i+1/2)/N - 1, b = 2(j+1/2)/N - 1, cube direction per face,
# envlight = (x, y, -z), azimuth = atan2(x, -z), elevation = asin(y/|d|),
# u = (azimuth + pi)/(2 pi) W - 1/2, v = (pi/2 - elevation)/pi H - 1/2.

ISSUE_FACES = {
    "px": lambda a, b: (1.0 + 0 * a, -b, -a),
    "nx": lambda a, b: (-1.0 + 0 * a, -b, a),
    "py": lambda a, b: (a, 1.0 + 0 * a, b),
    "ny": lambda a, b: (a, -1.0 + 0 * a, -b),
    "pz": lambda a, b: (a, -b, 1.0 + 0 * a),
    "nz": lambda a, b: (-a, -b, -1.0 + 0 * a),
}


def issue_directions(face: str, n: int, sub: int = 1) -> np.ndarray:
    """Unit envlight-v1 directions of the texel centres (or sub x sub sub-texel centres)."""
    t = 2.0 * (np.arange(n * sub) + 0.5) / (n * sub) - 1.0
    a, b = np.meshgrid(t, t)
    x, y, z = ISSUE_FACES[face](a, b)
    d = np.stack([x, y, -z], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def issue_pixel(d: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    azimuth = np.arctan2(d[..., 0], -d[..., 2])
    elevation = np.arcsin(np.clip(d[..., 1], -1.0, 1.0))
    return (azimuth + np.pi) / (2 * np.pi) * width - 0.5, (np.pi / 2 - elevation) / np.pi * height - 0.5


def pano_directions(height: int, width: int) -> np.ndarray:
    u = np.arange(width) + 0.5
    v = np.arange(height) + 0.5
    az = u / width * 2 * np.pi - np.pi
    el = np.pi / 2 - v / height * np.pi
    az, el = np.meshgrid(az, el)
    return np.stack([np.sin(az) * np.cos(el), np.sin(el), -np.cos(az) * np.cos(el)], axis=-1)


def pattern(d: np.ndarray) -> np.ndarray:
    """Test pattern: RGB = 1 + the *cube-frame* direction (x, y, z) = envlight (x, y, -z).
    Any wrong face, rotation or mirror changes the sign or order of a gradient."""
    return (1.0 + np.stack([d[..., 0], d[..., 1], -d[..., 2]], axis=-1)).astype(np.float32)


def smooth(d: np.ndarray) -> np.ndarray:
    """Smooth positive content (degree <= 2 polynomial of the direction)."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([2 + x + 0.5 * y * z, 2 + y - 0.3 * x * x, 2 + z + 0.4 * x * y], axis=-1).astype(np.float32)


def flux_pano(p: np.ndarray) -> np.ndarray:
    return np.einsum("hwc,h->c", p.astype(np.float64), row_solid_angles(p.shape[0], p.shape[1]))


def flux_cube(faces: tuple[np.ndarray, ...]) -> np.ndarray:
    omega = cf.texel_solid_angles(faces[0].shape[0])
    return sum(np.einsum("ijc,ij->c", f.astype(np.float64), omega) for f in faces)


# --------------------------------------------------------------------------- geometry


@pytest.mark.parametrize("n", [1, 2, 7, 16])
def test_maps_match_issue_formulas(n):
    width, height = 64, 32
    for face, (map_u, map_v) in zip(cm.FACES, cm.face_maps(n, width, height)):
        d = issue_directions(face, n)
        u, v = issue_pixel(d, width, height)
        du = np.mod(map_u - u + width / 2, width) - width / 2
        defined = np.abs(d[..., 1]) < 1 - 1e-12  # azimuth is arbitrary exactly at a pole
        assert np.abs(du[defined]).max(initial=0) < 1e-3, face
        assert np.abs(map_v - np.clip(v, 0, height - 1)).max() < 1e-3, face


def test_face_directions_are_the_issue_table():
    for face in cm.FACES:
        d = cf.cube_to_envlight(cf.face_directions(face, 5))
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        assert np.allclose(d, issue_directions(face, 5), atol=1e-12)


def test_texel_solid_angles_sum_to_sphere():
    for n in (1, 3, 64):
        omega = cf.texel_solid_angles(n)
        assert math.isclose(6 * omega.sum(), 4 * math.pi, rel_tol=1e-12)
        assert np.allclose(omega, omega.T) and np.allclose(omega, omega[::-1])
    # one texel per face: each face subtends 4 pi / 6 exactly
    assert math.isclose(cf.texel_solid_angles(1)[0, 0], 4 * math.pi / 6, rel_tol=1e-12)


@settings(max_examples=60, deadline=None)
@given(face=st.integers(0, 5), i=st.integers(0, 15), j=st.integers(0, 15))
def test_face_texel_inverse(face, i, j):
    d = issue_directions(cm.FACES[face], 16)[j, i]
    k, ii, jj = cf.envlight_to_face_texel(d, 16)
    assert (int(k), float(ii), float(jj)) == pytest.approx((face, i, j), abs=1e-9)


# --------------------------------------------------------------------------- placement and orientation


@pytest.mark.parametrize("filter_", ["nearest", "bilinear", "area"])
def test_pattern_face_placement_and_orientation(filter_):
    height, width = 256, 512
    pano = pattern(pano_directions(height, width))
    result = cm.equirect_to_cube(pano, cm.CubemapParams(face_size=32, filter=filter_))
    tolerance = {"nearest": 0.05, "bilinear": 0.01, "area": 0.01}[filter_]
    for face, got in zip(cm.FACES, result.faces):
        expected = pattern(issue_directions(face, 32))
        assert np.abs(got - expected).max() < tolerance, face
    # +Z centre is the panorama centre; +X centre is u = 3W/4; +Y is the zenith.
    assert result.face("pz")[16, 16] == pytest.approx([1, 1, 2], abs=0.05)
    assert result.face("px")[16, 16] == pytest.approx([2, 1, 1], abs=0.05)
    assert result.face("py")[16, 16] == pytest.approx([1, 2, 1], abs=0.05)


def test_hcross_and_vcross_cells():
    faces = tuple(np.full((4, 4, 3), k, np.float32) + np.arange(4, dtype=np.float32)[None, :, None] / 10 for k in range(1, 7))
    h = cm.assemble(faces, "hcross")
    assert h.shape == (12, 16, 3)
    for name, (col, row) in {"py": (1, 0), "nx": (0, 1), "pz": (1, 1), "px": (2, 1), "nz": (3, 1), "ny": (1, 2)}.items():
        assert np.array_equal(h[row * 4:(row + 1) * 4, col * 4:(col + 1) * 4], faces[cm.FACES.index(name)])
    assert h[0:4, 0:4].max() == 0 and h[8:12, 8:16].max() == 0  # empty cells
    v = cm.assemble(faces, "vcross")
    assert v.shape == (16, 12, 3)
    nz = faces[cm.FACES.index("nz")]
    assert np.array_equal(v[12:16, 4:8], nz[::-1, ::-1])  # rotated 180°
    assert np.array_equal(cm.assemble(faces, "vcross", vcross_style="unrotated")[12:16, 4:8], nz)
    for layout in ("hcross", "vcross", "strip"):
        for style in cm.VCROSS_STYLES:
            back = cm.split(cm.assemble(faces, layout, vcross_style=style), layout, vcross_style=style)
            assert all(np.array_equal(a, b) for a, b in zip(back, faces))
    assert cm.detect_layout(16, 12) == "hcross" and cm.detect_layout(12, 16) == "vcross" and cm.detect_layout(24, 4) == "strip"
    with pytest.raises(ImageShapeError):
        cm.detect_layout(10, 10)


# --------------------------------------------------------------------------- seams, round trip, energy


@pytest.mark.parametrize("filter_", ["nearest", "bilinear", "area"])
@pytest.mark.parametrize("n", [5, 16, 64])
def test_constant_panorama_gives_constant_faces(filter_, n):
    """No seam at u = 0 (inside -Z), no pole artefact, no border leaking in."""
    pano = np.full((64, 128, 3), 3.0, np.float32)
    for face in cm.equirect_to_cube(pano, cm.CubemapParams(face_size=n, filter=filter_)).faces:
        assert np.abs(face - 3.0).max() < 1e-5


def test_no_seam_in_minus_z():
    height, width = 128, 256
    pano = smooth(pano_directions(height, width))
    nz = cm.equirect_to_cube(pano, cm.CubemapParams(face_size=32)).face("nz")
    expected = smooth(issue_directions("nz", 32))
    err = np.abs(nz - expected).max(axis=2)
    # the wrap (u = 0) is the centre column pair of -Z: no worse there than elsewhere
    assert err[:, 15:17].max() <= 1.5 * err.max() and err.max() < 5e-3


def test_round_trip_smooth():
    height, width = 256, 512
    pano = smooth(pano_directions(height, width))
    cube = cm.equirect_to_cube(pano, cm.CubemapParams())
    back = cm.cube_to_equirect(cube.faces, width)
    assert back.shape == pano.shape
    assert np.abs(back - pano).max() / np.abs(pano).max() < 5e-3
    assert np.abs(back - pano).mean() / np.abs(pano).mean() < 5e-4


#: Corpus panoramas whose flux sits largely in a few isolated pixels (interior: 22 pixels
#: above 1000 carry 35 % of it; night similar). Sampling such spikes on a lattice of about
#: one panorama pixel keeps their flux only to ~1 % (measured 0.60 % and 0.95 %; see
#: docs/cubemap.md, "Limits"); every other corpus panorama is within 0.2 %.
SPIKY = {"interior": 0.01, "night": 0.01}


@pytest.mark.corpus
@pytest.mark.parametrize("divisor", [4, 8, 16])
def test_energy_preserved_on_corpus(corpus, divisor):
    for name, pano in corpus.items():
        cube = cm.equirect_to_cube(pano, cm.CubemapParams(face_size=pano.shape[1] // divisor))
        ratio = flux_cube(cube.faces) / flux_pano(pano)
        assert np.abs(ratio - 1).max() < SPIKY.get(name, 0.005), (name, ratio)


@pytest.mark.parametrize("n", [4, 8, 16, 32, 64, 128, 256, 512])
def test_small_bright_disc_keeps_flux(n):
    height, width = 512, 1024
    d = pano_directions(height, width)
    pano = np.full((height, width, 3), 0.01, np.float32)
    for centre in ((0.5, 0.34, -0.8), (0.02, 0.999, 0.03), (0.577, -0.577, 0.577)):  # a side face, the pole, a cube corner
        c = np.asarray(centre) / np.linalg.norm(centre)
        pano[np.degrees(np.arccos(np.clip(d @ c, -1, 1))) < 1.5] = 1000.0
    cube = cm.equirect_to_cube(pano, cm.CubemapParams(face_size=n))
    assert flux_cube(cube.faces) / flux_pano(pano) == pytest.approx([1, 1, 1], rel=0.01)


def test_area_filter_halves_bilinear_error_at_w_over_8():
    """Against a 4x4-supersampled bilinear reference built from the issue's formulas."""
    import cv2

    height, width = 256, 512
    rng = np.random.default_rng(3)
    pano = cv2.GaussianBlur(rng.random((height, width, 3), dtype=np.float32), (0, 0), 0.7) + 0.1
    n = width // 8
    errors = {}
    for filter_ in ("bilinear", "area"):
        cube = cm.equirect_to_cube(pano, cm.CubemapParams(face_size=n, filter=filter_))
        total = []
        for face, got in zip(cm.FACES, cube.faces):
            u, v = issue_pixel(issue_directions(face, n, 4), width, height)
            ref = cv2.remap(pano, u.astype(np.float32), np.clip(v, 0, height - 1).astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
            ref = ref.reshape(n, 4, n, 4, 3).mean(axis=(1, 3))
            total.append(np.abs(got - ref) / ref)
        errors[filter_] = float(np.mean(total))
    assert errors["area"] <= 0.5 * errors["bilinear"], errors


def test_nonfinite_and_extreme_values():
    pano = np.ones((32, 64, 3), np.float32)
    pano[0, 0] = np.inf
    pano[5, 5] = np.nan
    pano[10, 10] = 1e30
    for filter_ in cm.METHODS:
        cube = cm.equirect_to_cube(pano, cm.CubemapParams(face_size=8, filter=filter_))
        half = cm.assemble(cube.faces, "hcross", dtype=np.float16)
        assert half.dtype == np.float16 and not np.isinf(half).any()
    assert cm.equirect_to_cube(np.zeros((2, 4, 3), np.float32)).face_size == 1


def test_parameter_errors():
    with pytest.raises(ParameterError, match="'area', 'bilinear', 'nearest'"):
        cm.CubemapParams(filter="cubic")
    with pytest.raises(ParameterError, match="layout"):
        cm.CubemapParams(layout="cross")
    with pytest.raises(ParameterError, match="face_size"):
        cm.CubemapParams(face_size=0)
    with pytest.raises(ImageShapeError):
        cm.equirect_to_cube(np.zeros((4, 8), np.float32))
    with pytest.raises(ParameterError):
        cm.cube_to_equirect([np.zeros((4, 4, 3), np.float32)] * 6, 7)


# --------------------------------------------------------------------------- files


@pytest.mark.parametrize("dtype", ["half", "float"])
def test_exr_readable_by_openexr_and_cv2(tmp_path, dtype):
    import OpenEXR

    pano = smooth(pano_directions(64, 128))
    cube = cm.equirect_to_cube(pano, cm.CubemapParams(face_size=16))
    image = cm.assemble(cube.faces, "hcross", dtype=np.float16 if dtype == "half" else np.float32)
    path = tmp_path / "cube.exr"
    io.write_exr(path, image, dtype=dtype, attributes=cube.attributes(), compression="piz")
    exr = OpenEXR.File(str(path), separate_channels=True)
    channels, header = exr.channels(), exr.header()
    assert channels["R"].pixels.dtype == (np.float16 if dtype == "half" else np.float32)
    assert np.allclose(channels["G"].pixels, image[..., 1], rtol=1e-3)
    assert header["envlight:layout"] == "hcross"
    assert header["envlight:face_order"] == "+X,-X,+Y,-Y,+Z,-Z"
    assert header["envlight:filter"] == "area" and header["envlight:frame"].startswith("opengl-ktx")
    import cv2

    if not cv2.haveImageReader(str(path)):
        pytest.skip(f"this OpenCV {cv2.__version__} build has no OpenEXR codec (cv2.imread cannot read any EXR)")
    read = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert read is not None and np.allclose(read[..., ::-1], image, rtol=1e-3)


@pytest.fixture()
def jpeg_pano(tmp_path):
    from envlight.transfer import linear_to_srgb

    rgb = np.round(linear_to_srgb(pattern(pano_directions(64, 128)) / 2) * 255).astype(np.uint8)
    path = tmp_path / "room.jpg"
    io.write_image(path, rgb, quality=98)
    return path


def test_cli_cubemap_and_equirect_round_trip(tmp_path, capsys, jpeg_pano):
    out = tmp_path / "cube.exr"
    code, _, err = _run(["cubemap", str(jpeg_pano), "-o", str(out)], capsys)
    assert code == 0, err
    header = io.read_exr_attributes(out)
    assert header["envlight:layout"] == "hcross" and header["envlight:face_size"] == "32"
    assert io.read_image_size(out) == (128, 96)
    back = tmp_path / "back.exr"
    code, _, err = _run(["equirect", str(out), "-o", str(back)], capsys)
    assert code == 0, err
    original = io.read_panorama(jpeg_pano).pixels
    restored = io.read_panorama(back).pixels
    assert np.abs(restored - original).mean() < 0.02


@pytest.mark.parametrize(("args", "filter_", "pixel_type"), [
    (["--quality", "fast"], "bilinear", np.float16),
    ([], "area", np.float16),
    (["--quality", "best"], "area", np.float32),
    (["--quality", "best", "--dtype", "half", "--filter", "nearest"], "nearest", np.float16),  # explicit options win
])
def test_cli_quality_presets(tmp_path, capsys, jpeg_pano, args, filter_, pixel_type):
    import OpenEXR

    out = tmp_path / "cube.exr"
    code, _, err = _run(["cubemap", str(jpeg_pano), "-o", str(out), *args], capsys)
    assert code == 0, err
    exr = OpenEXR.File(str(out), separate_channels=True)
    assert exr.header()["envlight:filter"] == filter_
    assert exr.channels()["R"].pixels.dtype == pixel_type


def test_cli_faces_naming_png_and_formats(tmp_path, capsys, jpeg_pano):
    code, _, err = _run(["cubemap", str(jpeg_pano), "--layout", "faces", "-o", str(tmp_path / "sky.png"), "--face-size", "8"], capsys)
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.glob("sky_*.png")) == sorted(f"sky_{f}.png" for f in cm.FACES)
    assert io.read_image_size(tmp_path / "sky_pz.png") == (8, 8)
    code, _, err = _run(["equirect", str(tmp_path / "sky_px.png"), "-o", str(tmp_path / "pano.png")], capsys)
    assert code == 0, err
    assert io.read_image_size(tmp_path / "pano.png") == (32, 16)
    code, _, err = _run(["cubemap", str(jpeg_pano), "--layout", "vcross", "-o", str(tmp_path / "v.hdr")], capsys)
    assert code == 0 and io.read_image_size(tmp_path / "v.hdr") == (96, 128)


def test_cli_errors(tmp_path, capsys, jpeg_pano):
    hdr = tmp_path / "h.exr"
    io.write_exr(hdr, smooth(pano_directions(32, 64)))
    code, _, err = _run(["cubemap", str(hdr), "--format", "png", "-o", str(tmp_path / "x.png")], capsys)
    assert code == 2 and "LDR" in err and not (tmp_path / "x.png").exists()
    code, _, err = _run(["cubemap", str(jpeg_pano), "--filter", "cubic"], capsys)
    assert code == 2
    code, _, err = _run(["cubemap", str(jpeg_pano), "--format", "hdr", "-o", str(tmp_path / "a.exr")], capsys)
    assert code == 2 and "--format" in err
    code, _, err = _run(["cubemap", str(tmp_path / "missing.jpg"), "-o", str(tmp_path / "m.exr")], capsys)
    assert code == 1 and "missing.jpg" in err
    code, _, err = _run(["equirect", str(hdr), "-o", str(tmp_path / "e.exr")], capsys)  # 2:1 is no cube layout
    assert code == 1 and "layout" in err


def test_run_has_a_cached_cubemap_stage(tmp_path, capsys):
    import json

    pano = tmp_path / "pano.exr"
    io.write_exr(pano, smooth(pano_directions(32, 64)))
    args = ["run", str(pano), "-o", str(tmp_path / "out")]
    code, _, err = _run(args, capsys)
    assert code == 0 and "cubemap" in err, err
    folder = tmp_path / "out" / "pano"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["stages"]["cubemap"]["artefacts"] == ["cubemap.exr"]
    assert io.read_exr_attributes(folder / "cubemap.exr")["envlight:layout"] == "hcross"
    assert io.read_image_size(folder / "cubemap.exr") == (64, 48)
    code, _, err = _run(args, capsys)
    assert code == 0 and "up to date" in err


@pytest.mark.parametrize("layout,style", [("hcross", "rotated"), ("vcross", "rotated"), ("vcross", "unrotated"), ("strip", "rotated")])
@pytest.mark.parametrize("scale", [1.0, 1e5])  # 1e5: beyond half range, the unfused route
def test_fused_half_layout_equals_two_steps(layout, style, scale):
    pano = smooth(pano_directions(64, 128)) * np.float32(scale)
    params = cm.CubemapParams(layout=layout, vcross_style=style)
    image, attributes, size = cm.equirect_to_layout(pano, params, dtype=np.float16)
    two_step = cm.assemble(cm.equirect_to_cube(pano, params).faces, layout, vcross_style=style, dtype=np.float16)
    assert image.dtype == np.float16 and size == 32 and attributes["envlight:layout"] == layout
    assert np.array_equal(np.isinf(image), np.isinf(two_step)) and not np.isinf(image).any()
    assert np.allclose(image.astype(np.float32), two_step.astype(np.float32), rtol=1e-3, atol=0)


def _textured(height: int, width: int) -> np.ndarray:
    rng = np.random.default_rng(16)
    pano = rng.uniform(0.0, 4.0, (height, width, 3)).astype(np.float32)
    pano[: height // 8] *= 50.0  # a bright sky band: the polar prefilter and its square matter
    return pano


@pytest.mark.parametrize(("width", "size"), [(256, 64), (250, 61), (256, 20)])
def test_area_filter_row_bands_and_blur_chunks_do_not_change_values(monkeypatch, width, size):
    pano = _textured(width // 2, width)
    params = cm.CubemapParams(face_size=size, layout="vcross")
    whole = cm.equirect_to_cube(pano, params).faces
    whole_layout = cm.equirect_to_layout(pano, params, dtype=np.float16)[0]
    monkeypatch.setattr(cm, "_AREA_BAND_ROWS", 7)  # many bands, the last one short
    monkeypatch.setattr(cm, "_BLUR_CHUNK_ROWS", 3)
    banded = cm.equirect_to_cube(pano, params).faces
    for a, b in zip(whole, banded):
        assert a.dtype == b.dtype == np.float32 and a.tobytes() == b.tobytes()
    banded_layout = cm.equirect_to_layout(pano, params, dtype=np.float16)[0]
    assert banded_layout.dtype == np.float16 and banded_layout.tobytes() == whole_layout.tobytes()
    # the fused half layout holds the same values as faces assembled afterwards
    assert banded_layout.tobytes() == cm.assemble(banded, "vcross", dtype=np.float16).tobytes()


def test_area_filter_leaves_the_panorama_unchanged():
    pano = _textured(128, 256)
    before = pano.copy()
    cm.equirect_to_layout(pano, cm.CubemapParams(face_size=64), dtype=np.float16)
    cm.equirect_to_cube(pano, cm.CubemapParams(face_size=30))
    assert pano.tobytes() == before.tobytes()


def test_release_freed_memory_changes_no_values():
    from envlight.heap import release_freed_memory

    faces = cm.equirect_to_cube(_textured(64, 128)).faces
    copies = [f.copy() for f in faces]
    assert release_freed_memory() is None
    assert all(a.tobytes() == b.tobytes() for a, b in zip(faces, copies))


def test_box_sum_in_place_equals_a_separate_output():
    """The area filter sums the 2x2 corners in place; an OpenCV whose boxFilter ran in
    parallel stripes or read rows after writing them would fail here."""
    import cv2

    rng = np.random.default_rng(3)
    corner = (rng.standard_normal((2049, 2064, 3)) * np.exp(rng.uniform(-20.0, 20.0, (2049, 2064, 3)))).astype(np.float32)
    expected = cv2.boxFilter(corner, -1, (2, 2), normalize=False, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
    out = cv2.boxFilter(corner, -1, (2, 2), dst=corner, normalize=False, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
    assert np.shares_memory(out, corner) and out.tobytes() == expected.tobytes()
