"""Golden outputs: run every command on the corpus and on phone photos, digest what it wrote.

A refactor that should keep the behaviour is checked by running this before and after it::

    python benchmarks/golden.py /tmp/golden-before          # on the old code
    python benchmarks/golden.py /tmp/golden-after --compare /tmp/golden-before/digests.json

Inputs: the 8 corpus EXRs; each photographed as a phone photo sphere JPEG by two captures
(envlight.capture: arithmetic-mean and geometric-mean metering, 1024 × 512); one partial
photo sphere (GPano crop in XMP) and one with EXIF place and time; a three-frame bracket.
Commands: detect (balanced, fast, best, --thesis, --rig full, --keep-stages, --pseudo-hdr,
--recover clip-gain/none, place/time options), run, cubemap (several layouts and formats),
equirect, hdr (pseudo and bracket), export (every target), eval, preview.

Digests: JSON (its key order kept) with every ``envlight_version`` and timing key removed and the output folder
and this checkout's path replaced by placeholders (so worktrees compare); images by their
decoded pixels (EXR also by their header attributes, minus the version). ``--compare`` prints
each file whose digest changed, appeared or disappeared, and exits 1 if any did.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT / "fixtures" / "corpus"
SCENES = ("city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset")
VOLATILE = {"envlight_version", "seconds", "elapsed_s", "time_s", "generator"}
ENVLIGHT = [sys.executable, "-m", "envlight"]


def scrub(value: object) -> object:
    """JSON without its version and timing keys (and with absolute tmp paths made relative)."""
    if isinstance(value, dict):
        return {k: scrub(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [scrub(v) for v in value]
    return value


def digest(path: Path, base: Path) -> str:
    import cv2

    data = path.read_bytes()
    suffix = path.suffix.lower()
    if suffix == ".json":
        text = data.decode()
        lines = [json.loads(line) for line in text.splitlines() if line.strip()] if path.name.endswith("summary.json") else [json.loads(text)]
        canon = json.dumps(scrub(lines)).replace(str(base), "<out>").replace(str(ROOT), "<root>")  # key order kept: byte-for-byte
        return hashlib.sha256(canon.encode()).hexdigest()
    if suffix == ".exr":
        import OpenEXR

        with OpenEXR.File(str(path)) as exr:
            header = {k: str(v) for k, v in exr.header().items() if "version" not in k.lower()}
            h = hashlib.sha256(json.dumps(header, sort_keys=True).encode())
            for name, channel in sorted(exr.channels().items()):
                h.update(name.encode())
                h.update(np.ascontiguousarray(channel.pixels).tobytes())
            return h.hexdigest()
    if suffix in (".png", ".jpg", ".hdr"):
        pixels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        return hashlib.sha256(np.ascontiguousarray(pixels).tobytes()).hexdigest()
    return hashlib.sha256(data.replace(str(base).encode(), b"<out>").replace(str(ROOT).encode(), b"<root>")).hexdigest()


def make_inputs(folder: Path) -> dict[str, list[Path]]:
    """Phone photos, a partial sphere, a bracket (deterministic: same bytes every run)."""
    import cv2

    sys.path.insert(0, str(ROOT / "tests"))
    from test_metadata import gpano_xmp, write_jpeg

    sys.path.insert(0, str(ROOT))
    from envlight import io
    from envlight.capture import CaptureParams, photograph
    from envlight.hdr import simulate_bracket

    folder.mkdir(parents=True, exist_ok=True)
    phones: list[Path] = []
    for scene in SCENES:
        radiance = io.read_panorama(CORPUS / f"{scene}.exr").pixels
        for metering in ("mean", "geometric"):
            codes = photograph(radiance, CaptureParams(metering=metering, jpeg_quality=None))
            path = folder / f"{scene}_{metering}.jpg"
            cv2.imwrite(str(path), np.ascontiguousarray(codes[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 90])
            phones.append(path)
    sunny = photograph(io.read_panorama(CORPUS / "sunset.exr").pixels, CaptureParams(jpeg_quality=None))
    extra = [
        write_jpeg(folder / "sunset_exif.jpg", sunny, exif={0x9003: "2023:06:21 19:30:00", 0x9011: "+02:00"},
                   gps={1: "N", 2: (52.0, 5.0, 0.0), 3: "E", 4: (5.0, 7.0, 0.0)}),
        write_jpeg(folder / "partial.jpg", sunny[64:448],
                   xmp=gpano_xmp({"ProjectionType": "equirectangular", "FullPanoWidthPixels": 1024, "FullPanoHeightPixels": 512,
                                  "CroppedAreaImageWidthPixels": 1024, "CroppedAreaImageHeightPixels": 384,
                                  "CroppedAreaLeftPixels": 0, "CroppedAreaTopPixels": 64, "PoseHeadingDegrees": 30.0})),
    ]
    frames, _ = simulate_bracket(io.read_panorama(CORPUS / "courtyard.exr").pixels, [-2.0, 0.0, 2.0], scale=0.5)
    bracket = []
    for j, frame in enumerate(frames):
        path = folder / f"bracket_{j}.png"
        cv2.imwrite(str(path), np.ascontiguousarray(frame[..., ::-1]))
        bracket.append(path)
    return {"phones": phones, "extra": extra, "bracket": bracket}


def commands(out: Path, inputs: dict[str, list[Path]]) -> list[list[str]]:
    exrs = [str(CORPUS / f"{s}.exr") for s in SCENES]
    phones = [str(p) for p in inputs["phones"]]
    extra = [str(p) for p in inputs["extra"]]
    some = [exrs[6], exrs[3], phones[13], phones[6]]
    cmds: list[list[str]] = [
        ["detect", *exrs, *phones, *extra, "-o", f"{out}/detect", "--json", f"{out}/detect/all.json", "--summary", f"{out}/detect/summary.json"],
        ["detect", *exrs, *phones, "-o", f"{out}/fast", "--quality", "fast", "--no-images"],
        ["detect", *some, "-o", f"{out}/best", "--quality", "best"],
        ["detect", *some, "-o", f"{out}/thesis", "--thesis", "--keep-stages"],
        ["detect", *some, "-o", f"{out}/full", "--rig", "full"],
        ["detect", *some, "-o", f"{out}/pseudo", "--pseudo-hdr", "--no-images"],
        ["detect", *phones[:6], "-o", f"{out}/clipgain", "--recover", "clip-gain", "--no-images"],
        ["detect", *phones[:6], "-o", f"{out}/norecover", "--recover", "none", "--no-images"],
        ["detect", phones[14], "-o", f"{out}/place", "--lat", "52.1", "--lon", "5.1", "--time", "2023-06-21T19:30:00+02:00", "--heading", "40", "--yaw", "30"],
        # the adaptive step's truth is started on the loaded pixels: a rolled or canvas copy must not use it
        ["detect", exrs[3], exrs[6], "-o", f"{out}/yaw_hdr", "--yaw", "30", "--no-images"],
        ["detect", phones[0], extra[1], "-o", f"{out}/yaw_norecover", "--yaw", "-45", "--recover", "none"],
        ["run", exrs[6], exrs[4], phones[12], extra[1], "-o", f"{out}/run", "--keep-stages"],
        ["run", phones[0], "-o", f"{out}/run_fast", "--quality", "fast"],
        ["cubemap", exrs[0], "-o", f"{out}/cube/city_cube.exr"],
        ["cubemap", exrs[1], "-o", f"{out}/cube/courtyard_v.exr", "--layout", "vcross", "--quality", "best", "--face-size", "96"],
        ["cubemap", exrs[2], "-o", f"{out}/cube/forest.hdr", "--layout", "strip", "--quality", "fast"],
        ["cubemap", phones[0], "-o", f"{out}/cube/phone.png", "--face-size", "64"],
        ["cubemap", exrs[5], "-o", f"{out}/cube/faces/studio.exr", "--layout", "faces", "--face-size", "32", "--dtype", "float"],
        ["cubemap", *exrs[:3], "--output-dir", f"{out}/cubebatch", "--face-size", "48"],
        ["equirect", f"{out}/cube/city_cube.exr", "-o", f"{out}/cube/city_back.exr", "--width", "256"],
        ["hdr", phones[2], "-o", f"{out}/hdr/pseudo.exr", "--json", f"{out}/hdr/pseudo.json"],
        ["hdr", *[str(p) for p in inputs["bracket"]], "--ev=-2,0,2", "-o", f"{out}/hdr/bracket.exr", "--json", f"{out}/hdr/bracket.json"],
        ["hdr", *[str(p) for p in inputs["bracket"]], "--ev=-2,0,2", "--response", "calibrate", "--merge", "opencv", "--half", "-o", f"{out}/hdr/bracket_cal.exr"],
        ["detect", f"{out}/hdr/bracket.exr", f"{out}/hdr/pseudo.exr", f"{out}/run/{Path(phones[12]).stem}/hdr.exr", "-o", f"{out}/detect_merged", "--no-images"],
    ]
    rig = f"{out}/detect/sunrise/lights.json"
    for target in ("gltf", "threejs", "unity", "blender", "arcore"):
        cmds.append(["export", rig, "--to", target, "-o", f"{out}/export/sunrise.{target}.out"])
    cmds.append(["export", f"{out}/detect/sunset_exif/lights.json", "--to", "gltf", "-o", f"{out}/export/exif.gltf"])
    for scene in ("sunrise", "interior", "sunset_geometric"):
        cmds.append(["eval", f"{out}/detect/{scene}/lights.json", "--truth", exrs[SCENES.index(scene.split('_')[0])], "--json", f"{out}/eval/{scene}.json"])
    cmds.append(["preview", exrs[6], "-o", f"{out}/preview/sunrise.png", "--width", "96", "--height", "64"])
    return cmds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--compare", type=Path, help="digests.json of an earlier run")
    args = parser.parse_args()
    out = args.out.resolve()
    if out.exists() and any(out.iterdir()):  # an earlier run's files would be digested (and its logs appended to)
        parser.error(f"{out} is not empty: give a new folder")
    inputs = make_inputs(out / "inputs")
    failures = 0
    (out / "cube" / "faces").mkdir(parents=True, exist_ok=True)
    for d in ("hdr", "export", "eval", "preview"):
        (out / d).mkdir(parents=True, exist_ok=True)
    for cmd in commands(out, inputs):
        env = os.environ | {"PYTHONPATH": str(ROOT)}  # this checkout's envlight, whatever is installed
        done = subprocess.run([*ENVLIGHT, *cmd], cwd=out, capture_output=True, text=True, env=env)
        if done.returncode:
            failures += 1
        for name, text in (("exit_codes.txt", f"{done.returncode} {' '.join(cmd[:2])}\n".replace(str(out), "<out>")),
                           ("stdout.txt", done.stdout.replace(str(out), "<out>")), ("stderr.log", f"$ envlight {' '.join(cmd)}\n{done.stderr}")):
            with open(out / name, "a") as log:
                log.write(text)
    digests = {str(p.relative_to(out)): digest(p, out) for p in sorted(out.rglob("*"))
               if p.is_file() and p.name not in ("digests.json", "stderr.log") and "inputs" not in p.parts}
    (out / "digests.json").write_text(json.dumps(digests, indent=1, sort_keys=True))
    print(f"{len(digests)} files digested, {failures} commands exited non-zero", file=sys.stderr)
    if args.compare is None:
        return 0
    before = json.loads(args.compare.read_text())
    changed = sorted(k for k in set(before) | set(digests) if before.get(k) != digests.get(k))
    for name in changed:
        state = "new" if name not in before else "gone" if name not in digests else "changed"
        print(f"{state:8s} {name}")
    print(f"{len(changed)} of {len(digests)} differ", file=sys.stderr)
    return 1 if changed else 0


if __name__ == "__main__":
    raise SystemExit(main())
