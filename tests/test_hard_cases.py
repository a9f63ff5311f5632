"""Hard cases, round two (issue 18): calendar edges, metadata that claims too much,
unbounded sizes, finite input with infinite arithmetic, nonsense exposure times — and a
fuzz test of the metadata readers. Exit 4 ("internal error") must never happen.

Every file is made here; see docs/robustness.md ("Round two" and "Limits").
"""

from __future__ import annotations

import json
import math
import os
import struct
import subprocess
import sys
import tracemalloc
import zlib
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from envlight import io, limits
from envlight.errors import InputError, ParameterError
from envlight.jobs import DetectJob, detect_file
from envlight.metadata import PanoCrop, PhotoMetadata, PhotoOverrides, parse_gpano, parse_metadata, parse_time_option
from tests.clitools import run_cli as _run
from tests.test_metadata import gpano_xmp, write_jpeg

#: ENVLIGHT_HYPOTHESIS_SCALE=10 runs ten times the examples (as tests/test_properties.py).
SCALE = float(os.environ.get("ENVLIGHT_HYPOTHESIS_SCALE", "1"))


def examples(n: int) -> settings:
    return settings(max_examples=max(1, int(n * SCALE)), deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def scene(height: int = 32, width: int = 64) -> np.ndarray:
    """A dim room with one bright lamp (8-bit RGB)."""
    rgb = np.full((height, width, 3), 60, np.uint8)
    rgb[height // 4 : height // 4 + 2, width // 3 : width // 3 + 2] = 255
    return rgb


def assert_finite_metadata(meta: PhotoMetadata) -> None:
    """What a metadata reader returns: finite numbers, in range, and a JSON-safe record."""
    for value in (meta.heading_deg, meta.latitude, meta.longitude, meta.altitude_m):
        assert value is None or math.isfinite(value)
    assert meta.heading_deg is None or 0.0 <= meta.heading_deg < 360.0
    assert meta.latitude is None or -90.0 <= meta.latitude <= 90.0
    assert meta.utc_offset_minutes is None or abs(meta.utc_offset_minutes) <= 14 * 60
    assert meta.time_utc is None or meta.time_utc.utcoffset().total_seconds() == 0.0
    if meta.crop is not None:
        assert all(isinstance(v, int) and v >= 0 for v in meta.crop.record().values())
        assert meta.crop.full_width == 2 * meta.crop.full_height
    json.dumps(meta.record(), allow_nan=False)


# --------------------------------------------------------------------------- 1. calendar edges


def test_calendar_edge_capture_times_are_ignored_with_a_warning(tmp_path: Path) -> None:
    """9999-12-31 23:59:59 at −14:00, and 0001-01-01 00:00 with the zone guessed from
    longitude 170° E (+11:00), fall outside datetime's calendar in UTC: they raised
    OverflowError out of resolve_time (exit 4). Now the time is unused, with a warning."""
    late = write_jpeg(tmp_path / "late.jpg", scene(), exif={0x9003: "9999:12:31 23:59:59", 0x9011: "-14:00"})
    early = write_jpeg(tmp_path / "early.jpg", scene(), exif={0x9003: "0001:01:01 00:00:00"},
                       gps={1: "N", 2: (10.0, 0.0, 0.0), 3: "E", 4: (170.0, 0.0, 0.0)})
    for path, zone in ((late, "UTC-14:00"), (early, "UTC+11:00")):
        metadata = detect_file(path, None, DetectJob(images=False)).document["metadata"]
        assert metadata["time_utc"] is None and metadata["time_source"] is None
        assert any(zone in w and "outside the calendar" in w for w in metadata["warnings"]), metadata["warnings"]
    # the GPS UTC stamp at the calendar's last second (+ its time of day) overflowed too
    meta = parse_metadata(None, {}, {"GPSDateStamp": "9999:12:31", "GPSTimeStamp": (23.0, 59.0, 60.5)})
    assert meta.time_utc is None
    # a wall clock 8000 years from its GPS stamp gives no ±14 h offset
    meta = parse_metadata(None, {"DateTimeOriginal": "9999:12:31 23:59:59"}, {"GPSDateStamp": "2000:01:01", "GPSTimeStamp": (0.0, 0.0, 0.0)})
    assert meta.utc_offset_minutes is None and meta.time_utc == datetime(2000, 1, 1, tzinfo=timezone.utc)
    assert_finite_metadata(meta)


def test_calendar_ends_that_can_be_placed_still_are() -> None:
    meta = parse_metadata(None, {"DateTimeOriginal": "0001:01:01 00:00:00", "OffsetTimeOriginal": "-14:00"}, {})
    assert meta.time_utc == datetime(1, 1, 1, 14, tzinfo=timezone.utc) and meta.time_source == "exif-offset"
    meta = parse_metadata(None, {"DateTimeOriginal": "9999:12:31 23:59:59", "OffsetTimeOriginal": "+00:00"}, {})
    assert meta.time_utc == datetime(9999, 12, 31, 23, 59, 59, tzinfo=timezone.utc)


@pytest.mark.parametrize("args, fragment", [
    (["--time", "9999-12-31T23:59:59-14:00"], "cannot be placed in UTC"),
    (["--time", "0001-01-01T00:00:00+01:00"], "cannot be placed in UTC"),
    (["--time", "9999-12-31T20:00:00"], "at any offset within ±14:00"),  # naive: the file's zone could push it out
    (["--time", "9999-12-31T20:00:00", "--utc-offset", "-7"], "cannot be placed in UTC"),
    (["--time", "2024-06-21T12:00:00+20:00"], "within ±14:00"),
])
def test_time_option_outside_the_calendar_is_exit_2(tmp_path: Path, capsys, args: list[str], fragment: str) -> None:
    path = write_jpeg(tmp_path / "p.jpg", scene())
    code, out, err = _run(["detect", str(path), "-o", str(tmp_path / "out"), *args], capsys)
    assert code == 2 and fragment in err and "Traceback" not in err and out == ""
    assert not (tmp_path / "out").exists()


def test_time_override_at_the_calendar_end() -> None:
    late = parse_time_option("9999-12-31T09:59:59")
    assert PhotoOverrides(time=late, utc_offset_minutes=-14 * 60).time == late  # 23:59:59 UTC: the last second
    with pytest.raises(ParameterError, match="cannot be placed in UTC"):
        PhotoOverrides(time=parse_time_option("9999-12-31T10:00:00"), utc_offset_minutes=-14 * 60)


def test_batch_of_calendar_edge_photos_writes_every_lights_json(tmp_path: Path, capsys) -> None:
    folder = tmp_path / "in"
    folder.mkdir()
    write_jpeg(folder / "a_late.jpg", scene(), exif={0x9003: "9999:12:31 23:59:59", 0x9011: "-14:00"})
    write_jpeg(folder / "b_early.jpg", scene(), exif={0x9003: "0001:01:01 00:00:00"}, gps={1: "S", 2: (1.0, 0.0, 0.0), 3: "E", 4: (179.0, 0.0, 0.0)})
    write_jpeg(folder / "c_plain.jpg", scene(), exif={0x9003: "2024:06:21 12:00:00", 0x9011: "+02:00"})
    code, _, err = _run(["-q", "detect", str(folder), "-o", str(tmp_path / "out"), "--no-images"], capsys)
    assert code == 0, err
    assert all((tmp_path / "out" / stem / "lights.json").exists() for stem in ("a_late", "b_early", "c_plain"))


# --------------------------------------------------------------------------- 2. oversized metadata


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png_with_text(rgb: np.ndarray, chunks: list[tuple[bytes, bytes]]) -> bytes:
    """An 8-bit RGB PNG with extra chunks (kind, data) before its image data."""
    h, w = rgb.shape[:2]
    raw = b"".join(b"\x00" + rgb[r].tobytes() for r in range(h))
    body = _png_chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    body += b"".join(_png_chunk(kind, data) for kind, data in chunks)
    return b"\x89PNG\r\n\x1a\n" + body + _png_chunk(b"IDAT", zlib.compress(raw)) + _png_chunk(b"IEND", b"")


BIG_XMP = gpano_xmp({"PoseHeadingDegrees": 90}) + b" " * (5 << 20)  # 5 MB, compresses to a few kB


@pytest.mark.parametrize("kind, chunk", [
    ("compressed iTXt", (b"iTXt", b"XML:com.adobe.xmp\x00\x01\x00\x00\x00" + zlib.compress(BIG_XMP))),
    ("compressed zTXt", (b"zTXt", b"Comment\x00\x00" + zlib.compress(BIG_XMP))),
    ("plain iTXt", (b"iTXt", b"XML:com.adobe.xmp\x00\x00\x00\x00\x00" + BIG_XMP)),
])
def test_png_with_oversized_metadata_is_processed_with_a_warning(tmp_path: Path, capsys, kind: str, chunk: tuple[bytes, bytes]) -> None:
    """A 512x256 PNG with a 5 MB *compressed* XMP chunk was refused (exit 1, "Decompressed
    data too large for PngImagePlugin.MAX_TEXT_CHUNK"); the plain one only warned."""
    path = tmp_path / "meta.png"
    path.write_bytes(png_with_text(scene(256, 512), [chunk]))
    assert io.read_image_size(path) == (512, 256)
    code, _, err = _run(["-q", "detect", str(path), "-o", str(tmp_path / "out"), "--no-images"], capsys)
    assert code == 0, err
    metadata = json.loads((tmp_path / "out/meta/lights.json").read_text())["metadata"]
    assert any("ignored" in w for w in metadata["warnings"]), metadata["warnings"]
    assert metadata["heading_deg"] is None  # the oversized packet's GPano is not used


def test_oversized_png_text_keeps_the_rest_of_the_metadata(tmp_path: Path) -> None:
    """Pillow is asked again with such chunks skipped, so EXIF in the same file still counts."""
    from PIL import Image

    exif = Image.Exif()
    exif.get_ifd(0x8769).update({0x9003: "2024:06:21 12:00:00", 0x9011: "+02:00"})
    exif_data = exif.tobytes()[6:] if exif.tobytes().startswith(b"Exif\x00\x00") else exif.tobytes()
    path = tmp_path / "both.png"
    path.write_bytes(png_with_text(scene(), [(b"iTXt", b"XML:com.adobe.xmp\x00\x01\x00\x00\x00" + zlib.compress(BIG_XMP)), (b"eXIf", exif_data)]))
    raw = io.read_photo_metadata(path)
    assert raw.xmp is None and raw.exif.get("OffsetTimeOriginal") == "+02:00"
    assert any("oversized metadata ignored" in p for p in raw.problems)


# --------------------------------------------------------------------------- 3. the declared canvas


def _gpano_crop(full_w: int, full_h: int, w: int, h: int, left: int = 0, top: int = 0) -> bytes:
    return gpano_xmp({"ProjectionType": "equirectangular", "FullPanoWidthPixels": full_w, "FullPanoHeightPixels": full_h,
                      "CroppedAreaLeftPixels": left, "CroppedAreaTopPixels": top,
                      "CroppedAreaImageWidthPixels": w, "CroppedAreaImageHeightPixels": h})


def test_gpano_canvas_over_max_pixels_is_ignored(tmp_path: Path, capsys) -> None:
    """A small JPEG whose GPano claims a 20000x10000 canvas allocated all of it with
    --quality best (past 3 GB). The canvas counts against --max-pixels: over it, the crop
    is ignored with a warning and the image is taken as it is."""
    path = write_jpeg(tmp_path / "claims.jpg", scene(64, 128), xmp=_gpano_crop(20000, 10000, 128, 64))
    code, _, err = _run(["-q", "detect", str(path), "-o", str(tmp_path / "out"), "--quality", "best", "--no-images"], capsys)
    assert code == 0, err
    document = json.loads((tmp_path / "out/claims/lights.json").read_text())
    assert document["metadata"]["crop"] is None
    assert any("over --max-pixels=134217728; crop ignored" in w for w in document["metadata"]["warnings"])
    # a lower --max-pixels drops a canvas the default allows
    code, _, _ = _run(["-q", "detect", str(path), "-o", str(tmp_path / "low"), "--max-pixels", "100000", "--no-images"], capsys)
    assert code == 0


def test_tiny_crop_in_a_huge_canvas_is_analysed_at_a_bounded_size(tmp_path: Path) -> None:
    """Under --max-pixels (16000x8000) but around a 128x64 crop: with --quality best the
    canvas took 10 GB and 31 s. It is now at most CANVAS_FACTOR × the stored pixels (or
    2048x1024): the traced peak (214 MB measured) stays far below the 2 GB that the full
    canvas's four float32 planes alone would take."""
    from envlight.jobs import DEFAULT_ANALYSIS_WIDTH, quality_job
    from envlight.jobs.sphere import CANVAS_FACTOR, canvas_width

    path = write_jpeg(tmp_path / "tiny_crop.jpg", scene(64, 128), xmp=_gpano_crop(16000, 8000, 128, 64, left=500, top=3000))
    tracemalloc.start()
    try:
        document = detect_file(path, None, quality_job("best", images=False)).document
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert document["metadata"]["crop"]["full_width"] == 16000  # the crop is used...
    assert peak < 500e6, peak  # ...on a bounded canvas
    crop = PanoCrop(16000, 8000, 500, 3000, 128, 64)
    assert canvas_width(crop, (64, 128), None) == int(math.sqrt(2 * DEFAULT_ANALYSIS_WIDTH**2 // 2))
    assert canvas_width(crop, (2000, 4000), None) == int(math.sqrt(2 * CANVAS_FACTOR * 2000 * 4000))
    assert canvas_width(crop, (4000, 8000), 2048) == 2048


# --------------------------------------------------------------------------- 4. sizes a user asks for


def test_cubemap_face_size_is_bounded_and_no_thread_traceback(tmp_path: Path) -> None:
    """--face-size 65536 began allocating 288 GiB, and the map-building thread's traceback
    reached stderr. Now: exit 2 before any work, one line, no traceback (real process)."""
    path = write_jpeg(tmp_path / "pano.jpg", scene())
    for args, fragment in ((["--face-size", "65536"], "1<=x<=2048"),
                           (["--face-size", "1024", "--max-pixels", "1000000"], "over --max-pixels=1000000")):
        run = subprocess.run([sys.executable, "-m", "envlight", "cubemap", str(path), "-o", str(tmp_path / "c.exr"), *args],
                             capture_output=True, text=True, timeout=20, cwd=tmp_path)
        assert run.returncode == 2, run.stderr
        assert fragment in run.stderr and "Traceback" not in run.stderr
        assert not (tmp_path / "c.exr").exists()


def test_cube_map_thread_failure_is_reported_once_by_the_caller(tmp_path: Path, monkeypatch) -> None:
    """The head-start thread swallows its failure (pytest would report an unhandled thread
    exception as an error here); the main thread's own call raises it, once."""
    import envlight.cubemap as cubemap
    from envlight.jobs import cube

    calls = []

    def failing(*args, **kwargs):
        calls.append(args)
        raise MemoryError("Unable to allocate 288. GiB")

    monkeypatch.setattr(cube, "prepare", failing)
    path = write_jpeg(tmp_path / "pano.jpg", scene())
    panorama = cube.read_prepared(str(path), cubemap.CubemapParams(face_size=16))
    assert panorama.width == 64 and len(calls) == 1


def test_resolved_face_size_is_capped() -> None:
    from envlight.cubemap import CubemapParams

    assert CubemapParams().resolved_face_size(65536) == limits.MAX_FACE_SIZE
    assert CubemapParams().resolved_face_size(512) == 128
    with pytest.raises(ParameterError, match="2048"):
        CubemapParams(face_size=limits.MAX_FACE_SIZE + 1)


@pytest.fixture(scope="module")
def small_files(tmp_path_factory) -> dict[str, str]:
    folder = tmp_path_factory.mktemp("bounds")
    pano = write_jpeg(folder / "pano.jpg", scene())
    rig = folder / "rig.json"
    rig.write_text(json.dumps({"lights": [], "ambient": {"sh": [[0.1, 0.1, 0.1]] + [[0.0] * 3] * 8}}))
    return {"pano": str(pano), "rig": str(rig), "dir": str(folder)}


@pytest.mark.parametrize("command", [
    "preview {pano} -o {dir}/p.png --width 5000",
    "preview {pano} -o {dir}/p.png --width 4096 --height 4096",  # each side allowed, the product not
    "preview {pano} -o {dir}/p.png --height 5000",
    "eval {rig} --truth {pano} --normals 5001",
    "eval {rig} --truth {pano} --truth-width 1025",
    "detect {pano} -o {dir}/o --max-lights 1000",
    "detect {pano} -o {dir}/o --rounds 100",
    "detect {pano} -o {dir}/o --analysis-width 100000",
    "detect {pano} -o {dir}/o -j 1000",
    "detect {pano} -o {dir}/o --max-pixels 8589934592",
    "detect {pano} -o {dir}/o --alpha 1e308",  # overflowed float32 (RuntimeWarnings on stderr)
    "detect {pano} -o {dir}/o --beta -1e10",
    "detect {pano} -o {dir}/o --yaw inf",
    "detect {pano} -o {dir}/o --yaw nan",
    "detect {pano} -o {dir}/o --yaw 1e300",
    "equirect {pano} -o {dir}/e.exr --width 8194",
    "export {rig} --to gltf -o - --scale 1e13",
    "cubemap {pano} -o {dir}/c.exr --face-size 2049",
    "hdr " + " ".join(["{pano}"] * 17) + " -o {dir}/h.exr --ev=" + ",".join(["0"] * 17),
])
def test_sizes_past_their_bound_are_exit_2(small_files: dict[str, str], capsys, command: str) -> None:
    code, out, err = _run(command.format(**small_files).split(), capsys)
    assert code == 2, err
    assert "Traceback" not in err and "internal error" not in err and out == ""
    assert not any((Path(small_files["dir"]) / name).exists() for name in ("p.png", "o", "e.exr", "c.exr", "h.exr"))


def test_equirect_output_counts_against_max_pixels(tmp_path: Path, capsys) -> None:
    cube = tmp_path / "cube.exr"
    code, _, err = _run(["-q", "cubemap", str(write_jpeg(tmp_path / "p.jpg", scene())), "-o", str(cube), "--face-size", "8"], capsys)
    assert code == 0, err
    code, _, err = _run(["equirect", str(cube), "-o", str(tmp_path / "e.exr"), "--width", "4096", "--max-pixels", "1000000"], capsys)
    assert code == 2 and "over --max-pixels=1000000" in err and not (tmp_path / "e.exr").exists()


# --------------------------------------------------------------------------- 5. huge rig values


def _rig(value: float) -> dict:
    return {"frame": "envlight-v1", "input": {"path": "pano.exr"},
            "lights": [{"direction": [0.0, 1.0, 0.0], "irradiance": [value] * 3, "angular_radius_deg": 1.0}],
            "ambient": {"sh": [[value] * 3] * 9}}


def test_rig_with_huge_finite_values_is_refused_naming_the_field(tmp_path: Path, capsys) -> None:
    """irradiance and SH of 1e300: eval overflowed (exit 4 after RuntimeWarnings), export
    --scale 1e10 made inf (exit 4). Now exit 1, one line naming the file and the field."""
    huge = tmp_path / "huge.json"
    huge.write_text(json.dumps(_rig(1e300)))
    truth = tmp_path / "truth.exr"
    io.write_exr(truth, np.ones((16, 32, 3), np.float32))
    for args in (["eval", str(huge), "--truth", str(truth)], ["export", str(huge), "--to", "gltf", "--scale", "1e10", "-o", "-"]):
        code, out, err = _run(args, capsys)
        assert code == 1 and out == "", err
        assert len(err.strip().splitlines()) == 1 and "huge.json" in err and "ambient.sh[0][0]=1e+300" in err


@pytest.mark.parametrize("target", ["gltf", "threejs", "unity", "blender", "arcore"])
def test_rig_values_at_the_ceiling_export_finite_at_the_largest_scale(tmp_path: Path, capsys, target: str) -> None:
    rig = tmp_path / "big.json"
    rig.write_text(json.dumps(_rig(limits.RIG_VALUE_CEILING)))
    code, out, err = _run(["export", str(rig), "--to", target, "--scale", str(limits.MAX_EXPORT_SCALE), "-o", "-"], capsys)
    assert code == 0, err
    if target != "blender":
        json.loads(out, parse_constant=lambda name: pytest.fail(f"{name} in the export"))
    assert "inf" not in out.lower().replace("info", "")


def test_eval_and_preview_at_the_ceiling_are_finite(tmp_path: Path, capsys) -> None:
    rig = tmp_path / "big.json"
    rig.write_text(json.dumps(_rig(limits.RIG_VALUE_CEILING)))
    truth = tmp_path / "truth.exr"
    io.write_exr(truth, np.ones((16, 32, 3), np.float32))
    code, out, err = _run(["-q", "eval", str(rig), "--truth", str(truth)], capsys)
    assert code == 0 and err == ""
    json.loads(out, parse_constant=lambda name: pytest.fail(f"{name} in eval's JSON"))
    code, _, err = _run(["-q", "preview", str(truth), "--lights", str(rig), "-o", str(tmp_path / "p.png"), "--width", "32", "--height", "16"], capsys)
    assert code == 0 and err == ""


@pytest.mark.parametrize("document, fragment", [
    ({**_rig(1.0), "input": "pano.exr"}, None),  # export read input.path of a string: AttributeError
    ({**_rig(1.0), "effects": "soft"}, "effects must be an object"),
    ({**_rig(1.0), "effects": {"lights": [{"shadow": "blurry"}]}}, "effects.lights"),
    ({**_rig(1.0), "effects": {"shadows": {"effective_radius_deg": "wide"}}}, "effective_radius_deg"),
])
def test_rig_side_fields_of_the_wrong_type(tmp_path: Path, capsys, document: dict, fragment: str | None) -> None:
    rig = tmp_path / "odd.json"
    rig.write_text(json.dumps(document))
    truth = tmp_path / "truth.exr"
    io.write_exr(truth, np.ones((16, 32, 3), np.float32))
    code, _, err = _run(["export", str(rig), "--to", "blender", "-o", "-"], capsys)
    assert code == 0, err
    code, _, err = _run(["-q", "preview", str(truth), "--lights", str(rig), "-o", str(tmp_path / "p.png"), "--width", "32", "--height", "16"], capsys)
    assert (code, fragment is None or fragment in err) == ((0, True) if fragment is None else (2, True)), err


def test_rig_light_count_is_bounded(tmp_path: Path, capsys) -> None:
    """A lights.json of 10000 lights took preview 46 s at 640x360: a rig has at most
    MAX_LIGHTS lights, and preview's lights × pixels are bounded."""
    light = {"direction": [0.0, 1.0, 0.0], "irradiance": [1.0, 1.0, 1.0]}
    many = tmp_path / "many.json"
    many.write_text(json.dumps({**_rig(1.0), "lights": [light] * (limits.MAX_LIGHTS + 1)}))
    truth = tmp_path / "truth.exr"
    io.write_exr(truth, np.ones((16, 32, 3), np.float32))
    code, _, err = _run(["eval", str(many), "--truth", str(truth)], capsys)
    assert code == 1 and f"{limits.MAX_LIGHTS + 1} lights; a rig has at most {limits.MAX_LIGHTS}" in err
    full = tmp_path / "full.json"
    full.write_text(json.dumps({**_rig(1.0), "lights": [light] * limits.MAX_LIGHTS}))
    code, _, err = _run(["preview", str(truth), "--lights", str(full), "-o", str(tmp_path / "p.png"), "--width", "2048", "--height", "1024"], capsys)
    assert code == 2 and "lights × pixels" in err and not (tmp_path / "p.png").exists()


def test_json_nested_too_deeply_is_a_bad_input(tmp_path: Path, capsys) -> None:
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    code, _, err = _run(["export", str(deep), "--to", "gltf", "-o", "-"], capsys)
    assert code == 1 and "nested too deeply" in err


# --------------------------------------------------------------------------- more hard cases


@pytest.mark.parametrize("shape", [(1, 2), (1, 64), (2, 4), (3, 7)])
def test_aligning_tiny_frames(shape: tuple[int, int]) -> None:
    """--align on frames shorter than 2^6 pixels failed an OpenCV assertion (exit 4); a 1x1
    frame crashed the process. Fewer pyramid levels are used, or none (a note) under 2 px."""
    from envlight.hdr import MergeParams, merge_bracket

    rng = np.random.default_rng(3)
    frames = [rng.integers(0, 256, (*shape, 3), dtype=np.uint8) for _ in range(3)]
    result = merge_bracket(frames, [0.01, 0.04, 0.16], MergeParams(align=True))
    assert np.isfinite(result.radiance).all()
    assert (shape[0] < 2) == any("too small to align" in n for n in result.notes)


def test_a_tiny_negative_heading_wraps_into_0_360() -> None:
    """Found by the fuzz test: −1e-300 % 360 is 360.0 in floating point."""
    assert parse_metadata(gpano_xmp({"PoseHeadingDegrees": -1e-300}), {}, {}).heading_deg == 0.0
    assert PhotoOverrides(heading_deg=-1e-300).apply(PhotoMetadata()).heading_deg == 0.0


@pytest.mark.parametrize("dtype, code", [(np.float64, 0), (np.int16, 1), (np.int32, 1), (np.int8, 1)])
def test_tiff_sample_types(tmp_path: Path, capsys, dtype: type, code: int) -> None:
    """An RGB TIFF of float64 or signed integers reached OpenCV's colour conversion, which
    refuses them (exit 4). float64 is now read as HDR like float32 (values past float32
    become inf, then 0 and counted); signed integers are a one-line error."""
    import cv2

    path = tmp_path / "samples.tif"
    values = np.full((16, 32, 3), 3, dtype)
    if dtype == np.float64:
        values[0, 0] = 1e300
    assert cv2.imwrite(str(path), values)
    status, _, err = _run(["-q", "detect", str(path), "-o", str(tmp_path / "out"), "--no-images"], capsys)
    assert status == code, err
    if code:
        assert f"unsupported sample type {np.dtype(dtype).name}" in err and len(err.strip().splitlines()) == 1
    else:
        document = json.loads((tmp_path / "out/samples/lights.json").read_text())
        assert document["input"]["kind"] == "hdr" and document["input"]["nonfinite_pixels"] == 1


def test_subnormal_hdr_pixels_read_as_zero(tmp_path: Path, capsys) -> None:
    """An EXR of 1e-45 (subnormal) pixels: eq 4.3's 2 / (min + max) overflowed float32
    (a RuntimeWarning on stderr, inf in normalised.exr). They are read as 0 now, so the
    image is black; the 1e-8 … 1e8 range of round one is untouched."""
    path = tmp_path / "subnormal.exr"
    pixels = np.full((16, 32, 3), 1e-45, np.float32)
    pixels[0, 0] = 1e-8
    io.write_exr(path, pixels)
    read = io.read_panorama(path).pixels
    assert read[0, 0, 0] == np.float32(1e-8) and np.count_nonzero(read) == 3
    code, _, err = _run(["detect", str(path), "-o", str(tmp_path / "out"), "--keep-stages", "--no-images"], capsys)
    assert code == 0 and "Warning" not in err
    for stage in ("luminance", "contrast", "normalised"):
        assert np.isfinite(io.read_panorama(tmp_path / "out/subnormal" / f"{stage}.exr", allow_aspect=True).pixels).all()


def test_pseudo_hdr_of_a_one_row_image(tmp_path: Path, capsys) -> None:
    """OpenCV's response calibration asserted on a 20000x1 image (exit 4): sRGB with a note."""
    from PIL import Image

    path = tmp_path / "row.png"
    Image.fromarray(np.random.default_rng(0).integers(0, 256, (1, 20000, 3), dtype=np.uint8)).save(path)
    code, _, err = _run(["hdr", str(path), "-o", str(tmp_path / "row.exr"), "--allow-aspect"], capsys)
    assert code == 0 and "calibration impossible on 20000x1 frames" in err and (tmp_path / "row.exr").exists()


def test_xmp_with_an_unknown_encoding_is_a_warning() -> None:
    """expat raises LookupError (not ParseError) for encoding='foo': it escaped parse_gpano."""
    fields, warnings = parse_gpano(b"<?xml version='1.0' encoding='foo'?><a/>")
    assert fields == {} and "LookupError" in warnings[0]


def test_batch_unexpected_exception_is_that_inputs_line(tmp_path: Path, capsys, monkeypatch) -> None:
    """One input's unexpected exception (a bug) is its own failure line; the others are
    still written; the exit code is the largest kind: 4 beats a bad input's 1."""
    from envlight.jobs import photo

    real = photo.detect_photo

    def buggy(panorama, job, metadata=None, **kwargs):
        if "boom" in panorama.path:
            raise RuntimeError("simulated bug")
        return real(panorama, job, metadata, **kwargs)

    monkeypatch.setattr(photo, "detect_photo", buggy)
    good = write_jpeg(tmp_path / "good.jpg", scene())
    boom = write_jpeg(tmp_path / "boom.jpg", scene())
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"not a jpeg")
    code, _, err = _run(["-q", "detect", str(boom), str(bad), str(good), "-o", str(tmp_path / "out"), "--no-images"], capsys)
    lines = err.strip().splitlines()
    assert code == 4 and len(lines) == 2 and "Traceback" not in err
    assert "internal error: RuntimeError" in lines[0] and "boom.jpg" in lines[0] and "bad.jpg" in lines[1]
    assert (tmp_path / "out/good/lights.json").exists() and not (tmp_path / "out/boom").exists()
    code, _, _ = _run(["-q", "detect", str(bad), str(good), "-o", str(tmp_path / "out2"), "--no-images"], capsys)
    assert code == 1


# --------------------------------------------------------------------------- fuzz: the metadata readers

GPANO_NAMES = ["PoseHeadingDegrees", "ProjectionType", "FullPanoWidthPixels", "FullPanoHeightPixels",
               "CroppedAreaImageWidthPixels", "CroppedAreaImageHeightPixels", "CroppedAreaLeftPixels", "CroppedAreaTopPixels"]
numbers = st.one_of(
    st.integers(-(10**30), 10**30), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(["nan", "inf", "-inf", "1e400", "0x10", "", " 7 ", "1_000", "２"]),
)
xml_text = st.text(st.characters(blacklist_categories=("Cs",)), max_size=40).map(
    lambda t: t.replace("&", "&amp;").replace("<", "&lt;").replace('"', "&quot;"))
gpano_values = st.dictionaries(st.sampled_from(GPANO_NAMES), st.one_of(numbers, xml_text), max_size=8)
exif_values = st.one_of(
    st.none(), st.text(max_size=30), st.binary(max_size=30), st.integers(-(2**70), 2**70), numbers,
    st.tuples(numbers, numbers, numbers), st.tuples(numbers), st.lists(st.floats(), max_size=5).map(tuple),
    st.sampled_from(["9999:12:31 23:59:59", "0001:01:01 00:00:00", "+14:00", "-14:00", "-13:59", "+09:30", "2024:02:30 12:00:00"]),
)
exif_dicts = st.dictionaries(st.sampled_from(["DateTimeOriginal", "OffsetTimeOriginal", "OffsetTime", "DateTime"]), exif_values, max_size=4)
gps_dicts = st.dictionaries(
    st.sampled_from(["GPSLatitudeRef", "GPSLatitude", "GPSLongitudeRef", "GPSLongitude", "GPSAltitudeRef", "GPSAltitude", "GPSTimeStamp", "GPSDateStamp"]),
    exif_values, max_size=8)


@examples(150)
@given(xmp=st.one_of(st.none(), st.binary(max_size=300), gpano_values.map(lambda a: gpano_xmp(a)),
                     gpano_values.map(lambda e: gpano_xmp(None, e)), xml_text.map(str.encode)),
       exif=exif_dicts, gps=gps_dicts)
def test_fuzz_parse_metadata_never_raises_and_stays_finite(xmp: bytes | None, exif: dict, gps: dict) -> None:
    assert_finite_metadata(parse_metadata(xmp, exif, gps))


rationals = st.tuples(st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1))
ascii_text = st.text(st.characters(min_codepoint=1, max_codepoint=126), max_size=24)


@examples(40)
@given(gpano=gpano_values, when=st.one_of(ascii_text, st.sampled_from(["9999:12:31 23:59:59", "0001:01:01 00:00:00"])),
       offset=st.one_of(ascii_text, st.sampled_from(["-14:00", "+14:00", "+05:45"])),
       lat=st.tuples(rationals, rationals, rationals), lon=st.tuples(rationals, rationals, rationals),
       refs=st.tuples(ascii_text, ascii_text), stamp=st.tuples(rationals, rationals, rationals), date=ascii_text)
def test_fuzz_photo_metadata_read_from_a_jpeg(tmp_path_factory, gpano, when, offset, lat, lon, refs, stamp, date) -> None:
    """Arbitrary GPano and EXIF values written into a real JPEG and read back through the
    public reader (io.read_photo_metadata → parse_metadata): no exception, finite output."""
    from PIL.TiffImagePlugin import IFDRational

    def rational(pair: tuple[int, int]) -> IFDRational:
        return IFDRational(*pair)

    gps = {1: refs[0], 2: tuple(map(rational, lat)), 3: refs[1], 4: tuple(map(rational, lon)), 7: tuple(map(rational, stamp)), 29: date}
    path = tmp_path_factory.mktemp("fuzz") / "f.jpg"
    try:
        write_jpeg(path, scene(8, 16), exif={0x9003: when, 0x9011: offset}, gps=gps, xmp=gpano_xmp(gpano))
    except (ValueError, TypeError, struct.error, UnicodeEncodeError):  # Pillow cannot write every value
        return
    raw = io.read_photo_metadata(path)
    for value in [*raw.exif.values(), *raw.gps.values()]:
        for item in value if isinstance(value, tuple) else (value,):
            assert not isinstance(item, float) or math.isfinite(item), raw
    assert_finite_metadata(parse_metadata(raw.xmp, raw.exif, raw.gps, raw.problems))


@examples(60)
@given(data=st.binary(max_size=2000), suffix=st.sampled_from([".jpg", ".png", ".tif", ".exr"]),
       head=st.sampled_from([b"", b"\xff\xd8\xff\xe1", b"\x89PNG\r\n\x1a\n", b"II*\x00", b"MM\x00*", b"\x76\x2f\x31\x01", b"<x:xmpmeta"]))
def test_fuzz_photo_metadata_of_arbitrary_bytes(tmp_path_factory, data: bytes, suffix: str, head: bytes) -> None:
    """Any bytes under an image name: the reader raises nothing but InputError (an empty
    file), and what it returns parses to finite metadata."""
    path = tmp_path_factory.mktemp("bytes") / f"x{suffix}"
    path.write_bytes(head + data)
    try:
        raw = io.read_photo_metadata(path)
    except InputError:
        assert path.stat().st_size == 0
        return
    assert_finite_metadata(parse_metadata(raw.xmp, raw.exif, raw.gps, raw.problems))


def test_exr_metadata_attributes_that_are_garbage(tmp_path: Path) -> None:
    """envlight:exif/gps attributes (written by envlight hdr) that are not the JSON it
    writes: unreadable, nested too deeply, NaN, bytes that are not hex."""
    for attributes in ({"envlight:exif": "{not json", "envlight:gps": "[" * 50000 + "]" * 50000},
                       {"envlight:gps": '{"GPSLatitude": [NaN, 0, 0], "GPSLatitudeRef": {"bytes": "zz"}}'},
                       {"envlight:exif": '{"DateTimeOriginal": "9999:12:31 23:59:59", "OffsetTimeOriginal": "-14:00"}',
                        "envlight:gps": '{"GPSAltitude": Infinity, "GPSDateStamp": "9999:12:31", "GPSTimeStamp": [23, 59, 59]}'}):
        path = tmp_path / "m.exr"
        io.write_exr(path, np.ones((8, 16, 3), np.float32), attributes=attributes)
        raw = io.read_photo_metadata(path)
        assert_finite_metadata(parse_metadata(raw.xmp, raw.exif, raw.gps, raw.problems))
