"""Bias of the JPEG DCT-domain reduced decode (``io.read_panorama(reduce=N)``), measured.

For each corpus scene as a simulated 8K phone photo (benchmarks/accuracy.py's
``phone_codes``: mid-grey auto-exposure, clip, sRGB, JPEG q 90), compares the reduced decode
(averages of *encoded* values, linearised afterwards) with the full decode area-downsampled
in linear light to the same size: relative difference of the solid-angle mean luminance,
and of the mean luminance of the pixels that are bright in the reference (> 10 × the mean).

    python benchmarks/reduce_bias.py [--width 8192]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from accuracy import CORPUS, JPEG_QUALITY, SCENES, phone_codes  # noqa: E402
from scenes import resampled  # noqa: E402

from envlight import io  # noqa: E402
from envlight.ambient import mean_luminance  # noqa: E402
from envlight.clipping import analysis_image  # noqa: E402
from envlight.detect import luminance  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--width", type=int, default=8192)
    args = parser.parse_args()
    print("| scene | reduce | mean luminance, reduced vs area-downsampled | bright pixels (> 10× mean) |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for scene in SCENES:
            path = Path(tmp) / f"{scene}.jpg"
            io.write_image(path, phone_codes(resampled(io.read_panorama(CORPUS / f"{scene}.exr").pixels, args.width)), quality=JPEG_QUALITY)
            full = io.read_panorama(path).pixels
            for factor in (2, 4, 8):
                reduced = io.read_panorama(path, reduce=factor).pixels
                reference, _ = analysis_image(full, reduced.shape[1])
                y_ref, y_red = luminance(reference), luminance(reduced)
                m_ref, m_red = mean_luminance(y_ref), mean_luminance(y_red)
                bright = y_ref > 10 * m_ref
                b = (float(y_red[bright].mean()) / float(y_ref[bright].mean()) - 1.0) if bright.any() else float("nan")
                print(f"| {scene} | {factor} | {m_red / m_ref - 1.0:+.2%} | {b:+.2%} |", flush=True)


if __name__ == "__main__":
    main()
