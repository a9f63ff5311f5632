"""Fit the clipped-light energy prior of :mod:`envlight.recover`, held out by scene.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/clip_prior_fit.py [--cache blobs.npz] [--widths native,2048]``

For each of the 28 real HDRs (``fixtures/corpus`` + ``../shared/corpus-train``) and each
capture of :data:`envlight.capture.CAPTURES`, the photo's clipped blobs are found with
:func:`envlight.blobs.clipped_blobs` (their cues) and each blob's true gain
``g = Σ k L Ω / Σ L_photo Ω`` over its pixels is read from the HDR (``k`` the capture's
exposure). The model of ``log g`` is fitted by weighted least squares (weights: the blob's
share of the scene's true energy to the power :data:`WEIGHT_POWER`, ``--weight-power``: the
lights that matter count most, the minor ones still count), leave one scene out: each
scene's blobs are predicted by the model fitted on the other 27.

Prints the held-out error of ``log g`` (energy-weighted RMS, and the share of energy whose
factor error is within 2×) for: no recovery (g = 1), the constant gain fitted on the other
scenes, and each model; the held-out residual's correlation with the ground and blue-sky
cues; a recognised sun's gain from the sky — the clear sky's and the ground's, the ground's
albedo fitted leave one scene out and on all 28 (what ships as
:data:`envlight.solar.GROUND_ALBEDO`); then the coefficients fitted on all 28 (what ships in
:data:`envlight.recover.PRIOR`).
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402
from scenes import SUN_SCENES, photo_file, resampled, scene_paths  # noqa: E402

from envlight import io  # noqa: E402
from envlight.blobs import FEATURES, MIN_MEASURED_SHARE, clipped_blobs  # noqa: E402
from envlight.capture import CAPTURES, CaptureParams, exposure_scale  # noqa: E402
from envlight.clipping import at_clip_level  # noqa: E402
from envlight.detect import luminance  # noqa: E402
from envlight.evaluate import EvalParams, dominant_source  # noqa: E402
from envlight.frame import (  # noqa: E402
    LUMA_REC709,  # noqa: E402
    angular_distance_deg,
    area_downsample,
    row_solid_angles,
)
from envlight.recover import (  # noqa: E402
    Prior,
    RecoverParams,
    at_work_width,
    share_to_log_gain,
    sky_over_clip,
    sun_centre,
)
from envlight.solar import sun_gains_from_sky  # noqa: E402


def collect(folder: Path, widths: tuple[int | None, ...] = (None,)) -> dict[str, np.ndarray]:
    """Every blob of every scene's photos; ``widths``: photograph each HDR as it is (None) or
    resampled to that width (:func:`scenes.resampled`; its captures named ``capture@width``),
    the blobs found at :attr:`RecoverParams.work_width` columns as the estimate finds them."""
    rows: dict[str, list] = {"scene": [], "capture": [], "x": [], "y": [], "weight": [], "sun": [], "radius": [], "sun_sin": [], "sky_over_clip": []}
    for name, path in scene_paths().items():
        hdr = io.read_panorama(path).pixels
        for width in widths:
            truth = hdr if width is None else resampled(hdr, width)
            key, _, _ = dominant_source(truth, EvalParams())
            for capture, params in CAPTURES.items():
                _collect_photo(rows, folder / f"{name}-{capture}.png", name, truth, key, capture if width is None else f"{capture}@{width}", params)
        print(f"collected {name}", file=sys.stderr)
    return {k: np.array(v) for k, v in rows.items()}


def _collect_photo(rows: dict[str, list], file: Path, name: str, truth: np.ndarray, key: np.ndarray | None, capture: str, params: CaptureParams) -> None:
    """:func:`collect`'s rows for one photo of ``truth`` (written to ``file``, read back)."""
    photo = photo_file(truth, params, file, analysis_width=2048)
    pixels = photo.pixels
    clipped = photo.clipped if photo.clipped is not None else at_clip_level(pixels, 1.0).astype(np.float32)
    pixels, clipped, _ = at_work_width(pixels, clipped, None, RecoverParams().work_width)  # as recover_clipped sees it
    h, w = clipped.shape
    exposed = truth * np.float32(exposure_scale(truth, params))
    if exposed.shape[1] != w:
        exposed = area_downsample(exposed, w)
    omega = row_solid_angles(h, w)
    true_luma = luminance(exposed).astype(np.float64)
    total_true = float(np.sum(true_luma * omega[:, None]))
    for blob in clipped_blobs(pixels, clipped, min_share=0.0):
        measured = float(np.dot(blob.irradiance, LUMA_REC709))
        true = float(np.sum(true_luma[blob.rows, blob.cols] * omega[blob.rows]))
        if not measured > 0.0 or not true > 0.0:
            continue
        rows["scene"].append(name)
        rows["capture"].append(capture)
        rows["x"].append(blob.feature_vector())
        rows["y"].append(np.log(true / measured))
        rows["weight"].append(true / total_true)
        near = key is not None and float(angular_distance_deg(np.asarray(blob.direction), key)) <= blob.radius_deg + 3.0
        sun = bool(near and name in SUN_SCENES)
        rows["sun"].append(sun)
        rows["radius"].append(blob.radius_deg)
        rows["sun_sin"].append(float(sun_centre(blob)[1]))
        rows["sky_over_clip"].append(sky_over_clip(pixels, blob, measured) if sun else np.nan)  # envlight.recover's


