"""Inference speed: frames per second at batch 1, measured fairly across models.

Every model of a table is timed in the same process, on the same device, with the same input,
after warm-up. On a shared, noisy machine a model timed alone can look faster or slower only
because of what else ran meanwhile, so :func:`compare_fps` interleaves the models in rounds
(rotating the order) and keeps each model's median round.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import torch
from torch import nn

Model = Callable[[torch.Tensor], object]


def device_name(device: str | torch.device = "cpu") -> str:
    """Human name of a device for a table caption, e.g. ``NVIDIA H100 80GB HBM3`` or ``CPU x86_64 (2 threads)``."""
    device = torch.device(device)
    if device.type == "cuda":
        return torch.cuda.get_device_name(device)
    cpu = _cpu_model() or platform.processor() or platform.machine()
    return f"CPU {cpu} ({torch.get_num_threads()} threads)"


def _cpu_model() -> str | None:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def resolve_device(device: str) -> torch.device:
    """``"auto"`` -> CUDA when available, else CPU; anything else as given."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def _prepare(model: Model, device: torch.device) -> Model:
    if isinstance(model, nn.Module):
        model.eval().to(device)
    return model


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


@torch.inference_mode()
def _time_forwards(model: Model, x: torch.Tensor, repeats: int) -> float:
    """Seconds per forward pass, averaged over ``repeats`` passes."""
    _sync(x.device)
    start = time.perf_counter()
    for _ in range(repeats):
        model(x)
    _sync(x.device)
    return (time.perf_counter() - start) / repeats


def measure_fps(
    model: Model,
    input_size: Sequence[int] = (1, 1, 256, 256),
    warmup: int = 3,
    repeats: int = 10,
    device: str | torch.device = "cpu",
) -> dict[str, float | str]:
    """Frames per second of ``model`` on a random input of ``input_size`` (B, C, H, W).

    An ``nn.Module`` is put in eval mode and moved to ``device``; any other callable must already
    live there. Returns ``{"fps": frames per second, "ms": milliseconds per forward, "device_name": str}``
    (with B > 1, fps counts images: B / seconds per forward).
    """
    if warmup < 0 or repeats < 1:
        raise ValueError(f"need warmup >= 0 and repeats >= 1, got {warmup} and {repeats}")
    device = torch.device(device)
    model = _prepare(model, device)
    x = torch.rand(*input_size, device=device)
    if warmup:
        _time_forwards(model, x, warmup)
    seconds = _time_forwards(model, x, repeats)
    return {"fps": input_size[0] / seconds, "ms": 1000.0 * seconds, "device_name": device_name(device)}


def compare_fps(
    models: Mapping[str, Model],
    input_size: Sequence[int] = (1, 1, 256, 256),
    warmup: int = 3,
    repeats: int = 10,
    rounds: int = 5,
    device: str | torch.device = "cpu",
    reference: str | None = "unet",
) -> dict[str, dict[str, float | str]]:
    """FPS of several models measured in interleaved rounds, in one process, on one device and input.

    Each round times every model for ``repeats`` forwards, in an order rotated by one per round;
    a model's time is its median round. ``ratio`` is fps / fps of ``reference`` (NaN when the
    reference is not among ``models``). Returns ``{name: {"fps", "ms", "ratio", "device_name"}}``.
    """
    if not models:
        raise ValueError("no models to time")
    if rounds < 1:
        raise ValueError(f"need rounds >= 1, got {rounds}")
    device = torch.device(device)
    names = list(models)
    prepared = {name: _prepare(models[name], device) for name in names}
    x = torch.rand(*input_size, device=device)
    for name in names:
        if warmup:
            _time_forwards(prepared[name], x, warmup)
    times: dict[str, list[float]] = {name: [] for name in names}
    for r in range(rounds):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            times[name].append(_time_forwards(prepared[name], x, repeats))
    label = device_name(device)
    results = {}
    for name in names:
        seconds = float(np.median(times[name]))
        results[name] = {"fps": input_size[0] / seconds, "ms": 1000.0 * seconds, "device_name": label}
    ref_fps = results[reference]["fps"] if reference in results else float("nan")
    for name in names:
        results[name]["ratio"] = results[name]["fps"] / ref_fps
    return results
