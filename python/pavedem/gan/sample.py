"""``pavedem gan sample``: a model's labelled silhouettes -> imaging pipeline -> quality filter -> database rows.

:class:`GanModel` loads a checked checkpoint (:func:`pavedem.gan.checkpoint.read_checkpoint`) for generation;
:func:`sample_particles` draws until enough silhouettes pass; :func:`sample_to_database` writes the output folder
atomically (:func:`pavedem.staging.staged_output`) and then imports it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pavedem.gan.checkpoint import CheckpointError, read_checkpoint
from pavedem.gan.config import TrainConfig, smooth_label

if TYPE_CHECKING:
    from pavedem.gan.models import Generator

__all__ = ["GanModel", "file_sha256", "register", "sample_particles", "sample_to_database"]


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass
class GanModel:
    """A trained generator with what is needed to read its images in millimetres."""

    path: Path
    cfg: TrainConfig
    generator: Generator
    vocab: dict[str, list[str]]
    label_names: list[str]
    scale: dict[str, float]
    scale_by: str | None
    meta: dict
    step: int

    @classmethod
    def load(cls, path: Path, ema: bool = True) -> GanModel:
        """Load a checkpoint (a :class:`CheckpointError` with a plain message if it is unusable).

        With ``ema`` (default) a checkpoint trained with ``ema > 0`` samples from its generator weight average
        (``generator_ema``); ``ema=False`` takes the trained weights.
        """
        from pavedem.gan.models import MODELS, Generator

        ck = read_checkpoint(path)
        cfg = TrainConfig.from_dict(ck["config"], origin=path, complete=True).resolved()
        vocab = ck["data"]["vocab"]
        names = list(vocab) if MODELS[cfg.model][0] else []
        smooth = smooth_label(cfg, {k: vocab[k] for k in names})
        g = Generator([len(vocab[k]) for k in names], cfg.size, cfg.dim, cfg.z_dim, cfg.emb_dim, cfg.upsample,
                      cfg.out_blur, smooth, cfg.bilinear_weight)  # fmt: skip
        try:
            g.load_state_dict(ck["generator_ema"] if ema and "generator_ema" in ck else ck["generator"])
        except RuntimeError as exc:
            first = str(exc).splitlines()[0][:200]
            raise CheckpointError(f"generator weights do not fit its configuration ({first})", path) from None
        g.eval()
        return cls(
            Path(path), cfg, g, vocab, names, ck["data"]["scale"], ck["data"]["scale_by"], ck["data"], int(ck["step"])
        )

    @property
    def conditional(self) -> bool:
        """The model is conditioned on labels (ACWGAN-gp, ACGAN)."""
        return bool(self.label_names)

    def codes(self, labels: Mapping[str, str]) -> list[int]:
        """The generator's code of each label it is conditioned on; ``ValueError`` for a missing or unknown value."""
        out = []
        for k in self.label_names:
            if k not in labels or labels[k] is None:
                raise ValueError(f"{self.cfg.model} is conditioned on {k!r}: give one of {self.vocab[k]}")
            if str(labels[k]) not in self.vocab[k]:
                raise ValueError(f"{k}={labels[k]!r} is not a class of this model; choose one of {self.vocab[k]}")
            out.append(self.vocab[k].index(str(labels[k])))
        return out

    def mm_per_px(self, labels: Mapping[str, str] | None) -> float:
        """Pixel size of the largest particle of the given labels' class (the median over classes when the class
        is not known); every image of a class with one pixel size has it (see :meth:`pixel_sizes`)."""
        if self.scale_by and labels and labels.get(self.scale_by) in self.scale:
            return float(self.scale[labels[self.scale_by]])
        return float(np.median(list(self.scale.values())))

    def pixel_sizes(self, images: np.ndarray, labels: Mapping[str, str] | None) -> np.ndarray:
        """Pixel size (mm) of each of ``images`` of the given labels, read from its area where its class is drawn
        with a size-dependent pixel size (:func:`pavedem.gan.data.pixel_size_of`); the median over the classes'
        readings when the class is not known."""
        from pavedem.gan.data import pixel_size_of
        from pavedem.gan.pipeline import silhouette_area_px

        area, laws = silhouette_area_px(images), self.meta["size_law"]
        if self.scale_by and labels and labels.get(self.scale_by) in self.scale:
            c = labels[self.scale_by]
            return pixel_size_of(area, self.scale[c], laws.get(c))
        return np.median([pixel_size_of(area, s, laws.get(c)) for c, s in self.scale.items()], axis=0)

    def area_range(self, labels: Mapping[str, str] | None) -> tuple[float, float] | None:
        """Area range (px) of the training silhouettes of the labels' class (of all, when not scaled per class)."""
        ranges = self.meta["area_px_range"]
        key = self.scale_by and labels and labels.get(self.scale_by)
        r = ranges.get(key) or ranges.get("*")
        return (float(r[0]), float(r[1])) if r else None

    def generate(self, n: int, labels: Mapping[str, str] | None = None, seed: int = 0, batch: int = 256) -> np.ndarray:
        """``n`` silhouettes ``(n, size, size)`` in [-1, 1] of the given labels (ignored when unconditional)."""
        import torch

        codes = self.codes(labels or {}) if self.conditional else []
        rng = torch.Generator().manual_seed(seed)
        out = []
        with torch.no_grad():
            for start in range(0, n, batch):
                m = min(batch, n - start)
                z = torch.randn(m, self.cfg.z_dim, generator=rng)
                y = [torch.full((m,), c, dtype=torch.long) for c in codes]
                out.append(self.generator(z, y)[:, 0].numpy())
        return np.concatenate(out) if out else np.zeros((0, self.cfg.size, self.cfg.size), np.float32)


