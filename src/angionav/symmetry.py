"""The symmetries of the square on an image tensor's last two axes, and test-time averaging over them.

A network trained with flips and quarter turns (the segmenters, the route map) can be averaged over the same
symmetries at inference: transform the input, run the network, undo the transform on its output, average.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

TTA_CHOICES = {
    "none": ((0, False),),
    "flips": ((0, False), (0, True), (2, False), (2, True)),  # identity, left-right, up-down (2 turns + flip), both
    "dihedral": tuple((k, f) for k in range(4) for f in (False, True)),
}
"""Test-time augmentation sets: (quarter turns, flip) pairs. "flips" keeps an image's shape; "dihedral" adds the
quarter turns, which swap height and width."""


def dihedral(x: torch.Tensor, k: int, flip: bool) -> torch.Tensor:
    """One of the eight symmetries of the square on the last two axes: ``k`` quarter turns, then a flip."""
    x = torch.rot90(x, k, (-2, -1))
    return x.flip(-1) if flip else x


def dihedral_inverse(x: torch.Tensor, k: int, flip: bool) -> torch.Tensor:
    """The inverse of ``dihedral(., k, flip)``."""
    x = x.flip(-1) if flip else x
    return torch.rot90(x, -k, (-2, -1))


def symmetric_mean(fn: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor, tta: str = "none") -> torch.Tensor:
    """Mean over the ``TTA_CHOICES[tta]`` symmetries s of s^-1(fn(s(x))), one call of ``fn`` per symmetry
    (``fn`` maps (B, C, H, W) to (B, C', H, W): probabilities, not logits, are what should be averaged)."""
    if tta not in TTA_CHOICES:
        raise ValueError(f"tta={tta!r}: use one of {', '.join(TTA_CHOICES)}")
    out = None
    for k, flip in TTA_CHOICES[tta]:
        y = dihedral_inverse(fn(dihedral(x, k, flip)), k, flip)
        out = y if out is None else out + y
    return out / len(TTA_CHOICES[tta])


__all__ = ["TTA_CHOICES", "dihedral", "dihedral_inverse", "symmetric_mean"]
