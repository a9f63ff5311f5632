"""Sun step on tagged LDR photo spheres made from the corpus's sunny HDRs (docs/sun.md).

For each sun scene (city, sunrise, sunset; ``--scenes`` takes any of scenes.SUN_SCENES,
the train ones from ../shared) the HDR is the truth. A consistent place and time are
invented: at the first of PLACES where the sun gets that high on DATE (Paris, else Aswan
for the near-zenith suns), the UTC time when the sun's apparent elevation equals the HDR
sun's (evening for sunset, else morning), and the heading that puts the sun's compass
azimuth on the HDR sun's column. The "phone photo" is the HDR photographed by
envlight.capture (``--captures``; default "mean": mean luminance → 0.18, clipped at 1),
sRGB-encoded 8-bit JPEG at the capture's quality (q 90 unless it says otherwise), tagged
with EXIF GPS + DateTimeOriginal/OffsetTimeOriginal and GPano XMP.

Printed per scene: sun label count, angle of the labelled sun to the true (HDR) sun, its
compass-azimuth error, the sun/sky ratio (sun irradiance / sky diffuse horizontal
irradiance) of the clipped measure (``clipped_ratio``), of the sun step's sky model
(``model_ratio``: for an estimated sun the value ``sun.cross_check`` records beside it), of
the light as the rig has it (``light_ratio``) and of the truth, and the diffuse-irradiance error
(scale-invariant relative RMSE over 512 Fibonacci normals, envlight.evaluate) with and
without metadata. With pvlib's ``spa.py`` importable (``--pvlib DIR``), also the solar
position differences of both built-in algorithms against SPA on random dates.

    python benchmarks/sun_accuracy.py [--out DIR] [--rig adaptive|full] [--captures mean,geometric] [--scenes all|city,...] [--holdout BLOBS] [--pvlib DIR] [--brackets]

``--brackets``: only tagged −8…+2 EV brackets of the sunny scenes merged by ``envlight hdr``,
detected with and without the metadata the merge carried (docs/sun.md, "Merged brackets").
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from envlight import io  # noqa: E402
from envlight.capture import ALL_CAPTURES, photograph  # noqa: E402
from envlight.detect import detect, luminance  # noqa: E402
from envlight.evaluate import brute_force_irradiance, downsample_truth, fibonacci_normals, relative_rmse, rig_irradiance  # noqa: E402
from envlight.frame import (  # noqa: E402
    LUMA_REC709,  # noqa: E402
    angular_distance_deg,
    row_solid_angles,
)
from envlight.jobs import DetectJob, detect_file  # noqa: E402
from envlight.solar import sky_horizontal_irradiance, solar_position  # noqa: E402

SCENES = ("city", "sunrise", "sunset")  # the repository's sun scenes (fixtures/corpus)
EVENING = ("sunset",)  # the others are given a morning
#: lat, lon, altitude (m): Paris; Aswan (24.09 N, June's noon sun 89.4° up) for the suns Paris never reaches
PLACES = ((48.8566, 2.3522, 35.0), (24.0889, 32.8998, 194.0))
DATE = datetime(2024, 6, 21, tzinfo=timezone.utc)
OFFSET = timezone(timedelta(hours=2))  # CEST


def time_for_elevation(elevation: float, half: str, place: tuple[float, float, float]) -> datetime | None:
    """UTC time on DATE at ``place`` when the apparent solar elevation crosses ``elevation``
    while rising (morning) or setting (evening): minute scan, then bisection; None if the
    sun never gets that high there."""
    lat, lon, alt = place
    el = lambda t: solar_position(t, lat, lon, altitude_m=alt).elevation_deg  # noqa: E731
    times = [DATE + timedelta(minutes=m) for m in range(0, 24 * 60)]
    values = [el(t) - elevation for t in times]
    for i in range(len(times) - 1):
        rising = values[i] < 0 <= values[i + 1]
        setting = values[i] >= 0 > values[i + 1]
        if (half == "morning" and rising) or (half == "evening" and setting):
            lo, hi = times[i], times[i + 1]
            for _ in range(30):
                mid = lo + (hi - lo) / 2
                if (el(mid) - elevation < 0) == (values[i] < 0):
                    lo = mid
                else:
                    hi = mid
            return lo
    return None


def place_and_time(elevation: float, name: str) -> tuple[tuple[float, float, float], datetime]:
    """The first of PLACES where the sun reaches ``elevation`` on DATE, and the UTC time it does."""
    half = "evening" if name in EVENING else "morning"
    for place in PLACES:
        when = time_for_elevation(elevation, half, place)
        if when is not None:
            return place, when
    raise RuntimeError(f"the sun never reaches {elevation:.2f}° at any of {PLACES} on {DATE.date()}")


def phone_photo(hdr: np.ndarray, capture: str = "mean") -> np.ndarray:
    """The phone capture of envlight.capture (``capture`` an ALL_CAPTURES name; "mean": mean
    metering -> 0.18, clipped, sRGB 8-bit), before the JPEG step (write_tagged_jpeg encodes it
    with the metadata, at the capture's quality)."""
    return photograph(hdr, dataclasses.replace(ALL_CAPTURES[capture], jpeg_quality=None))


def write_tagged_jpeg(path: Path, rgb: np.ndarray, when_utc: datetime, heading: float, place: tuple[float, float, float],
                      quality: int = 90) -> None:
    from PIL import Image

    lat, lon, alt = place
    local = when_utc.astimezone(OFFSET)
    exif = Image.Exif()
    gps = exif.get_ifd(0x8825)
    dms = lambda v: (float(int(v)), float(int(v * 60 % 60)), round(v * 3600 % 60, 4))  # noqa: E731
    gps.update({1: "N" if lat >= 0 else "S", 2: dms(abs(lat)), 3: "E" if lon >= 0 else "W", 4: dms(abs(lon)), 5: b"\x00", 6: alt})
    sub = exif.get_ifd(0x8769)
    sub[0x9003] = local.strftime("%Y:%m:%d %H:%M:%S")
    sub[0x9011] = local.strftime("%z")[:3] + ":" + local.strftime("%z")[3:]
    h, w = rgb.shape[:2]
    xmp = (
        '<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
        '<rdf:Description rdf:about="" xmlns:GPano="http://ns.google.com/photos/1.0/panorama/" '
        f'GPano:ProjectionType="equirectangular" GPano:PoseHeadingDegrees="{heading:.3f}" '
        f'GPano:FullPanoWidthPixels="{w}" GPano:FullPanoHeightPixels="{h}" '
        f'GPano:CroppedAreaImageWidthPixels="{w}" GPano:CroppedAreaImageHeightPixels="{h}" '
        'GPano:CroppedAreaLeftPixels="0" GPano:CroppedAreaTopPixels="0"/></rdf:RDF></x:xmpmeta>'
    ).encode()
    Image.fromarray(rgb).save(path, quality=quality, exif=exif, xmp=xmp)


def scenes(out: Path, rig: str = "adaptive", blobs: dict | None = None, captures: tuple[str, ...] = ("mean",),
           names: tuple[str, ...] = SCENES) -> None:
    from photo_bench import held_out_recover
    from scenes import scene_paths

    normals = fibonacci_normals(512)
    out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, list[dict]] = {capture: [] for capture in captures}
    paths = scene_paths()
    for name in names:
        hdr = io.read_panorama(paths[name]).pixels
        truth = brute_force_irradiance(downsample_truth(hdr), normals)
        hdr_result = detect(hdr)
        true_sun = hdr_result.lights[0]
        true_ratio = true_sun.irradiance_luminance / float(np.dot(sky_horizontal_irradiance(hdr, hdr_result.labels == true_sun.label), LUMA_REC709))
        place, when = place_and_time(true_sun.elevation_deg, name)
        position = solar_position(when, place[0], place[1], altitude_m=place[2])
        heading = (position.azimuth_deg - true_sun.azimuth_deg) % 360.0
        recover = held_out_recover(blobs, name)
        for capture in captures:
            path = out / f"{name}-{capture}.jpg"
            write_tagged_jpeg(path, phone_photo(hdr, capture), when, heading, place, ALL_CAPTURES[capture].jpeg_quality or 90)
            with_meta = detect_file(path, None, DetectJob(rig=rig, recover=recover)).document  # the sun step takes recover's (held-out) albedo
            without = detect_file(path, None, DetectJob(rig=rig, read_metadata=False, recover=recover)).document
            suns = [light for light in with_meta["lights"] if light.get("kind") == "sun"]
            e_with = relative_rmse(rig_irradiance(with_meta, normals), truth)
            e_without = relative_rmse(rig_irradiance(without, normals), truth)
            record = {"scene": name, "capture": capture, "time_utc": when.isoformat(timespec="seconds"), "heading": round(heading, 2),
                      "sun_elevation": round(true_sun.elevation_deg, 2), "suns": len(suns),
                      "rmse_without": e_without, "rmse_with": e_with, "true_ratio": true_ratio}
            if suns:
                sun = suns[0]
                sky = with_meta["sun"].get("sky_model", {}).get("sky_horizontal_irradiance")
                sky_y = float(np.dot(sky, LUMA_REC709)) if sky else float("nan")
                light_y = float(np.dot(sun["irradiance"], LUMA_REC709))
                clipped_y = (sun["irradiance_range"][0] if sun.get("irradiance_range")
                             else float(np.dot(sun.get("irradiance_measured", sun["irradiance"]), LUMA_REC709)))
                check = with_meta["sun"].get("cross_check")
                model_y = check["sky_model_irradiance"] if check else light_y if sun.get("irradiance_source") == "sky-model" else float("nan")
                record.update(
                    angle=float(angular_distance_deg(np.asarray(sun["direction"]), np.asarray(true_sun.direction))),
                    compass_error=(sun["compass_azimuth_deg"] - position.azimuth_deg + 180.0) % 360.0 - 180.0,
                    clipped_ratio=clipped_y / sky_y, model_ratio=model_y / sky_y, light_ratio=light_y / sky_y,
                    # the region the prediction matched (or, when it matched none, the image's own sun)
                    detected_angle=float(angular_distance_deg(np.asarray(with_meta["sun"].get("detected_direction", sun["direction"])),
                                                              np.asarray(true_sun.direction))),
                    source=sun.get("irradiance_source"), status=with_meta["sun"].get("status"),
                )
            rows[capture].append(record)
            print(record, flush=True)
    for capture, done in rows.items():
        mean_with = float(np.mean([r["rmse_with"] for r in done]))
        mean_without = float(np.mean([r["rmse_without"] for r in done]))
        print(f"{capture}: mean diffuse-irradiance error: without metadata {mean_without:.4f}, with {mean_with:.4f} "
              f"({100 * (1 - mean_with / mean_without):+.1f} % reduction); median {np.median([r['rmse_without'] for r in done]):.4f} "
              f"-> {np.median([r['rmse_with'] for r in done]):.4f}")
    if len(rows) > 1:
        every = [r for done in rows.values() for r in done]
        print(f"all {len(every)} photos: mean {np.mean([r['rmse_without'] for r in every]):.4f} -> {np.mean([r['rmse_with'] for r in every]):.4f}, "
              f"median {np.median([r['rmse_without'] for r in every]):.4f} -> {np.median([r['rmse_with'] for r in every]):.4f}")


