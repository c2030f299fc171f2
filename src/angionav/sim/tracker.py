"""Guidewire tip tracking from the image alone: a tiny U-Net with a one-channel keypoint heatmap head.

The network is ``angionav.segmentation.unet.UNet`` (1 input channel, 1 output channel: the heatmap logits).
Training treats the heatmap as one spatial softmax over the crop (cross-entropy against a Gaussian of
``sigma_px`` around the exact projected tip, which the simulator knows); inference takes the arg-max and
refines it to sub-pixel by the probability-weighted centroid of its 5x5 neighbourhood. After the first
frame the tracker looks only at a ``roi_px`` window around the previous tip (full frame again when the peak
is weak), which is what keeps it real-time on a CPU.

Shipped as ``models/tip_tracker/`` (``model.pt``: fp16 state dict, ``config.yaml``, ``README.md`` model card).
Training: ``python -m angionav.sim.train_tracker`` (frames rendered from phantom seeds
``TRACKER_TRAIN_SEED_START``..; errors reported on ``TRACKER_HELDOUT_SEED_START``..).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
import yaml

from angionav.errors import RunError
from angionav.runs import check_finite, in_checkout, load_weights_file
from angionav.segmentation.unet import UNet
from angionav.sim.wire import Guidewire, SimTree

DEFAULT_MODEL = Path("models/tip_tracker")


def build_net(base_width: int = 8, depth: int = 3) -> UNet:
    return UNet(in_channels=1, out_channels=1, base_width=base_width, depth=depth)


def normalise(x: np.ndarray) -> np.ndarray:
    """Per-crop standardisation (the detector sees contrast, not absolute brightness)."""
    x = np.asarray(x, np.float32)
    return (x - x.mean()) / (x.std() + 1e-4)


def heatmap_target(shape: tuple[int, int], rc: np.ndarray, sigma_px: float) -> np.ndarray:
    """(H, W) Gaussian around ``rc``, summing to 1."""
    rr, cc = np.mgrid[: shape[0], : shape[1]].astype(np.float32)
    g = np.exp(-((rr - rc[0]) ** 2 + (cc - rc[1]) ** 2) / (2 * sigma_px**2))
    return g / g.sum()


def softmax_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Cross-entropy between the spatial softmax of ``logits`` (B, 1, H, W) and target distributions."""
    logp = F.log_softmax(logits.flatten(1), dim=1)
    return -(target.flatten(1) * logp).sum(1).mean()


def peak(prob: np.ndarray) -> tuple[np.ndarray, float]:
    """Sub-pixel (row, col) of a probability map's peak (5x5 centroid) and the mass in that window."""
    r, c = np.unravel_index(int(np.argmax(prob)), prob.shape)
    r0, r1 = max(r - 2, 0), min(r + 3, prob.shape[0])
    c0, c1 = max(c - 2, 0), min(c + 3, prob.shape[1])
    w = prob[r0:r1, c0:c1]
    mass = float(w.sum())
    rr, cc = np.mgrid[r0:r1, c0:c1]
    return np.array([(rr * w).sum() / mass, (cc * w).sum() / mass]), mass


@dataclass
class Track:
    """One tracked frame: tip (row, col) px, confidence (heatmap mass near the peak), whether the ROI was used."""

    rc: np.ndarray
    confidence: float
    roi: bool