def sample_particles(
    model: GanModel,
    n: int,
    labels: Mapping[str, str] | None,
    seed: int = 0,
    max_rounds: int = 10,
    upsample: int = 4,
    tag: str | None = None,
):
    """Generate until ``n`` silhouettes pass the quality filter and the imaging pipeline (at most ``max_rounds``).

    Returns ``(result, rejected, pngs, n_generated)``: ``result``, ``rejected`` and ``pngs`` as
    :func:`pavedem.gan.pipeline.analyse_silhouettes`, ``result`` holding at most ``n`` rows labelled
    ``source="gan"`` with the requested labels (passing images beyond ``n`` are dropped), ``n_generated`` the
    number of images generated.
    """
    from pavedem.gan.pipeline import REJECT_REASONS, analyse_silhouettes
    from pavedem.imaging.analyze import AnalysisResult

    labels = {k: v for k, v in (labels or {}).items() if v is not None}
    if model.conditional:
        model.codes(labels)  # validate early
    area = model.area_range(labels)
    tag = tag or f"{model.cfg.model}_s{model.step}_" + "_".join(f"{v}" for v in labels.values())
    result, rejected, pngs, n_generated = AnalysisResult(), {r: 0 for r in REJECT_REASONS}, {}, 0
    for rnd in range(max_rounds):
        need = n - len(result.rows)
        if need <= 0:
            break
        m = int(np.ceil(need * (1.25 if rnd == 0 else 2.0))) + 4
        imgs = model.generate(m, labels, seed=seed * 1000 + rnd)
        n_generated += m
        names = [f"{tag}_r{rnd}_{i:05d}.png" for i in range(m)]
        res, acc, rej, png = analyse_silhouettes(
            imgs, model.pixel_sizes(imgs, labels), [labels] * m, names, [area] * m, upsample=upsample, keep_png=True
        )
        for k, v in rej.items():
            rejected[k] += v
        keep = res.rows[:need]
        result.rows += keep
        for r in keep:
            result.contours[r["contour_key"]] = res.contours[r["contour_key"]]
            pngs[r["image"]] = png[r["image"]]
    return result, rejected, pngs, n_generated


def register(model: GanModel, db_path: Path) -> int:
    """Record the model in the database's models table (idempotent) and return its id."""
    from pavedem.database import register_model

    params = {
        "config": dict(vars(model.cfg)),
        "step": model.step,
        "vocab": model.vocab,
        "scale_mm_per_px": model.scale,
        "size_law": model.meta["size_law"],
        "scale_by": model.scale_by,
    }
    training = model.meta.get("training_data") or f"fingerprint {model.meta.get('fingerprint')}"
    return register_model(db_path, model.cfg.model, str(training), params, file_sha256(model.path))


