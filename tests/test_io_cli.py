"""Loading panoramas, writing artefacts, and the detect/run commands."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np
import OpenEXR
import pytest
from conftest import CORPUS
from synthetic import SyntheticLight, render_lights, sunny_scene

from envlight import io
from envlight.capture import CaptureParams, photograph
from envlight.errors import ImageShapeError, InputError
from tests.clitools import run_cli as _run


def _write_exr(path, planes: dict[str, np.ndarray]) -> None:
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {k: np.ascontiguousarray(v) for k, v in planes.items()}) as f:
        f.write(str(path))


def _scene(h=64, w=128):
    image, _ = render_lights([SyntheticLight(30.0, 20.0, 4.0, 5000.0, 50.0)], h, w)
    return image


# --------------------------------------------------------------------------- loading


def test_srgb_8bit_is_linearised(tmp_path):
    grey = np.full((8, 16, 3), 128, np.uint8)
    cv2.imwrite(str(tmp_path / "g.png"), grey)
    pano = io.read_panorama(tmp_path / "g.png")
    # IEC 61966-2-1: code 128 → ((128/255 + 0.055)/1.055)^2.4 = 0.2158605
    np.testing.assert_allclose(pano.pixels, 0.2158605, rtol=1e-5)
    assert pano.kind == "ldr" and pano.linearised and pano.clip_level == 1.0
    encoded = io.read_panorama(tmp_path / "g.png", linearise=False)
    np.testing.assert_allclose(encoded.pixels, 128 / 255, rtol=1e-6)


def test_16bit_grey_and_rgba_inputs(tmp_path):
    grey16 = np.full((8, 16), 65535, np.uint16)
    cv2.imwrite(str(tmp_path / "g16.png"), grey16)
    pano = io.read_panorama(tmp_path / "g16.png")
    assert pano.pixels.shape == (8, 16, 3) and pano.bit_depth == 16
    np.testing.assert_allclose(pano.pixels, 1.0)
    rgba = np.zeros((8, 16, 4), np.uint8)
    rgba[..., 2] = 255  # BGRA: red
    rgba[..., 3] = 7
    cv2.imwrite(str(tmp_path / "rgba.png"), rgba)
    pano = io.read_panorama(tmp_path / "rgba.png")
    np.testing.assert_allclose(pano.pixels[0, 0], [1.0, 0.0, 0.0])


@pytest.mark.parametrize("layout", ["RGB", "RGBA", "Y", "half"])
def test_exr_layouts(tmp_path, layout):
    h, w = 8, 16
    value = np.full((h, w), 2.5, np.float32)
    if layout == "Y":
        planes = {"Y": value}
    elif layout == "half":
        planes = {c: value.astype(np.float16) for c in "RGB"}
    else:
        planes = {c: value for c in layout}
    _write_exr(tmp_path / "x.exr", planes)
    pano = io.read_panorama(tmp_path / "x.exr")
    assert pano.pixels.shape == (h, w, 3) and pano.pixels.dtype == np.float32
    np.testing.assert_allclose(pano.pixels, 2.5)
    assert pano.kind == "hdr"


def test_nonfinite_and_negative_pixels_zeroed_and_counted(tmp_path):
    image = np.ones((8, 16, 3), np.float32)
    image[0, 0, 0] = np.nan
    image[0, 1, 1] = np.inf
    image[1, 0, 2] = -0.5
    image[1, 1] = -1.0
    _write_exr(tmp_path / "bad.exr", {c: image[..., i] for i, c in enumerate("RGB")})
    pano = io.read_panorama(tmp_path / "bad.exr")
    assert pano.nonfinite_pixels == 2 and pano.negative_pixels == 2
    assert np.all(np.isfinite(pano.pixels)) and pano.pixels.min() == 0.0


def test_radiance_hdr(tmp_path):
    image = _scene()
    cv2.imwrite(str(tmp_path / "s.hdr"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    pano = io.read_panorama(tmp_path / "s.hdr")
    np.testing.assert_allclose(pano.pixels, image, rtol=0.01, atol=1e-3)  # RGBE: 8-bit mantissa


@pytest.mark.parametrize("columns", [32, 48])
def test_radiance_and_exr_downsampled_in_strips_match_the_whole_image(tmp_path, monkeypatch, columns):
    # detect reads an HDR wider than the analysis width strip by strip; the result must be
    # the whole image's area downsample. Seed 4 at 128 px puts the scanline mark (02 02 00
    # 80) inside the data once, so a strip must skip a false split.
    from envlight.frame import area_downsample

    monkeypatch.setattr(io.decode, "STRIP_ROWS", 8)
    image = np.random.default_rng(4).gamma(0.5, 2.0, (64, 128, 3)).astype(np.float32)
    cv2.imwrite(str(tmp_path / "g.hdr"), image)  # (as BGR: only whole against strips matters)
    assert (tmp_path / "g.hdr").read_bytes().count(bytes((2, 2, 0, 128))) == 65
    io.write_exr(tmp_path / "g.exr", image, dtype="float")
    for name in ("g.hdr", "g.exr"):
        whole = io.read_panorama(tmp_path / name)
        small = io.read_panorama(tmp_path / name, analysis_width=columns)
        np.testing.assert_allclose(small.pixels, area_downsample(whole.pixels, columns), rtol=1e-5, atol=1e-6)
        assert small.source_size == (128, 64) and small.pixels.shape == (columns // 2, columns, 3)
    assert io.decode._read_radiance_small(tmp_path / "g.hdr", columns) is not None  # the strips, not the fallback


def test_aspect_ratio_is_checked(tmp_path):
    cv2.imwrite(str(tmp_path / "sq.png"), np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ImageShapeError, match="not a 2:1"):
        io.read_panorama(tmp_path / "sq.png")
    assert io.read_panorama(tmp_path / "sq.png", allow_aspect=True).pixels.shape == (10, 10, 3)


def test_missing_and_undecodable_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        io.read_panorama(tmp_path / "nope.jpg")
    (tmp_path / "text.jpg").write_text("not an image")
    with pytest.raises(InputError, match="text.jpg"):
        io.read_panorama(tmp_path / "text.jpg")


def test_exr_writer_round_trip_and_half_clamp(tmp_path):
    image = _scene().copy()
    image[0, 0] = 1e6  # beyond half range: clamped to 65504, never inf
    io.write_exr(tmp_path / "f.exr", image, dtype="float", attributes={"envlight:test": "yes"})
    io.write_exr(tmp_path / "h.exr", image, dtype="half")
    np.testing.assert_array_equal(io.read_panorama(tmp_path / "f.exr").pixels, image)
    half = io.read_panorama(tmp_path / "h.exr").pixels
    assert half[0, 0, 0] == 65504.0 and np.all(np.isfinite(half))
    assert io.read_exr_attributes(tmp_path / "f.exr")["envlight:test"] == "yes"
    assert not list(tmp_path.glob(".*tmp*"))  # no temp files left behind


# --------------------------------------------------------------------------- CLI


@pytest.fixture()
def pano_file(tmp_path):
    path = tmp_path / "pano.exr"
    io.write_exr(path, _scene(), dtype="float")
    return path


@pytest.mark.parametrize("yaw", [0.0, 90.0])
def test_overlay_drawn_on_the_early_display_image_is_the_direct_one(tmp_path, pano_file, yaw):
    # detect_file tone-maps the loaded pixels beside detection; with --yaw detection analyses
    # a rolled copy, and the overlay must then be drawn on that copy, not on the early image.
    from envlight import draw
    from envlight.jobs import DetectJob, detect_file, detect_panorama, read_for_detect

    job = DetectJob(yaw_deg=yaw, read_metadata=False)
    detect_file(pano_file, tmp_path / "out" / "pano", job)
    panorama, metadata = read_for_detect(pano_file, job)
    image, _, document = detect_panorama(panorama, job, metadata)
    size = (document["input"]["width"], document["input"]["height"])
    io.write_image(tmp_path / "expected.jpg", draw.overlay(image, document["lights"], source_size=size))
    assert np.array_equal(cv2.imread(str(tmp_path / "out" / "pano" / "overlay.jpg")), cv2.imread(str(tmp_path / "expected.jpg")))


def test_detect_writes_contract_artefacts(tmp_path, pano_file, capsys):
    code, out, err = _run(["detect", str(pano_file), "-o", str(tmp_path / "out"), "--keep-stages"], capsys)
    assert code == 0, err
    folder = tmp_path / "out" / "pano"
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["contrast.exr", "lights.json", "luminance.exr", "mask.png", "normalised.exr", "overlay.jpg", "regions.json"]
    doc = json.loads((folder / "lights.json").read_text())
    assert doc["schema"] == 1 and doc["frame"] == "envlight-v1"
    assert set(doc["input"]) >= {"path", "width", "height", "kind", "linearised", "nonfinite_pixels", "negative_pixels"}
    assert len(doc["lights"]) == 1 and len(doc["ambient"]["sh"]) == 9
    light = doc["lights"][0]
    assert set(light) >= {"direction", "azimuth_deg", "elevation_deg", "pixel", "color_rgb", "cct_kelvin", "duv", "irradiance",
                          "intensity_thesis", "solid_angle_sr", "angular_radius_deg", "peak_radiance", "clipped_fraction"}
    assert light["azimuth_deg"] == pytest.approx(30.0, abs=1.0)
    assert doc["params"]["max_lights"] == 8 and doc["params"]["analysis_width"] == 2048
    mask = cv2.imread(str(folder / "mask.png"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (64, 128) and set(np.unique(mask)) == {0, 1}


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_artefacts_get_the_callers_umask(tmp_path, pano_file, capsys, umask):
    # the atomic writer's temporary file is private (0600); the artefact must not stay so
    import os
    import stat

    previous = os.umask(umask)
    try:
        code, _, err = _run(["-q", "detect", str(pano_file), "-o", str(tmp_path / "out"), "--keep-stages"], capsys)
        assert code == 0, err
        io.write_hdr(tmp_path / "out" / "pano.hdr", _scene())
        io.write_bytes(tmp_path / "out" / "export.txt", b"x")
    finally:
        os.umask(previous)
    files = sorted(p for p in (tmp_path / "out").rglob("*") if p.is_file())
    assert {p.name for p in files} >= {"lights.json", "mask.png", "overlay.jpg", "luminance.exr", "regions.json", "pano.hdr", "export.txt"}
    assert {p.name: oct(stat.S_IMODE(p.stat().st_mode)) for p in files} == {p.name: oct(0o666 & ~umask) for p in files}


def test_detect_json_stdout_is_deterministic(tmp_path, pano_file, capsys):
    code, first, _ = _run(["-q", "detect", str(pano_file), "-o", str(tmp_path / "a"), "--json", "-"], capsys)
    code2, second, _ = _run(["-q", "detect", str(pano_file), "-o", str(tmp_path / "b"), "--json", "-"], capsys)
    assert code == code2 == 0
    assert first == second and json.loads(first)["lights"]
    assert (tmp_path / "a/pano/lights.json").read_bytes() == (tmp_path / "b/pano/lights.json").read_bytes()


def test_multi_file_run_continues_after_failure(tmp_path, pano_file, capsys):
    bad = tmp_path / "broken.jpg"
    bad.write_bytes(b"\xff\xd8 truncated")
    code, out, err = _run(["detect", str(bad), str(pano_file), "-o", str(tmp_path / "out")], capsys)
    assert code == 1
    assert (tmp_path / "out/pano/lights.json").exists()
    lines = [line for line in err.splitlines() if "error" in line]
    assert len(lines) == 1 and "broken.jpg" in lines[0] and "Traceback" not in err
    assert not (tmp_path / "out/broken").exists()


def test_bad_option_value_is_a_usage_error(pano_file, capsys):
    code, _, err = _run(["detect", str(pano_file), "--size-measure", "area"], capsys)
    assert code == 2 and "area" in err


def test_thesis_flag_records_thesis_params(tmp_path, capsys):
    image = (np.clip(_scene() / 50.0, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "ldr.png"), image[..., ::-1])
    code, out, _ = _run(["-q", "detect", str(tmp_path / "ldr.png"), "--thesis", "-o", str(tmp_path / "o"), "--json", "-"], capsys)
    doc = json.loads(out)
    assert code == 0 and doc["input"]["linearised"] is False
    assert doc["params"]["thesis"] is True and doc["params"]["cct_method"] == "thesis"


def test_run_manifest_and_caching(tmp_path, pano_file, capsys):
    args = ["run", str(pano_file), "-o", str(tmp_path / "out")]
    code, _, err = _run(args, capsys)
    assert code == 0 and "ran detect" in err
    manifest = json.loads((tmp_path / "out/pano/manifest.json").read_text())
    assert manifest["input"]["sha256"] == io.file_sha256(pano_file)
    assert "lights.json" in manifest["stages"]["detect"]["artefacts"]
    code, _, err = _run(args, capsys)
    assert code == 0 and "up to date" in err
    code, _, err = _run(args + ["--max-lights", "2"], capsys)  # changed parameter: recomputed
    assert code == 0 and "ran detect" in err


@pytest.mark.parametrize("args, loaded", [(["--help"], []), (["detect", "--help"], ["envlight.cli.detect"])])
def test_help_and_version_are_fast_imports(args, loaded):
    code = (f"import sys, envlight.cli as c\ntry:\n    c.main({args!r})\nexcept SystemExit:\n    pass\n"
            "print('HEAVY', [m for m in ('numpy', 'colour', 'cv2', 'OpenEXR', 'PIL') if m in sys.modules])\n"
            "print('COMMANDS', sorted(m for m in sys.modules if m.startswith('envlight.cli.') and m != 'envlight.cli.options'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "HEAVY []" in out and "detect" in out and f"COMMANDS {loaded!r}" in out
    version = subprocess.run([sys.executable, "-m", "envlight", "--version"], capture_output=True, text=True, check=True)
    assert "envlight, version" in version.stdout


@pytest.mark.parametrize("columns, stored", [("80", True), ("", True), ("120", False)])
@pytest.mark.parametrize("args", [["--help"], ["detect", "--help"], ["cubemap", "-h"]])
def test_the_command_prints_stored_help_without_click(args, columns, stored):
    # the console script (envlight.__main__:main) answers a plain --help at 80 columns (or
    # through a pipe) from envlight._helptexts, exactly as click would print it
    import os

    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"} | ({"COLUMNS": columns} if columns else {})
    code = "import sys, runpy\ntry:\n    runpy.run_module('envlight', run_name='__main__')\nfinally:\n    print('CLICK', 'click' in sys.modules, file=sys.stderr)"
    fast = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env)
    direct = subprocess.run([sys.executable, "-c", "from envlight.cli import main; main()", *args], capture_output=True, text=True, env=env)
    assert fast.returncode == direct.returncode == 0
    assert fast.stdout == direct.stdout and "Usage: envlight" in fast.stdout
    assert f"CLICK {not stored}" in fast.stderr


def test_stored_help_texts_are_current():
    from pathlib import Path

    from envlight.cli.helptext import module_source

    stored = (Path(__file__).parent.parent / "envlight" / "_helptexts.py").read_text(encoding="utf-8")
    assert stored == module_source(), "stale: run python -m envlight.cli.helptext > envlight/_helptexts.py"


@pytest.mark.parametrize("columns", [60, 80, 200])
def test_command_list_of_help_is_the_commands_own(columns):
    # envlight --help lists the commands from cli.SUMMARIES, not importing them: it must read
    # exactly as click's listing made from the commands themselves
    import importlib

    import click

    from envlight import cli

    plain = click.Group("envlight", commands={name: importlib.import_module(module).command for name, module in cli.COMMANDS.items()})
    for group in (plain, cli.cli):
        assert set(group.list_commands(click.Context(group))) == set(cli.SUMMARIES)
    listings = []
    for group in (cli.cli, plain):
        formatter = click.HelpFormatter(width=columns)
        group.format_commands(click.Context(group), formatter)
        listings.append(formatter.getvalue())
    assert listings[0] == listings[1] and "detect" in listings[0]


@pytest.mark.parametrize("preset, expected", [(None, "1"), ("3", "3")])
def test_cli_runs_numpy_with_one_blas_thread_unless_told(preset, expected):
    # main() sets OPENBLAS_NUM_THREADS before numpy loads (importing the CLI must not load it)
    import os

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if preset is not None:
        env["OPENBLAS_NUM_THREADS"] = preset
    code = ("import os, sys\nimport envlight.cli as c\nprint('NUMPY', 'numpy' in sys.modules)\ntry:\n    c.main(['--version'])\n"
            "except SystemExit:\n    pass\nprint('BLAS', os.environ.get('OPENBLAS_NUM_THREADS'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env).stdout
    assert "NUMPY False" in out and f"BLAS {expected}" in out


def test_detection_preparation_runs_once_and_builds_the_cct_table():
    from envlight import cct
    from envlight.jobs import photo

    started = photo.prepare_detection()
    assert photo.prepare_detection() is started
    assert started.result(timeout=60) is None  # finished, and raised nothing
    cct.planckian_table.cache_clear()
    photo._prepare_detection()
    assert cct.planckian_table.cache_info().currsize == 1


@pytest.mark.corpus
def test_corpus_detect_end_to_end(tmp_path, capsys):
    paths = sorted(str(p) for p in CORPUS.glob("*.exr"))
    code, out, err = _run(["-q", "detect", *paths, "-o", str(tmp_path), "--json", "-", "--no-images"], capsys)
    assert code == 0, err
    docs = [json.loads(line) for line in out.splitlines()]
    assert len(docs) == 8
    for doc in docs:
        assert len(doc["lights"]) <= 8
        assert np.all(np.isfinite(doc["ambient"]["sh"]))
        for light in doc["lights"]:
            assert np.linalg.norm(light["direction"]) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize(
    "size, strip_rows",
    [((64, 128), 64), ((64, 128), 8), ((96, 192), 64), ((60, 120), 64), ((60, 120), 8)],  # one strip; 8 strips
)  # (threads); factor 6: strips of 60 rows, the last one short; a non-integer factor: across, then down
def test_loader_downsample_matches_decode_then_resize(tmp_path, monkeypatch, size, strip_rows):
    from envlight.clipping import analysis_image

    monkeypatch.setattr(io.decode, "STRIP_ROWS", strip_rows)
    rng = np.random.default_rng(3)
    codes = rng.integers(0, 255, size=(*size, 3), dtype=np.uint8)  # nothing clipped but the patch
    codes[5:9, 10:20] = 255  # a clipped patch across a strip boundary (8-row strips)
    cv2.imwrite(str(tmp_path / "p.png"), codes)
    small = io.read_panorama(tmp_path / "p.png", analysis_width=32)
    full = io.read_panorama(tmp_path / "p.png")
    image, clipped = analysis_image(full.pixels, 32, clip_level=1.0)
    np.testing.assert_allclose(small.pixels, image, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(small.clipped, clipped, atol=1e-6)
    assert small.source_size == (size[1], size[0]) and small.input_record()["width"] == size[1]


def test_lights_json_matches_the_published_schema(tmp_path, pano_file, capsys):
    import jsonschema
    from conftest import ROOT

    schema = json.loads((ROOT / "docs" / "lights.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    code, out, _ = _run(["-q", "detect", str(pano_file), "-o", str(tmp_path / "o"), "--json", "-"], capsys)
    assert code == 0
    jsonschema.validate(json.loads(out), schema)
    broken = json.loads(out)
    broken["lights"][0]["direction"] = [2.0, 0.0, 0.0]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(broken, schema)


def test_every_irradiance_source_follows_the_schema(tmp_path, capsys):
    # an LDR lamp in a dark room gets an estimate (or, with recover=clip-gain, the clip
    # prior); an HDR scene's adaptive rig is fitted
    import jsonschema
    from conftest import ROOT

    schema = json.loads((ROOT / "docs" / "lights.schema.json").read_text())
    room = np.full((128, 256, 3), 0.02, np.float32)
    lamp, _ = render_lights([SyntheticLight(40.0, 30.0, 3.0, 3000.0, 50.0)], 128, 256, background=room)
    io.write_image(tmp_path / "room.png", np.round(np.clip(lamp, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8))
    io.write_exr(tmp_path / "scene.exr", _scene())
    # and a sunny photo: an estimated sun, with its kind and its direction's uncertainty
    io.write_image(tmp_path / "sunny.jpg", photograph(sunny_scene()[0], CaptureParams("mean")), quality=90)
    seen, fields, uncertain_others = set(), set(), []
    cases = (("room.png", []), ("room.png", ["--recover", "clip-gain"]), ("scene.exr", []), ("sunny.jpg", []), ("sunny.jpg", ["--rig", "full"]))
    for out_dir, (name, options) in enumerate(cases):
        code, out, err = _run(["-q", "detect", str(tmp_path / name), "-o", str(tmp_path / f"o{out_dir}"), "--no-metadata", "--json", "-", *options], capsys)
        assert code == 0, err
        document = json.loads(out)
        jsonschema.validate(document, schema)
        seen |= {light["irradiance_source"] for light in document["lights"]}
        fields |= {key for light in document["lights"] for key in light}
        uncertain_others += [light for light in document["lights"] if light.get("kind") != "sun" and "direction_uncertainty_deg" in light]
    assert {"estimated", "clip-prior", "fitted"} <= seen, seen
    assert {"kind", "irradiance_range", "cues", "direction_uncertainty_deg"} <= fields, fields
    assert not uncertain_others  # the room's estimated lamp states none: only a sun placed in a glow does
    broken = json.loads(out)
    (sun,) = [light for light in broken["lights"] if light.get("kind") == "sun"]
    sun["direction_uncertainty_deg"] = -1.0
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(broken, schema)


def test_overlay_circles_each_light_at_its_scaled_position():
    from envlight.draw import overlay

    image = np.zeros((64, 128, 3), np.float32)
    light = {"pixel": [255.5, 63.5], "angular_radius_deg": 5.0, "cct_kelvin": 3000.0}  # file is 512x256
    canvas = overlay(image, [light], source_size=(512, 256))
    yellow = (canvas[..., 0] > 200) & (canvas[..., 1] > 150) & (canvas[..., 2] < 100)
    rows, cols = np.nonzero(yellow)
    assert rows.size > 0
    ring = np.hypot(rows - 15.5, cols - 63.5)  # the light's centre in the 128x64 canvas
    # radius: angular radius in canvas pixels + 4 (5 here), at least 8 px x the canvas scale (0.4)
    assert np.median(ring) == pytest.approx(5.0, abs=1.0)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_tiff_8_and_16_bit(tmp_path, dtype):
    top = np.iinfo(dtype).max
    codes = np.zeros((8, 16, 3), dtype)
    codes[..., 1] = top  # BGR: green at full scale
    cv2.imwrite(str(tmp_path / "p.tif"), codes)
    pano = io.read_panorama(tmp_path / "p.tif")
    assert pano.bit_depth == (8 if dtype == np.uint8 else 16)
    np.testing.assert_allclose(pano.pixels[0, 0], [0.0, 1.0, 0.0])


def test_run_chains_detect_pseudo_hdr_and_cubemap_for_ldr(tmp_path, capsys):
    image = (np.clip(_scene() / 50.0, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "ldr.jpg"), image[..., ::-1])
    args = ["run", str(tmp_path / "ldr.jpg"), "-o", str(tmp_path / "out")]
    code, _, err = _run(args, capsys)
    assert code == 0 and "ran detect, pseudo_hdr, cubemap" in err
    folder = tmp_path / "out" / "ldr"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert list(manifest["stages"]) == ["detect", "pseudo_hdr", "cubemap"]
    assert manifest["stages"]["pseudo_hdr"]["artefacts"] == ["hdr.exr"]
    assert io.read_exr_attributes(folder / "cubemap.exr")  # an EXR the cube map stage wrote
    hdr = io.read_panorama(folder / "hdr.exr").pixels
    assert np.all(np.isfinite(hdr)) and hdr.max() > 0
    code, _, err = _run(args, capsys)
    assert code == 0 and "up to date" in err
    for stage in manifest["stages"].values():  # as the version before per-stage revisions recorded them: 3 for every stage
        stage["params"]["revision"] = 3
    (folder / "manifest.json").write_text(json.dumps(manifest))
    code, _, err = _run(args, capsys)
    assert code == 0 and "ran detect" in err and "pseudo_hdr" not in err and "cubemap" not in err, err  # only detect changed since
