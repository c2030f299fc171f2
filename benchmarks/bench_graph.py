"""Milliseconds per 512x512 mask: our full geometric graph vs skan's Skeleton + summarize; patch embeddings.

    python benchmarks/bench_graph.py [--masks 12] [--repeats 5] [--patch-images 2]

Writes experiments/benchmarks/graph_build.csv (one row per mask, timings side by side, interleaved in one
run so both sides see the same machine load) and experiments/benchmarks/graph_patches.csv (ResNet-18 vs a
SCAR-UNet encoder as the patch encoder, per image). Masks: ARCADE val (../shared/data/arcade) when present,
and phantom masks always.

Columns of graph_build.csv: ``ours_full_ms`` build_vessel_graph (closing, skeleton, spur pruning, graph,
all features and groups); ``skan_full_ms`` closing + skimage ``skeletonize`` + skan.Skeleton + skan.summarize
(what a skan user runs); ``ratio_full`` = ours / skan. ``ours_skeleton_ms`` our closing + skeleton step
(thinning on the mask's bounding box, the same skeleton) and ``skimage_skeleton_ms`` closing + full-image
skeletonize; ``ratio_graph`` compares what follows the skeleton: (ours_full - ours_skeleton) /
(skan_full - skimage_skeleton).
"""

from __future__ import annotations

import argparse
import os
import warnings
from pathlib import Path

import numpy as np
import torch
from _timing import timed as _timed
from _timing import write_rows

from angionav.graph import build_vessel_graph
from angionav.graph.skeleton import close_mask, skeleton_of

ROOT = Path(__file__).resolve().parents[1]
ARCADE = ROOT / ".." / "shared" / "data" / "arcade"
OUT = ROOT / "experiments" / "benchmarks"


def masks(n_arcade: int, n_phantom: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, mask, image) of ARCADE val images (if present) and phantom images, all 512x512."""
    out = []
    if (ARCADE / "syntax" / "val").is_dir():
        from angionav.data.arcade import list_arcade_names, load_arcade_sample

        for name in sorted(list_arcade_names(ARCADE, "val"), key=lambda s: (len(s), s))[:n_arcade]:
            s = load_arcade_sample(ARCADE, "val", name)
            out.append((f"arcade_val_{name}", s.mask, s.image))
    from angionav.data.phantom.generate import generate_phantom

    for seed in range(100_000, 100_000 + n_phantom):
        s = generate_phantom(seed)
        out.append((f"phantom_{seed}", s.mask, s.image))
    return out


def timed(fn, *args) -> float:
    """Wall milliseconds of one call (the shared helper in _timing.py)."""
    return _timed(fn, *args).wall_ms


def skimage_skeleton(mask: np.ndarray) -> np.ndarray:
    from skimage.morphology import skeletonize

    return skeletonize(close_mask(mask, 1))


def skan_summary(mask: np.ndarray) -> None:
    import skan

    skan.summarize(skan.Skeleton(skimage_skeleton(mask)), separator="_")


def bench_build(items, repeats: int) -> list[dict]:
    import skan

    skan.summarize(skan.Skeleton(np.eye(8, dtype=bool)), separator="_")  # numba compilation, not timed
    rows = []
    for name, mask, _ in items:
        keys = ("ours_skeleton_ms", "skimage_skeleton_ms", "ours_full_ms", "skan_full_ms", "ours_peeled_ms")
        t = {k: [] for k in keys}
        for _ in range(repeats):  # interleaved: all five see the same load
            t["ours_skeleton_ms"].append(timed(lambda m: skeleton_of(close_mask(m, 1)), mask))
            t["skimage_skeleton_ms"].append(timed(skimage_skeleton, mask))
            t["ours_full_ms"].append(timed(build_vessel_graph, mask))
            t["skan_full_ms"].append(timed(skan_summary, mask))
            t["ours_peeled_ms"].append(timed(lambda m: build_vessel_graph(m, skeleton_peel_px=1.0), mask))
        med = {k: round(float(np.median(v)), 2) for k, v in t.items()}
        g = build_vessel_graph(mask)
        rows.append(
            {
                "mask": name,
                "skeleton_px": int(g.skeleton.sum()),
                "nodes": g.num_nodes,
                "edges": g.num_edges,
                **med,
                **ratios(med),
            }
        )
        print(rows[-1])
    return rows


def ratios(ms: dict) -> dict:
    graph = (ms["ours_full_ms"] - ms["ours_skeleton_ms"]) / max(ms["skan_full_ms"] - ms["skimage_skeleton_ms"], 1e-6)
    return {
        "ratio_full": round(ms["ours_full_ms"] / ms["skan_full_ms"], 3),
        "ratio_graph": round(graph, 3),
        "ratio_peel": round(ms["ours_peeled_ms"] / ms["ours_full_ms"], 3),
    }


def bench_patches(items, repeats: int) -> list[dict]:
    from angionav.graph.patches import PatchEmbedder
    from angionav.segmentation.scarunet import SCARUNet

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # random init is the point here: speed, not features
        resnet = PatchEmbedder("resnet18")
    seg = PatchEmbedder("segmentation", segmentation_encoder=SCARUNet().eval())
    rows = []
    for name, mask, image in items:
        g = build_vessel_graph(mask, image=image)
        for label, emb in (("resnet18", resnet), ("scarunet_encoder", seg)):
            emb.embed(image, g.node_rc[:2])  # warm-up
            t = float(np.median([timed(emb.embed, image, g.node_rc) for _ in range(repeats)]))
            rows.append(
                {
                    "image": name,
                    "encoder": label,
                    "nodes": g.num_nodes,
                    "dim": emb.feature_dim,
                    "ms_per_image": round(t, 1),
                    "ms_per_node": round(t / max(g.num_nodes, 1), 2),
                }
            )
            print(rows[-1])
    return rows


def write(rows: list[dict], path: Path) -> None:
    write_rows(rows, path)
    print(f"wrote {path.relative_to(ROOT)}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--masks", type=int, default=12, help="ARCADE val masks (plus a third as many phantoms)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--patch-images", type=int, default=2)
    p.add_argument("--patch-repeats", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    items = masks(args.masks, max(1, args.masks // 3))
    rows = bench_build(items, args.repeats)
    keys = ("ours_skeleton_ms", "skimage_skeleton_ms", "ours_full_ms", "skan_full_ms", "ours_peeled_ms")
    mean = {k: round(float(np.mean([r[k] for r in rows])), 2) for k in keys}
    rows.append({"mask": "MEAN", "skeleton_px": "", "nodes": "", "edges": "", **mean, **ratios(mean)})
    print(rows[-1])
    write(rows, OUT / "graph_build.csv")
    if args.patch_images > 0:
        write(bench_patches(items[: args.patch_images], args.patch_repeats), OUT / "graph_patches.csv")


if __name__ == "__main__":
    main()
