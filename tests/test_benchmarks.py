"""The benchmarks' held-out fitting: what they score a scene with is what ships, fitted on
the other scenes only (a tiny synthetic blob collection; the real one is
``benchmarks/clip_prior_fit.py``'s)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from envlight.blobs import FEATURES  # noqa: E402
from envlight.recover import PRIOR  # noqa: E402


def _collection(seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = 60
    x = rng.normal(size=(n, len(FEATURES)))
    x[:, FEATURES.index("log_energy_share")] = math.log(0.05)  # every blob large enough to be fitted
    return {"scene": np.repeat(np.array(["a", "b", "c"]), n // 3), "capture": np.array(["mean"] * n), "x": x,
            "y": x @ rng.normal(size=len(FEATURES)) + 1.0, "weight": np.full(n, 0.05), "sun": np.arange(n) % 5 == 0,
            "radius": np.full(n, 5.0), "sun_sin": np.full(n, 0.5), "sky_over_clip": np.where(np.arange(n) % 5 == 0, 1.0, np.nan)}


def test_held_out_recover_fits_the_shipped_kind_of_prior_without_the_scene() -> None:
    from clip_prior_fit import ALBEDOS, fit_ground_albedo, fit_prior
    from photo_bench import held_out_recover

    data = _collection()
    params = held_out_recover(data, "a")
    assert [target for target, _ in params.prior.members] == [target for target, _ in PRIOR.members]  # the pair, as shipped
    assert params.prior.members[1][1][1 + FEATURES.index("log_ground_over_sky")] == 0.0
    assert params.prior.members == fit_prior({k: v[data["scene"] != "a"] for k, v in data.items()}).members  # without scene a
    assert params.prior.members != fit_prior(data).members
    assert params.sun_ground_albedo == fit_ground_albedo(data, exclude="a") and params.sun_ground_albedo in ALBEDOS
    # scene b's suns move the albedo: held out, its own are left out of the fit
    assert held_out_recover(data, "b").sun_ground_albedo == fit_ground_albedo(data, exclude="b") != fit_ground_albedo(data)
    assert held_out_recover(None, "a") is None
