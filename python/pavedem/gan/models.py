"""Networks and losses of the ACWGAN-gp and of its baselines (DCGAN, WGAN-gp, ACGAN), on one backbone.

Backbone (DCGAN layout, Radford et al. 2016, as in the official WGAN-gp ``gan_64x64.py``):

* **Generator**: noise ``z`` (``z_dim``) concatenated with one learnt embedding per label -> Linear ->
  ``8·dim x 4 x 4`` -> stages that double the side and halve the channels up to ``size`` -> ``tanh``. A stage
  is, by default (``upsample="nearest"``), a nearest-neighbour 2x enlargement followed by a 3 x 3 convolution;
  ``upsample="deconv"`` gives DCGAN's transposed convolution (kernel 4, stride 2). The departure from DCGAN:
  transposed convolutions overlap unevenly and print a fine periodic pattern on the output (Odena, Dumoulin &
  Olah 2016, "Deconvolution and checkerboard artifacts"); on a silhouette this is a wavy boundary, which
  gradient angularity reads as angularity (measurements: ``docs/gan.md``). The samples of one label value
  (``smooth_label``; "after abrasion" by default, see ``bilinear_for`` in :class:`pavedem.gan.config.TrainConfig`)
  get a blend of bilinear and nearest-neighbour enlargements instead (``bilinear_weight``, even by default), with
  the same weights. Batch normalisation + ReLU between layers (batch norm is harmless in the generator; at
  sampling time the generator runs in eval mode on its running statistics, so a sample never depends on the
  other samples of its batch).
* **Critic**: convolutions (kernel 4, stride 2) ``dim, 2·dim, 4·dim, 8·dim`` down to ``4 x 4``, LeakyReLU 0.2,
  **GroupNorm(1, C)** (layer normalisation over ``C, H, W`` of each sample, with a per-channel affine) after every
  convolution but the first; never batch norm, which couples the samples of a batch and breaks the per-sample
  gradient penalty (WGAN-gp paper, section 4). Heads: a raw score (no sigmoid; a logit for the
  DCGAN/ACGAN losses) and, for the auxiliary-classifier models, raw class logits per label (no softmax:
  ``cross_entropy`` applies it).

Losses (``adv`` = score head; ``CE`` = sum over labels of the cross-entropy of the auxiliary logits):

=========== ============================================================ =============================================
model       critic / discriminator                                        generator
=========== ============================================================ =============================================
acwgan-gp   E[D(x~)] - E[D(x)] + 10·GP + ``ac_weight_d``·CE(x, y)         -E[D(x~)] + ``ac_weight_g``·CE(x~, y~)
wgan-gp     E[D(x~)] - E[D(x)] + 10·GP (unconditional)                   -E[D(x~)]
dcgan       BCE(D(x), 1) + BCE(D(x~), 0) (unconditional)                 BCE(D(x~), 1) (non-saturating)
acgan       BCE(real/fake) + CE(x, y) + CE(x~, y~) (Odena et al. 2017)    BCE(D(x~), 1) + CE(x~, y~)
=========== ============================================================ =============================================

**Edge-roughness matching** (``rough_weight`` of :class:`pavedem.gan.config.TrainConfig`, 5 by default, 0 for
the table's losses alone): every generator loss gains ``rough_weight · roughness_matching``, which pulls each
class's mean :class:`EdgeRoughness` (the mean absolute outline curvature, a differentiable stand-in for the
gradient angularity) of the generated batch to that of the class's training images (one pooled target for the
unconditional models), so the generated GA is held where the real one is instead of drifting with training
(measurements: ``docs/gan.md``).

**Projection** (``Critic(projection=True)``, the default of :class:`pavedem.gan.config.TrainConfig`): the score
of the conditional critic is ``psi(h) + sum_k <V_k[y_k], h>`` (Miyato & Koyama 2018, "cGANs with projection
discriminator"), one learnt embedding ``V_k`` per label, the auxiliary heads kept, so the Wasserstein term
itself compares each class's real and generated images (``D(x~, y~)`` in the table above, the gradient penalty
taken with the labels of the real batch, which a critic step's fakes share). It serves labels that an auxiliary
classifier barely learns, such as the abrasion state (measurements: ``docs/gan.md``).

The ACWGAN-gp critic learns the classes on real samples only (igul222 ``gan_cifar_resnet.py``; training it on
fakes hurts, jalola/improved-wgan-pytorch#10). Default weights ``ac_weight_d = 1`` and ``ac_weight_g = 1``
(jalola's ``ACGAN_SCALE_G``; igul222 uses 0.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import torch
import torch.nn.functional as F
from torch import nn

#: generator upsampling layers: transposed convolution (DCGAN) or resize + 3 x 3 convolution
UPSAMPLE = ("deconv", "nearest", "bilinear")

#: model name -> (conditional, wasserstein)
MODELS = {
    "acwgan-gp": (True, True),
    "wgan-gp": (False, True),
    "dcgan": (False, False),
    "acgan": (True, False),
}


def check_model_name(name: str) -> str:
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r}; choose one of {sorted(MODELS)}")
    return name


def _n_stages(size: int) -> int:
    n = int(round(math.log2(size / 4)))
    if size < 8 or 4 * 2**n != size:
        raise ValueError(f"image size must be a power of two >= 8, got {size}")
    return n


class GaussianBlur(nn.Module):
    """Fixed (not trained) Gaussian blur of a one-channel image, ``sigma`` px, edges replicated.

    Placed before the generator's ``tanh``: the field whose 0 level is the particle outline is then band-limited,
    so its outline cannot carry pixel-scale wiggles, while ``tanh`` still makes the edge as sharp as the data's.
    """

    def __init__(self, sigma: float):
        super().__init__()
        if not sigma > 0:
            raise ValueError(f"out_blur must be > 0 px, got {sigma}")
        r = max(1, int(3 * sigma + 0.5))
        x = torch.arange(-r, r + 1, dtype=torch.float32)
        k = torch.exp(-0.5 * (x / sigma) ** 2)
        self.r = r
        self.register_buffer("k", (k / k.sum()).view(1, 1, 1, -1), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        k = self.get_buffer("k")
        x = F.conv2d(F.pad(x, (self.r, self.r, 0, 0), mode="replicate"), k)
        return F.conv2d(F.pad(x, (0, 0, self.r, self.r), mode="replicate"), k.transpose(2, 3))


def _central_gradient(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Central differences ``(d/dx, d/dy)`` of ``(B, 1, H, W)`` on the interior ``(H - 2) x (W - 2)``."""
    return (x[..., 1:-1, 2:] - x[..., 1:-1, :-2]) / 2, (x[..., 2:, 1:-1] - x[..., :-2, 1:-1]) / 2


