"""``pavedem gan validate``: the paper's three validations (section 4.3), made quantitative.

1. **Loss**: critic and generator losses and the Wasserstein estimate over training (``losses.png``), with the
   estimate's mean over the first and last tenth of training.
2. **Model performance, per class** (size class x abrasion state): the held-out real silhouettes and generated
   ones of the same class go through the same imaging pipeline at the same resolution
   (:mod:`pavedem.gan.pipeline`). For GA, Form 2D, sphericity and aspect ratio: cumulative distributions
   (``cdf_<index>.png``; ``cdf_ga.png`` is the paper's Fig. 9), two-sample KS statistic and 1D Wasserstein
   distance. The abrasion effect: median GA after abrasion below before abrasion in every size class, for real
   and generated. Label fidelity: an independent classifier (:mod:`pavedem.gan.classifier`) trained on the real
   training images scores the held-out real images and the generated ones of each class.
3. **Multi-model comparison**: one t-SNE figure (``tsne.png``) of classifier features of real and generated
   samples, a panel per model; per model precision / recall / density / coverage on standardised shape
   descriptors, a Frechet distance on classifier features, and a memorisation check (pixel distance of each
   generated image to its nearest training image under the 8 flips/quarter turns, against the same distance of
   held-out real images).

Pass marks of the model under test, each against a real-vs-real reference computed the same way:

* per class, KS(GA; generated vs held-out real) <= 2 x KS_ref. KS_ref is the median, over 50 random splits of
  all the class's real images (training and holdout) into two halves, of the KS between the halves. KS noise goes
  with the effective size ``n m / (n + m)``: with a holdout of a quarter, the two halves of a class have about
  the effective size of its holdout against many generated images, so both statistics carry about the same
  sampling noise;
* the abrasion effect survives: in every size class the median GA of the generated "after abrasion" images is
  below that of the generated "before abrasion" ones (strict inequality of the medians, all generated images of
  the class); the same rule on all real images of the class is reported as the reference;
* classifier accuracy on generated images >= 0.8 x its accuracy on held-out real images.

``reference.ga_ks_ratio_training_images`` in the report is the GA ratio (KS over 2 x KS_ref) of the real
training images against the holdout: what a model that reproduced its training images exactly would score, a
gauge of how near the mark is to the split's own noise.

Sample sizes: the real side is what the holdout gives; the generated side is ``n_per_class`` images (500 by
default: more generated images only remove the generated side's sampling noise from the KS statistic, the
reference keeps the noise of the real side, so the mark is not loosened by it). The figures measured with these
marks are in ``docs/gan.md``.

The report folder is written atomically (:func:`pavedem.staging.staged_output`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

INDICES = ("ga", "form2d", "sphericity_diameter", "aspect_ratio")
#: dimensionless descriptors for precision/recall/coverage and the t-SNE-independent comparisons
DESCRIPTORS = (
    "ga",
    "form2d",
    "sphericity_diameter",
    "aspect_ratio",
    "circularity",
    "solidity",
    "convexity",
    "roundness",
)
KS_FACTOR = 2.0
_REAL_CACHE: dict = {}  # per process: the real silhouettes' analysis and the classifier of the last source
ACC_RATIO = 0.8


def _table(result, names=INDICES + DESCRIPTORS) -> dict[str, np.ndarray]:
    names = list(dict.fromkeys(names))
    return {k: np.array([float(r.get(k) if r.get(k) is not None else np.nan) for r in result.rows]) for k in names}


def ks_w1(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    from scipy.stats import ks_2samp, wasserstein_distance

    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return float("nan"), float("nan")
    return float(ks_2samp(a, b).statistic), float(wasserstein_distance(a, b))


def split_ks(values: np.ndarray, n_part: int, seed: int, repeats: int = 50) -> float:
    """Median KS between a random ``n_part`` of ``values`` and the rest (the real-vs-real reference)."""
    from scipy.stats import ks_2samp

    v = values[np.isfinite(values)]
    n_part = min(max(n_part, 2), len(v) // 2)
    if len(v) < 4:
        return float("nan")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(repeats):
        p = rng.permutation(len(v))
        out.append(ks_2samp(v[p[:n_part]], v[p[n_part:]]).statistic)
    return float(np.median(out))


def nearest_train_distance(images: np.ndarray, train: np.ndarray) -> np.ndarray:
    """RMS pixel distance of each image to its nearest training image, minimised over the 8 flips/quarter turns."""
    t = train.reshape(len(train), -1).astype(np.float32)
    t2 = (t**2).sum(1)
    best = np.full(len(images), np.inf, dtype=np.float64)
    for k in range(8):
        x = images
        if k & 1:
            x = x[..., ::-1]
        if k & 2:
            x = np.swapaxes(x, -1, -2)
        if k & 4:
            x = x[..., ::-1, ::-1]
        x = np.ascontiguousarray(x).reshape(len(images), -1).astype(np.float32)
        d2 = (x**2).sum(1)[:, None] + t2[None, :] - 2.0 * x @ t.T
        best = np.minimum(best, np.maximum(d2, 0).min(1))
    return np.sqrt(best / t.shape[1])


class _Analysed:
    """Silhouettes with their pipeline rows (NaN rows for rejected images) and labels."""

    def __init__(self, images, mm_per_px, codes, data, name, area_ranges=None):
        from pavedem.gan.pipeline import analyse_silhouettes

        labels = [data.decode_joint(int(c)) for c in codes]
        names = [f"{name}_{i:05d}" for i in range(len(images))]
        res, acc, rej, _ = analyse_silhouettes(images, mm_per_px, labels, names, area_ranges)
        self.images, self.codes, self.rejected = images, np.asarray(codes), rej
        self.accepted = np.zeros(len(images), bool)
        self.accepted[acc] = True
        tab = _table(res)
        self.values = {k: np.full(len(images), np.nan) for k in tab}
        for k, v in tab.items():
            self.values[k][acc] = v

    def of(self, index: str, code: int | None = None) -> np.ndarray:
        m = self.accepted if code is None else self.accepted & (self.codes == code)
        return self.values[index][m]

    def descriptors(self) -> np.ndarray:
        return np.stack([self.values[k] for k in DESCRIPTORS], 1)[self.accepted]


def _plot_cdfs(index, real, gens, data, path):
    from pavedem.plotting import pyplot

    plt = pyplot()

    sizes, abr = data.vocab.get("size_class", ["*"]), data.vocab.get("abrasion", ["*"])
    fig, axes = plt.subplots(1, len(sizes), figsize=(3.2 * len(sizes), 3.2), squeeze=False, sharey=True)
    for code in range(data.n_joint()):
        lab = data.decode_joint(code)
        ax = axes[0, sizes.index(lab.get("size_class", "*"))]
        ls = "-" if lab.get("abrasion") == abr[-1] else "--"
        for src, an, color in [("real", real, "k")] + [(m, g, f"C{i}") for i, (m, g) in enumerate(gens.items())]:
            v = np.sort(an.of(index, code))
            if len(v):
                ax.step(v, np.arange(1, len(v) + 1) / len(v), ls, color=color, where="post", lw=1.2,
                        label=f"{src} {lab.get('abrasion', '')}")  # fmt: skip
        ax.set_title(f"size class {lab.get('size_class', '*')} mm")
        ax.set_xlabel(index)
    axes[0, 0].set_ylabel("cumulative share")
    axes[0, -1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_tsne(feats: dict[str, np.ndarray], real: np.ndarray, path: Path, seed: int) -> None:
    from pavedem.plotting import pyplot

    plt = pyplot()
    from sklearn.manifold import TSNE

    # at most 800 points per model (a random subset): t-SNE time grows faster than linearly with the points
    rng = np.random.default_rng(seed)
    feats = {n: f[np.sort(rng.permutation(len(f))[:800])] for n, f in feats.items()}
    allx = np.concatenate([real] + list(feats.values()))
    emb = TSNE(n_components=2, perplexity=min(30.0, (len(allx) - 1) / 3), init="pca", random_state=seed).fit_transform(
        allx
    )
    nr = len(real)
    fig, axes = plt.subplots(1, len(feats), figsize=(3.6 * len(feats), 3.6), squeeze=False)
    start = nr
    for ax, (name, f) in zip(axes[0], feats.items(), strict=True):
        ax.scatter(emb[:nr, 0], emb[:nr, 1], s=4, c="0.6", label="real (held out)")
        ax.scatter(emb[start : start + len(f), 0], emb[start : start + len(f), 1], s=4, c="C3", alpha=0.6, label=name)
        start += len(f)
        ax.set_title(name)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle("t-SNE of classifier features: real vs generated")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def validate(
    model_paths: Sequence[Path],
    source: Path,
    out_dir: Path,
    n_per_class: int = 500,
    seed: int = 0,
    classifier_steps: int = 600,
    tsne: bool = True,
    overwrite: bool = True,
) -> dict:
    """Validate ``model_paths[0]`` (the model judged by the pass marks) and compare it with the others.

    Parameters
    ----------
    model_paths : checkpoints; the first is the model under test, the rest are compared with it
    source : the database file or analysis folder the first model was trained on (its holdout is used)
    out_dir : folder of the report (``report.json``, figures, ``manifest.json``), written atomically
        (:func:`pavedem.staging.staged_output`)
    n_per_class : generated images per joint class (and per model)
    seed : seed of generation, splits, classifier and t-SNE
    classifier_steps : training steps of the independent classifier
    tsne : draw the t-SNE figure
    overwrite : replace an earlier report folder at ``out_dir`` (``--overwrite``); a folder of other files never is
    """
    from pavedem.gan.sample import GanModel
    from pavedem.staging import check_output_dir, staged_output

    check_output_dir(Path(out_dir), overwrite=overwrite)
    models = [GanModel.load(p) for p in model_paths]  # every checkpoint is checked before the work
    with staged_output(Path(out_dir), overwrite=overwrite) as stage:
        return _validate_into(stage, models, model_paths, source, n_per_class, seed, classifier_steps, tsne)


def _validate_into(out_dir: Path, models: list, model_paths: Sequence[Path], source: Path, n_per_class: int,
                   seed: int, classifier_steps: int, tsne: bool) -> dict:  # fmt: skip
    """:func:`validate`'s work, every file written into ``out_dir`` (the staging folder)."""
    from pavedem.atomic import atomic_write_text
    from pavedem.gan.checkpoint import history_rows, read_checkpoint
    from pavedem.gan.classifier import SilhouetteClassifier, frechet_distance, prdc
    from pavedem.gan.data import model_set
    from pavedem.gan.plots import plot_losses
    from pavedem.manifest import Timings, write_manifest

    timings = Timings()
    main = models[0]
    names = []
    for m in models:
        nm = m.cfg.model
        while nm in names:
            nm += "'"
        names.append(nm)
    data, train, hold = model_set(source, main.meta, main.vocab)
    if len(hold) == 0:
        raise ValueError(f"{source}: none of the model's held-out particles found; validate on its training source")
    n_joint = data.n_joint()
    codes = data.class_codes()
    report: dict = {"model": str(model_paths[0]), "source": str(source), "n_train": int(len(train)),
                    "n_holdout": int(len(hold)), "n_per_class": n_per_class, "models": {}}  # fmt: skip

    # 1. loss curves
    with timings("losses"):
        for nm, p in zip(names, model_paths, strict=True):
            rows = history_rows(read_checkpoint(p))
            if rows:
                plot_losses(rows, out_dir / f"losses_{nm}.png", title=nm)
                w = np.array([r.get("wasserstein", np.nan) for r in rows], float)
                tenth = max(1, len(rows) // 10)
                report["models"].setdefault(nm, {})["loss"] = {
                    "steps": len(rows),
                    "d_loss_last_tenth": float(np.nanmean([r["d_loss"] for r in rows[-tenth:]])),
                    "g_loss_last_tenth": float(np.nanmean([r["g_loss"] for r in rows[-tenth:]])),
                    "wasserstein_first_tenth": float(np.nanmean(w[:tenth])) if np.isfinite(w).any() else None,
                    "wasserstein_last_tenth": float(np.nanmean(w[-tenth:])) if np.isfinite(w).any() else None,
                }

    # real silhouettes through the pipeline (cached per process: the benchmark validates many checkpoints)
    with timings("real_pipeline"):
        key = (data.fingerprint(), tuple(np.round(data.mm_per_px, 12)))
        if key not in _REAL_CACHE:
            _REAL_CACHE.clear()  # one source at a time
            _REAL_CACHE[key] = _Analysed(data.images, data.mm_per_px, codes, data, "real")
        real_all = _REAL_CACHE[key]
    real_hold_mask = np.zeros(len(data), bool)
    real_hold_mask[hold] = True

    class _View:  # the held-out part of the analysed real images
        def __init__(self, a, m):
            self.a, self.m = a, m

        def of(self, index, code=None):
            sel = self.a.accepted & self.m & (True if code is None else self.a.codes == code)
            return self.a.values[index][sel]

    real_hold = _View(real_all, real_hold_mask)

    # independent classifier
    with timings("classifier"):
        ckey = ("classifier", data.fingerprint(), tuple(train), seed, classifier_steps)
        if ckey not in _REAL_CACHE:
            _REAL_CACHE[ckey] = SilhouetteClassifier(n_joint, seed=seed).fit(
                data.images[train], codes[train], steps=classifier_steps
            )
        clf = _REAL_CACHE[ckey]
        pred_hold = clf.predict(data.images[hold])
        acc_real = float((pred_hold == codes[hold]).mean())
        feat_real = clf.features(data.images[hold])
        feat_train = clf.features(data.images[train])
    report["classifier"] = {
        "accuracy_real_holdout": acc_real,
        "per_label_real": _label_acc(pred_hold, codes[hold], data),
        "per_class_real": {
            data.joint_names()[c]: float((pred_hold[codes[hold] == c] == c).mean())
            for c in range(n_joint)
            if (codes[hold] == c).any()
        },  # fmt: skip
        "chance": 1.0 / n_joint,
        "steps": classifier_steps,
    }
    fd_ref = frechet_distance(feat_train, feat_real)
    real_desc = np.stack([real_all.values[k] for k in DESCRIPTORS], 1)[real_all.accepted]
    mu, sd = np.nanmean(real_desc, 0), np.nanstd(real_desc, 0) + 1e-12
    real_desc_hold = np.stack([real_all.values[k] for k in DESCRIPTORS], 1)[real_all.accepted & real_hold_mask]
    ok_rows = lambda x: x[np.isfinite(x).all(1)]  # noqa: E731
    d_train_hold = nearest_train_distance(data.images[hold], data.images[train])
    report["reference"] = {
        "frechet_train_vs_holdout": fd_ref,
        "memorisation_holdout_to_train_median": float(np.median(d_train_hold)),
        "prdc_holdout_vs_all_real": prdc(ok_rows((real_desc - mu) / sd), ok_rows((real_desc_hold - mu) / sd)),
    }

    # per class references
    ks_ref = {}
    for c in range(n_joint):
        ks_ref[c] = {k: split_ks(real_all.of(k, c), len(real_all.of(k, c)) // 2, seed + c) for k in INDICES}
    # the score of a model that reproduced its training images exactly: how near the GA mark is to the split's noise
    real_train = _View(real_all, ~real_hold_mask)
    report["reference"]["ga_ks_ratio_training_images"] = {
        data.joint_names()[c]: ks_w1(real_train.of("ga", c), real_hold.of("ga", c))[0] / (KS_FACTOR * ks_ref[c]["ga"])
        for c in range(n_joint)
    }

    gens, feats = {}, {}
    for nm, m in zip(names, models, strict=True):
        with timings(f"generate_{nm}"):
            gcodes = np.repeat(np.arange(n_joint), n_per_class)
            if m.conditional:
                imgs = np.concatenate(
                    [m.generate(n_per_class, data.decode_joint(c), seed=seed + 17 * c) for c in range(n_joint)]
                )
            else:
                imgs = m.generate(n_joint * n_per_class, None, seed=seed)
            if m.conditional:
                mmpp = np.concatenate([m.pixel_sizes(imgs[gcodes == c], data.decode_joint(c)) for c in range(n_joint)])
            else:
                mmpp = m.pixel_sizes(imgs, None)
            areas = [m.area_range(data.decode_joint(int(c))) for c in gcodes] if m.conditional else None
            an = _Analysed(imgs, mmpp, gcodes, data, nm, areas)
        gens[nm] = an
        mr = report["models"].setdefault(nm, {})
        mr.update(model=m.cfg.model, path=str(m.path), step=m.step, conditional=m.conditional)
        mr["acceptance"] = float(an.accepted.mean())
        mr["rejected"] = an.rejected
        # pooled (all classes) distribution figures: the only ones an unconditional model can be judged on
        mr["pooled"] = {k: dict(zip(("ks", "w1"), ks_w1(an.of(k), real_hold.of(k)), strict=True)) for k in INDICES}
        gd = an.descriptors()
        mr["prdc_descriptors"] = (
            prdc(ok_rows((real_desc - mu) / sd), ok_rows((gd - mu) / sd)) if len(ok_rows(gd)) > 5 else None
        )
        feats[nm] = clf.features(imgs)
        mr["frechet_classifier_features"] = frechet_distance(feats[nm], feat_real)
        dist = nearest_train_distance(imgs, data.images[train])
        mr["memorisation"] = {
            "nearest_train_median": float(np.median(dist)),
            "ratio_to_holdout": float(np.median(dist) / np.median(d_train_hold)),
            "share_closer_than_holdout_p1": float((dist < np.percentile(d_train_hold, 1)).mean()),
        }
        if m.conditional:
            pred = clf.predict(imgs)
            acc = float((pred == gcodes).mean())
            mr["classifier"] = {
                "accuracy_generated": acc,
                "per_label_generated": _label_acc(pred, gcodes, data),
                "ratio_to_real": acc / acc_real if acc_real > 0 else float("nan"),
                "per_class": {data.joint_names()[c]: float((pred[gcodes == c] == c).mean()) for c in range(n_joint)},
            }
            per = {}
            for c in range(n_joint):
                row: dict[str, Any] = {}
                for k in INDICES:
                    ks, w1 = ks_w1(an.of(k, c), real_hold.of(k, c))
                    gen_k = an.of(k, c)
                    row[k] = {"ks": ks, "w1": w1, "ks_ref": ks_ref[c][k],
                              "median_gen": float(np.nanmedian(gen_k)) if len(gen_k) else None,
                              "median_real": float(np.nanmedian(real_hold.of(k, c)))}  # fmt: skip
                row["n_gen"], row["n_real"] = int(len(an.of("ga", c))), int(len(real_hold.of("ga", c)))
                per[data.joint_names()[c]] = row
            mr["per_class"] = per
            mr["abrasion_effect"] = _abrasion(an, real_all, data)

    # pass marks for the model under test
    mr = report["models"][names[0]]
    if main.conditional:
        ks_ok = {c: v["ga"]["ks"] <= KS_FACTOR * v["ga"]["ks_ref"] for c, v in mr["per_class"].items()}
        acc_ok = mr["classifier"]["ratio_to_real"] >= ACC_RATIO
        report["pass"] = {
            "ga_ks_within_2x_reference": ks_ok,
            "all_ga_ks": all(ks_ok.values()),
            "classifier_ratio": mr["classifier"]["ratio_to_real"],
            "classifier_ratio_ok": acc_ok,
            "abrasion_effect_ok": mr["abrasion_effect"]["generated_all_classes"],
            "abrasion_effect_real": mr["abrasion_effect"]["real_all_classes"],
            "passed": bool(
                all(ks_ok.values()) and acc_ok and mr["abrasion_effect"]["generated_all_classes"] is not False
            ),
        }
    else:
        report["pass"] = {"passed": None, "note": "pass marks need a conditional model (per-class samples)"}
    report["winners"] = _winners(report)

    with timings("figures"):
        for k in INDICES:
            _plot_cdfs(k, real_hold, {n: g for n, g in gens.items() if report["models"][n]["conditional"]}, data,
                       out_dir / f"cdf_{k}.png")  # fmt: skip
        if tsne:
            _plot_tsne(feats, feat_real, out_dir / "tsne.png", seed)
        _gallery(gens, data, out_dir / "samples.png")
    atomic_write_text(out_dir / "report.json", json.dumps(report, indent=2, default=_json) + "\n")
    write_manifest(out_dir, "pavedem gan validate", seed,
                   {"models": [str(p) for p in model_paths], "source": str(source), "n_per_class": n_per_class,
                    "classifier_steps": classifier_steps}, timings,
                   extra={"passed": report["pass"].get("passed")})  # fmt: skip
    return report


def _json(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    return str(o)


def _label_acc(pred: np.ndarray, true: np.ndarray, data) -> dict[str, float]:
    """Accuracy of each label alone (e.g. abrasion right whatever the size class) from joint predictions."""
    out = {}
    for name in data.vocab:
        p = [data.decode_joint(int(c))[name] for c in pred]
        t = [data.decode_joint(int(c))[name] for c in true]
        out[name] = float(np.mean([a == b for a, b in zip(p, t, strict=True)])) if len(t) else float("nan")
    return out


def _abrasion(gen: _Analysed, real: _Analysed, data) -> dict:
    """Median GA after vs before abrasion per size class, for generated and real silhouettes."""
    if "abrasion" not in data.vocab or "size_class" not in data.vocab:
        return {"generated_all_classes": None}
    out, ok_gen, ok_real = {}, True, True
    for sc in data.vocab["size_class"]:
        med = {}
        for ab in data.vocab["abrasion"]:
            lab = {**{k: data.vocab[k][0] for k in data.vocab}, "size_class": sc, "abrasion": ab}
            code = [c for c in range(data.n_joint()) if all(data.decode_joint(c)[k] == v for k, v in lab.items())]
            g = np.concatenate([gen.of("ga", c) for c in code]) if code else np.array([])
            r = np.concatenate([real.of("ga", c) for c in code]) if code else np.array([])
            med[ab] = (float(np.median(g)) if len(g) else float("nan"), float(np.median(r)) if len(r) else float("nan"))
        if {"before", "after"} <= set(med):
            g_ok = med["after"][0] < med["before"][0]
            r_ok = med["after"][1] < med["before"][1]
            ok_gen &= bool(g_ok)
            ok_real &= bool(r_ok)
            out[sc] = {"gen_before": med["before"][0], "gen_after": med["after"][0], "real_before": med["before"][1],
                       "real_after": med["after"][1], "gen_after_below_before": bool(g_ok)}  # fmt: skip
    return {"per_size_class": out, "generated_all_classes": ok_gen, "real_all_classes": ok_real}


def _winners(report: dict) -> dict:
    """For each comparison figure, the model that does best."""
    ms = report["models"]
    crit = {
        "pooled_ga_ks (lower)": (lambda m: m["pooled"]["ga"]["ks"], min),
        "pooled_form2d_ks (lower)": (lambda m: m["pooled"]["form2d"]["ks"], min),
        "precision (higher)": (lambda m: (m["prdc_descriptors"] or {}).get("precision", np.nan), max),
        "recall (higher)": (lambda m: (m["prdc_descriptors"] or {}).get("recall", np.nan), max),
        "coverage (higher)": (lambda m: (m["prdc_descriptors"] or {}).get("coverage", np.nan), max),
        "frechet_classifier_features (lower)": (lambda m: m["frechet_classifier_features"], min),
        "acceptance (higher)": (lambda m: m["acceptance"], max),
        "classifier_accuracy (higher, conditional only)": (
            lambda m: m.get("classifier", {}).get("accuracy_generated", np.nan),
            max,
        ),
        "memorisation distance ratio (closest to 1)": (
            lambda m: -abs(np.log(m["memorisation"]["ratio_to_holdout"])),
            max,
        ),
    }
    out = {}
    for name, (f, best) in crit.items():
        vals = {n: f(m) for n, m in ms.items() if np.isfinite(f(m))}
        if vals:
            out[name] = best(vals, key=vals.__getitem__)
    return out


def _gallery(gens: dict, data, path: Path, per: int = 4) -> None:
    """A sheet of generated silhouettes: a row of ``per`` images per class and model (first accepted ones)."""
    from pavedem.plotting import pyplot

    plt = pyplot()

    n_joint, size = data.n_joint(), data.size
    blank = -np.ones((size, size), np.float32)
    fig, axes = plt.subplots(1, len(gens), figsize=(1.1 * per * len(gens) + 1.5, 0.9 * n_joint + 0.6), squeeze=False)
    for ax, (name, an) in zip(axes[0], gens.items(), strict=True):
        rows = []
        for c in range(n_joint):
            idx = list(np.flatnonzero(an.codes == c)[:per])
            rows.append(np.concatenate([an.images[i] for i in idx] + [blank] * (per - len(idx)), axis=1))
        ax.imshow(np.concatenate(rows, axis=0), cmap="gray_r", vmin=-1, vmax=1)
        ax.set_title(name, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([(c + 0.5) * size for c in range(n_joint)])
        ax.set_yticklabels(
            [n.replace("size_class=", "").replace(",abrasion=", " ") for n in data.joint_names()], fontsize=7
        )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