def against_spa(pvlib_dir: str, count: int = 2000) -> None:
    """Max |Δ| of zenith and azimuth of both built-in algorithms vs pvlib's NREL SPA."""
    sys.path.insert(0, pvlib_dir)
    import importlib.util

    spec = importlib.util.spec_from_file_location("spa", Path(pvlib_dir) / "pvlib" / "spa.py")
    spa = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(spa)  # type: ignore[union-attr]
    rng = np.random.default_rng(8)
    start = datetime(1990, 1, 1, tzinfo=timezone.utc).timestamp()
    stop = datetime(2050, 1, 1, tzinfo=timezone.utc).timestamp()
    stamps = rng.uniform(start, stop, count)
    lats = rng.uniform(-70, 70, count)
    lons = rng.uniform(-180, 180, count)
    for method in ("meeus1998", "psa2001"):
        dz, da = [], []
        for t, lat, lon in zip(stamps, lats, lons, strict=True):
            when = datetime.fromtimestamp(float(t), tz=timezone.utc)
            ours = solar_position(when, float(lat), float(lon), pressure_hpa=1010.0, temperature_c=10.0, method=method)
            if ours.true_elevation_deg < 5.0:
                continue
            ref = spa.solar_position(np.array([t]), lat, lon, 0.0, 1010.0, 10.0, 69.0, 0.5667, numthreads=1)
            zen, az = float(ref[0][0]), float(ref[4][0])  # apparent (refracted) zenith, azimuth
            dz.append(abs(ours.zenith_deg - zen))
            da.append(abs((ours.azimuth_deg - az + 180.0) % 360.0 - 180.0) * math.cos(math.radians(90.0 - zen)))
        print(f"{method} vs SPA, {len(dz)} sun-up samples 1990-2050: zenith max {max(dz):.4f}° mean {np.mean(dz):.4f}°; "
              f"azimuth (× cos elevation) max {max(da):.4f}° mean {np.mean(da):.4f}°")


