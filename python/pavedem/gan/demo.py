"""The GAN stage of ``pavedem demo``: a short training on the demo database, samples back into it, a small report.

The demo's training is **short on purpose** (quick: 100 steps at 32 x 32 px with a raised learning rate of
1e-3, about half a minute; full: 350 steps of the default 64 x 64 px configuration): it shows the machinery end
to end, and its validation figures are those of an under-trained model. ``pavedem gan train`` with its defaults
(750 steps) is the real training; ``bench/gan.py`` measures how long that takes to pass the validation marks.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["demo_stage"]


def demo_stage(out: Path, db_path: Path, seed: int, quick: bool) -> dict[str, Any]:
    """Train briefly on ``db_path``, add generated particles to it (source = gan), validate.

    Writes, in ``out``: ``train/`` (checkpoints, ``model.pt``, ``losses.csv``, ``losses.png``, manifest),
    ``samples/`` (the sampled images, their analysis folder, manifest) and ``validation/`` (``report.json``,
    ``cdf_*.png``, ``tsne.png``, ``samples.png``, ``losses_*.png``, manifest), plus ``manifest.json``.

    Parameters
    ----------
    out : Path
        Folder of this stage's results.
    db_path : Path
        The demo database (its real/generated particles are the training data; the GAN rows are added to it).
    seed : int
        Seed of the training, the holdout split, the sampling and the validation.
    quick : bool
        The quick configuration (see the module notes).

    Returns
    -------
    dict
        ``model`` (path), ``model_id``, ``steps``, ``train_s``, ``critic_images_per_s``, ``sampled``
        (particles added), ``acceptance`` (share of generated images passing the quality filter),
        ``report`` (path), ``passed``, ``classifier_ratio``, ``ga_ks_max_ratio`` (largest per-class GA KS over its
        2x real-vs-real allowance, <= 1 passes), ``abrasion_effect`` (generated GA after < before in every size class).
    """
    from pavedem.gan.sample import sample_to_database
    from pavedem.gan.train import run_training
    from pavedem.gan.validate import validate
    from pavedem.manifest import Timings, write_manifest

    out = Path(out)
    timings = Timings()
    if quick:
        cfg = dict(size=32, dim=16, batch=32, steps=100, lr=1e-3, checkpoint_every=100)
        n_sample, n_per_class, clf_steps = 16, 16, 100
    else:
        cfg = dict(steps=350, checkpoint_every=175)
        n_sample, n_per_class, clf_steps = 100, 100, 600
    with timings("train"):
        fig = run_training(db_path, out / "train", seed=seed, progress=False, db=db_path, **cfg)
    model = Path(fig["model_path"])
    from pavedem.gan.sample import GanModel

    vocab = GanModel.load(model).vocab
    labels = {"size_class": vocab["size_class"][-1], "abrasion": vocab["abrasion"][-1]}  # largest, after abrasion
    with timings("sample"):
        s = sample_to_database(model, db_path, out / "samples", n_sample, labels, seed=seed)
    with timings("validate"):
        rep = validate([model], db_path, out / "validation", n_per_class=n_per_class, seed=seed,
                       classifier_steps=clf_steps)  # fmt: skip
    m = rep["models"][fig["model"]]
    ratios = [v["ga"]["ks"] / (2.0 * v["ga"]["ks_ref"]) for v in m["per_class"].values() if v["ga"]["ks_ref"]]
    result = {
        "model": str(model),
        "model_id": fig["model_id"],
        "steps": fig["steps"],
        "train_s": fig["train_s"],
        "critic_images_per_s": fig["critic_images_per_s"],
        "sampled": s["imported"],
        "sample_labels": labels,
        "acceptance": s["acceptance"],
        "report": str(out / "validation" / "report.json"),
        "passed": rep["pass"]["passed"],
        "classifier_ratio": rep["pass"]["classifier_ratio"],
        "ga_ks_max_ratio": max(ratios) if ratios else None,
        "abrasion_effect": rep["pass"]["abrasion_effect_ok"],
        "note": "short demo training: figures of an under-trained model (see pavedem.gan.demo)",
    }
    write_manifest(out, "pavedem demo (gan stage)", seed, {"quick": quick, "db": str(db_path), **cfg}, timings,
                   extra={"figures": result})  # fmt: skip
    return result
