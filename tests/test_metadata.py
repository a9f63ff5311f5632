"""Photo-sphere metadata: GPano XMP, EXIF GPS/time, overrides, partial panoramas.

Every JPEG here is written by the test itself: EXIF through Pillow, XMP as a hand-built
APP1 segment (``http://ns.adobe.com/xap/1.0/\\0`` + packet) inserted after SOI.
"""

from __future__ import annotations

import io as stdio
import json
import struct
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from envlight import io
from envlight.errors import ParameterError
from envlight.jobs import DetectJob, detect_file
from envlight.metadata import (
    PanoCrop,
    PhotoOverrides,
    apply_overrides,
    fill_unknown,
    parse_gpano,
    parse_metadata,
    parse_offset_option,
    parse_time_option,
    parse_utc_offset,
    place_in_canvas,
)

RDF = "http://www.w3.org/1999/02/22-rdf-syntax-ns#"
GPANO = "http://ns.google.com/photos/1.0/panorama/"


def gpano_xmp(attributes: dict[str, object] | None = None, elements: dict[str, object] | None = None) -> bytes:
    """An XMP packet with GPano properties as attributes and/or child elements."""
    attrs = " ".join(f'GPano:{k}="{v}"' for k, v in (attributes or {}).items())
    children = "".join(f"<GPano:{k}>{v}</GPano:{k}>" for k, v in (elements or {}).items())
    return (
        '<?xpacket begin="" id="W5M0MpCehiHzreSzNTczkc9d"?>'
        f'<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="{RDF}">'
        f'<rdf:Description rdf:about="" xmlns:GPano="{GPANO}" {attrs}>{children}</rdf:Description>'
        '</rdf:RDF></x:xmpmeta><?xpacket end="w"?>'
    ).encode()


def insert_xmp(jpeg: bytes, packet: bytes) -> bytes:
    """Insert an XMP APP1 segment right after the JPEG's SOI marker."""
    payload = b"http://ns.adobe.com/xap/1.0/\x00" + packet
    return jpeg[:2] + b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload + jpeg[2:]


def write_jpeg(path: Path, rgb: np.ndarray, *, exif: dict[int, object] | None = None, gps: dict[int, object] | None = None, xmp: bytes | None = None) -> Path:
    from PIL import Image

    tags = Image.Exif()
    if gps:
        tags.get_ifd(0x8825).update(gps)
    if exif:
        tags.get_ifd(0x8769).update(exif)
    buffer = stdio.BytesIO()
    Image.fromarray(rgb).save(buffer, format="JPEG", quality=95, exif=tags)
    data = buffer.getvalue()
    path.write_bytes(insert_xmp(data, xmp) if xmp is not None else data)
    return path


GOLDEN_GPS = {1: "N", 2: (39.0, 44.0, 32.9136), 3: "W", 4: (105.0, 10.0, 42.96), 5: b"\x00", 6: 1830.14}
GOLDEN_EXIF = {0x9003: "2003:10:17 12:30:30", 0x9011: "-07:00"}


def grey(height: int = 32, width: int = 64) -> np.ndarray:
    return np.full((height, width, 3), 128, dtype=np.uint8)


def test_exif_gps_time_and_gpano_attributes_round_trip(tmp_path: Path) -> None:
    path = write_jpeg(tmp_path / "p.jpg", grey(), exif=GOLDEN_EXIF, gps=GOLDEN_GPS,
                      xmp=gpano_xmp({"PoseHeadingDegrees": 372.5, "ProjectionType": "equirectangular"}))
    raw = io.read_photo_metadata(path)
    meta = parse_metadata(raw.xmp, raw.exif, raw.gps, raw.problems)
    assert meta.heading_deg == pytest.approx(12.5)  # 372.5 wrapped to [0, 360)
    assert meta.latitude == pytest.approx(39.742476, abs=1e-6)  # 39°44'32.9136" N
    assert meta.longitude == pytest.approx(-105.1786, abs=1e-6)  # 105°10'42.96" W -> negative
    assert meta.altitude_m == pytest.approx(1830.14)
    assert meta.time_utc == datetime(2003, 10, 17, 19, 30, 30, tzinfo=timezone.utc)
    assert meta.time_source == "exif-offset" and meta.utc_offset_minutes == -420
    assert meta.warnings == () and meta.crop is None
    record = meta.record()
    assert record["found"] is True and record["sources"]["heading_deg"] == "xmp"


