"""Training loop of the GAN models: seeded, checkpointed, exactly resumable.

Every random choice after the weight initialisation (the real batch, the flips/quarter turns of augmentation,
the noise, the labels of the fakes, the interpolation weights of the penalty) is drawn from one
``torch.Generator`` whose state goes into each checkpoint together with the weights, the optimiser states and the
loss history (:mod:`pavedem.gan.checkpoint`). Resuming a checkpoint therefore continues the run exactly: on CPU a
run interrupted and resumed ends bitwise equal to the uninterrupted one with the same thread count. The CPU
kernels used here are deterministic for a fixed thread count, so torch's deterministic-algorithm mode is off by
default; ``deterministic=True`` forces it, e.g. on a GPU.

One *step* is one generator update, preceded by ``n_critic`` critic updates (5 for the Wasserstein models,
1 for DCGAN/ACGAN). The fakes of a critic update carry the labels of its real batch (igul222); the generator
update draws its labels from the training labels.
"""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pavedem.atomic import atomic_write_text
from pavedem.gan.augment import random_dihedral
from pavedem.gan.checkpoint import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    LOG_FIELDS,
    CheckpointError,
    history_rows,
    history_table,
    read_checkpoint,
    write_checkpoint,
)
from pavedem.gan.config import TrainConfig, smooth_label
from pavedem.gan.data import SilhouetteSet

if TYPE_CHECKING:
    from pavedem.gan.models import EdgeRoughness, Generator

__all__ = ["Trainer", "resolve_device"]


def resolve_device(device: str) -> str:
    """``"auto"`` -> ``"cuda"`` when available, else ``"cpu"``; any other name is returned as given."""
    import torch

    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return device


