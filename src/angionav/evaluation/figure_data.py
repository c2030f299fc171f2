"""What the figure notebooks read: small bundles under ``experiments/figure_data/``, written from runs and cases.

Each bundle is one ``.npz``: equal-shape arrays plus a JSON ``meta`` string for what varies in length (graph edges,
routes). The notebooks in ``notebooks/`` only call :func:`load_bundle`; nothing there trains or plans.

- ``segmentation_<dataset>.npz`` (:func:`segmentation_bundle`): the first images of a split (or phantom images),
  their masks and every run's predicted mask, with per-image Dice: the qualitative comparison.
- ``graphs_<dataset>.npz`` (:func:`graph_bundle`): ground-truth-mask vessel graphs with node types from the
  phantom's 3D truth or ARCADE's SYNTAX labels (true bifurcations vs projection-induced crossings).
- ``routes_<dataset>.npz`` (:func:`route_bundle`): apparent-crossing cases with every planner's route, the true
  route and both Table III outcomes per planner (the paper's Fig. 3(a)).

Bundles hold image pixels, so they stay out of version control (ARCADE images may not be redistributed).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from angionav.data.phantom.config import PHANTOM_SEED_START

log = logging.getLogger(__name__)

KINDS = ("segmentation", "graphs", "routes")


def save_bundle(path: str | Path, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> Path:
    """Write ``arrays`` and the JSON-serialisable ``meta`` to one compressed ``.npz``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, meta=np.array(json.dumps(meta)), **arrays)
    return path


def load_bundle(path: str | Path) -> dict[str, Any]:
    """The arrays of a bundle and its decoded ``meta`` (a dict under the key ``meta``)."""
    with np.load(Path(path), allow_pickle=False) as data:
        out = {k: data[k] for k in data.files if k != "meta"}
        out["meta"] = json.loads(str(data["meta"]))
    return out


def _rc_list(a: np.ndarray | None) -> list | None:
    return None if a is None else np.round(np.asarray(a, dtype=np.float64), 2).tolist()


def _run_label(cfg) -> str:
    from angionav.evaluation.segmentation_eval import MODEL_LABELS, _ablation_text

    label = MODEL_LABELS.get(str(cfg.get("model_name")), str(cfg.get("model_name")))
    ablated = _ablation_text(cfg)
    return f"{label} w/o {ablated}" if ablated else label