def load_blobs(path: Path, widths: tuple[int | None, ...] = (None,)) -> dict[str, np.ndarray]:
    """The blob collection cached at ``path`` (collected at ``widths`` and cached there first
    if missing)."""
    if not path.exists():
        with tempfile.TemporaryDirectory() as tmp:
            np.savez(path, **collect(Path(tmp), widths))
    blobs = dict(np.load(path))
    if "sky_over_clip" not in blobs or blobs["x"].shape[1] != len(FEATURES):
        raise SystemExit(f"{path}: a blob collection from another version of the cues; delete it to collect again")
    return blobs


#: The ground albedos tried by :func:`fit_ground_albedo`.
ALBEDOS = np.geomspace(0.02, 0.5, 161)


def sky_log_gains(data: dict[str, np.ndarray], albedo: float, where: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each blob's log gains from the clear sky and from the ground (envlight.solar.sun_gains_from_sky
    with ``albedo`` and the shipped turbidity, as envlight.recover.sun_sky_gains takes them), NaN
    where it has none (no sky measure; the ground's also where the photo has no ground against sky)
    or where the optional bool mask ``where`` is false (not computed)."""
    clear, ground = np.full(len(data["y"]), np.nan), np.full(len(data["y"]), np.nan)
    ground_over_sky = data["x"][:, FEATURES.index("log_ground_over_sky")]
    wanted = np.isfinite(data["sky_over_clip"]) if where is None else np.isfinite(data["sky_over_clip"]) & where
    for i in np.flatnonzero(wanted):
        gains = sun_gains_from_sky(float(data["sun_sin"][i]), float(ground_over_sky[i]), float(data["sky_over_clip"][i]), albedo=albedo,
                                   linke_turbidity=RecoverParams().sun_linke_turbidity)
        clear[i], ground[i] = (math.log(gains[key]) if key in gains else np.nan for key in ("clear_sky_gain", "ground_gain"))
    return clear, ground


def fit_ground_albedo(data: dict[str, np.ndarray], *, exclude: str | None = None) -> float:
    """The albedo of :data:`ALBEDOS` whose ground gains (:func:`sky_log_gains`) best fit the
    true log gains (RMS) of the suns (blobs at the true sun holding ≥ :data:`MIN_SHARE` of
    their scene's energy) of every scene but ``exclude``."""
    suns = data["sun"] & (data["weight"] >= MIN_SHARE)
    keep = (data["scene"][suns] != exclude)
    errors = np.nanmean((_ground_log_gains(data)[:, keep] - data["y"][suns][keep]) ** 2, axis=1)
    return float(ALBEDOS[int(np.nanargmin(errors))])


#: id of a collection's ``y`` → (that array, kept so the id cannot be reused, its table)
_GROUND_TABLES: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _ground_log_gains(data: dict[str, np.ndarray]) -> np.ndarray:
    """``(len(ALBEDOS), n)``: :func:`sky_log_gains`' ground gains of the scored suns (as in
    :func:`fit_ground_albedo`) at every albedo, computed once per collection (every held-out
    scene's fit slices it)."""
    key = id(data["y"])
    if key not in _GROUND_TABLES or _GROUND_TABLES[key][0] is not data["y"]:
        suns = data["sun"] & (data["weight"] >= MIN_SHARE)
        _GROUND_TABLES[key] = (data["y"], np.array([sky_log_gains(data, a, suns)[1][suns] for a in ALBEDOS]))
    return _GROUND_TABLES[key][1]


def fit(x: np.ndarray, y: np.ndarray, weight: np.ndarray, ridge: float = 1e-3) -> np.ndarray:
    """Weighted ridge least squares of ``y ≈ [1, x] · β`` (the intercept not penalised)."""
    design = np.hstack([np.ones((x.shape[0], 1)), x])
    sw = np.sqrt(weight)[:, None]
    a = design * sw
    penalty = ridge * np.eye(design.shape[1])
    penalty[0, 0] = 0.0
    return np.linalg.solve(a.T @ a + penalty, a.T @ (y * sw[:, 0]))


def predict(beta: np.ndarray, x: np.ndarray) -> np.ndarray:
    return beta[0] + x @ beta[1:]


def scores(pred: np.ndarray, y: np.ndarray, weight: np.ndarray) -> tuple[float, float]:
    err = pred - y
    rms = float(np.sqrt(np.sum(weight * err**2) / np.sum(weight)))
    within = float(np.sum(weight * (np.abs(err) <= np.log(2.0))) / np.sum(weight))
    return rms, within


#: Blobs holding at least this share of their scene's true energy are the ones scored.
MIN_SHARE = 0.01


def fitted(data: dict[str, np.ndarray]) -> np.ndarray:
    """The blobs the prior is fitted on: those it is applied to (measured share at least
    envlight.blobs.MIN_MEASURED_SHARE); smaller glints keep their clipped measure."""
    return np.exp(data["x"][:, FEATURES.index("log_energy_share")]) >= MIN_MEASURED_SHARE


#: A log-gain model is fitted with each blob weighted by its share of the scene's true energy
#: to this power: 0.5 — the best held out of 0, 0.25, 0.5, 1 and 2 on the rigs
#: (``photo_bench.py --holdout``, every scene's power chosen on the other 27 scenes picked
#: 0.5 for all 28; docs/accuracy.md "One photo"), where 1 lets a few suns and skies dominate
#: the fit and 0 lets the many minor blobs. The scores stay energy-weighted.
WEIGHT_POWER = 0.5


def targets(data: dict[str, np.ndarray], target: str, power: float = WEIGHT_POWER) -> tuple[np.ndarray, np.ndarray]:
    """What a prior of ``target`` fits, and its weights: the log gain weighted by the blob's
    true energy share to ``power`` (:data:`WEIGHT_POWER`; "log-gain"), or the logit of that share, every
    blob alike ("logit-share")."""
    if target == "log-gain":
        return data["y"], data["weight"] ** power
    share = np.clip(data["weight"], 1e-6, 1.0 - 1e-6)
    return np.log(share / (1.0 - share)), np.ones_like(share)


def as_log_gain(z: np.ndarray, data: dict[str, np.ndarray], target: str) -> np.ndarray:
    return z if target == "log-gain" else share_to_log_gain(z, data["x"][:, FEATURES.index("log_energy_share")])


#: The shipped prior's target: the mean log gain of two log-gain models, one on every cue,
#: one on every cue but the ground against the sky (that cue's weight halved: it was the
#: newest when the pair was chosen).
PAIR = "log-gain-pair"
#: What the second model of the pair leaves out.
PAIR_WITHOUT = "log_ground_over_sky"
TARGETS = (PAIR, "log-gain", "logit-share", "both")


def held_out(data: dict[str, np.ndarray], columns: list[int] | None, target: str = "log-gain", power: float = WEIGHT_POWER) -> np.ndarray:
    """Each scene's blobs' log gain predicted by the model fitted on the other scenes'
    blobs; ``target`` "both": the mean of the log-gain and logit-share models' log gains;
    :data:`PAIR`: the mean of the log-gain models with and without :data:`PAIR_WITHOUT`."""
    if target == "both":
        return 0.5 * (held_out(data, columns, "log-gain", power) + held_out(data, columns, "logit-share", power))
    if target == PAIR:
        without = [c for c in (columns or []) if c != FEATURES.index(PAIR_WITHOUT)]
        return 0.5 * (held_out(data, columns, "log-gain", power) + held_out(data, without, "log-gain", power))
    pred = np.zeros_like(data["y"])
    x = data["x"][:, columns] if columns is not None else np.zeros((len(data["y"]), 0))
    y, weight = targets(data, target, power)
    for scene in np.unique(data["scene"]):
        test = data["scene"] == scene
        train = ~test & fitted(data)
        beta = fit(x[train], y[train], weight[train])
        pred[test] = predict(beta, x[test])
    return as_log_gain(pred, data, target)


def fit_prior(data: dict[str, np.ndarray], *, exclude: str | None = None, target: str = PAIR, power: float = WEIGHT_POWER) -> Prior:
    """The prior fitted on every scene but ``exclude`` (``target``: one of :data:`TARGETS`),
    its sigma the held-out
    RMS log error (energy-weighted) over the fitted scenes' own leave-one-out predictions."""
    keep = data["scene"] != exclude if exclude is not None else np.ones(len(data["y"]), dtype=bool)
    subset = {k: v[keep] for k, v in data.items()}
    train = fitted(subset)
    members = []
    for name in ("log-gain", "logit-share") if target == "both" else ("log-gain",) if target == PAIR else (target,):
        y, weight = targets(subset, name, power)
        members.append((name, tuple(float(b) for b in fit(subset["x"][train], y[train], weight[train]))))
    if target == PAIR:  # the model without the cue, its coefficient 0
        y, weight = targets(subset, "log-gain", power)
        x = subset["x"][train].copy()
        x[:, FEATURES.index(PAIR_WITHOUT)] = 0.0
        beta = fit(x, y[train], weight[train])
        beta[1 + FEATURES.index(PAIR_WITHOUT)] = 0.0
        members.append(("log-gain", tuple(float(b) for b in beta)))
    pred = held_out(subset, list(range(len(FEATURES))), target, power)
    big = subset["weight"] >= MIN_SHARE
    sigma, _ = scores(pred[big], subset["y"][big], subset["weight"][big])
    label = "all scenes" if exclude is None else f"all scenes but {exclude}"
    return Prior(members=tuple(members), sigma=sigma, provenance=f"clip_prior_fit.py ({target}) on {label}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cache", type=Path, help="read the collected blobs from this .npz, or write them there")
    parser.add_argument("--target", choices=TARGETS, default=PAIR, help=f"what the printed prior models (shipped: {PAIR})")
    parser.add_argument("--weight-power", type=float, default=WEIGHT_POWER, help=f"fit weights: energy share to this power (shipped: {WEIGHT_POWER})")
    parser.add_argument("--widths", default="", help="collect photos of each HDR resampled to these widths (comma-separated; "
                        "'native': as it is), e.g. native,2048 (default: native); only when the blobs are collected, not read from --cache")
    args = parser.parse_args()
    try:
        widths = tuple(None if w == "native" else int(w) for w in args.widths.split(",") if w) or (None,)
    except ValueError:
        parser.error(f"--widths {args.widths!r}: comma-separated widths in pixels or 'native'")
    if args.cache:
        data = load_blobs(args.cache, widths)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            data = collect(Path(tmp), widths)
    fitted_held_out = functools.partial(held_out, data, power=args.weight_power)
    y, weight = data["y"], data["weight"]
    big = weight >= MIN_SHARE
    print(f"{len(y)} blobs from {len(np.unique(data['scene']))} scenes, {int(big.sum())} holding >= {MIN_SHARE:.0%} of their scene's energy "
          f"({int((big & data['sun']).sum())} of them suns); scored on those, held out by scene")
    print("| model | held-out RMS log error (energy-weighted) | energy within 2× | suns: RMS | suns: within 2× |")
    print("|---|---|---|---|---|")
    sun = big & data["sun"]

    def row(label: str, pred: np.ndarray) -> None:
        print(f"| {label} | %.3f | %.3f | %.3f | %.3f |" % (scores(pred[big], y[big], weight[big]) + scores(pred[sun], y[sun], weight[sun])))

    row("no recovery (g = 1)", np.zeros_like(y))
    row("constant gain", fitted_held_out(None))
    for i, name in enumerate(FEATURES):
        row(f"{name} only", fitted_held_out([i]))
    every = list(range(len(FEATURES)))
    row("all cues, log gain", fitted_held_out(every))
    row(f"all cues but {PAIR_WITHOUT}, log gain (the pair's second member)", fitted_held_out([c for c in every if c != FEATURES.index(PAIR_WITHOUT)]))
    newest = FEATURES.index("blue_sky_share")
    row("the pair without blue_sky_share (the prior before it)", fitted_held_out([c for c in every if c != newest], PAIR))
    row("mean of the two log-gain models (shipped)", fitted_held_out(every, PAIR))
    row("all cues, logit share", fitted_held_out(list(range(len(FEATURES))), "logit-share"))
    row("all cues, mean of both", fitted_held_out(list(range(len(FEATURES))), "both"))
    # what the model on the other cues leaves unexplained on each photo's top blob, against
    # each photo-level cue (the same on every blob of a photo), both held out
    photo = np.char.add(data["scene"].astype(str), np.char.add("/", data["capture"].astype(str)))
    top = np.array([np.flatnonzero(photo == p)[np.argmax(weight[photo == p])] for p in np.unique(photo)])
    for name in (PAIR_WITHOUT, "blue_sky_share"):
        residual = y - fitted_held_out([c for c in every if c != FEATURES.index(name)])
        cue = data["x"][top, FEATURES.index(name)]
        r, rw = np.corrcoef(residual[top], cue)[0, 1], np.cov(residual[top], cue, aweights=weight[top])
        print(f"{name} against the held-out residual of the other cues' model on each photo's top blob ({top.size} photos): "
              f"r = {r:.2f}, energy-weighted {rw[0, 1] / np.sqrt(rw[0, 0] * rw[1, 1]):.2f}")
        for capture in np.unique(data["capture"]):
            pick = data["capture"][top] == capture
            print(f"  {capture}: r = {np.corrcoef(residual[top][pick], cue[pick])[0, 1]:.2f}")
    suns = data["sun"] & (weight >= MIN_SHARE)
    picks = {scene: fit_ground_albedo(data, exclude=scene) for scene in np.unique(data["scene"][suns])}
    held = np.concatenate([sky_log_gains(data, picks[s], suns & (data["scene"] == s))[1][suns & (data["scene"] == s)] for s in picks])
    truth = np.concatenate([y[suns & (data["scene"] == s)] for s in picks])
    clear = sky_log_gains(data, 0.0)[0]
    print(f"sun gains from the sky, {int(suns.sum())} suns of {len(picks)} scenes, RMS log error: clear sky {np.sqrt(np.nanmean((clear[suns] - y[suns]) ** 2)):.3f}, "
          f"ground (albedo held out by scene: " + ", ".join(f"{s} {a:.3g}" for s, a in picks.items()) + f") {np.sqrt(np.nanmean((held - truth) ** 2)):.3f}; "
          f"fitted on all: sun_ground_albedo={fit_ground_albedo(data):.3g}")
    prior = fit_prior(data, target=args.target, power=args.weight_power)
    print("fitted on all 28 (envlight.recover.PRIOR): members (target, (intercept, " + ", ".join(FEATURES) + ")), sigma:")
    for name, beta in prior.members:
        print(f'("{name}", (' + ", ".join(f"{b:.4g}" for b in beta) + ")),")
    print(f"sigma={prior.sigma:.3g}")


if __name__ == "__main__":
    main()