@dataclass
class Trainer:
    """State of one training run; :meth:`run` advances it, :meth:`save` / :meth:`resume` checkpoint it."""

    cfg: TrainConfig
    data: SilhouetteSet
    step: int = 0
    history: list = field(default_factory=list)

    def __post_init__(self) -> None:
        import torch

        from pavedem.gan.models import MODELS, Critic, Generator

        self.cfg = self.cfg.resolved()
        c = self.cfg
        if c.size != self.data.size:
            raise ValueError(f"config size {c.size} != image size {self.data.size}")
        if c.threads:
            torch.set_num_threads(c.threads)
        self.device = resolve_device(c.device)
        if c.deterministic:
            torch.use_deterministic_algorithms(True)
        self.conditional = MODELS[c.model][0]
        self.label_names = list(self.data.vocab) if self.conditional else []
        n_classes = [len(self.data.vocab[k]) for k in self.label_names]
        torch.manual_seed(c.seed)
        smooth = smooth_label(c, self.data.vocab if self.conditional else {})
        self.G = Generator(n_classes, c.size, c.dim, c.z_dim, c.emb_dim, c.upsample, c.out_blur, smooth,
                           c.bilinear_weight).to(self.device)  # fmt: skip
        self.D = Critic(n_classes, c.size, c.dim, projection=c.projection).to(self.device)
        if not 0.0 <= c.ema < 1.0:
            raise ValueError(f"ema must be in [0, 1), got {c.ema}")
        self.G_ema: Generator | None = None
        if c.ema > 0:
            import copy

            self.G_ema = copy.deepcopy(self.G)
            for p in self.G_ema.parameters():
                p.requires_grad_(False)
        self.memory_format = torch.channels_last if c.channels_last else torch.contiguous_format
        self.G.to(memory_format=self.memory_format)
        self.D.to(memory_format=self.memory_format)
        self.n_critic, self.lr, beta1, beta2 = c.optimiser_settings()
        self.opt_g = torch.optim.Adam(self.G.parameters(), lr=self.lr, betas=(beta1, beta2))
        self.opt_d = torch.optim.Adam(self.D.parameters(), lr=self.lr, betas=(beta1, beta2))
        self.rng = torch.Generator().manual_seed(c.seed + 1)
        self.x = torch.from_numpy(self.data.images[:, None].astype(np.float32))
        self.y = [torch.from_numpy(self.data.labels[k]) for k in self.label_names]
        from pavedem.gan.models import LossWeights

        self.weights = LossWeights(c.gp_weight, c.ac_weight_d, c.ac_weight_g)
        if c.rough_weight < 0:
            raise ValueError(f"rough_weight must be >= 0, got {c.rough_weight}")
        self.roughness: EdgeRoughness | None = None
        if c.rough_weight > 0:
            self._roughness_targets()

    def _roughness_targets(self) -> None:
        """Mean and spread of the edge roughness of each joint class's training images (the matching targets)."""
        import torch

        from pavedem.gan.models import EdgeRoughness, class_means

        # each training image's joint class (one pooled class for an unconditional model), drawn with its batch
        codes = self.data.class_codes() if self.conditional else np.zeros(len(self.data), dtype=np.int64)
        self.joint_class = torch.from_numpy(codes)
        rough = self.roughness = EdgeRoughness().to(self.device)
        with torch.no_grad():
            r = torch.cat([rough(self.x[i : i + 256].to(self.device)) for i in range(0, len(self.x), 256)])
        code = self.joint_class.to(self.device)
        mean, n = class_means(r, code, self.data.n_joint() if self.conditional else 1)
        var, _ = class_means((r - mean[code]) ** 2, code, len(n))
        # a class without images is never drawn; one with a single image gets the spread of all of them
        self.rough_mean, self.rough_sd = mean, torch.where(n > 1, var.sqrt(), r.std()).clamp(min=1e-6)

    # -- one step ---------------------------------------------------------------------------------------------
    def _real_batch(self):
        import torch

        idx = torch.randint(len(self.x), (self.cfg.batch,), generator=self.rng)
        x = self.x[idx]
        if self.cfg.augment:
            x = random_dihedral(x, self.rng)
        return x.to(self.device).contiguous(memory_format=self.memory_format), [y[idx].to(self.device) for y in self.y]

    def _noise(self, n: int):
        import torch

        return torch.randn(n, self.cfg.z_dim, generator=self.rng).to(self.device)

    def train_step(self) -> dict[str, float]:
        """One generator update after ``n_critic`` critic updates; returns the logged figures."""
        import torch

        from pavedem.gan.models import critic_loss, generator_loss, roughness_matching

        c = self.cfg
        logs: dict[str, float] = {}
        t0 = time.perf_counter()
        lr = self.lr * (max(0.0, 1.0 - self.step / c.steps) if c.lr_decay else 1.0)
        for opt in (self.opt_d, self.opt_g):
            for group in opt.param_groups:
                group["lr"] = lr
        for _ in range(self.n_critic):
            real, y = self._real_batch()
            with torch.no_grad():
                fake = self.G(self._noise(len(real)), y)
            alpha = torch.rand(len(real), 1, 1, 1, generator=self.rng).to(self.device)
            loss_d, logs = critic_loss(c.model, self.D, real, fake, y, y, alpha, self.weights)
            self.opt_d.zero_grad(set_to_none=True)
            loss_d.backward()
            self.opt_d.step()
        idx = torch.randint(len(self.x), (c.batch,), generator=self.rng)
        y_g = [y[idx].to(self.device) for y in self.y]
        fake = self.G(self._noise(c.batch), y_g)
        for p in self.D.parameters():
            p.requires_grad_(False)
        loss_g, logs_g = generator_loss(c.model, self.D, fake, y_g, self.weights)
        if self.roughness is not None:
            joint = self.joint_class[idx].to(self.device)
            rough = roughness_matching(self.roughness(fake), joint, self.rough_mean, self.rough_sd)
            loss_g = loss_g + c.rough_weight * rough
            logs_g["rough"] = float(rough.detach())
        self.opt_g.zero_grad(set_to_none=True)
        loss_g.backward()
        self.opt_g.step()
        for p in self.D.parameters():
            p.requires_grad_(True)
        self.step += 1
        if self.G_ema is not None:
            self._update_ema()
        row = {"step": self.step, **logs, **logs_g, "seconds": time.perf_counter() - t0}
        for k, v in row.items():
            if k != "step" and not np.isfinite(v):
                raise FloatingPointError(f"{c.model}: {k} became {v} at step {self.step}")
        self.history.append(row)
        return row

    def _update_ema(self) -> None:
        """``ema <- d·ema + (1 - d)·G`` over parameters and batch-norm statistics, ``d = min(ema, (1 + t) / (10 + t))``.

        The warm-up of ``d`` (as in TensorFlow's ``ExponentialMovingAverage`` with ``num_updates``) keeps the
        average from being dominated by the random initial weights in a short training. Deterministic: it
        depends on the step and the weights only, so resuming continues it exactly.
        """
        import torch

        ema = self.G_ema
        if ema is None:
            return
        d = min(self.cfg.ema, (1.0 + self.step) / (10.0 + self.step))
        with torch.no_grad():
            for pe, p in zip(ema.parameters(), self.G.parameters(), strict=True):
                pe.lerp_(p, 1.0 - d)
            for be, b in zip(ema.buffers(), self.G.buffers(), strict=True):
                if be.dtype.is_floating_point:
                    be.lerp_(b, 1.0 - d)
                else:
                    be.copy_(b)

    def sampling_generator(self):
        """The generator that samples: the weight average when ``ema > 0``, else the trained weights."""
        return self.G_ema if self.G_ema is not None else self.G

    def run(
        self,
        until: int | None = None,
        out_dir: Path | None = None,
        progress: bool = True,
        callback: Callable[[Trainer], None] | None = None,
    ) -> Trainer:
        """Train up to step ``until`` (default ``cfg.steps``), checkpointing into ``out_dir`` every N steps."""
        from tqdm import tqdm

        until = self.cfg.steps if until is None else until
        bar = tqdm(total=until, initial=self.step, desc=f"train {self.cfg.model}", disable=not progress, unit="step")
        while self.step < until:
            row = self.train_step()
            bar.update(1)
            if "wasserstein" in row:
                bar.set_postfix(W=f"{row['wasserstein']:.3f}", refresh=False)
            if out_dir is not None and self.step % self.cfg.checkpoint_every == 0:
                self.save(Path(out_dir) / "checkpoints" / f"step_{self.step:06d}.pt")
                self.write_log(Path(out_dir) / "losses.csv")
            if callback is not None:
                callback(self)
        bar.close()
        return self

    # -- checkpoints ------------------------------------------------------------------------------------------
    def data_meta(self) -> dict:
        """The training data's record of a checkpoint (:data:`~pavedem.gan.checkpoint.DATA_KEYS`, and the holdout
        and provenance a :func:`~pavedem.gan.data.training_set` keeps in its ``meta``)."""
        from pavedem.gan.pipeline import silhouette_area_px

        d = self.data
        area = silhouette_area_px(d.images)
        group = np.array([d.vocab[d.scale_by][c] for c in d.labels[d.scale_by]]) if d.scale_by else np.full(len(d), "*")
        ranges = {str(g): [float(area[group == g].min()), float(area[group == g].max())] for g in np.unique(group)}
        return {
            "blur": 0.0,  # a set not made by build_silhouettes: drawn without blur or size cap
            "max_size_ratio": None,
            **d.meta,
            "area_px_range": ranges,
            "vocab": d.vocab,
            "scale": d.scale,
            "size_law": d.size_law,
            "scale_by": d.scale_by,
            "size": d.size,
            "fingerprint": d.fingerprint(),
            "n_train": len(d),
        }

    def state_dict(self) -> dict:
        """The checkpoint of the run's current state (without its checksum, which :meth:`save` adds)."""
        return {
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "config": asdict(self.cfg),
            "step": self.step,
            "generator": self.G.state_dict(),
            **({"generator_ema": self.G_ema.state_dict()} if self.G_ema is not None else {}),
            "critic": self.D.state_dict(),
            "opt_g": self.opt_g.state_dict(),
            "opt_d": self.opt_d.state_dict(),
            "rng": self.rng.get_state(),
            "history": history_table(self.history),
            "data": self.data_meta(),
        }

    def save(self, path: Path) -> Path:
        """Write the checkpoint atomically, with the checksum of its weights
        (:func:`~pavedem.gan.checkpoint.write_checkpoint`)."""
        return write_checkpoint(self.state_dict(), Path(path))

    def load_state(self, ck: dict) -> Trainer:
        """Restore weights, optimisers, random state and history from a checked checkpoint dict
        (:func:`~pavedem.gan.checkpoint.read_checkpoint`); refuses one trained on other data."""
        fp = self.data.fingerprint()
        if ck["data"]["fingerprint"] != fp:
            raise CheckpointError(
                "the checkpoint was trained on different data (fingerprint "
                f"{ck['data']['fingerprint'][:12]} vs {fp[:12]}); resume with the same database/analysis and holdout"
            )
        self.G.load_state_dict(ck["generator"])
        if self.G_ema is not None:
            if "generator_ema" not in ck:
                raise CheckpointError("the checkpoint has no weight average (ema) to resume; resume with ema=0")
            self.G_ema.load_state_dict(ck["generator_ema"])
        self.D.load_state_dict(ck["critic"])
        self.opt_g.load_state_dict(ck["opt_g"])
        self.opt_d.load_state_dict(ck["opt_d"])
        self.rng.set_state(ck["rng"])
        self.step = int(ck["step"])
        self.history = history_rows(ck)
        return self

    @classmethod
    def resume(cls, checkpoint: Path | dict, data: SilhouetteSet, **overrides: Any) -> Trainer:
        """A trainer continuing ``checkpoint`` (a path, or a dict from :func:`~pavedem.gan.checkpoint.read_checkpoint`);
        ``overrides`` may change settings such as ``steps`` or ``threads`` (an unknown name is refused)."""
        ck = checkpoint if isinstance(checkpoint, dict) else read_checkpoint(checkpoint)
        TrainConfig.from_dict(overrides, origin="Trainer.resume")
        cfg = TrainConfig.from_dict({**ck["config"], **overrides}, origin="checkpoint config")
        return cls(cfg, data).load_state(ck)

    # -- logs -------------------------------------------------------------------------------------------------
    def write_log(self, path: Path) -> Path:
        """The loss history as CSV, written atomically: one row per step, columns
        :data:`~pavedem.gan.checkpoint.LOG_FIELDS`."""
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=LOG_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in self.history:
            w.writerow(r)
        atomic_write_text(Path(path), buf.getvalue())
        return Path(path)