def test_gpano_child_element_form() -> None:
    fields, warnings = parse_gpano(gpano_xmp(elements={"PoseHeadingDegrees": "90.0", "FullPanoWidthPixels": 400}))
    assert fields == {"PoseHeadingDegrees": "90.0", "FullPanoWidthPixels": "400"} and warnings == []


def test_no_metadata_gives_empty_record(tmp_path: Path) -> None:
    path = write_jpeg(tmp_path / "plain.jpg", grey())
    raw = io.read_photo_metadata(path)
    meta = parse_metadata(raw.xmp, raw.exif, raw.gps, raw.problems)
    assert not meta.has_place_and_time and meta.heading_deg is None and meta.record()["found"] is False
    assert io.read_photo_metadata(Path(__file__).parent.parent / "fixtures" / "corpus" / "city.exr").xmp is None


@pytest.mark.parametrize(
    ("xmp", "exif", "gps", "fragment"),
    [
        (b"<x:xmpmeta xmlns:x='adobe:ns:meta/'><rdf:RDF", {}, {}, "not well-formed"),
        (b'<!DOCTYPE x [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]><x:xmpmeta>&b;</x:xmpmeta>', {}, {}, "DTD"),
        (gpano_xmp({"PoseHeadingDegrees": "north-ish"}), {}, {}, "PoseHeadingDegrees"),
        (gpano_xmp({"PoseHeadingDegrees": "nan"}), {}, {}, "not finite"),
        (None, {"DateTimeOriginal": "yesterday"}, {}, "DateTimeOriginal"),
        (None, {"DateTimeOriginal": "2003:10:17 12:30:30", "OffsetTimeOriginal": "+99:99"}, {}, "OffsetTimeOriginal"),
        (None, {}, {"GPSLatitudeRef": "X", "GPSLatitude": (1.0, 0.0, 0.0), "GPSLongitudeRef": "E", "GPSLongitude": (2.0, 0.0, 0.0)}, "N/S/E/W"),
        (None, {}, {"GPSLatitudeRef": "N", "GPSLatitude": (91.0, 0.0, 0.0), "GPSLongitudeRef": "E", "GPSLongitude": (2.0, 0.0, 0.0)}, "valid angle"),
        (None, {}, {"GPSLatitudeRef": "N", "GPSLatitude": (float("nan"), 0.0, 0.0)}, "valid angle"),
        (None, {}, {"GPSAltitude": float("inf")}, "GPSAltitude"),
        (gpano_xmp({"FullPanoWidthPixels": 100, "FullPanoHeightPixels": 50, "CroppedAreaLeftPixels": 0}), {}, {}, "crop incomplete"),
        (gpano_xmp({"FullPanoWidthPixels": 100, "FullPanoHeightPixels": 50, "CroppedAreaLeftPixels": 0, "CroppedAreaTopPixels": 40,
                    "CroppedAreaImageWidthPixels": 10, "CroppedAreaImageHeightPixels": 20}), {}, {}, "does not fit"),
    ],
)
def test_garbled_metadata_is_a_warning_never_an_error(xmp: bytes | None, exif: dict, gps: dict, fragment: str) -> None:
    meta = parse_metadata(xmp, exif, gps)
    assert any(fragment in w for w in meta.warnings), meta.warnings
    assert not meta.has_place_and_time