def brackets(out: Path, rig: str = "adaptive") -> None:
    """The sunny scenes as tagged −8…+2 EV brackets (issue 4's judged set-up, both base
    exposures), merged by the real ``envlight hdr`` command (``--exposure-times``), detected
    on the merged EXR with and without the metadata it carries. Also, from the tagged run:
    the share of the sun's region clipped in every frame, the clipped pixels' share of its
    measured energy, and the HDR sun's energy over the clear-sky model's."""
    import subprocess

    from envlight import hdr as hdr_stage
    from envlight.jobs import detect_panorama, read_for_detect

    normals = fibonacci_normals(512)
    out.mkdir(parents=True, exist_ok=True)
    evs = [-8, -6, -4, -2, 0, 2]
    print("| scene | base | clipped px | diffuse error, merge without metadata | with metadata | sun irradiance source "
          "| sun region clipped | clipped share of its energy | HDR sun ÷ clear sky |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    errors: dict[str, list[float]] = {"without": [], "with": []}
    for name in SCENES:
        hdr = io.read_panorama(ROOT / "fixtures" / "corpus" / f"{name}.exr").pixels
        truth = brute_force_irradiance(downsample_truth(hdr), normals)
        true_sun = detect(hdr).lights[0]
        place, when = place_and_time(true_sun.elevation_deg, name)
        position = solar_position(when, place[0], place[1], altitude_m=place[2])
        heading = (position.azimuth_deg - true_sun.azimuth_deg) % 360.0
        for base, scale in (("mid-grey", hdr_stage.mid_grey_scale(hdr)), ("unit", 1.0)):
            frames, times = hdr_stage.simulate_bracket(hdr, evs, scale=scale)
            paths = []
            for ev, frame in zip(evs, frames):
                paths.append(out / f"{name}_{base}_{ev:+d}.jpg")
                write_tagged_jpeg(paths[-1], frame, when, heading, place)
            merged = out / f"{name}_{base}_merged.exr"
            subprocess.run([sys.executable, "-m", "envlight", "hdr", *map(str, paths), "-o", str(merged), "--no-mask",
                            "--exposure-times", ",".join(f"{t:.9g}" for t in times)], check=True, stderr=subprocess.DEVNULL)
            job = DetectJob(rig=rig)
            panorama, metadata = read_for_detect(merged, job)
            clipped = int(np.count_nonzero(panorama.clipped))
            image, result, with_meta = detect_panorama(panorama, job, metadata)
            without = detect_file(merged, None, DetectJob(rig=rig, read_metadata=False)).document
            e_with = relative_rmse(rig_irradiance(with_meta, normals), truth)
            e_without = relative_rmse(rig_irradiance(without, normals), truth)
            errors["with"].append(e_with)
            errors["without"].append(e_without)
            suns = [light for light in with_meta["lights"] if light.get("kind") == "sun"]
            source = suns[0].get("irradiance_source", "measured") if suns else "no sun found"
            region = result.labels == result.lights[with_meta["sun"]["light_index"]].label
            energy = luminance(image) * row_solid_angles(*image.shape[:2])[:, None]
            share = float(np.sum((energy * panorama.clipped)[region]) / np.sum(energy[region]))
            clear = with_meta["sun"]["sky_model"]["clear_sky_irradiance"]
            print(f"| {name} | {base} | {clipped} | {e_without:.4f} | {e_with:.4f} | {source} | {float(np.mean(panorama.clipped[region])):.3f} | "
                  f"{share:.2f} | 1/{clear / (scale * true_sun.irradiance_luminance):.0f} |", flush=True)
    print(f"| **mean** | | | **{np.mean(errors['without']):.4f}** | **{np.mean(errors['with']):.4f}** | | | | |")
    print(f"| **cases ≤ 0.08** | | | {sum(e <= 0.08 for e in errors['without'])} of {len(errors['without'])} | "
          f"{sum(e <= 0.08 for e in errors['with'])} of {len(errors['with'])} | | | | |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="/tmp/envlight-sun-accuracy", help="where the tagged JPEGs are written")
    parser.add_argument("--pvlib", help="a folder containing pvlib/spa.py (e.g. an unpacked pvlib wheel)")
    parser.add_argument("--rig", default="adaptive", choices=["adaptive", "full"], help="envlight detect --rig")
    parser.add_argument("--brackets", action="store_true", help="only the tagged −8…+2 EV brackets merged by envlight hdr")
    parser.add_argument("--captures", default="mean", help="envlight.capture.ALL_CAPTURES names, comma-separated")
    parser.add_argument("--scenes", default=",".join(SCENES), help="scenes.SUN_SCENES names, comma-separated, or 'all'")
    parser.add_argument("--holdout", type=Path, metavar="BLOBS_NPZ",
                        help="photos detected with the clipped-light prior fitted on the other scenes (clip_prior_fit's blob collection (--cache))")
    args = parser.parse_args()
    print(f"rig: {args.rig}")
    if args.brackets:
        brackets(Path(args.out), args.rig)
        return
    from clip_prior_fit import load_blobs
    from scenes import SUN_SCENES, capture_names, scene_names

    names = tuple(scene_names(parser, "" if args.scenes == "all" else args.scenes, SUN_SCENES))
    scenes(Path(args.out), args.rig, load_blobs(args.holdout) if args.holdout else None, tuple(capture_names(parser, args.captures)), names)
    if args.pvlib:
        against_spa(args.pvlib)


if __name__ == "__main__":
    main()