class EdgeRoughness(nn.Module):
    """A differentiable stand-in for the gradient angularity of a silhouette: the mean absolute curvature of
    its outline, per image ``(B,)``.

    The image (``[-1, 1]``, particle = 1) is blurred by ``sigma`` px, the outline normal is ``n = grad s /
    |grad s|`` and its curvature ``div n``; the result is the ``|grad s|``-weighted mean of ``|div n|``, i.e.
    the mean absolute curvature along the soft outline (1/px). GA sums the orientation change between
    boundary points, which is the same quantity seen through a contour.
    """

    def __init__(self, sigma: float = 1.0):
        super().__init__()
        self.blur = GaussianBlur(sigma)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s = self.blur((x + 1) / 2)
        gx, gy = _central_gradient(s)
        mag = torch.sqrt(gx * gx + gy * gy + 1e-8)
        # the 1e-3 keeps the normal bounded (and its gradient finite) away from the outline, where |grad s| -> 0
        nx, ny = gx / (mag + 1e-3), gy / (mag + 1e-3)
        curvature = _central_gradient(nx)[0] + _central_gradient(ny)[1]
        w = mag[..., 1:-1, 1:-1]
        return (w * curvature.abs()).flatten(1).sum(1) / (w.flatten(1).sum(1) + 1e-6)


