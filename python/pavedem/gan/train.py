"""Training loop of the GAN models: seeded, checkpointed, exactly resumable.

Every random choice after the weight initialisation (the real batch, the flips/quarter turns of augmentation,
the noise, the labels of the fakes, the interpolation weights of the penalty) is drawn from one
``torch.Generator`` whose state goes into each checkpoint together with the weights, the optimiser states and the
loss history. Resuming a checkpoint therefore continues the run exactly: on CPU a run interrupted and resumed
ends bitwise equal to the uninterrupted one with the same thread count (tested for 1 and 2 threads). The CPU
kernels used here are deterministic for a fixed thread count, so torch's deterministic-algorithm mode is off by
default (it doubled the step time on our 2-core machine); ``deterministic=True`` forces it, e.g. on a GPU.

One *step* is one generator update, preceded by ``n_critic`` critic updates (5 for the Wasserstein models,
1 for DCGAN/ACGAN). The fakes of a critic update carry the labels of its real batch (igul222); the generator
update draws its labels from the training labels.
"""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from pavedem.errors import BadInputError
from pavedem.gan.data import MAX_SIZE_RATIO, SilhouetteSet
from pavedem.manifest import atomic_write_bytes, atomic_write_text, save_figure

CHECKPOINT_FORMAT = "pavedem-gan-checkpoint"
#: Version 2 stores ``weights_sha256`` (:func:`weights_digest`); version 1 files (without it) still load.
CHECKPOINT_VERSION = 2
_READABLE_VERSIONS = (1, 2)
#: The network weights a checkpoint's checksum covers (those present).
WEIGHT_KEYS = ("generator", "generator_ema", "critic")
LOG_FIELDS = ("step", "d_loss", "g_loss", "wasserstein", "gp", "ce_real", "acc_real", "ce_fake", "seconds", "rough")


class CheckpointError(BadInputError):
    """A checkpoint file that cannot be used (missing, truncated, corrupt or not a pavedem GAN checkpoint)."""


