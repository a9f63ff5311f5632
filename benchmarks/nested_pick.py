"""A setting chosen leave one scene out from several held-out runs of photo_bench.py.

Run: ``python benchmarks/nested_pick.py 0.5=a.csv 1=b.csv ...`` — each argument a value of
the setting and the ``--csv`` of ``photo_bench.py --holdout BLOBS --methods new`` run with
it (e.g. ``--weight-power 0.5``). For every scene, the value with the lowest mean error over
the *other* scenes (every capture) is picked, and that scene's errors under it are kept:
the nested figures, with no choice made on the scene scored. Prints how often each value
was picked, then per capture the nested median and mean.
"""

from __future__ import annotations

import csv
import statistics
import sys


def main(arguments: list[str]) -> int:
    if len(arguments) < 2 or not all("=" in argument for argument in arguments):
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    runs = dict(argument.split("=", 1) for argument in arguments)
    errors = {}
    for value, path in runs.items():
        with open(path, newline="") as handle:
            for row in csv.DictReader(handle):
                if row["method"] == "new":
                    errors[value, row["scene"], row["capture"]] = float(row["error"])
    scenes = sorted({key[1] for key in errors})
    captures = list(dict.fromkeys(key[2] for key in errors))
    picked, nested = {}, {}
    for scene in scenes:
        others = [(s, c) for s in scenes if s != scene for c in captures]
        picked[scene] = min(runs, key=lambda value: statistics.mean(errors[value, s, c] for s, c in others))
        for capture in captures:
            nested[scene, capture] = errors[picked[scene], scene, capture]
    print("picked:", {value: sum(1 for v in picked.values() if v == value) for value in runs})
    for capture in captures:
        values = [nested[s, capture] for s in scenes]
        print(f"{capture}: nested median {statistics.median(values):.3f}, mean {statistics.mean(values):.3f}")
    print(f"all photos: {statistics.mean(nested.values()):.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
