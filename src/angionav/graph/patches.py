"""Multi-scale appearance embeddings at graph nodes: patches P_i^(s), s in {32, 64, 96}, one shared CNN.

The paper embeds each node's patches with an ImageNet ResNet-18 and global pooling. Nothing is downloaded
here: pass ``weights_path`` (a local torchvision ``resnet18`` state dict) for pretrained features; without
it the network is randomly initialised and a warning says so. The trained segmentation encoder (e.g. a
SCAR-UNet's ``encode``) can be used instead, so the two can be compared on the same patches.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

ENCODERS = ("resnet18", "segmentation")
RANDOM_INIT_SEED = 0
"""Seed of the ResNet-18 initialisation when no weights are given (a fixed random feature map)."""
_warned_random = False


def crop_patches(image: np.ndarray, node_rc: np.ndarray, size: int) -> np.ndarray:
    """(N, size, size) float32 crops of ``image`` (H, W) centred on ``node_rc`` (N, 2), reflect-padded.

    For even ``size`` the node sits at index (size // 2, size // 2) of its patch.
    """
    half = size // 2
    padded = np.pad(image.astype(np.float32, copy=False), half + 1, mode="reflect")
    windows = np.lib.stride_tricks.sliding_window_view(padded, (size, size))
    r = np.asarray(node_rc[:, 0], dtype=np.int64) + 1
    c = np.asarray(node_rc[:, 1], dtype=np.int64) + 1
    return np.ascontiguousarray(windows[r, c])


def normalise_patches(patches: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Zero mean, unit variance per patch ((N, s, s) -> same); a flat patch becomes all zeros."""
    mean = patches.mean(axis=(1, 2), keepdims=True)
    std = patches.std(axis=(1, 2), keepdims=True)
    return (patches - mean) / np.maximum(std, eps)


def resnet18_trunk(weights_path: str | Path | None = None) -> nn.Module:
    """torchvision ResNet-18 up to global average pooling: (B, 3, h, w) -> (B, 512).

    Args:
        weights_path: local state dict of ``torchvision.models.resnet18`` (the ``fc`` keys may be absent).
    Raises:
        FileNotFoundError: ``weights_path`` given but missing.
    """
    from torchvision.models import resnet18

    # Without weights the trunk is a fixed random projection: seeded, so that the features a cache was built
    # with and the features computed at planning time are the same function of the patch.
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(RANDOM_INIT_SEED)
        net = resnet18(weights=None)
    if weights_path is not None:
        path = Path(weights_path)
        if not path.is_file():
            raise FileNotFoundError(
                f"ResNet-18 weights not found at {path}; give a local torchvision "
                "resnet18 state dict (nothing is downloaded)"
            )
        state = torch.load(path, map_location="cpu", weights_only=True)
        state = {k: v for k, v in state.items() if not k.startswith("fc.")}
        missing, unexpected = net.load_state_dict(state, strict=False)
        missing = [k for k in missing if not k.startswith("fc.")]
        if missing or unexpected:
            raise ValueError(f"{path} is not a resnet18 state dict: missing {missing[:3]}, unexpected {unexpected[:3]}")
    net.fc = nn.Identity()
    return net


class _PooledEncoder(nn.Module):
    """Wraps a map (B, 1, h, w) -> (B, C, h', w') or a list of maps; returns the global mean of the last."""

    def __init__(self, encode: Callable[[Tensor], Tensor | Sequence[Tensor]]) -> None:
        super().__init__()
        self.encode = encode
        if isinstance(encode, nn.Module):
            self.module = encode  # registered so .to(device) and .eval() reach it

    def forward(self, x: Tensor) -> Tensor:
        out = self.encode(x)
        if isinstance(out, (list, tuple)):
            out = out[-1]
        if out.dim() != 4:
            raise ValueError(f"segmentation encoder must return (B, C, h, w) maps, got shape {tuple(out.shape)}")
        return out.mean(dim=(2, 3))


class PatchEmbedder:
    """Embed multi-scale node patches with one shared CNN, batched per image.

    Args:
        encoder: "resnet18" (torchvision, 3 channels: the grey patch is repeated) or "segmentation".
        patch_sizes: patch sides in pixels; the embedding concatenates one pooled vector per size.
        weights_path: local ResNet-18 state dict (resnet18 only).
        device: torch device string.
        segmentation_encoder: for "segmentation": an ``nn.Module`` with ``encode`` (a SCARUNet), or any
            module/callable mapping (B, 1, h, w) to (B, C, h', w') or to a list of maps (the last is pooled).
        normalise: zero-mean/unit-variance patches (the paper's choice); None means True for resnet18 and
            False for the segmentation encoder, which was trained on [0, 1] images.
        batch_size: patches per forward pass.
    """

    def __init__(
        self,
        encoder: str = "resnet18",
        patch_sizes: Sequence[int] = (32, 64, 96),
        weights_path: str | Path | None = None,
        device: str = "cpu",
        segmentation_encoder: nn.Module | Callable[[Tensor], Tensor | Sequence[Tensor]] | None = None,
        normalise: bool | None = None,
        batch_size: int = 128,
    ) -> None:
        global _warned_random
        if encoder not in ENCODERS:
            raise ValueError(f"patch encoder {encoder!r} unknown; valid: {list(ENCODERS)}")
        self.encoder_name = encoder
        self.patch_sizes = tuple(int(s) for s in patch_sizes)
        self.device = torch.device(device)
        self.batch_size = int(batch_size)
        if encoder == "resnet18":
            if segmentation_encoder is not None:
                raise ValueError("segmentation_encoder is only used with encoder='segmentation'")
            self.net: nn.Module = resnet18_trunk(weights_path)
            self.channels = 3
            if weights_path is None and not _warned_random:
                warnings.warn(
                    "PatchEmbedder: ResNet-18 is randomly initialised with a fixed seed (no weights_path; "
                    "ImageNet weights are never downloaded)",
                    stacklevel=2,
                )
                _warned_random = True
        else:
            if segmentation_encoder is None:
                raise ValueError("encoder='segmentation' needs segmentation_encoder (e.g. a trained SCARUNet)")
            if weights_path is not None:
                raise ValueError("weights_path is for resnet18; load the segmentation network's checkpoint itself")
            encode = getattr(segmentation_encoder, "encode", segmentation_encoder)
            self.net = _PooledEncoder(encode)
            self.channels = 1
        self.normalise = (encoder == "resnet18") if normalise is None else bool(normalise)
        self.net.to(self.device).eval()
        self._dim: int | None = None

    @property
    def feature_dim(self) -> int:
        """Length of one node's embedding: len(patch_sizes) * pooled channels."""
        if self._dim is None:
            with torch.inference_mode():
                probe = torch.zeros(1, self.channels, self.patch_sizes[0], self.patch_sizes[0], device=self.device)
                self._dim = int(self.net(probe).shape[1])
        return self._dim * len(self.patch_sizes)

    def embed(self, image: np.ndarray, node_rc: np.ndarray) -> np.ndarray:
        """(N, len(patch_sizes) * C) float32 embeddings of the nodes at ``node_rc`` (N, 2) in ``image`` (H, W)."""
        image = np.asarray(image, dtype=np.float32)
        if image.ndim != 2:
            raise ValueError(f"image must be (H, W), got shape {image.shape}")
        node_rc = np.asarray(node_rc).reshape(-1, 2)
        if len(node_rc) == 0:
            return np.zeros((0, self.feature_dim), np.float32)
        out = []
        with torch.inference_mode():
            for size in self.patch_sizes:
                patches = crop_patches(image, node_rc, size)
                if self.normalise:
                    patches = normalise_patches(patches)
                x = torch.from_numpy(patches).unsqueeze(1)
                feats = []
                for i in range(0, len(x), self.batch_size):
                    xb = x[i : i + self.batch_size].to(self.device)
                    if self.channels == 3:
                        xb = xb.expand(-1, 3, -1, -1)
                    feats.append(self.net(xb).float().cpu())
                out.append(torch.cat(feats))
        emb = torch.cat(out, dim=1).numpy()
        self._dim = emb.shape[1] // len(self.patch_sizes)
        return emb
