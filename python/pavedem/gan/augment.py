"""Augmentation of silhouette batches: the 8 flips and quarter turns of the square (the dihedral group D4).

Shape descriptors do not depend on orientation, so the trainer and the independent classifier both show every
real image in a random one of the 8 orientations.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import torch

__all__ = ["dihedral", "random_dihedral"]


def dihedral(x: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """Apply one of the 8 flips/quarter turns to each sample of ``x`` ``(B, C, H, W)``; ``k`` ``(B,)`` in 0..7.

    Bit 1 of ``k`` flips left-right, bit 2 transposes, bit 4 turns by a half; ``k = 0`` is the identity.
    """
    import torch

    def m(bit: int) -> torch.Tensor:
        return ((k & bit) > 0).view(-1, 1, 1, 1)

    x = torch.where(m(1), x.flip(-1), x)
    x = torch.where(m(2), x.transpose(-1, -2), x)
    return torch.where(m(4), x.flip(-1, -2), x)


def random_dihedral(x: torch.Tensor, rng: torch.Generator) -> torch.Tensor:
    """:func:`dihedral` with an orientation per sample drawn from ``rng`` (one ``randint`` of ``len(x)``)."""
    import torch

    return dihedral(x, torch.randint(8, (len(x),), generator=rng))
