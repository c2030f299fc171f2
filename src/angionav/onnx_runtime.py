"""ONNX Runtime for segmentation inference on CPU: the same network, exported once, about twice as fast.

``export_onnx`` writes a segmentation network's main output (logits, any H x W that is a multiple of its size
divisor) as ONNX; ``OnnxNet`` runs such a file with ``onnxruntime`` and is called like the torch network it
replaces (a (B, 1, H, W) float tensor in, logits out). A shipped model folder may hold ``model.onnx`` beside
``model.pt`` (``python -m angionav.runs export RUN OUT --onnx``); ``Segmenter.from_run(..., runtime="onnxruntime")``
uses it (refused when it was exported from other weights than the ``model.pt`` beside it), or exports the network
in memory when the folder has none (once per process). ``onnxruntime`` is an
optional dependency (the ``bench`` extra); without it ``runtime=onnxruntime`` is a one-line error.
"""

from __future__ import annotations

import io
import logging
from pathlib import Path

import numpy as np
import torch

from angionav.errors import ConfigError

log = logging.getLogger(__name__)

ONNX_FILE = "model.onnx"
RUNTIMES = ("torch", "onnxruntime")


class _MainOutput(torch.nn.Module):
    """The network's main logits only (an auxiliary head is a training device)."""

    def __init__(self, net: torch.nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.net(x)
        return out["main"] if isinstance(out, dict) else out


def weights_digest(path: str | Path) -> str:
    """sha1 of a weights file (``model.pt``): recorded in the ONNX file it was exported from."""
    import hashlib

    return hashlib.sha1(Path(path).read_bytes()).hexdigest()


def export_onnx(net: torch.nn.Module, target: str | Path | io.BytesIO, size: int = 512, weights_sha1: str = "") -> None:
    """Export ``net`` (eval mode, CPU) to ONNX with dynamic height and width; ``size`` is the trace input side.
    ``weights_sha1`` (of the ``model.pt`` it came from) is stored in the file's metadata, so that a stale
    ``model.onnx`` beside replaced weights is refused."""
    import onnx

    net = net.to("cpu").eval()
    x = torch.zeros(1, 1, size, size)
    buf = io.BytesIO()
    with torch.no_grad():
        torch.onnx.export(
            _MainOutput(net),
            (x,),
            buf,
            input_names=["image"],
            output_names=["logits"],
            dynamic_axes={
                "image": {0: "batch", 2: "height", 3: "width"},
                "logits": {0: "batch", 2: "height", 3: "width"},
            },
            opset_version=17,
            dynamo=False,
        )
    model = onnx.load_from_string(buf.getvalue())
    if weights_sha1:
        onnx.helper.set_model_props(model, {"weights_sha1": weights_sha1})
    data = model.SerializeToString()
    if isinstance(target, io.BytesIO):
        target.write(data)
    else:
        Path(target).write_bytes(data)


class OnnxNet:
    """An ONNX segmentation network run by ``onnxruntime``; called like the torch network (tensor in, logits out).

    Args:
        model: path of a ``.onnx`` file, or its bytes.
        threads: intra-op threads (None: torch's current thread count, as the torch runtime would use).
    """

    def __init__(self, model: str | Path | bytes, threads: int | None = None, multiple: int = 1) -> None:
        try:
            import onnxruntime as ort
        except ImportError:
            raise ConfigError(
                "runtime=onnxruntime needs the onnxruntime package (pip install 'angionav[bench]'), or use runtime=torch"
            ) from None
        options = ort.SessionOptions()
        options.intra_op_num_threads = int(threads or torch.get_num_threads())
        options.log_severity_level = 3
        source = str(model) if isinstance(model, (str, Path)) else model
        self.session = ort.InferenceSession(source, options, providers=["CPUExecutionProvider"])
        self.multiple = int(multiple)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        # The export traced an input whose sides are multiples of 2**depth (no padding branch): pad as the network
        # itself would (angionav.segmentation.blocks.pad_to_multiple, reflect) and crop back.
        h, w = x.shape[-2:]
        pad_h, pad_w = -h % self.multiple, -w % self.multiple
        if pad_h or pad_w:
            x = torch.nn.functional.pad(x, (0, pad_w, 0, pad_h), mode="reflect")
        (logits,) = self.session.run(["logits"], {"image": np.ascontiguousarray(x.detach().cpu().numpy(), np.float32)})
        return torch.from_numpy(logits)[..., :h, :w]

    @property
    def weights_sha1(self) -> str:
        return self.session.get_modelmeta().custom_metadata_map.get("weights_sha1", "")

    @classmethod
    def for_run(cls, net: torch.nn.Module, run_dir: Path, weights: Path, size: int = 512, multiple: int = 1) -> OnnxNet:
        """The ``model.onnx`` of a shipped model folder (refused unless it was exported from ``weights``), else
        ``net`` exported in memory (logged)."""
        path = Path(run_dir) / ONNX_FILE
        if path.is_file():
            onnx_net = cls(path, multiple=multiple)
            if onnx_net.weights_sha1 != weights_digest(weights):
                raise ConfigError(
                    f"{path} was not exported from {Path(weights).name} beside it (stale): export it again with "
                    f"python -m angionav.runs export --onnx, or delete it"
                )
            return onnx_net
        log.info("no %s in %s: exporting the network to ONNX in memory (once per process)", ONNX_FILE, run_dir)
        buf = io.BytesIO()
        export_onnx(net, buf, size)
        return cls(buf.getvalue(), multiple=multiple)


__all__ = ["ONNX_FILE", "RUNTIMES", "OnnxNet", "export_onnx", "weights_digest"]