def sample_to_database(
    model_path: Path,
    db_path: Path,
    out_dir: Path,
    n: int,
    labels: Mapping[str, str] | None,
    seed: int = 0,
    templates: str | None = "bubblepack",
    progress: bool = False,
    overwrite: bool = True,
) -> dict:
    """Generate, analyse, filter, write the images and their analysis, import them as ``source=gan``.

    Parameters
    ----------
    model_path : Path
        Checkpoint (the ``model.pt`` of a training run).
    db_path : Path
        Database that receives the particles; the model is recorded in its models table.
    out_dir : Path
        Output folder: ``images/*.png`` (the analysed, enlarged images), ``analysis/`` (``particles.csv``,
        ``.parquet``, ``contours.npz``) and ``manifest.json``. Written atomically, before the import, which
        reads it from its final place; the manifest is completed with the import's figures after it.
    n : int
        Particles to add (after the quality filter).
    labels : mapping
        The class to draw, e.g. ``{"size_class": "8-11.2", "abrasion": "after"}`` (ignored when unconditional).
    seed : int
        Seed of the generation.
    templates : str or None
        Clump templates to build on import (:func:`pavedem.database.import_analysis`).
    progress : bool
        Progress bar of the import.
    overwrite : bool
        Replace an earlier output folder at ``out_dir`` (``--overwrite``); a folder of other files never is.

    Returns
    -------
    dict
        The figures of the run: ``requested``, ``accepted``, ``generated``, ``acceptance``, ``rejected`` (per
        reason), ``model_id``, ``imported``, ``labels``, ``mm_per_px``.

    Raises
    ------
    CheckpointError, BadInputError
        A bad checkpoint, value, database or output folder, before anything is generated.
    NothingProcessedError
        No generated silhouette passed the quality filter (nothing is written or imported).
    """
    from pavedem.atomic import atomic_write_bytes
    from pavedem.database import import_analysis
    from pavedem.database.schema import preflight
    from pavedem.errors import BadInputError, NothingProcessedError
    from pavedem.imaging.analyze import write_outputs
    from pavedem.manifest import Timings, write_manifest
    from pavedem.staging import check_output_dir, staged_output

    out_dir = Path(out_dir)
    timings = Timings()
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise BadInputError(f"must be a whole number >= 1; got {n!r}", "-n")
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise BadInputError(f"must be a whole number >= 0; got {seed!r}", "--seed")
    model = GanModel.load(model_path)
    preflight(db_path, write=True)  # before generating: a junk, newer or read-only database is refused now
    check_output_dir(out_dir, overwrite=overwrite)
    if model.conditional:
        model.codes({k: v for k, v in (labels or {}).items() if v is not None})
    with timings("generate_and_analyse"):
        result, rejected, pngs, n_generated = sample_particles(model, n, labels, seed=seed)
    if not result.rows:
        reasons = ", ".join(f"{k} {v}" for k, v in rejected.items() if v) or "none generated"
        raise NothingProcessedError(
            f"none of the {n_generated} generated silhouettes passed the quality filter (rejected: {reasons})",
            model_path,
            "the model is undertrained or damaged: train longer or use another checkpoint; nothing was written",
        )
    figures = {
        "requested": n,
        "accepted": len(result.rows),
        "generated": n_generated,
        "acceptance": 1.0 - sum(rejected.values()) / n_generated,
        "rejected": rejected,
        "model_id": None,
        "imported": None,
        "labels": dict(labels or {}),
        "mm_per_px": model.mm_per_px(labels),  # of the class's largest particle; each row has its own
    }
    config = {"model": str(model_path), "model_sha256": file_sha256(model_path), "db": str(db_path), "n": n,
              "labels": dict(labels or {}), "templates": templates}  # fmt: skip

    def manifest(folder: Path, status: str, outputs: Mapping[str, Path]) -> None:
        final = {k: str(out_dir / "analysis" / Path(v).name) for k, v in outputs.items()}
        extra = {"status": status, "figures": figures, "outputs": final}
        write_manifest(folder, "pavedem gan sample", seed, config, timings, extra=extra)

    with staged_output(out_dir, overwrite=overwrite) as stage:
        for name, data in pngs.items():
            atomic_write_bytes(stage / "images" / name, data)
        paths = write_outputs(result, stage / "analysis")
        manifest(stage, "written, not imported yet", paths)
    with timings("import"):
        figures["model_id"] = register(model, db_path)
        rep = import_analysis(
            db_path, out_dir / "analysis", source_override="gan", model_id=figures["model_id"],
            templates=templates, progress=progress, command="pavedem gan sample",
        )  # fmt: skip
    figures["imported"] = rep.n_imported
    manifest(out_dir, "imported", paths)
    return figures
