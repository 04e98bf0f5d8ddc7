"""Figures of a training run: the loss curves."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from pavedem.plotting import save_figure

__all__ = ["plot_losses"]


def plot_losses(history: Sequence[Mapping[str, float]], path: Path, title: str = "") -> Path:
    """Loss curves (critic, generator, Wasserstein estimate, critic class accuracy) against generator steps, as a
    PNG written atomically; ``history`` holds one dict of :data:`pavedem.gan.checkpoint.LOG_FIELDS` per step."""
    from pavedem.plotting import pyplot

    plt = pyplot()

    steps = np.array([r["step"] for r in history])

    def series(k: str) -> np.ndarray:
        return np.array([r.get(k, np.nan) for r in history], dtype=float)

    def smooth(v: np.ndarray) -> np.ndarray:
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
        axes[1].text(0.5, 0.5, "no Wasserstein estimate\nor class accuracy", ha="center", va="center",
                     transform=axes[1].transAxes)  # fmt: skip
    axes[1].set_xlabel("generator step")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