def class_means(values: torch.Tensor, group: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean of ``values`` in each of the ``k`` groups (0 for an empty one) and the group sizes."""
    n = torch.bincount(group, minlength=k).to(values.dtype)
    return torch.zeros(k, dtype=values.dtype, device=values.device).index_add(0, group, values) / n.clamp(min=1), n


def roughness_matching(rough: torch.Tensor, group: torch.Tensor, target_mean: torch.Tensor,
                       target_sd: torch.Tensor) -> torch.Tensor:  # fmt: skip
    """``sum_k (n_k / B) huber(z_k)``, ``z_k = (mean of rough in group k - target_mean_k) / target_sd_k``, over
    the groups in the batch (``huber(z) = z^2 / 2`` for ``|z| <= 1``, ``|z| - 1/2`` beyond).

    Matches each class's mean edge roughness to that of its real images (feature matching, Salimans et al.
    2016, on one hand-made feature); ``group`` holds each sample's class index into the targets. The Huber
    form bounds the pull while the generator's early images are far from any outline (``z`` of 20-30).
    """
    mean, n = class_means(rough, group, len(target_mean))
    z = (mean - target_mean) / target_sd
    return (n / len(rough) * F.huber_loss(z, torch.zeros_like(z), reduction="none", delta=1.0)).sum()


class Enlarge(nn.Module):
    """2x enlargement by ``mode``; the samples flagged in ``smooth`` (a ``(B,)`` bool mask) get ``w·bilinear +
    (1 - w)·mode`` instead (``w`` = ``bilinear_weight``)."""

    def __init__(self, mode: str, bilinear_weight: float = 1.0):
        super().__init__()
        self.mode, self.bilinear_weight = mode, float(bilinear_weight)

    def forward(self, x: torch.Tensor, smooth: torch.Tensor | None = None) -> torch.Tensor:
        out = F.interpolate(x, scale_factor=2, mode=self.mode)
        if smooth is None or self.mode == "bilinear" or not bool(smooth.any()):
            return out
        # one lerp with a per-sample weight (0 for the others: lerp(a, b, 0) is exactly a), no select pass
        w = (smooth.to(x.dtype) * self.bilinear_weight).view(-1, 1, 1, 1)
        return torch.lerp(out, F.interpolate(x, scale_factor=2, mode="bilinear"), w)


class Generator(nn.Module):
    """Noise + label embeddings -> ``(B, 1, size, size)`` image in ``[-1, 1]``.

    ``smooth_label = (k, code)``: the samples whose label ``k`` is ``code`` are enlarged in every stage by
    ``bilinear_weight`` x bilinear + the rest by ``upsample``, the others by ``upsample`` alone (see
    :class:`pavedem.gan.config.TrainConfig`, ``bilinear_for``).
    """

    def __init__(self, n_classes: list[int], size: int = 64, dim: int = 32, z_dim: int = 64, emb_dim: int = 16,
                 upsample: str = "deconv", out_blur: float = 0.0,
                 smooth_label: tuple[int, int] | None = None, bilinear_weight: float = 1.0):  # fmt: skip
        super().__init__()
        stages = _n_stages(size)
        if upsample not in UPSAMPLE:
            raise ValueError(f"upsample must be one of {UPSAMPLE}, got {upsample!r}")
        if smooth_label is not None:
            k, code = smooth_label
            if upsample == "deconv" or not (0 <= k < len(n_classes) and 0 <= code < n_classes[k]):
                raise ValueError(f"smooth_label {smooth_label} needs resize enlargements and a label value of "
                                 f"the generator's labels {n_classes}, upsample {upsample!r}")  # fmt: skip
        if not 0.0 <= bilinear_weight <= 1.0:
            raise ValueError(f"bilinear_weight must be in [0, 1], got {bilinear_weight}")
        self.smooth_label = smooth_label
        self.z_dim, self.size = z_dim, size
        self.embeds = nn.ModuleList(nn.Embedding(n, emb_dim) for n in n_classes)
        ch = dim * 2 ** (stages - 1)
        self.fc = nn.Linear(z_dim + emb_dim * len(n_classes), ch * 16)
        self.bn0 = nn.BatchNorm2d(ch)
        layers: list[nn.Module] = []

        def up(cin, cout):
            if upsample == "deconv":
                return [nn.ConvTranspose2d(cin, cout, 4, 2, 1)]
            return [Enlarge(upsample, bilinear_weight), nn.Conv2d(cin, cout, 3, 1, 1)]

        for _ in range(stages - 1):
            layers += [*up(ch, ch // 2), nn.BatchNorm2d(ch // 2), nn.ReLU(inplace=True)]
            ch //= 2
        layers += [*up(ch, 1), *([GaussianBlur(out_blur)] if out_blur > 0 else []), nn.Tanh()]
        self.net = nn.Sequential(*layers)
        self.ch0 = dim * 2 ** (stages - 1)

    def forward(self, z: torch.Tensor, labels: list[torch.Tensor] | None = None) -> torch.Tensor:
        parts = [z] + [emb(y) for emb, y in zip(self.embeds, labels or [], strict=False)]
        h = F.relu(self.bn0(self.fc(torch.cat(parts, dim=1)).view(len(z), self.ch0, 4, 4)))
        smooth = None
        if self.smooth_label is not None and labels:
            smooth = labels[self.smooth_label[0]] == self.smooth_label[1]
        for layer in self.net:
            h = layer(h, smooth) if isinstance(layer, Enlarge) else layer(h)
        return h


class Critic(nn.Module):
    """Image -> (raw score ``(B,)``, list of raw class logits ``(B, n_k)``); features via :meth:`features`.

    ``projection=True`` adds the projection term of Miyato & Koyama (2018, "cGANs with projection
    discriminator") to the score: ``D(x, y) = psi(h) + sum_k <V_k[y_k], h>`` with one learnt embedding
    ``V_k`` (``n_k x n_features``) per label, so the score itself depends on the labels (``forward`` then needs
    them); the auxiliary logits stay available.
    """

    def __init__(self, n_classes: list[int], size: int = 64, dim: int = 32, projection: bool = False):
        super().__init__()
        stages = _n_stages(size)
        layers: list[nn.Module] = [nn.Conv2d(1, dim, 4, 2, 1), nn.LeakyReLU(0.2, inplace=True)]
        ch = dim
        for _ in range(stages - 1):
            layers += [nn.Conv2d(ch, ch * 2, 4, 2, 1), nn.GroupNorm(1, ch * 2), nn.LeakyReLU(0.2, inplace=True)]
            ch *= 2
        self.net = nn.Sequential(*layers)
        self.n_features = ch * 16
        self.score = nn.Linear(self.n_features, 1)
        self.heads = nn.ModuleList(nn.Linear(self.n_features, n) for n in n_classes)
        self.projection = bool(projection and n_classes)
        if self.projection:
            self.proj = nn.ModuleList(nn.Embedding(n, self.n_features) for n in n_classes)
            for e in self.proj:  # small start: the score begins as the unconditional critic's
                nn.init.normal_(e.get_parameter("weight"), std=0.02)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).flatten(1)

    def forward(
        self, x: torch.Tensor, labels: list[torch.Tensor] | None = None
    ) -> tuple[torch.Tensor, list[torch.Tensor]]:
        h = self.features(x)
        score = self.score(h).squeeze(1)
        if self.projection:
            if labels is None or len(labels) != len(self.proj):
                raise ValueError("a projection critic needs one label tensor per label")
            score = score + sum((e(y) * h).sum(1) for e, y in zip(self.proj, labels, strict=True))
        return score, [head(h) for head in self.heads]


def interpolate(real: torch.Tensor, fake: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    """``x^ = alpha·real + (1 - alpha)·fake`` with one weight per sample (``alpha`` of shape ``(B, 1, ..., 1)``)."""
    if alpha.shape != (real.shape[0],) + (1,) * (real.dim() - 1):
        raise ValueError(f"alpha must have shape (B, 1, ...), got {tuple(alpha.shape)}")
    return (alpha * real + (1.0 - alpha) * fake).requires_grad_(True)


def penalty_from_scores(score_hat: torch.Tensor, x_hat: torch.Tensor) -> torch.Tensor:
    """``E[(||grad_x D(x^)||_2 - 1)^2]``, the norm over all non-batch dimensions of each sample."""
    (grad,) = torch.autograd.grad(score_hat.sum(), x_hat, create_graph=True)
    return ((grad.flatten(1).norm(2, dim=1) - 1.0) ** 2).mean()


def gradient_penalty(critic: nn.Module, real: torch.Tensor, fake: torch.Tensor, alpha: torch.Tensor,
                     labels: list[torch.Tensor] | None = None) -> torch.Tensor:  # fmt: skip
    """WGAN-gp penalty on ``x^ = alpha·real + (1 - alpha)·fake`` (Gulrajani et al. 2017, eq. 3).

    ``alpha`` has one weight per sample (shape ``(B, 1, 1, 1)``); the gradient norm is taken over all non-batch
    dimensions of each sample; ``D`` is the raw score (the first output when the critic returns a tuple).
    ``labels`` (those of ``real``, which the fakes of a critic step share) go to a projection critic.
    """
    x = interpolate(real, fake, alpha)
    out = critic(x, labels) if getattr(critic, "projection", False) else critic(x)
    return penalty_from_scores(out[0] if isinstance(out, tuple) else out, x)


@dataclass
class LossWeights:
    gp: float = 10.0
    ac_d: float = 1.0
    ac_g: float = 1.0


def _ce(logits: list[torch.Tensor], labels: list[torch.Tensor]) -> torch.Tensor:
    if not logits:
        return torch.zeros(())
    return cast(torch.Tensor, sum(F.cross_entropy(lg, y) for lg, y in zip(logits, labels, strict=True)))


def critic_loss(
    model: str,
    critic: nn.Module,
    real: torch.Tensor,
    fake: torch.Tensor,
    y_real: list[torch.Tensor],
    y_fake: list[torch.Tensor],
    alpha: torch.Tensor,
    w: LossWeights,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Critic (discriminator) loss of ``model`` and the figures to log."""
    conditional, wasserstein = MODELS[model]
    b = len(real)
    # one forward pass over [real, fake]: the critic normalises per sample, so this equals two separate passes,
    # and the larger batch runs faster (the penalty's pass stays separate: its double backward should not
    # run over the real and fake halves)
    proj = getattr(critic, "projection", False)
    both = [torch.cat([a, b]) for a, b in zip(y_real, y_fake, strict=True)] if proj else None
    scores, logits = critic(torch.cat([real, fake]), both) if proj else critic(torch.cat([real, fake]))
    s_real, s_fake = scores[:b], scores[b:]
    lg_real, lg_fake = [lg[:b] for lg in logits], [lg[b:] for lg in logits]
    logs: dict[str, float] = {}
    if wasserstein:
        w_est = s_real.mean() - s_fake.mean()
        gp = gradient_penalty(critic, real, fake, alpha, y_real if proj else None)
        loss = -w_est + w.gp * gp
        logs.update(wasserstein=float(w_est.detach()), gp=float(gp.detach()))
    else:
        loss = F.binary_cross_entropy_with_logits(s_real, torch.ones_like(s_real)) + F.binary_cross_entropy_with_logits(
            s_fake, torch.zeros_like(s_fake)
        )
    if conditional:
        ce_real = _ce(lg_real, y_real)
        if wasserstein:
            loss = loss + w.ac_d * ce_real
        else:  # Odena's AC-GAN trains the classifier on both
            loss = loss + ce_real + _ce(lg_fake, y_fake)
        logs["ce_real"] = float(ce_real.detach())
        logs["acc_real"] = float(
            torch.stack([(lg.argmax(1) == y).float().mean() for lg, y in zip(lg_real, y_real, strict=True)]).mean()
        )
    logs["d_loss"] = float(loss.detach())
    return loss, logs


def generator_loss(
    model: str, critic: nn.Module, fake: torch.Tensor, y_fake: list[torch.Tensor], w: LossWeights
) -> tuple[torch.Tensor, dict[str, float]]:
    """Generator loss of ``model`` and the figures to log."""
    conditional, wasserstein = MODELS[model]
    s_fake, lg_fake = critic(fake, y_fake) if getattr(critic, "projection", False) else critic(fake)
    if wasserstein:
        loss = -s_fake.mean()
    else:
        loss = F.binary_cross_entropy_with_logits(s_fake, torch.ones_like(s_fake))
    logs: dict[str, float] = {}
    if conditional:
        ce_fake = _ce(lg_fake, y_fake)
        loss = loss + (w.ac_g if wasserstein else 1.0) * ce_fake
        logs["ce_fake"] = float(ce_fake.detach())
    logs["g_loss"] = float(loss.detach())
    return loss, logs
