"""Phantom statistics for ``data/README.md``: crossings per image, routes through crossings, realism vs ARCADE.

    python -m angionav.data.phantom.stats --num 200 --arcade ../shared/data/arcade --out experiments/results

writes ``phantom_crossings.csv`` (one row per image) and ``phantom_realism.csv`` (phantom vs ARCADE val).
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from angionav.data.phantom.config import PhantomConfig, as_config
from angionav.data.phantom.generate import generate_phantom
from angionav.data.phantom.realism import summarise, yolo_polygon_mask


def crossing_sites(crossings_rc: np.ndarray, radius_px: float = 12.0) -> int:
    """Number of distinct crossing places: crossings (N, 2) px closer than ``radius_px`` count once
    (three vessels overlapping at one place give three pairwise crossings but one site)."""
    if len(crossings_rc) == 0:
        return 0
    pairs = cKDTree(crossings_rc).query_pairs(radius_px, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(crossings_rc),) * 2)
    return int(connected_components(graph, directed=False)[0])


def crossing_rows(seeds: Iterable[int], config: PhantomConfig | Mapping[str, Any] | None = None) -> list[dict]:
    """One dict per image: tree, C-arm angles, crossings, routes and routes that pass a crossing."""
    cfg = as_config(config)
    rows = []
    for seed in seeds:
        s = generate_phantom(seed, cfg)
        rows.append(
            {
                "seed": seed,
                "tree": s.geometry["tree"],
                "primary_deg": round(s.geometry["primary_deg"], 1),
                "secondary_deg": round(s.geometry["secondary_deg"], 1),
                "vessels": len(s.vessels),
                "bifurcations": len(s.bifurcations),
                "crossings": len(s.crossings),
                "crossing_sites": crossing_sites(np.array([c.rc for c in s.crossings]).reshape(-1, 2)),
                "routes": len(s.routes),
                "routes_through_crossing": sum(bool(r.crossings) for r in s.routes),
                "median_depth_separation_mm": float(np.median([c.depth_separation_mm for c in s.crossings]))
                if s.crossings
                else float("nan"),
                "vessel_fraction": float(s.mask.mean()),
            }
        )
    return rows


def crossing_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Mean / median crossings per image, share of images with one or more, share of routes through one."""
    crossings = np.array([r["crossings"] for r in rows])
    out = {
        "images": len(rows),
        "crossings_mean": float(crossings.mean()),
        "crossings_median": float(np.median(crossings)),
        "images_with_crossing": float((crossings > 0).mean()),
        "crossing_sites_mean": float(np.mean([r["crossing_sites"] for r in rows])),
        "routes_through_crossing": float(
            sum(r["routes_through_crossing"] for r in rows) / max(sum(r["routes"] for r in rows), 1)
        ),
    }
    for tree in ("left", "right"):
        sub = [r for r in rows if r["tree"] == tree]
        if sub:
            out[f"{tree}_images"] = len(sub)
            out[f"{tree}_crossings_mean"] = float(np.mean([r["crossings"] for r in sub]))
            out[f"{tree}_routes_through_crossing"] = float(
                sum(r["routes_through_crossing"] for r in sub) / max(sum(r["routes"] for r in sub), 1)
            )
    return out


def arcade_pairs(
    root: str | Path, split: str = "val", limit: int | None = None
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """ARCADE SYNTAX (image float32 [0, 1], union-of-polygon mask) pairs, one at a time; none if absent."""
    folder = Path(root) / "syntax" / split
    paths = sorted((folder / "images").glob("*.png"), key=lambda p: int(p.stem)) if folder.exists() else []
    for path in paths[:limit]:
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        label = folder / "labels" / f"{path.stem}.txt"
        if image is not None and label.exists():
            yield image.astype(np.float32) / 255.0, yolo_polygon_mask(label, image.shape)


def phantom_pairs(
    seeds: Iterable[int], config: PhantomConfig | Mapping[str, Any] | None = None
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(image, mask) of phantoms with the given seeds, one at a time."""
    cfg = as_config(config)
    for seed in seeds:
        sample = generate_phantom(seed, cfg)
        yield sample.image, sample.mask


def realism_rows(
    num: int, arcade_root: str | Path | None, config: PhantomConfig | None = None, arcade_limit: int | None = None
) -> list[dict]:
    """Vessel fraction, width percentiles and contrast for ``num`` phantoms and (if found) ARCADE val."""
    cfg = as_config(config)
    rows = [{"source": f"phantom (difficulty {cfg.difficulty:g})", **summarise(phantom_pairs(range(num), cfg))}]
    if arcade_root is not None and (Path(arcade_root) / "syntax" / "val").exists():
        rows.append({"source": "ARCADE syntax val", **summarise(arcade_pairs(arcade_root, "val", arcade_limit))})
    return rows


def _write(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def main(argv: Sequence[str] | None = None) -> int:
    """Compute both tables, write CSVs, print the summaries."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num", type=int, default=200)
    parser.add_argument("--arcade", default=None, help="ARCADE root (with syntax/val); omitted: phantom only")
    parser.add_argument("--out", type=Path, default=Path("experiments/results"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = crossing_rows(range(args.num))
    _write(rows, args.out / "phantom_crossings.csv")
    print(crossing_summary(rows))
    realism = realism_rows(args.num, args.arcade)
    _write(realism, args.out / "phantom_realism.csv")
    for row in realism:
        print(row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