class TipTracker:
    """Heatmap tip detector. ``track(frame, prior_rc)`` per frame; ``reset()`` between runs.

    Args:
        net: the U-Net; roi_px: side of the search window around the previous tip (0: always the full frame);
        min_confidence: below this heatmap mass the window result is discarded for a full-frame search.
    """

    def __init__(
        self, net: torch.nn.Module, roi_px: int = 64, min_confidence: float = 0.2, config: dict | None = None
    ) -> None:
        self.net = net.eval().float()
        self.roi_px, self.min_confidence = int(roi_px), float(min_confidence)
        self.config = dict(config or {})
        self.prior: np.ndarray | None = None

    @classmethod
    def load(
        cls, folder: str | Path = DEFAULT_MODEL, roi_px: int | None = None, min_confidence: float | None = None
    ) -> TipTracker:
        """Load a shipped tracker folder (``model.pt`` fp16 state dict + ``config.yaml``)."""
        folder = in_checkout(Path(folder))
        weights, cfg_path = folder / "model.pt", folder / "config.yaml"
        if not weights.is_file() or not cfg_path.is_file():
            raise RunError(
                f"tip tracker {folder} needs model.pt and config.yaml (train one: python -m angionav.sim.train_tracker)"
            )
        cfg = yaml.safe_load(cfg_path.read_text()) or {}
        net = build_net(**cfg.get("model", {}))
        state = load_weights_file(weights)  # weights_only=True; a crafted or damaged file is one line
        check_finite(state, weights)
        try:
            net.load_state_dict({k: v.float() for k, v in state.items()})
        except Exception as exc:  # noqa: BLE001 (a state dict of another shape raises many types)
            raise RunError(f"tip tracker {weights} is corrupt or does not fit its config ({exc})") from None
        track = cfg.get("tracking", {})
        return cls(
            net,
            track.get("roi_px", 64) if roi_px is None else roi_px,
            track.get("min_confidence", 0.2) if min_confidence is None else min_confidence,
            cfg,
        )

    def save(self, folder: str | Path, extra: dict | None = None) -> Path:
        """Write ``model.pt`` (fp16 state dict) and ``config.yaml``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        state = {k: (v.half() if v.is_floating_point() else v) for k, v in self.net.state_dict().items()}
        torch.save(state, folder / "model.pt")
        cfg = {
            **self.config,
            "tracking": {"roi_px": self.roi_px, "min_confidence": self.min_confidence},
            **dict(extra or {}),
        }
        (folder / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        return folder / "model.pt"

    def reset(self) -> None:
        self.prior = None

    @torch.no_grad()
    def detect(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        """(row, col) and confidence of the tip in ``image`` (a frame or a crop)."""
        x = torch.from_numpy(normalise(image))[None, None]
        logits = self.net(x)[0, 0]
        prob = torch.softmax(logits.flatten(), 0).reshape(logits.shape).numpy()
        return peak(prob)

    def track(self, frame: np.ndarray, prior_rc: np.ndarray | None = None) -> Track:
        """Find the tip in ``frame``; searches a window around ``prior_rc`` (default: the last result)."""
        prior = self.prior if prior_rc is None else np.asarray(prior_rc, float)
        h, w = frame.shape
        if prior is not None and 0 < self.roi_px < min(h, w):
            half = self.roi_px // 2
            r0 = int(np.clip(round(prior[0]) - half, 0, h - self.roi_px))
            c0 = int(np.clip(round(prior[1]) - half, 0, w - self.roi_px))
            rc, conf = self.detect(frame[r0 : r0 + self.roi_px, c0 : c0 + self.roi_px])
            if conf >= self.min_confidence:
                self.prior = rc + (r0, c0)
                return Track(self.prior.copy(), conf, True)
        rc, conf = self.detect(frame)
        self.prior = rc
        return Track(rc.copy(), conf, False)


class TruthTracker:
    """The exact projected tip plus optional Gaussian noise (``sigma_px``): the controller's tests and a ceiling."""

    def __init__(self, wire: Guidewire, sigma_px: float = 0.0, seed: int = 0) -> None:
        self.wire, self.sigma = wire, float(sigma_px)
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        pass

    def track(self, frame: np.ndarray | None, prior_rc: np.ndarray | None = None) -> Track:
        rc = self.wire.tip_rc() + (self.rng.normal(0, self.sigma, 2) if self.sigma > 0 else 0.0)
        return Track(rc, 1.0, False)


def random_wire_state(tree: SimTree, rng: np.random.Generator, wire_cfg: dict | None = None) -> Guidewire:
    """A wire pushed to a random depth with random rotations on the way (so some states are wrong entries)."""
    wire = Guidewire.create(
        tree,
        {
            **dict(wire_cfg or {}),
            "tip_slip": 0.0,
            "rotation_noise_deg": 0.0,
            "rotation_backlash_deg": 0.0,
            "initial_rotation_deg": float(rng.uniform(0, 360)),
        },
        seed=int(rng.integers(1 << 31)),
        root=tree.roots[int(rng.integers(len(tree.roots)))],
    )
    target = float(rng.uniform(1.0, 160.0))
    while wire.inserted_mm() < target and not wire.stalled:
        wire.rotate(float(rng.uniform(-120, 120)))
        wire.advance(float(rng.uniform(2.0, 15.0)))
    return wire
