"""Speed of the image -> route pipeline per stage, and eager vs exported segmentation, on the current device.

    python benchmarks/bench_pipeline.py                       # 256x256 phantoms, SCAR-UNet base 16 depth 4
    python benchmarks/bench_pipeline.py --size 512 --base-width 64 --device cuda --repeats 5

``pipeline_stages.csv``: one row per image (median over ``--repeats`` calls) with the stages side by side:
segmentation, graph build, patch embedding (ResNet-18, 32/64/96 px patches), GAT, planning
(``gat_transitions``) and the whole call, plus the peak resident memory during the call (psutil, sampled
every 2 ms) and, on CUDA, peak allocated GPU memory. Networks have random weights (speed does not depend
on them); since an untrained segmenter finds no vessels, the graph is built from each phantom's true mask
after the segmentation stage has run on the image (the ``mask_from`` column says so). With
``--segmentation-run <run dir>`` a trained segmenter is used and its own mask drives the later stages.

``segmentation_export.csv``: the segmentation network eager vs TorchScript (trace) vs ONNX Runtime, timed in
interleaved rounds by ``angionav.evaluation.speed.compare_fps``, with the largest output difference to eager.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import torch
from _timing import timed, write_rows

os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
OUT = Path(__file__).resolve().parents[1] / "experiments" / "benchmarks"
STAGES = ("segmentation", "graph", "patches", "gat", "planning", "total")


class PeakRSS:
    """Context manager: peak resident set size (MB) of this process while the block runs."""

    def __init__(self, every_s: float = 0.002) -> None:
        self.proc, self.every_s, self.peak, self.start = psutil.Process(), every_s, 0, 0
        self._stop = threading.Event()

    def _poll(self) -> None:
        while not self._stop.is_set():
            self.peak = max(self.peak, self.proc.memory_info().rss)
            time.sleep(self.every_s)

    def __enter__(self) -> PeakRSS:
        self.start = self.peak = self.proc.memory_info().rss
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, self.proc.memory_info().rss)


class _Main(torch.nn.Module):
    """The main logits of a network that may also return an auxiliary head (what export needs)."""

    def __init__(self, net: torch.nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.net(x)
        return out["main"] if isinstance(out, dict) else out


def build_pipeline(args, device: torch.device):
    from angionav.graph.patches import PatchEmbedder
    from angionav.pipeline import Pipeline
    from angionav.reasoning.gat import GATReasoner
    from angionav.reasoning.loading import Reasoner
    from angionav.segmentation.inference import Segmenter
    from angionav.segmentation.scarunet import SCARUNet

    if args.segmentation_run:
        segmenter = Segmenter.from_run(args.segmentation_run, str(device))
    else:
        net = SCARUNet(base_width=args.base_width, depth=args.depth).to(device).eval()
        segmenter = Segmenter(net, 0.5, args.size, 2**args.depth, device)
    embedder = PatchEmbedder("resnet18", (32, 64, 96), device=str(device))
    reasoner = Reasoner(
        GATReasoner().to(device).eval(),
        use_geometry=True,
        use_patches=True,
        patch_sizes=(32, 64, 96),
        embedder=embedder,
    )
    return Pipeline(segmenter, {}, reasoner, planner="gat_transitions"), segmenter


def time_pipeline(args, device: torch.device, label: str) -> list[dict]:
    from angionav.planning.case_generation import phantom_cases, phantom_inputs

    pipe, segmenter = build_pipeline(args, device)
    config = {"size": args.size}
    cases, seen = [], set()
    for case in phantom_cases(range(100_000, 100_000 + 20 * args.images), config, min_cases=5 * args.images):
        if case.image not in seen and len(cases) < args.images:  # one route per image: distinct images
            seen.add(case.image)
            cases.append(case)
    rows = []
    for n, case in enumerate(cases):
        inputs = phantom_inputs(int(case.image.split(":")[1]), config)
        src, tgt = case.source_rc[::-1], case.target_rc[::-1]
        runs, peaks, gpu_peaks = [], [], []
        for r in range(args.repeats + 1):  # the first call warms up (lazy layers, allocator, caches)
            if device.type == "cuda":
                torch.cuda.synchronize()
                torch.cuda.reset_peak_memory_stats()
            sync = torch.cuda.synchronize if device.type == "cuda" else None
            with PeakRSS() as mem:
                if args.segmentation_run:
                    run = timed(pipe.plan, inputs.image, src, tgt, spacing=inputs.spacing, sync=sync)
                    result, whole = run.result, run.wall_s
                    seg_s = result.timings["segmentation"]
                else:  # segmentation timed on its own, then planning on the ground-truth mask
                    seg = timed(segmenter.predict_mask, inputs.image, sync=sync)
                    run = timed(pipe.plan, inputs.image, src, tgt, mask=inputs.mask, spacing=inputs.spacing, sync=sync)
                    result, seg_s, whole = run.result, seg.wall_s, seg.wall_s + run.wall_s
            if r == 0:
                continue
            runs.append({**result.timings, "segmentation": seg_s, "total": whole})
            peaks.append((mem.peak / 2**20, (mem.peak - mem.start) / 2**20))
            gpu_peaks.append(torch.cuda.max_memory_allocated() / 2**20 if device.type == "cuda" else float("nan"))
        row = {
            "device": label,
            "load_avg_1min": round(os.getloadavg()[0], 2),
            "image": case.id,
            "size": args.size,
            "nodes": result.graph.num_nodes,
            "edges": result.graph.num_edges,
            "mask_from": "segmentation" if args.segmentation_run else "true mask (random-weight segmenter)",
        }
        for stage in STAGES:
            row[f"{stage}_ms"] = round(1000 * float(np.median([t[stage] for t in runs])), 2)
        row["peak_rss_mb"] = round(max(p[0] for p in peaks), 1)
        row["peak_rss_increase_mb"] = round(max(p[1] for p in peaks), 1)
        row["cuda_peak_allocated_mb"] = round(max(gpu_peaks), 1)
        rows.append(row)
        print({k: row[k] for k in ("image", "nodes", *(f"{s}_ms" for s in STAGES), "peak_rss_mb")})
    median = {"device": label, "image": "median", "size": args.size, "mask_from": rows[0]["mask_from"]}
    for key in rows[0]:
        if key.endswith(("_ms", "_mb")) or key in ("nodes", "edges"):
            median[key] = round(float(np.median([r[key] for r in rows])), 2)
    return rows + [median]


def time_export(args, device: torch.device, label: str) -> list[dict]:
    import onnxruntime as ort

    from angionav.evaluation.speed import compare_fps
    from angionav.segmentation.scarunet import SCARUNet

    torch.manual_seed(0)
    net = _Main(SCARUNet(base_width=args.base_width, depth=args.depth)).eval()
    x = torch.rand(1, 1, args.size, args.size)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        onnx_path = Path(tmp) / "scarunet.onnx"
        torch.onnx.export(
            net, (x,), str(onnx_path), input_names=["image"], output_names=["logits"], opset_version=17, dynamo=False
        )
        providers = [p for p in ("CUDAExecutionProvider", "CPUExecutionProvider") if p in ort.get_available_providers()]
        for dev in dict.fromkeys([torch.device("cpu"), device]):
            eager = _Main(net.net.to(dev)).eval()
            with torch.no_grad():
                traced = torch.jit.trace(eager, x.to(dev))
                ref = eager(x.to(dev)).cpu()
            models = {"eager": eager, "torchscript": traced}
            wanted = "CPUExecutionProvider" if dev.type == "cpu" else "CUDAExecutionProvider"
            if wanted in providers:
                session = ort.InferenceSession(str(onnx_path), providers=[wanted])
                models["onnxruntime"] = lambda t, s=session: s.run(None, {"image": t.detach().cpu().numpy()})[0]
            diffs = {"eager": 0.0}
            with torch.no_grad():
                diffs["torchscript"] = float((traced(x.to(dev)).cpu() - ref).abs().max())
            if "onnxruntime" in models:
                diffs["onnxruntime"] = float(np.abs(models["onnxruntime"](x) - ref.numpy()).max())
            res = compare_fps(
                models,
                (1, 1, args.size, args.size),
                warmup=2,
                repeats=args.export_repeats,
                rounds=args.rounds,
                device=dev,
                reference="eager",
            )
            for name, r in res.items():
                rows.append(
                    {
                        "device": r["device_name"],
                        "runtime": name,
                        "size": args.size,
                        "base_width": args.base_width,
                        "depth": args.depth,
                        "ms": round(r["ms"], 2),
                        "fps": round(r["fps"], 2),
                        "speedup_vs_eager": round(r["ratio"], 3),
                        "max_abs_diff_vs_eager": f"{diffs[name]:.2e}",
                    }
                )
                print(rows[-1])
    return rows


def write_csv(rows: list[dict], path: Path) -> None:
    write_rows(rows, path)
    print(f"wrote {path}")


def main() -> None:
    from angionav.evaluation.speed import device_name
    from angionav.segmentation.inference import resolve_device

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--base-width", type=int, default=16)
    parser.add_argument("--depth", type=int, default=4)
    parser.add_argument("--images", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--export-repeats", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--device", default="auto")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--segmentation-run", default=None)
    parser.add_argument("--suffix", default="", help="appended to the CSV names, e.g. _h100")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    label = device_name(device)
    print(f"device: {label}; load average {os.getloadavg()}")
    write_csv(time_pipeline(args, device, label), OUT / f"pipeline_stages{args.suffix}.csv")
    write_csv(time_export(args, device, label), OUT / f"segmentation_export{args.suffix}.csv")


if __name__ == "__main__":
    main()