def test_garbled_file_still_detects(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from envlight.cli import cli

    rgb = grey()
    rgb[4:6, 30:33] = 255
    path = write_jpeg(tmp_path / "bad.jpg", rgb, exif={0x9003: "garbage", 0x9011: "+25:00"}, xmp=b"<x:xmpmeta <<< not xml")
    result = CliRunner().invoke(cli, ["detect", str(path), "-o", str(tmp_path / "out"), "--no-images", "--rig", "full", "--json", "-"])
    assert result.exit_code == 0, result.output
    import json

    document = json.loads(result.stdout)
    assert document["lights"] and document["metadata"]["warnings"]
    # garbled metadata gives no place and time, so no predicted sun (a sun the image itself
    # shows may still be recognised: docs/detect.md "Clipped lights")
    assert document.get("sun", {}).get("status") != "found" and "predicted" not in document.get("sun", {})


def test_local_time_without_offset_guesses_from_longitude_and_override_settles_it() -> None:
    exif = {"DateTimeOriginal": "2003:10:17 12:30:30"}
    gps = {"GPSLatitudeRef": "N", "GPSLatitude": (39.742476,), "GPSLongitudeRef": "W", "GPSLongitude": (105.1786,)}
    meta = parse_metadata(None, exif, gps)
    assert meta.time_source == "longitude-guess" and meta.utc_offset_minutes == -420  # round(-105.18 / 15) = -7 h
    assert any("no UTC offset" in w for w in meta.warnings)
    settled = apply_overrides(meta, utc_offset_minutes=-360)
    assert settled.time_source == "override" and settled.time_utc == datetime(2003, 10, 17, 18, 30, 30, tzinfo=timezone.utc)
    assert not any("no UTC offset" in w for w in settled.warnings)


def test_gps_utc_stamp_is_used_when_there_is_no_offset() -> None:
    exif = {"DateTimeOriginal": "2003:10:17 12:30:30"}
    gps = {"GPSDateStamp": "2003:10:17", "GPSTimeStamp": (19.0, 30.0, 30.0)}
    meta = parse_metadata(None, exif, gps)
    assert meta.time_source == "gps-utc" and meta.time_utc == datetime(2003, 10, 17, 19, 30, 30, tzinfo=timezone.utc)
    assert meta.utc_offset_minutes == -420


def test_overrides_replace_file_values() -> None:
    meta = parse_metadata(gpano_xmp({"PoseHeadingDegrees": 10}), {}, {})
    aware = datetime(2024, 6, 21, 18, 0, tzinfo=timezone(timedelta(hours=2)))
    out = PhotoOverrides(latitude=48.85, longitude=2.35, time=aware, heading_deg=-30.0).apply(meta)
    assert out.heading_deg == pytest.approx(330.0) and out.sources["heading_deg"] == "override"
    assert out.time_utc == datetime(2024, 6, 21, 16, 0, tzinfo=timezone.utc) and out.has_place_and_time
    with pytest.raises(ParameterError, match="lat"):
        PhotoOverrides(latitude=91.0)


@pytest.mark.parametrize(("text", "minutes"), [("+02:00", 120), ("-07:00", -420), ("+0530", 330), ("-7", -420), ("5.5", 330)])
def test_offset_option(text: str, minutes: int) -> None:
    assert parse_offset_option(text) == minutes


@pytest.mark.parametrize("text", ["", "7h", "+15:00", "nan", "inf"])
def test_offset_option_rejects(text: str) -> None:
    with pytest.raises(ParameterError, match="utc-offset"):
        parse_offset_option(text)
    assert parse_utc_offset(text) is None


def test_time_option_forms() -> None:
    assert parse_time_option("2003:10:17 12:30:30") == datetime(2003, 10, 17, 12, 30, 30)
    assert parse_time_option("2003-10-17T12:30:30Z").utcoffset() == timedelta(0)
    with pytest.raises(ParameterError, match="ISO 8601"):
        parse_time_option("last tuesday")


# --------------------------------------------------------------------------- partial panoramas


def test_place_in_canvas_wraps_the_seam_and_scales() -> None:
    crop = PanoCrop(full_width=40, full_height=20, left=30, top=5, width=20, height=10)
    stored = np.ones((5, 10, 3), np.float32)  # a half-size copy of the crop
    canvas, valid = place_in_canvas(stored, crop)
    assert canvas.shape == (20, 40, 3) and valid.sum() == 200
    assert valid[5:15, 30:].all() and valid[5:15, :10].all() and not valid[:5].any() and not valid[5:15, 10:30].any()
    np.testing.assert_allclose(canvas[valid], 1.0)
    # columns that differ: the crop's first half lands left of the seam, its second half right of it
    ramp = np.broadcast_to(np.arange(20, dtype=np.float32)[None, :, None], (10, 20, 3))
    placed, _ = place_in_canvas(ramp, crop)
    np.testing.assert_array_equal(placed[5:15, 30:], ramp[:, :10])
    np.testing.assert_array_equal(placed[5:15, :10], ramp[:, 10:])
    small, small_valid = place_in_canvas(stored, crop, analysis_width=20)
    assert small.shape == (10, 20, 3) and small_valid.sum() == 50
    # any number of channels, at a non-integer area ratio too (OpenCV resizes at most four at
    # a time there), each placed as alone; and a 2-D map, resized or not, as one channel
    planes = np.random.default_rng(0).random((11, 23, 5)).astype(np.float32)
    together, _ = place_in_canvas(planes, crop)
    for c in range(5):
        np.testing.assert_array_equal(together[:, :, c], place_in_canvas(planes[:, :, c : c + 1], crop)[0][:, :, 0])
    assert place_in_canvas(np.ones((10, 20)), crop)[0].shape == place_in_canvas(np.ones((5, 10)), crop)[0].shape == (20, 40, 1)


def test_a_scaled_partial_sphere_goes_through_hdr_and_run(tmp_path: Path) -> None:
    """A 300×100 stored copy of a 270×90 crop of a 540×270 canvas (a non-integer area
    resize): the pseudo-HDR's radiance and its two masks, five planes, are placed in one
    call, which OpenCV's area resize refuses for more than 4 channels at such a ratio
    unless :func:`envlight.metadata.place_in_canvas` splits them."""
    from envlight.cli import main

    rgb = np.full((100, 300, 3), 120, np.uint8)
    rgb[:, :20] = 255
    path = write_jpeg(tmp_path / "scaled.jpg", rgb, xmp=gpano_xmp({
        "FullPanoWidthPixels": 540, "FullPanoHeightPixels": 270, "CroppedAreaLeftPixels": 0, "CroppedAreaTopPixels": 90,
        "CroppedAreaImageWidthPixels": 270, "CroppedAreaImageHeightPixels": 90}))
    for args in (["hdr", str(path), "-o", str(tmp_path / "h.exr")], ["run", str(path), "-o", str(tmp_path / "run")]):
        with pytest.raises(SystemExit) as ended:
            main(["-q", *args])
        assert ended.value.code == 0, args
    assert (tmp_path / "h.exr").exists() and (tmp_path / "run" / "scaled" / "manifest.json").exists()


def test_fill_unknown_uses_the_known_ambient_mean() -> None:
    image = np.zeros((4, 8, 3), np.float32)
    image[:2] = 2.0
    valid = np.zeros((4, 8), bool)
    valid[:2] = True
    filled = fill_unknown(image, valid, np.ones((4, 8), bool))
    np.testing.assert_allclose(filled, 2.0)
    assert np.all(fill_unknown(image, np.zeros((4, 8), bool), np.ones((4, 8), bool)) == 0.0)


def test_partial_photo_sphere_unknown_area_is_neither_dark_nor_light(tmp_path: Path) -> None:
    """A uniform sky with one lamp, stored as a 180°x90° crop: the lamp is found at its
    full-frame direction and the ambient equals the uniform level, not a darkened one."""
    from envlight.frame import angular_distance_deg, azimuth_elevation_to_direction

    full_w, full_h = 256, 128
    rgb = np.full((full_h, full_w, 3), 110, np.uint8)
    # lamp at full-frame column 170 (azimuth (170.5/256)·360 − 180 = 59.8°), row 50 (elevation 19.0°)
    rgb[49:52, 169:172] = 255
    left, top, w, h = 128, 32, 128, 64
    crop = rgb[top : top + h, left : left + w]
    xmp = gpano_xmp({"ProjectionType": "equirectangular", "FullPanoWidthPixels": full_w, "FullPanoHeightPixels": full_h,
                     "CroppedAreaLeftPixels": left, "CroppedAreaTopPixels": top,
                     "CroppedAreaImageWidthPixels": w, "CroppedAreaImageHeightPixels": h})
    path = write_jpeg(tmp_path / "partial.jpg", crop[:, :120], xmp=xmp.replace(b'ImageWidthPixels="128"', b'ImageWidthPixels="120"'))
    document = detect_file(path, None, DetectJob(rig="full")).document
    assert document["metadata"]["crop"]["full_width"] == full_w
    lamp = document["lights"][0]
    expected = azimuth_elevation_to_direction(np.radians((170.5 / 256) * 360 - 180), np.radians(90 - (50.5 / 128) * 180))
    assert float(angular_distance_deg(np.asarray(lamp["direction"]), expected)) < 1.5
    level = float(io.read_panorama(path, allow_aspect=True).pixels[5, 5, 1])  # decoded uniform sky level
    c0 = document["ambient"]["sh"][0][1]
    assert c0 == pytest.approx(level * 0.282095 * 4 * np.pi, rel=0.03)  # a zero-filled canvas would give ~18 %
    assert document["input"]["width"] == 120  # the input block describes the file itself


def test_crop_for_image_keeps_scaled_copies_and_drops_other_shapes() -> None:
    from envlight.metadata import PhotoMetadata, crop_for_image

    crop = PanoCrop(full_width=1024, full_height=512, left=0, top=64, width=1024, height=384)
    metadata = PhotoMetadata(crop=crop, sources={"crop": "xmp"})
    assert crop_for_image(metadata, 1024, 384) is metadata
    assert crop_for_image(metadata, 512, 192) is metadata  # a half-size copy of the crop
    assert crop_for_image(metadata, 525, 192) is metadata  # scales 0.513 ± 0.001 and 0.5 ± 0.003: within 2 %
    assert crop_for_image(metadata, 530, 192).crop is None  # 0.518 against at most 0.503 × 1.02
    stale = crop_for_image(metadata, 1024, 512)  # already in its canvas, the partial source's XMP kept
    assert stale.crop is None and "crop" not in stale.sources and "not the shape" in stale.warnings[-1]
    assert crop_for_image(metadata, 0, 0) is metadata  # nothing to judge
    tiny = PhotoMetadata(crop=PanoCrop(full_width=64, full_height=32, left=0, top=8, width=40, height=15))
    assert crop_for_image(tiny, 44, 15) is tiny  # 10 % off, but 15 rows give the scale only to ± 0.067
    assert crop_for_image(tiny, 45, 15).crop is None  # 1.1–1.15 against 0.93–1.07 (× 1.02): beyond


@settings(max_examples=300, deadline=None)
@given(st.integers(2, 4000), st.integers(2, 2000), st.floats(0.05, 4.0))
@example(2, 2000, 0.05)  # a 1-pixel-wide copy: its width says nothing of its scale
def test_crop_for_image_keeps_every_scaled_copy(width: int, height: int, scale: float) -> None:
    """A crop's stored image may be any scaled copy of it, rounded to whole pixels: the shape
    test keeps the crop for each (the one-pixel rule covers the rounding of small images)."""
    from envlight.metadata import PhotoMetadata, crop_for_image

    crop = PanoCrop(full_width=2 * max(width, 2 * height), full_height=max(width, 2 * height), left=0, top=0, width=width, height=height)
    metadata = PhotoMetadata(crop=crop)
    stored_w, stored_h = max(1, round(width * scale)), max(1, round(height * scale))
    assert crop_for_image(metadata, stored_w, stored_h).crop == crop


def _partial_sphere(tmp_path: Path, *, left: int = 0, top: int = 24, width: int = 256, height: int = 80, name: str = "band") -> tuple[Path, PanoCrop]:
    """A 256×128 scene stored as its ``width × height`` crop at (``left``, ``top``) with GPano XMP."""
    rng = np.random.default_rng(3)
    rgb = rng.uniform(40, 200, (128, 256, 3)).astype(np.uint8)
    crop = PanoCrop(full_width=256, full_height=128, left=left, top=top, width=width, height=height)
    xmp = gpano_xmp({"ProjectionType": "equirectangular", "FullPanoWidthPixels": 256, "FullPanoHeightPixels": 128,
                     "CroppedAreaLeftPixels": left, "CroppedAreaTopPixels": top,
                     "CroppedAreaImageWidthPixels": width, "CroppedAreaImageHeightPixels": height})
    return write_jpeg(tmp_path / f"{name}.jpg", np.ascontiguousarray(rgb[top:top + height, left:left + width]), xmp=xmp), crop


def test_read_sphere_places_a_partial_sphere_in_its_canvas(tmp_path: Path) -> None:
    """The stored band lands in its rows of the full canvas, the rest 0; its pseudo-HDR is the
    band's own, placed (the unseen part does not enter the expansion); a 2:1 image still
    carrying a crop's XMP is read as it is (its crop dropped)."""
    from envlight.hdr import pseudo_hdr
    from envlight.jobs.sphere import place_result, read_sphere, sphere_codes, sphere_metadata
    from envlight.limits import InputLimits

    path, crop = _partial_sphere(tmp_path)
    stored = io.read_panorama(path, allow_aspect=True).pixels
    panorama, placed_by = read_sphere(path)
    assert placed_by == crop and panorama.pixels.shape == (128, 256, 3) and panorama.source_size == (256, 80)
    np.testing.assert_array_equal(panorama.pixels[24:104], stored)
    assert not panorama.pixels[:24].any() and not panorama.pixels[104:].any()
    codes, code_crop = sphere_codes(path, InputLimits())
    assert code_crop == crop and codes.shape == (80, 256, 3)
    alone = pseudo_hdr(codes)
    placed = place_result(alone, crop)
    np.testing.assert_array_equal(placed.radiance[24:104], alone.radiance)
    assert not placed.radiance[:24].any() and not placed.clipped[:24].any() and not placed.underexposed[104:].any()
    assert place_result(alone, None) is alone
    stale = gpano_xmp({"FullPanoWidthPixels": 256, "FullPanoHeightPixels": 128, "CroppedAreaLeftPixels": 0, "CroppedAreaTopPixels": 24,
                       "CroppedAreaImageWidthPixels": 256, "CroppedAreaImageHeightPixels": 80})
    whole = write_jpeg(tmp_path / "whole.jpg", np.full((128, 256, 3), 90, np.uint8), xmp=stale)
    as_is, none = read_sphere(whole, InputLimits())
    assert none is None and as_is.pixels.shape == (128, 256, 3) and as_is.pixels.min() > 0
    assert any("not the shape" in w for w in sphere_metadata(whole, InputLimits()).warnings)  # dropped for its shape


def test_a_crop_the_limits_drop_is_refused_with_the_reason(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Under a --max-pixels smaller than its canvas the crop is ignored; the 256×80 image is
    then not a panorama, and every command says why (not only "not 2:1")."""
    from clitools import run_cli

    from envlight.errors import ImageShapeError
    from envlight.jobs.sphere import read_sphere
    from envlight.limits import InputLimits

    path, _ = _partial_sphere(tmp_path)
    with pytest.raises(ImageShapeError, match="over --max-pixels=30000; crop ignored, and the 256x80 image is not a 2:1"):
        read_sphere(path, InputLimits(max_pixels=30000))
    stretched, crop = read_sphere(path, InputLimits(allow_aspect=True, max_pixels=30000))
    assert crop is None and stretched.pixels.shape == (80, 256, 3)
    out = tmp_path / "out"
    for command in (["detect", str(path), "-o", str(out)], ["cubemap", str(path), "-o", str(out / "c.exr")],
                    ["hdr", str(path), "-o", str(out / "h.exr")], ["preview", str(path), "-o", str(out / "p.png")],
                    ["run", str(path), "-o", str(out)]):
        code, _, err = run_cli([*command, "--max-pixels", "30000"], capsys)
        assert code == 1 and "over --max-pixels=30000; crop ignored, and the 256x80 image is not a 2:1" in err, (command, err)
    # a crop that is not the image's shape (a 200x80 image declaring a 256x80 crop): the same
    wrong = write_jpeg(tmp_path / "wrong.jpg", np.full((80, 200, 3), 100, np.uint8), xmp=gpano_xmp(
        {"FullPanoWidthPixels": 256, "FullPanoHeightPixels": 128, "CroppedAreaLeftPixels": 0, "CroppedAreaTopPixels": 24,
         "CroppedAreaImageWidthPixels": 256, "CroppedAreaImageHeightPixels": 80}))
    for command in (["detect", str(wrong), "-o", str(out)], ["cubemap", str(wrong), "-o", str(out / "w.exr")]):
        code, _, err = run_cli(command, capsys)
        assert code == 1 and "is not the shape of the stored 200x80 image; crop ignored, and the 200x80 image is not a 2:1" in err, err


def test_a_placed_pseudo_hdr_reports_the_photo_s_clipped_share(tmp_path: Path) -> None:
    """A band whose left quarter is clipped: its pseudo-HDR, placed in the canvas, says 25 %
    of the photo was clipped — the share of the pixels the phone saw (``HDRResult.known``),
    not of the canvas (15.6 %); the EXR's attribute says the same."""
    from envlight.hdr import PseudoHDRParams, pseudo_hdr
    from envlight.jobs.merge import MergeWork, pseudo_hdr_of
    from envlight.limits import InputLimits

    rgb = np.full((80, 256, 3), 120, np.uint8)
    rgb[:, :64] = 255
    path = write_jpeg(tmp_path / "bright.jpg", rgb, xmp=gpano_xmp(
        {"FullPanoWidthPixels": 256, "FullPanoHeightPixels": 128, "CroppedAreaLeftPixels": 0, "CroppedAreaTopPixels": 24,
         "CroppedAreaImageWidthPixels": 256, "CroppedAreaImageHeightPixels": 80}))
    placed = pseudo_hdr_of(str(path), PseudoHDRParams(), InputLimits())
    alone = pseudo_hdr(io.read_codes(path, allow_aspect=True))
    assert placed.radiance.shape == (128, 256, 3) and alone.clipped_fraction == pytest.approx(0.25, abs=0.01)
    assert placed.clipped_fraction == alone.clipped_fraction and placed.underexposed_fraction == alone.underexposed_fraction
    _, summary = MergeWork(PseudoHDRParams())((str(path),), tmp_path / "bright.exr")
    assert summary["clipped_fraction"] == pytest.approx(alone.clipped_fraction, rel=1e-5)
    assert float(io.read_exr_attributes(tmp_path / "bright.exr")["envlight:clipped_fraction"]) == pytest.approx(alone.clipped_fraction, rel=1e-5)


def test_whole_sphere_commands_take_a_partial_sphere(tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """cubemap, hdr, preview and run on a GPano partial sphere (they refused it as not 2:1):
    the cube map is the canvas's — its top face's centre, at the zenith the phone did not
    see, is black, its front face the canvas's — the pseudo-HDR is the 2:1 canvas, which
    detect and run's cube map take as it is, also for a crop of nearly 2:1 (200×100 in
    256×128) that an aspect test alone would place a second time; the preview renders the
    canvas."""
    from clitools import run_cli

    import envlight.preview
    from envlight.cubemap import CubemapParams, equirect_to_layout
    from envlight.jobs.sphere import read_sphere

    path, _ = _partial_sphere(tmp_path)
    code, _, err = run_cli(["cubemap", str(path), "-o", str(tmp_path / "cube.exr"), "--layout", "faces", "--face-size", "32"], capsys)
    assert code == 0, err
    top = io.read_panorama(tmp_path / "cube_py.exr", allow_aspect=True).pixels
    front = io.read_panorama(tmp_path / "cube_pz.exr", allow_aspect=True).pixels
    assert not top[12:20, 12:20].any() and front[12:20, 12:20].min() > 0.0
    faces, _, _ = equirect_to_layout(read_sphere(path)[0].pixels, CubemapParams(layout="faces", face_size=32))
    np.testing.assert_allclose(front, faces["pz"], atol=2e-3)  # half floats on disk
    near, _ = _partial_sphere(tmp_path, left=28, top=14, width=200, height=100, name="near")
    for source in (path, near):
        code, _, err = run_cli(["hdr", str(source), "-o", str(tmp_path / f"{source.stem}.exr")], capsys)
        assert code == 0, err
        merged, crop = read_sphere(tmp_path / f"{source.stem}.exr")
        assert crop is None and merged.pixels.shape == (128, 256, 3)
    merged = io.read_panorama(tmp_path / "near.exr").pixels
    known = merged.max(axis=2) > 0
    assert known[14:114, 28:228].mean() > 0.99 and not known[:14].any() and not known[:, :28].any()
    from envlight.hdr import pseudo_hdr

    alone = pseudo_hdr(io.read_codes(near, allow_aspect=True)).radiance  # the crop's own expansion, placed
    np.testing.assert_allclose(merged[14:114, 28:228], alone, rtol=1e-6, atol=1e-7)
    document = detect_file(tmp_path / "band.exr", None, DetectJob()).document
    assert document["metadata"]["crop"] is None and not document["metadata"]["warnings"]
    shown: list[np.ndarray] = []
    render = envlight.preview.render_preview
    monkeypatch.setattr(envlight.preview, "render_preview", lambda doc, pixels, params: shown.append(pixels) or render(doc, pixels, params))
    code, _, err = run_cli(["preview", str(path), "-o", str(tmp_path / "preview.png"), "--width", "32", "--height", "24"], capsys)
    assert code == 0, err
    assert shown[0].shape == (128, 256, 3) and not shown[0][:24].any() and shown[0][24:104].min() > 0.0
    code, _, err = run_cli(["detect", str(path), "-o", str(tmp_path / "lights")], capsys)
    assert code == 0, err
    lights = next((tmp_path / "lights").rglob("lights.json"))
    code, _, err = run_cli(["preview", str(path), "--lights", str(lights), "-o", str(tmp_path / "preview2.png"), "--width", "32", "--height", "24"], capsys)
    assert code == 0, err  # from a lights.json, no detection: the same canvas rendered
    np.testing.assert_array_equal(shown[1], shown[0])
    code, _, err = run_cli(["run", str(near), "-o", str(tmp_path / "run")], capsys)
    assert code == 0 and "ran detect, pseudo_hdr, cubemap" in err, err
    manifest_path = tmp_path / "run" / "near" / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    for stage in ("pseudo_hdr", "cubemap"):  # as an older version recorded them
        del manifest["stages"][stage]["params"]["revision"]
    manifest_path.write_text(json.dumps(manifest))
    code, _, err = run_cli(["run", str(near), "-o", str(tmp_path / "run")], capsys)
    assert code == 0 and "ran pseudo_hdr, cubemap" in err, err
    manifest = json.loads(manifest_path.read_text())
    del manifest["stages"]["detect"]["params"]["revision"]  # the detect stage's own revision: it alone re-runs
    manifest_path.write_text(json.dumps(manifest))
    code, _, err = run_cli(["run", str(near), "-o", str(tmp_path / "run")], capsys)
    assert code == 0 and "ran detect" in err and "pseudo_hdr" not in err, err
    import envlight.jobs.run

    monkeypatch.setitem(envlight.jobs.run.STAGE_REVISIONS, "detect", envlight.jobs.run.STAGE_REVISIONS["detect"] + 1)
    code, _, err = run_cli(["run", str(near), "-o", str(tmp_path / "run")], capsys)  # a new detect revision: detect alone re-runs
    assert code == 0 and "ran detect" in err and "pseudo_hdr" not in err, err
    code, _, err = run_cli(["cubemap", str(near), "-o", str(tmp_path / "near_cube.exr")], capsys)
    assert code == 0, err
    ran = io.read_panorama(tmp_path / "run" / "near" / "cubemap.exr", allow_aspect=True).pixels.max(axis=2) > 0
    direct = io.read_panorama(tmp_path / "near_cube.exr", allow_aspect=True).pixels.max(axis=2) > 0
    assert (ran & direct).sum() / (ran | direct).sum() > 0.97  # the same part of the sphere seen


def test_gps_altitude_below_sea_level_and_missing_refs() -> None:
    from envlight.metadata import parse_gps

    place, warnings = parse_gps(
        {"GPSLatitude": (10.0, 30.0, 0.0), "GPSLongitude": (20.0,), "GPSAltitudeRef": b"\x01", "GPSAltitude": 28.0}
    )
    assert place == {"latitude": 10.5, "longitude": 20.0, "altitude_m": -28.0}  # Dead Sea style: ref 1 = below
    assert sum("Ref missing" in w for w in warnings) == 2


def test_xmp_found_by_scanning_when_the_container_hides_it(tmp_path: Path) -> None:
    """A packet in an APP1 segment without the standard namespace header is still found."""
    path = write_jpeg(tmp_path / "odd.jpg", grey())
    data = path.read_bytes()
    packet = gpano_xmp({"PoseHeadingDegrees": 42})
    payload = b"vendor-blob\x00" + packet
    path.write_bytes(data[:2] + b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload + data[2:])
    raw = io.read_photo_metadata(path)
    assert parse_metadata(raw.xmp, raw.exif, raw.gps).heading_deg == pytest.approx(42.0)