def _phantom_images(n_images: int, size: int, first_seed: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
    from angionav.data.phantom import PhantomConfig, generate_phantom

    samples = [generate_phantom(first_seed + k, PhantomConfig(size=size)) for k in range(n_images)]
    return (
        np.stack([s.image for s in samples]).astype(np.float32),
        np.stack([s.mask for s in samples]),
        [f"phantom:{first_seed + k}" for k in range(n_images)],
    )


def load_segmentation_runs(run_dirs: str | Path | Sequence[str | Path], checkpoint: str = "best") -> list[tuple]:
    """(run directory, config, module) of every run that has its ``checkpoint`` (runs without it yet, e.g. still
    training, are left out with a warning): load once, pass to several :func:`segmentation_bundle` calls."""
    from angionav.runs import RunError, checkpoint_path, find_runs, load_run

    runs = []
    for run in find_runs(run_dirs):
        try:
            checkpoint_path(run, checkpoint)
            runs.append(run)
        except RunError as err:
            log.warning("left out of the segmentation figure: %s", err)
    if not runs:
        raise RunError(f"no run of {run_dirs} has its {checkpoint} checkpoint")
    return [(run, *load_run(run, checkpoint)) for run in runs]


def segmentation_bundle(
    run_dirs: str | Path | Sequence[str | Path] | Sequence[tuple],
    n_images: int = 4,
    images: str = "split",
    split: str = "val",
    checkpoint: str = "best",
    device: str = "cpu",
    phantom_first_seed: int = PHANTOM_SEED_START["test"],
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Every run's prediction on the same ``n_images`` images.

    Args:
        run_dirs: segmentation run directories, globs or sweeps (``angionav.runs.find_runs``), or what
            :func:`load_segmentation_runs` returned for them.
        images: "split" (the first images of the first run's ``split``, as ``evaluate.py`` reads them) or
            "phantom" (phantom test seeds from ``phantom_first_seed``, rendered at the first run's input size).
    Returns:
        (arrays, meta): ``image`` (N, H, W) float32, ``mask`` (N, H, W) bool, ``pred`` (M, N, H, W) bool and
        ``dice`` (M, N) per image; meta holds the run labels and directories, image names and the source.
    """
    import torch

    from angionav.evaluation import metrics as M
    from angionav.evaluation.segmentation_eval import split_loader

    given = list(run_dirs) if isinstance(run_dirs, (list, tuple)) else [run_dirs]
    if given and all(isinstance(r, tuple) for r in given):
        runs, loaded = [r for r, _, _ in given], [(cfg, module) for _, cfg, module in given]
    else:
        found = load_segmentation_runs(run_dirs, checkpoint)
        runs, loaded = [r for r, _, _ in found], [(cfg, module) for _, cfg, module in found]
    first_cfg = loaded[0][0]
    if images == "split":
        loader, actual, data_cfg = split_loader(first_cfg, split)
        batches, names = [], []
        for batch in loader:
            batches.append((batch["image"].numpy()[:, 0], batch["mask"].numpy()[:, 0] > 0.5))
            if sum(len(b[0]) for b in batches) >= n_images:
                break
        image = np.concatenate([b[0] for b in batches])[:n_images].astype(np.float32)
        mask = np.concatenate([b[1] for b in batches])[:n_images]
        names = [f"{data_cfg.get('source', 'data')}:{actual}:{k}" for k in range(len(image))]
        dataset = str(data_cfg.get("source", "data"))
    elif images == "phantom":
        image, mask, names = _phantom_images(n_images, int(first_cfg.scale.image_size), phantom_first_seed)
        dataset = "phantom"
    else:
        raise ValueError(f"images must be 'split' or 'phantom', got '{images}'")
    preds, dice = [], []
    with torch.no_grad():
        for cfg, module in loaded:
            module.to(device).eval()
            size = int(cfg.scale.image_size)
            if size != image.shape[-1]:
                raise ValueError(f"run {cfg.get('run_name')} takes {size} px images, the others {image.shape[-1]}")
            probs = module.predict_probs(torch.from_numpy(image[:, None]).to(device)).cpu().numpy()[:, 0]
            pred = probs > float(getattr(module, "threshold", 0.5))
            preds.append(pred)
            dice.append([M.dice_from_counts(*M.confusion_counts(p, g)) for p, g in zip(pred, mask)])
    meta = dict(
        kind="segmentation",
        dataset=dataset,
        images=images,
        split=split,
        checkpoint=checkpoint,
        names=names,
        labels=[_run_label(cfg) for cfg, _ in loaded],
        runs=[str(r) for r in runs],
    )
    return dict(image=image, mask=mask, pred=np.stack(preds), dice=np.asarray(dice, np.float64)), meta


def _graph_record(graph, labels) -> dict[str, Any]:
    return dict(
        node_rc=graph.node_rc.tolist(),
        node_type=labels.node_type.tolist(),
        edges=graph.edges.tolist(),
        edge_vessel=labels.edge_vessel.tolist(),
        edge_valid=labels.edge_valid.tolist(),
        edge_paths=[p.tolist() for p in graph.edge_paths],
    )


def graph_bundle(
    dataset: str,
    n_images: int = 3,
    arcade_root: str | Path | None = None,
    phantom_first_seed: int = PHANTOM_SEED_START["test"],
    phantom_size: int = 512,
    graph_kwargs: Mapping[str, Any] | None = None,
    scan_images: int | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Vessel graphs of ground-truth masks with their node types (0 endpoint, 1 bifurcation, 2 crossing, 3 other).

    Phantom images also carry the true crossing and bifurcation points of the 3D model; ARCADE's types come
    from the SYNTAX segments (``graph.labels.label_arcade``). Images are ARCADE val in file order or phantom test
    seeds from ``phantom_first_seed``: the first ``n_images``, or, with ``scan_images``, the ``n_images`` of the
    first ``scan_images`` with the most crossing nodes (earlier images first among equals).
    """
    from angionav.graph import build_vessel_graph

    graph_kwargs = dict(graph_kwargs or {})
    images, masks, records, names = [], [], [], []
    if dataset == "phantom":
        from angionav.data.phantom import PhantomConfig, generate_phantom
        from angionav.graph.labels import label_phantom

        for k in range(max(n_images, scan_images or 0)):
            sample = generate_phantom(phantom_first_seed + k, PhantomConfig(size=phantom_size))
            graph = build_vessel_graph(sample.mask, image=sample.image, **graph_kwargs)
            record = _graph_record(graph, label_phantom(graph, sample))
            record.update(
                true_crossings=[_rc_list(c.rc) for c in sample.crossings],
                true_bifurcations=[_rc_list(b.rc) for b in sample.bifurcations],
            )
            images.append(sample.image), masks.append(sample.mask), records.append(record)
            names.append(f"phantom:{phantom_first_seed + k}")
    elif dataset == "arcade":
        from angionav.data.arcade import SYNTAX_NAMES, SYNTAX_PARENT, list_arcade_names, load_arcade_sample
        from angionav.graph.labels import label_arcade

        if arcade_root is None or not Path(arcade_root).exists():
            raise FileNotFoundError(f"ARCADE not found at {arcade_root}")
        for name in list_arcade_names(arcade_root, "val")[: max(n_images, scan_images or 0)]:
            sample = load_arcade_sample(arcade_root, "val", name)
            graph = build_vessel_graph(sample.mask, image=sample.image, **graph_kwargs)
            labels = label_arcade(graph, sample.segment_map.astype(np.int64), SYNTAX_NAMES, SYNTAX_PARENT)
            records.append(dict(_graph_record(graph, labels), true_crossings=None, true_bifurcations=None))
            images.append(sample.image), masks.append(sample.mask), names.append(f"arcade:val/{name}")
    else:
        raise ValueError(f"dataset must be 'phantom' or 'arcade', got '{dataset}'")
    crossings = [sum(t == 2 for t in r["node_type"]) for r in records]
    keep = (
        sorted(sorted(range(len(records)), key=lambda k: -crossings[k])[:n_images])
        if scan_images
        else list(range(n_images))
    )
    images, masks = [images[k] for k in keep], [masks[k] for k in keep]
    meta = dict(
        kind="graphs",
        dataset=dataset,
        names=[names[k] for k in keep],
        graphs=[records[k] for k in keep],
        graph_kwargs=graph_kwargs,
        scanned=len(records),
        select="most crossing nodes" if scan_images else "first",
    )
    return dict(image=np.stack(images).astype(np.float32), mask=np.stack(masks)), meta


def _disagree(outcomes: Sequence[Mapping[str, Any]]) -> bool:
    return len({(o["disambiguation"], o["arrival"]) for o in outcomes}) > 1


def route_bundle(
    cases_file: str | Path,
    planners: Sequence[str],
    reasoning_run: str | Path | None = None,
    n_cases: int = 4,
    scan_cases: int | None = 60,
    select: str = "disagree",
    arcade_root: str | Path | None = None,
    planner_options: Mapping[str, dict] | None = None,
    dataset: str | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Every planner's route on apparent-crossing cases, scored as in Table III (ground-truth masks).

    Args:
        cases_file: JSON Lines cases (``planning.cases``).
        planners: names from ``planning.PLANNERS``; the ``gat*`` ones need ``reasoning_run``.
        n_cases: cases kept in the bundle.
        scan_cases: only the first this many crossing cases are planned (None: all).
        select: "disagree" keeps the first ``n_cases`` scanned cases whose planners' outcomes differ, then fills
            up with the first others; "first" keeps the first ``n_cases``. The rule is stored in the meta.
    Returns:
        (arrays, meta): ``image`` and ``mask`` (C, H, W) of the kept cases; meta has per case the source, target,
        true route, apparent crossings, and per planner its route and outcomes.
    """
    from angionav.evaluation.table3 import Variant, run_cases
    from angionav.planning.cases import load_inputs, read_cases

    if select not in ("disagree", "first"):
        raise ValueError(f"select must be 'disagree' or 'first', got '{select}'")
    cases = [c for c in read_cases(cases_file) if c.is_crossing_case][: scan_cases or None]
    if not cases:
        raise ValueError(f"{cases_file} has no apparent-crossing case")
    reasoner = None
    if any(p.startswith("gat") for p in planners):
        from angionav.reasoning.loading import Reasoner

        reasoner = Reasoner.from_run(reasoning_run)
    _, per_case = run_cases(
        cases,
        Variant("", list(planners), True, None, dict(planner_options or {}), reasoner),
        None,
        "ground_truth",
        Path(cases_file).parent,
        arcade_root,
        dataset,
        keep_paths=True,
    )
    by_case: dict[str, list[dict]] = {}
    for row in per_case:
        by_case.setdefault(row["case"], []).append(row)
    order = [c for c in cases if select == "first" or _disagree(by_case[c.id])]
    order += [c for c in cases if c not in order]
    kept = order[:n_cases]
    images, masks, records = [], [], []
    for case in kept:
        inputs = load_inputs(case, Path(cases_file).parent, arcade_root)
        images.append(inputs.image.astype(np.float32)), masks.append(np.asarray(inputs.mask, bool))
        records.append(
            dict(
                id=case.id,
                image=case.image,
                source=_rc_list(case.source_rc),
                target=_rc_list(case.target_rc),
                true_route=_rc_list(case.true_route_rc),
                crossings=[
                    dict(rc=_rc_list(c.rc), radius=float(c.radius_px), on_route=bool(c.on_route))
                    for c in case.crossings
                ],
                disagree=_disagree(by_case[case.id]),
                planners={
                    r["planner"]: dict(
                        route=_rc_list(r["path"]),
                        disambiguation=bool(r["disambiguation"]),
                        arrival=bool(r["arrival"]),
                        error=r["error"],
                    )
                    for r in by_case[case.id]
                },
            )
        )
    shapes = {im.shape for im in images}
    if len(shapes) > 1:
        raise ValueError(f"cases of {cases_file} have different image shapes {sorted(shapes)}")
    totals = {
        p: dict(
            cases=len(cases),
            disambiguation=sum(r["disambiguation"] for r in per_case if r["planner"] == p),
            arrival=sum(r["arrival"] for r in per_case if r["planner"] == p),
        )
        for p in planners
    }
    meta = dict(
        kind="routes",
        dataset=dataset or cases[0].dataset,
        cases_file=str(cases_file),
        select=select,
        scanned=len(cases),
        planners=list(planners),
        reasoning_run=str(reasoning_run or ""),
        cases=records,
        scanned_totals=totals,
    )
    return dict(image=np.stack(images), mask=np.stack(masks)), meta


def write_figure_data(cfg: Mapping[str, Any]) -> list[Path]:
    """Write the bundles ``cfg`` asks for (see ``conf/figures.yaml``); returns the written paths.

    A dataset that is absent (no ARCADE copy) or a run that is missing is skipped with a warning, so the
    notebooks draw what exists.
    """
    from angionav.errors import AngionavError
    from angionav.evaluation.table3 import planner_options

    out_dir = Path(cfg["out_dir"])
    written: list[Path] = []
    arcade_root = cfg.get("arcade_root")
    seg = cfg.get("segmentation") or {}
    if seg.get("enabled", True) and seg.get("images"):
        try:  # every checkpoint loaded once for all image sources
            seg_runs = load_segmentation_runs(seg["runs"], str(seg.get("checkpoint", "best")))
        except (AngionavError, FileNotFoundError) as err:
            log.warning("segmentation figure data skipped: %s", err)
            seg_runs = []
        for dataset, images in (seg["images"] if seg_runs else {}).items():
            try:
                arrays, meta = segmentation_bundle(
                    seg_runs,
                    int(seg.get("n_images", 4)),
                    images=images,
                    checkpoint=str(seg.get("checkpoint", "best")),
                    device=str(cfg.get("device", "cpu")),
                )
            except (AngionavError, FileNotFoundError) as err:
                log.warning("segmentation figure data for %s skipped: %s", dataset, err)
                continue
            written.append(save_bundle(out_dir / f"segmentation_{dataset}.npz", arrays, meta))
    graphs = cfg.get("graphs") or {}
    if graphs.get("enabled", True):
        for dataset in graphs.get("datasets") or ():
            try:
                arrays, meta = graph_bundle(
                    dataset,
                    int(graphs.get("n_images", 3)),
                    arcade_root=arcade_root,
                    phantom_size=int(graphs.get("phantom_size", 512)),
                    graph_kwargs=graphs.get("graph_kwargs") or {},
                    scan_images=graphs.get("scan_images"),
                )
            except (AngionavError, FileNotFoundError) as err:
                log.warning("graph figure data for %s skipped: %s", dataset, err)
                continue
            written.append(save_bundle(out_dir / f"graphs_{dataset}.npz", arrays, meta))
    routes = cfg.get("routes") or {}
    if routes.get("enabled", True):
        options = planner_options(routes.get("planner_conf") or "", routes["planners"])
        for dataset, cases_file in (routes.get("cases") or {}).items():
            if not Path(cases_file).is_file():
                log.warning("route figure data for %s skipped: no case file %s", dataset, cases_file)
                continue
            try:
                arrays, meta = route_bundle(
                    cases_file,
                    routes["planners"],
                    routes.get("reasoning_run"),
                    int(routes.get("n_cases", 4)),
                    routes.get("scan_cases"),
                    str(routes.get("select", "disagree")),
                    arcade_root,
                    options,
                    dataset,
                )
            except (AngionavError, FileNotFoundError, ValueError) as err:
                log.warning("route figure data for %s skipped: %s", dataset, err)
                continue
            written.append(save_bundle(out_dir / f"routes_{dataset}.npz", arrays, meta))
    return written
