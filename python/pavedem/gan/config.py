"""Settings of a training run (:class:`TrainConfig`) and how they are read back from a dict.

Nothing here imports torch.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from pavedem.errors import BadInputError

__all__ = ["TrainConfig", "smooth_label"]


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
        (:func:`~pavedem.gan.models.roughness_matching` of :class:`~pavedem.gan.models.EdgeRoughness`, against
        each joint class's training images; logged as ``rough``, not part of ``g_loss``); 0 turns it off.
    augment : bool
        Random flips and quarter turns of the real batch (:func:`pavedem.gan.augment.random_dihedral`).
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
        for name, default in zip(("n_critic", "lr", "beta1", "beta2"), d, strict=True):
            if getattr(out, name) is None:
                setattr(out, name, default)
        for name in ("steps", "batch", "n_critic", "checkpoint_every"):
            if getattr(out, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(out, name)}")
        return out

    def optimiser_settings(self) -> tuple[int, float, float, float]:
        """``(n_critic, lr, beta1, beta2)``, the model's defaults filled in (:meth:`resolved`)."""
        r = self.resolved()
        assert r.n_critic is not None and r.lr is not None and r.beta1 is not None and r.beta2 is not None
        return r.n_critic, r.lr, r.beta1, r.beta2

    @classmethod
    def field_names(cls) -> list[str]:
        """The settings' names, in declaration order."""
        return [f.name for f in fields(cls)]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], origin: str | Path = "config", complete: bool = False) -> TrainConfig:
        """A configuration from a mapping of settings (a checkpoint's ``config``, JSON overrides, keywords).

        Parameters
        ----------
        d : mapping
            Setting name -> value; the settings left out keep their defaults unless ``complete``.
        origin : str or Path
            Where ``d`` comes from (a file, an option), named in the error.
        complete : bool
            Every setting must be given (a checkpoint stores them all).

        Raises
        ------
        BadInputError
            ``origin: unknown key 'x' (known: ...)`` for a key that is not a setting, or (``complete``)
            ``origin: missing key 'x'``.
        """
        if not isinstance(d, Mapping):
            raise BadInputError(f"the configuration is a {type(d).__name__}, not a mapping of settings", origin)
        known = cls.field_names()
        for key in d:
            if key not in known:
                raise BadInputError(f"unknown key {key!r} (known: {', '.join(known)})", origin)
        if complete:
            missing = [k for k in known if k not in d]
            if missing:
                raise BadInputError(f"missing key {missing[0]!r} (a checkpoint stores every setting)", origin)
        return cls(**dict(d))


def smooth_label(cfg: TrainConfig, vocab: Mapping[str, list[str]]) -> tuple[int, int] | None:
    """``cfg.bilinear_for`` (``"label=value"``) as the generator's ``(label index, code)``; ``None`` when unused.

    The rule is unused when it is empty, the model is unconditional (``vocab`` empty) or the data lack that
    label value (a database without abrasion states trains without it); a malformed rule is an error.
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
