"""Phantom ground truth on disk: JSON per image, 8-bit PNGs, and a dataset writer.

Layout written by :func:`write_phantom_dataset`::

    <out>/index.json            config, seeds and per-sample summary
    <out>/images/<name>.png     8-bit angiogram (vessels dark)
    <out>/masks/<name>.png      8-bit mask, 0 / 255
    <out>/vessel_ids/<name>.png 16-bit vessel-id map, stored as id + 1 (0 = background)
    <out>/gt/<name>.json        everything else in PhantomSample, arrays as nested lists
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from angionav.data.phantom.config import PhantomConfig, as_config
from angionav.data.phantom.generate import generate_phantom
from angionav.data.phantom.types import Bifurcation, Crossing, PhantomSample, TrueRoute, Vessel

FORMAT_VERSION = 1
_VESSEL_ARRAYS = ("points_3d", "radius_mm", "points_rc", "radius_px", "depth_mm")


def _round(a: np.ndarray) -> list:
    return np.round(np.asarray(a, dtype=np.float64), 4).tolist()


def sample_to_dict(sample: PhantomSample, name: str = "") -> dict[str, Any]:
    """JSON-ready dict of a sample's ground truth, without image, mask and vessel-id map."""
    return {
        "format_version": FORMAT_VERSION,
        "name": name,
        "shape": list(sample.image.shape) if sample.image.size else list(sample.vessel_id.shape),
        "spacing": [float(s) for s in sample.spacing],
        "geometry": sample.geometry,
        "vessels": [
            {
                "id": v.id,
                "name": v.name,
                "parent": v.parent,
                "branch_index": v.branch_index,
                **{k: _round(getattr(v, k)) for k in _VESSEL_ARRAYS},
            }
            for v in sample.vessels
        ],
        "bifurcations": [{"rc": _round(b.rc), "parent": b.parent, "child": b.child} for b in sample.bifurcations],
        "crossings": [
            {**{k: val for k, val in asdict(c).items() if k != "rc"}, "rc": _round(c.rc)} for c in sample.crossings
        ],
        "routes": [
            {
                "target": r.target,
                "vessels": list(r.vessels),
                "path_rc": _round(r.path_rc),
                "crossings": list(r.crossings),
            }
            for r in sample.routes
        ],
    }


def sample_from_dict(
    data: Mapping[str, Any],
    image: np.ndarray | None = None,
    mask: np.ndarray | None = None,
    vessel_id: np.ndarray | None = None,
) -> PhantomSample:
    """Inverse of :func:`sample_to_dict`; missing pixel arrays become empty (0, 0) arrays."""
    vessels = [
        Vessel(
            id=v["id"],
            name=v["name"],
            parent=v["parent"],
            branch_index=v["branch_index"],
            **{k: np.asarray(v[k], dtype=np.float64) for k in _VESSEL_ARRAYS},
        )
        for v in data["vessels"]
    ]
    for v in vessels:
        v.points_3d = v.points_3d.reshape(-1, 3)
        v.points_rc = v.points_rc.reshape(-1, 2)
    empty = np.zeros((0, 0))
    return PhantomSample(
        image=empty.astype(np.float32) if image is None else image,
        mask=empty.astype(bool) if mask is None else mask,
        vessel_id=empty.astype(np.int16) if vessel_id is None else vessel_id,
        vessels=vessels,
        bifurcations=[
            Bifurcation(rc=np.asarray(b["rc"]), parent=b["parent"], child=b["child"]) for b in data["bifurcations"]
        ],
        crossings=[Crossing(**{**c, "rc": np.asarray(c["rc"])}) for c in data["crossings"]],
        routes=[
            TrueRoute(
                target=r["target"],
                vessels=list(r["vessels"]),
                path_rc=np.asarray(r["path_rc"], dtype=np.float64).reshape(-1, 2),
                crossings=list(r["crossings"]),
            )
            for r in data["routes"]
        ],
        spacing=tuple(data["spacing"]),
        geometry=dict(data["geometry"]),
    )


def write_sample(sample: PhantomSample, out_dir: str | Path, name: str) -> None:
    """Write one sample's PNGs and ground-truth JSON under ``out_dir`` (layout in the module docstring)."""
    out = Path(out_dir)
    for sub in ("images", "masks", "vessel_ids", "gt"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out / "images" / f"{name}.png"), np.rint(np.clip(sample.image, 0, 1) * 255).astype(np.uint8))
    cv2.imwrite(str(out / "masks" / f"{name}.png"), sample.mask.astype(np.uint8) * 255)
    cv2.imwrite(str(out / "vessel_ids" / f"{name}.png"), (sample.vessel_id.astype(np.int32) + 1).astype(np.uint16))
    (out / "gt" / f"{name}.json").write_text(json.dumps(sample_to_dict(sample, name)))


def write_phantom_dataset(
    out_dir: str | Path, num_samples: int, seed: int = 0, config: PhantomConfig | Mapping[str, Any] | None = None
) -> Path:
    """Generate ``num_samples`` phantoms with seeds seed .. seed + num_samples - 1 and write them to disk.

    Returns the dataset root (``out_dir``); sample i is named ``phantom_{seed + i}``.
    """
    cfg = as_config(config)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    entries = []
    for i in range(num_samples):
        name = f"phantom_{seed + i}"
        sample = generate_phantom(seed + i, cfg)
        write_sample(sample, out, name)
        entries.append(
            {
                "name": name,
                "seed": seed + i,
                "tree": sample.geometry["tree"],
                "image": f"images/{name}.png",
                "mask": f"masks/{name}.png",
                "vessel_ids": f"vessel_ids/{name}.png",
                "gt": f"gt/{name}.json",
                "num_crossings": len(sample.crossings),
                "num_bifurcations": len(sample.bifurcations),
            }
        )
    index = {
        "format_version": FORMAT_VERSION,
        "num_samples": num_samples,
        "seed": seed,
        "config": asdict(cfg),
        "samples": entries,
    }
    (out / "index.json").write_text(json.dumps(index, indent=1))
    return out


def load_phantom_ground_truth(json_path: str | Path) -> PhantomSample:
    """Read ``gt/<name>.json`` back; image, mask and vessel ids come from the PNGs beside ``gt/`` if present."""
    path = Path(json_path)
    data = json.loads(path.read_text())
    root, name = path.parent.parent, data.get("name") or path.stem
    image = cv2.imread(str(root / "images" / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
    mask = cv2.imread(str(root / "masks" / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
    ids = cv2.imread(str(root / "vessel_ids" / f"{name}.png"), cv2.IMREAD_UNCHANGED)
    return sample_from_dict(
        data,
        image=None if image is None else image.astype(np.float32) / 255.0,
        mask=None if mask is None else mask > 127,
        vessel_id=None if ids is None else (ids.astype(np.int32) - 1).astype(np.int16),
    )