def weights_digest(ck: dict) -> str:
    """SHA-256 of a checkpoint's network weights: every tensor of :data:`WEIGHT_KEYS` (name, dtype, shape and
    bytes, in name order). Stored as ``weights_sha256`` and checked by :func:`read_checkpoint`."""
    import hashlib

    h = hashlib.sha256()
    for key in WEIGHT_KEYS:
        sd = ck.get(key)
        if sd is None:
            continue
        h.update(f"[{key}]".encode())
        for name in sorted(sd):
            t = sd[name].detach().cpu().contiguous()
            h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
            h.update(t.view(-1).view(__import__("torch").uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


def _check_weights(ck: dict, path: Path) -> None:
    """Every weight is a finite tensor, and the checksum (version 2) matches; else :class:`CheckpointError`."""
    import torch

    for key in WEIGHT_KEYS:
        sd = ck.get(key)
        if sd is None:
            continue
        if not isinstance(sd, dict) or not all(isinstance(v, torch.Tensor) for v in sd.values()):
            raise CheckpointError(f"{path}: {key!r} is not a set of weight tensors; the file is damaged")
        for name, t in sd.items():
            if t.is_floating_point() and not bool(torch.isfinite(t).all()):
                raise CheckpointError(
                    f"{path}: weight {key}.{name} holds NaN or infinite values; the checkpoint is unusable "
                    "(a diverged training or a damaged file): use an earlier checkpoint or retrain"
                )
    stored = ck.get("weights_sha256")
    if ck.get("version", 1) >= 2 or stored is not None:
        if stored != weights_digest(ck):
            raise CheckpointError(
                f"{path}: the weights do not match the checksum stored in the checkpoint (altered or damaged "
                "after it was written); use another copy or retrain"
            )


@dataclass
class TrainConfig:
    """Settings of one training run (``None`` = the model's default, see :meth:`resolved`).

    Why the defaults are what they are, with the commands that measure it: ``docs/gan.md``.

    Attributes
    ----------
    model : str
        ``"acwgan-gp"``, ``"wgan-gp"``, ``"dcgan"`` or ``"acgan"`` (:data:`pavedem.gan.models.MODELS`).
    steps, batch, size : int
        Generator updates of the run; real images per critic update; side of the square images in pixels.
    dim, z_dim, emb_dim : int
        Base channel count of both networks; length of the noise vector; length of each label embedding.
    upsample : str
        The generator's enlargements: ``"nearest"`` (resize + 3x3 convolution) or ``"deconv"`` (transposed
        convolutions, as DCGAN); see :mod:`pavedem.gan.models`.
    out_blur : float
        Sigma (px) of a fixed Gaussian blur before the generator's ``tanh`` (:class:`~pavedem.gan.models.GaussianBlur`);
        0 leaves it out.
    bilinear_for, bilinear_weight : str, float
        ``"label=value"``: generated samples with that label value are enlarged in every stage by
        ``bilinear_weight`` x bilinear + (1 - ``bilinear_weight``) x ``upsample`` (same weights), the others by
        ``upsample``; ``""`` turns it off; unused when the data lack that label value.
    channels_last : bool
        Keep images and weights in NHWC memory order (faster CPU convolutions, same results up to rounding).
    n_critic, lr, beta1, beta2 : int, float or None
        Critic updates per generator update; Adam learning rate and moment decays of both networks.
    lr_decay : bool
        Decay the learning rate linearly from ``lr`` at step 0 to 0 at step ``steps`` (both networks); it depends
        on the step only, so a resumed run with the same ``steps`` continues it exactly.
    ema : float
        Decay of an exponential moving average of the generator's weights and batch-norm statistics, updated
        after every generator step with the warm-up ``min(ema, (1 + t) / (10 + t))``; stored in checkpoints and
        used for sampling (:meth:`pavedem.gan.sample.GanModel.load`); 0 turns it off.
    projection : bool
        Add the projection term of Miyato & Koyama (2018) to the critic's score, besides the auxiliary classifier.
    gp_weight, ac_weight_d, ac_weight_g : float
        Gradient-penalty weight lambda; weights of the auxiliary cross-entropy in the critic loss (real samples)
        and in the generator loss (generated samples).
    rough_weight : float
        Weight of the per-class edge-roughness matching term of the generator loss
        (:func:`~pavedem.gan.models.roughness_matching` of :class:`~pavedem.gan.models.EdgeRoughness`, a
        differentiable stand-in for the gradient angularity, against each joint class's training images;
        logged as ``rough``, not part of ``g_loss``); 0 turns it off.
    augment : bool
        Random flips and quarter turns of the real batch.
    seed, checkpoint_every, threads, device : int, int, int or None, str
        Seed of every random draw; generator steps between checkpoints; torch CPU threads; torch device.
    deterministic : bool
        Force torch's deterministic algorithms (slower; the CPU kernels used are deterministic for a fixed
        thread count without it).
    """

    model: str = "acwgan-gp"
    steps: int = 750
    batch: int = 32
    size: int = 64
    dim: int = 24
    z_dim: int = 64
    emb_dim: int = 16
    upsample: str = "nearest"
    out_blur: float = 0.0
    bilinear_for: str = "abrasion=after"
    bilinear_weight: float = 0.5
    channels_last: bool = True
    n_critic: int | None = None
    lr: float | None = None
    beta1: float | None = None
    beta2: float | None = None
    lr_decay: bool = False
    ema: float = 0.999
    projection: bool = True
    gp_weight: float = 10.0
    ac_weight_d: float = 1.0
    ac_weight_g: float = 1.0
    rough_weight: float = 5.0
    augment: bool = True
    seed: int = 0
    checkpoint_every: int = 500
    threads: int | None = None
    device: str = "cpu"
    deterministic: bool = False

    def resolved(self) -> TrainConfig:
        """Fill the model-dependent defaults ``(n_critic, lr, beta1, beta2)``.

        Wasserstein models: ``(5, 4e-4, 0, 0.9)``, the WGAN-gp paper's settings with a 4x larger learning rate
        (``lr=1e-4`` is the paper's; ``docs/gan.md`` says why). DCGAN/ACGAN: the DCGAN paper's
        ``(1, 2e-4, 0.5, 0.999)``.
        """
        from pavedem.gan.models import MODELS, check_model_name

        check_model_name(self.model)
        wass = MODELS[self.model][1]
        d = (5, 4e-4, 0.0, 0.9) if wass else (1, 2e-4, 0.5, 0.999)
        out = TrainConfig(**asdict(self))
        for name, default in zip(("n_critic", "lr", "beta1", "beta2"), d):
            if getattr(out, name) is None:
                setattr(out, name, default)
        for name in ("steps", "batch", "n_critic", "checkpoint_every"):
            if getattr(out, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(out, name)}")
        return out

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        names = {f.name for f in fields(cls)}
        # checkpoints written before these options had transposed convolutions and a constant learning rate
        d = {
            "upsample": "deconv",
            "lr_decay": False,
            "ema": 0.0,
            "projection": False,
            "bilinear_for": "",
            "rough_weight": 0.0,
            **d,
        }
        return cls(**{k: v for k, v in d.items() if k in names})


def smooth_label(cfg: TrainConfig, vocab: dict) -> tuple[int, int] | None:
    """``cfg.bilinear_for`` (``"label=value"``) as the generator's ``(label index, code)``; ``None`` when unused.

    The rule is unused when it is empty, the model is unconditional (``vocab`` empty) or the data lack that
    label value (a database without abrasion states trains as before); a malformed rule is an error.
    """
    if not cfg.bilinear_for:
        return None
    name, sep, value = cfg.bilinear_for.partition("=")
    if not sep or not name or not value:
        raise ValueError(f"bilinear_for must be 'label=value' (e.g. 'abrasion=after'), got {cfg.bilinear_for!r}")
    names = list(vocab)
    if name not in names or value not in vocab[name]:
        return None
    if cfg.upsample == "deconv":
        raise ValueError("bilinear_for needs resize enlargements: with upsample='deconv' set bilinear_for='' "
                         "(--bilinear-for '')")  # fmt: skip
    return names.index(name), list(vocab[name]).index(value)


def resolve_device(device: str) -> str:
    import torch

    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return device


def _dihedral(x, k):
    """Apply one of the 8 flips/quarter turns per sample (``k`` in 0..7)."""
    import torch

    m = lambda bit: ((k & bit) > 0).view(-1, 1, 1, 1)  # noqa: E731
    x = torch.where(m(1), x.flip(-1), x)
    x = torch.where(m(2), x.transpose(-1, -2), x)
    return torch.where(m(4), x.flip(-1, -2), x)


@dataclass
class Trainer:
    """State of one training run; :meth:`run` advances it, :meth:`save`/:meth:`load` checkpoint it."""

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
        self.G_ema = None
        if c.ema > 0:
            import copy

            self.G_ema = copy.deepcopy(self.G)
            for p in self.G_ema.parameters():
                p.requires_grad_(False)
        self.memory_format = torch.channels_last if c.channels_last else torch.contiguous_format
        self.G.to(memory_format=self.memory_format)
        self.D.to(memory_format=self.memory_format)
        self.opt_g = torch.optim.Adam(self.G.parameters(), lr=c.lr, betas=(c.beta1, c.beta2))
        self.opt_d = torch.optim.Adam(self.D.parameters(), lr=c.lr, betas=(c.beta1, c.beta2))
        self.rng = torch.Generator().manual_seed(c.seed + 1)
        self.x = torch.from_numpy(self.data.images[:, None].astype(np.float32))
        self.y = [torch.from_numpy(self.data.labels[k]) for k in self.label_names]
        from pavedem.gan.models import LossWeights

        self.weights = LossWeights(c.gp_weight, c.ac_weight_d, c.ac_weight_g)
        if c.rough_weight < 0:
            raise ValueError(f"rough_weight must be >= 0, got {c.rough_weight}")
        self.roughness = None
        if c.rough_weight > 0:
            self._roughness_targets()

    def _roughness_targets(self) -> None:
        """Mean and spread of the edge roughness of each joint class's training images (the matching targets)."""
        import torch

        from pavedem.gan.models import EdgeRoughness, class_means

        # each training image's joint class (one pooled class for an unconditional model), drawn with its batch
        codes = self.data.class_codes() if self.conditional else np.zeros(len(self.data), dtype=np.int64)
        self.joint_class = torch.from_numpy(codes)
        self.roughness = EdgeRoughness().to(self.device)
        with torch.no_grad():
            r = torch.cat([self.roughness(self.x[i : i + 256].to(self.device)) for i in range(0, len(self.x), 256)])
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
            x = _dihedral(x, torch.randint(8, (len(idx),), generator=self.rng))
        return x.to(self.device).contiguous(memory_format=self.memory_format), [y[idx].to(self.device) for y in self.y]

    def _noise(self, n: int):
        import torch

        return torch.randn(n, self.cfg.z_dim, generator=self.rng).to(self.device)

    def train_step(self) -> dict[str, float]:
        """One generator update after ``n_critic`` critic updates; returns the logged figures."""
        import torch

        from pavedem.gan.models import critic_loss, generator_loss, roughness_matching

        c, logs = self.cfg, {}
        t0 = time.perf_counter()
        lr = c.lr * (max(0.0, 1.0 - self.step / c.steps) if c.lr_decay else 1.0)
        for opt in (self.opt_d, self.opt_g):
            for group in opt.param_groups:
                group["lr"] = lr
        for _ in range(c.n_critic):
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
            group = self.joint_class[idx].to(self.device)
            rough = roughness_matching(self.roughness(fake), group, self.rough_mean, self.rough_sd)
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

        d = min(self.cfg.ema, (1.0 + self.step) / (10.0 + self.step))
        with torch.no_grad():
            for pe, p in zip(self.G_ema.parameters(), self.G.parameters()):
                pe.lerp_(p, 1.0 - d)
            for be, b in zip(self.G_ema.buffers(), self.G.buffers()):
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
        from pavedem.gan.pipeline import silhouette_area_px

        d = self.data
        area = silhouette_area_px(d.images)
        group = np.array([d.vocab[d.scale_by][c] for c in d.labels[d.scale_by]]) if d.scale_by else np.full(len(d), "*")
        ranges = {str(g): [float(area[group == g].min()), float(area[group == g].max())] for g in np.unique(group)}
        return {
            "area_px_range": ranges,
            "vocab": d.vocab,
            "scale": d.scale,
            "size_law": d.size_law,
            "scale_by": d.scale_by,
            "size": d.size,
            "fingerprint": d.fingerprint(),
            "n_train": len(d),
            **d.meta,
        }

    def state_dict(self) -> dict:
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
            "history": [[r.get(k, float("nan")) for k in LOG_FIELDS] for r in self.history],
            "data": self.data_meta(),
        }

    def save(self, path: Path) -> Path:
        """Write the checkpoint atomically (a crash mid-write never leaves a truncated file under ``path``),
        with the checksum of its weights (:func:`weights_digest`)."""
        import torch

        ck = self.state_dict()
        ck["weights_sha256"] = weights_digest(ck)
        buf = io.BytesIO()
        torch.save(ck, buf)
        atomic_write_bytes(Path(path), buf.getvalue())
        return Path(path)

    def load_state(self, ck: dict) -> Trainer:
        """Restore weights, optimisers, random state and history from a checkpoint dict (from :func:`read_checkpoint`)."""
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
        self.history = [
            {k: v for k, v in zip(LOG_FIELDS, row) if not (isinstance(v, float) and np.isnan(v))}
            for row in ck["history"]
        ]
        for r in self.history:
            r["step"] = int(r["step"])
        return self

    @classmethod
    def resume(cls, checkpoint: Path | dict, data: SilhouetteSet, **overrides) -> Trainer:
        """A trainer continuing ``checkpoint`` (a path, or a dict from :func:`read_checkpoint`); ``overrides``
        may change e.g. ``steps``, ``threads``."""
        ck = checkpoint if isinstance(checkpoint, dict) else read_checkpoint(checkpoint)
        cfg = TrainConfig.from_dict({**ck["config"], **overrides})
        return cls(cfg, data).load_state(ck)

    # -- logs -------------------------------------------------------------------------------------------------
    def write_log(self, path: Path) -> Path:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=LOG_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in self.history:
            w.writerow(r)
        atomic_write_text(Path(path), buf.getvalue())
        return Path(path)


def read_checkpoint(path: Path) -> dict:
    """Load and check a checkpoint: format, version, content, finite weights and (version 2) the weights'
    checksum; any problem raises :class:`CheckpointError` with a plain message."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated zip, garbage bytes, pickle errors...
        raise CheckpointError(
            f"checkpoint {path} cannot be read ({type(exc).__name__}: {str(exc).splitlines()[0][:200] if str(exc) else ''}); "
            "the file is corrupt or not a pavedem GAN checkpoint"
        ) from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} is not a pavedem GAN checkpoint")
    if ck.get("version") not in _READABLE_VERSIONS:
        raise CheckpointError(
            f"{path}: checkpoint version {ck.get('version')} is not supported (expected one of {_READABLE_VERSIONS})"
        )
    missing = {"config", "step", "generator", "critic", "opt_g", "opt_d", "rng", "history", "data"} - set(ck)
    if missing:
        raise CheckpointError(f"{path}: checkpoint lacks {sorted(missing)}")
    if not isinstance(ck["config"], dict) or not isinstance(ck["data"], dict):
        raise CheckpointError(f"{path}: the checkpoint's config or data record is damaged")
    _check_weights(ck, path)
    return ck


def plot_losses(history: list[dict], path: Path, title: str = "") -> Path:
    """Loss curves (critic, generator, Wasserstein estimate) against generator steps, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([r["step"] for r in history])

    def series(k):
        return np.array([r.get(k, np.nan) for r in history], dtype=float)

    def smooth(v):
        k = max(1, len(v) // 50)
        return np.convolve(v, np.ones(k) / k, mode="same") if k > 1 else v

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for k in ("d_loss", "g_loss"):
        axes[0].plot(steps, smooth(series(k)), label=k)
    axes[0].set_xlabel("generator step")
    axes[0].set_ylabel("loss")
    axes[0].legend()
    has_w, has_acc = (bool(np.isfinite(series(k)).any()) for k in ("wasserstein", "acc_real"))
    if has_w:
        axes[1].plot(steps, smooth(series("wasserstein")), color="C2", label="Wasserstein estimate")
        axes[1].legend(loc="upper right")
    if has_acc:
        ax2 = axes[1].twinx()
        ax2.plot(steps, smooth(series("acc_real")), color="C3", alpha=0.6, label="critic class accuracy (real)")
        ax2.set_ylim(0, 1)
        ax2.legend(loc="lower right")
    if not (has_w or has_acc):  # dcgan
        axes[1].text(
            0.5,
            0.5,
            "no Wasserstein estimate\nor class accuracy",
            ha="center",
            va="center",
            transform=axes[1].transAxes,
        )
    axes[1].set_xlabel("generator step")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def run_training(
    source: Path,
    out: Path,
    resume: Path | None = None,
    holdout: float = 0.25,
    split_seed: int = 0,
    db: Path | None = None,
    progress: bool = True,
    data=None,
    blur: float = 0.0,
    max_size_ratio: float | None = MAX_SIZE_RATIO,
    **config,
) -> dict:
    """``pavedem gan train``: data from ``source``, train (or resume), write the run folder, record the model.

    Writes ``out/checkpoints/step_*.pt``, ``out/model.pt`` (the final checkpoint), ``out/losses.csv``,
    ``out/losses.png`` and ``out/manifest.json``. The model goes into the models table of ``db`` (default:
    ``source`` when it is a database file). The holdout split depends on ``split_seed`` only, not on the training
    seed, so models trained on one source with different seeds (or baselines) share their held-out particles.
    ``data`` may pass a ready ``(SilhouetteSet, train, holdout)``; ``blur`` is the Gaussian blur (pixels) of the
    rendered training images (:func:`pavedem.gan.data.render_silhouette`) and ``max_size_ratio`` the cap of the
    drawn size range within a class (:func:`pavedem.gan.data.build_silhouettes`); validation renders the
    held-out real images the same way.
    """
    from pavedem.gan.data import training_set
    from pavedem.manifest import Timings, write_manifest

    out = Path(out)
    timings = Timings()
    cfg = TrainConfig(**{k: v for k, v in config.items() if v is not None})
    size = cfg.size
    if resume is not None:  # the checkpoint's rendering, whatever ``size``, ``blur`` and ``max_size_ratio`` say
        ck = read_checkpoint(resume)
        blur, size = float(ck["data"].get("blur", 0.0)), int(ck["config"].get("size", size))
        max_size_ratio = ck["data"].get("max_size_ratio")  # absent: trained before the cap existed
    with timings("data"):
        full, train, hold = (
            data
            if data is not None
            else training_set(
                source, size=size, holdout=holdout, seed=split_seed, blur=blur, max_size_ratio=max_size_ratio
            )
        )
        tdata = full.subset(train)
    with timings("train"):
        if resume is not None:
            # without an explicit ``steps`` the checkpoint's own end is kept
            end = {"steps": config["steps"]} if config.get("steps") is not None else {}
            trainer = Trainer.resume(ck, tdata, threads=cfg.threads, device=cfg.device, **end)
        else:
            trainer = Trainer(cfg, tdata)
        start = trainer.step
        trainer.run(out_dir=out, progress=progress)
    model_path = trainer.save(out / "model.pt")
    trainer.write_log(out / "losses.csv")
    plot_losses(trainer.history, out / "losses.png", title=trainer.cfg.model)
    model_id = None
    db = db if db is not None else (Path(source) if Path(source).is_file() else None)
    if db is not None:
        from pavedem.gan.sample import GanModel, register

        model_id = register(GanModel.load(model_path), db)
    train_s = timings.seconds["train"]
    steps_run = trainer.step - start
    figures = {
        "model": trainer.cfg.model,
        "steps": trainer.step,
        "n_train": len(train),
        "n_holdout": len(hold),
        "model_path": str(model_path),
        "model_id": model_id,
        "train_s": train_s,
        "critic_images_per_s": steps_run * trainer.cfg.n_critic * trainer.cfg.batch / train_s if steps_run else None,
        "last": trainer.history[-1] if trainer.history else None,
    }
    write_manifest(out, "pavedem gan train", trainer.cfg.seed,
                   {**asdict(trainer.cfg), "source": str(source), "holdout": holdout, "split_seed": split_seed, "blur": blur, "max_size_ratio": max_size_ratio, "resume": str(resume) if resume else None},
                   timings, extra={"figures": figures, "data": trainer.data_meta() | {"holdout_keys": len(hold)}})  # fmt: skip
    return figures
