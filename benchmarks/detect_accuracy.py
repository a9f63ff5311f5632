"""Diffuse-irradiance error of the detected rig on the 8 corpus panoramas (docs/detect.md).

Run: ``python benchmarks/detect_accuracy.py [--holdout blobs.npz]`` — with ``--holdout`` the
phone rig of each scene uses the clipped-light prior fitted on the other scenes
(``benchmarks/clip_prior_fit.py --cache``'s blob collection); without, the shipped prior, fitted on
scenes that include these 8.

For each scene: the scale-invariant relative RMSE of the irradiance over 1000 Fibonacci
normals (``envlight.evaluate``), rig vs brute-force integration of the original HDR, for

* ``sh-only``: order-2 SH of the whole panorama, no lights;
* ``thesis``:  ``--thesis`` settings on the HDR (one round, no growth, large regions to SH);
* ``rig``:     the default detection (``DetectJob()``, ``--rig adaptive``);
* ``phone``:   the same on a simulated phone photo (:mod:`envlight.capture`, mean metering,
  JPEG quality 90), and the SH-only score of the photo as it is.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from envlight import io  # noqa: E402
from envlight.capture import CaptureParams, photograph  # noqa: E402
from envlight.detect import DetectParams  # noqa: E402
from envlight.evaluate import brute_force_irradiance, downsample_truth, fibonacci_normals, relative_rmse, rig_irradiance  # noqa: E402
from envlight.jobs import DetectJob, detect_panorama  # noqa: E402

SCENES = ("city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset")


def phone_photo(radiance: np.ndarray, path: Path) -> Path:
    """The phone capture of envlight.capture (mean metering), written as a JPEG q 90."""
    io.write_image(path, photograph(radiance, CaptureParams("mean", jpeg_quality=None)), quality=90)
    return path


def main() -> None:
    import argparse

    from clip_prior_fit import load_blobs
    from photo_bench import held_out_recover

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--holdout", type=Path, metavar="BLOBS_NPZ", help="the phone rigs with the prior fitted on the other scenes")
    args = parser.parse_args()
    blobs = load_blobs(args.holdout) if args.holdout else None
    normals = fibonacci_normals(1000)
    thesis_hdr = DetectParams(rounds=1, grow=0.9, large="ambient")  # thesis stages, on linear HDR values
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in SCENES:
            hdr = io.read_panorama(ROOT / "fixtures" / "corpus" / f"{name}.exr")
            truth = brute_force_irradiance(downsample_truth(hdr.pixels), normals)
            phone = io.read_panorama(phone_photo(hdr.pixels, Path(tmp) / f"{name}.jpg"), analysis_width=2048)

            def error(panorama, job, truth=truth):
                document = detect_panorama(panorama, job)[2]
                return relative_rmse(rig_irradiance(document, normals), truth), len(document["lights"])

            sh_only = error(hdr, DetectJob(params=DetectParams(max_lights=0)))[0]
            thesis = error(hdr, DetectJob(params=thesis_hdr, rig="full"))
            full = error(hdr, DetectJob(rig="full"))
            rig = error(hdr, DetectJob())
            phone_sh = error(phone, DetectJob(params=DetectParams(max_lights=0, recover="none")))[0]
            phone_rig = error(phone, DetectJob(recover=held_out_recover(blobs, name)))
            rows.append((name, sh_only, thesis, full, rig, phone_sh, phone_rig))
    print("| scene | SH only | thesis stages (lights) | full rig (lights) | adaptive rig (lights) | phone: SH only | phone: rig (lights) |")
    print("|---|---|---|---|---|---|---|")
    for name, sh, th, full, rig, psh, prig in rows:
        print(f"| {name} | {sh:.4f} | {th[0]:.4f} ({th[1]}) | {full[0]:.4f} ({full[1]}) | {rig[0]:.4f} ({rig[1]}) | {psh:.4f} | {prig[0]:.4f} ({prig[1]}) |")
    med = lambda i, j=None: statistics.median(r[i] if j is None else r[i][j] for r in rows)  # noqa: E731
    print(f"| **median** | {med(1):.4f} | {med(2, 0):.4f} | {med(3, 0):.4f} | {med(4, 0):.4f} | {med(5):.4f} | {med(6, 0):.4f} |")
    print(f"| **max** | {max(r[1] for r in rows):.4f} | {max(r[2][0] for r in rows):.4f} | {max(r[3][0] for r in rows):.4f} | "
          f"{max(r[4][0] for r in rows):.4f} | {max(r[5] for r in rows):.4f} | {max(r[6][0] for r in rows):.4f} |")


if __name__ == "__main__":
    main()
