"""The main job: the whole pipeline on the built-in phantom, end to end, in a few minutes on 2 CPU cores.

``python -m angionav.demo`` or ``angionav-demo`` (from any folder; run folders are made under the current one):

1. takes the shipped phantom segmenter ``models/phantom_scarunet`` (a SCAR-UNet trained on phantom images with
   the settings below, no training needed) and a GAT trained on phantom vessel graphs: the shipped one when
   ``models/phantom_gat`` exists, else trained under ``runs/demo/`` with ``angionav.train.run`` on first use.
   ``--train`` trains both demo models instead (into ``runs/demo/``); a model whose run directory holds a
   checkpoint made from the same settings is reused, so later runs start at step 2;
2. plans routes for a few held-out phantom cases (test seeds, never trained on) from the images alone:
   segmentation -> vessel graph -> GAT scores -> ``gat_transitions`` planner, and the ``dijkstra``
   shortest path beside it for comparison;
3. prints one line per case (length, junctions, uncertain crossings, target arrival and disambiguation
   against the phantom's 3D truth) and where the overlay pictures and JSON records are.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import shutil
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import torch

import angionav
from angionav.data.datamodule import PHANTOM_SEED_OFFSETS, SegmentationDataModule
from angionav.data.phantom import PhantomSegmentationDataset, generate_phantom
from angionav.data.phantom.config import PHANTOM_SEED_START
from angionav.data.transforms import build_augmentation
from angionav.errors import AngionavError
from angionav.runs import in_checkout

SIZE = 128
"""Phantom and model-grid side in pixels: small enough to train on 2 CPU cores in minutes."""
PHANTOM = {"size": SIZE, "difficulty": 0.2}
SEGMENTATION = [
    "task=segmentation",
    "data=phantom",
    "data._target_=angionav.demo.GeneratedOnceDataModule",
    f"data.image_size={SIZE}",
    "++data.phantom.difficulty=0.2",
    "model=scarunet",
    "model.base_width=8",
    "model.depth=3",
    "data.batch_size=4",
    "data.num_samples.train=48",
    "data.num_samples.val=8",
    "trainer.max_epochs=60",
    "+trainer.max_time=00:00:03:00",
    "optimizer.lr=3e-3",
    "logger=csv",
    "trainer.log_every_n_steps=5",
    "trainer.enable_progress_bar=false",
]
REASONING = [
    "task=graph",
    f"++data.phantom.size={SIZE}",
    "++data.phantom.difficulty=0.2",
    "features=no_patches",
    "data.num_samples.train=96",
    "data.num_samples.val=16",
    "trainer.max_epochs=40",
    "+trainer.max_time=00:00:01:00",
    "optimizer.lr=3e-3",
    "logger=csv",
    "trainer.log_every_n_steps=5",
    "trainer.enable_progress_bar=false",
]
"""Compact training settings (Hydra overrides of conf/train.yaml). The GAT uses geometry features only:
without local ResNet-18 weights the patch encoder would be random (see graph.patches)."""
TEST_SEED = PHANTOM_SEED_START["test"]
"""Demo cases come from the phantom's test seed range (training uses 0.., validation 50000..)."""
SHIPPED = {
    name: in_checkout(Path(f"models/{m}"))
    for name, m in (("segmentation", "phantom_scarunet"), ("reasoning", "phantom_gat"))
}
"""Shipped demo models (``models/`` here, else in the source checkout); used unless ``--train`` is given."""


class GeneratedOncePhantomDataset(PhantomSegmentationDataset):
    """PhantomSegmentationDataset that keeps each generated phantom in memory: the demo trains many epochs
    on few images, and generating a phantom costs more than a training step at this size."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._made: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def __getitem__(self, index: int) -> dict:
        if not -self.num_samples <= index < self.num_samples:
            raise IndexError(f"index {index} out of range for {self.num_samples} phantom samples")
        index %= self.num_samples
        if index not in self._made:
            sample = generate_phantom(self.seed + index, self.config)
            self._made[index] = (sample.image, sample.mask.astype(np.uint8))
        image, mask = self._made[index]
        if self.transform is not None:
            out = self.transform(image=image, mask=mask)
            image, mask = out["image"], out["mask"]
        return {
            "image": torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))[None],
            "mask": torch.from_numpy(np.ascontiguousarray(mask > 0, dtype=np.float32))[None],
            "name": f"phantom_{self.seed + index}",
        }


class GeneratedOnceDataModule(SegmentationDataModule):
    """The phantom SegmentationDataModule over :class:`GeneratedOncePhantomDataset` (same seeds, same splits)."""

    def dataset(self, split: str):
        if split not in self.datasets and self.source == "phantom":
            transform = (
                build_augmentation(self.image_size, **self.augment) if split == "train" and self.augment else None
            )
            self.datasets[split] = GeneratedOncePhantomDataset(
                self.num_samples[split],
                seed=PHANTOM_SEED_OFFSETS[split],
                config={**self.phantom, "size": self.image_size},
                transform=transform,
            )
        return super().dataset(split)


def _stamp(overrides: list[str]) -> str:
    return hashlib.sha256(json.dumps([angionav.__version__, *overrides]).encode()).hexdigest()[:16]


def ensure_run(run_dir: Path, overrides: list[str], retrain: bool = False, log=print) -> Path:
    """Train ``conf/train.yaml`` + ``overrides`` into ``run_dir`` unless a checkpoint of the same settings is there.

    Returns:
        ``run_dir`` (holding ``config.yaml`` and ``checkpoints/best.ckpt``).
    """
    stamp_file = run_dir / "demo_stamp.txt"
    best = run_dir / "checkpoints" / "best.ckpt"
    if not retrain and best.is_file() and stamp_file.is_file() and stamp_file.read_text() == _stamp(overrides):
        log(f"reusing {run_dir}")
        return run_dir
    from hydra import compose, initialize_config_dir

    import angionav.config  # noqa: F401  (resolvers of conf/train.yaml)
    from angionav.train import run

    conf = angionav.config.conf_dir()
    if run_dir.exists():
        shutil.rmtree(run_dir)
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        cfg = compose(
            "train",
            overrides=[*overrides, f"run_dir={run_dir}", f"data.cache_root={run_dir.parent / 'graph_cache'}"]
            if "task=graph" in overrides
            else [*overrides, f"run_dir={run_dir}"],
        )
    start = time.perf_counter()
    log(f"training {run_dir.name} ({' '.join(overrides)}) ...")
    # The demo prints a short summary: Lightning's banners and tips, and library warnings, stay out of it.
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        metrics = run(cfg)
    shown = {k: round(v, 3) for k, v in metrics.items() if k.startswith("val/")}
    log(f"trained {run_dir.name} in {time.perf_counter() - start:.0f} s: {shown}")
    stamp_file.write_text(_stamp(overrides))
    return run_dir


def _case_line(case, result, inputs, planner: str) -> tuple[str, bool, bool]:
    from angionav.planning.metrics import disambiguation_success, route_coverage, target_arrival

    arrived = target_arrival(result.route_rc, case.true_route_rc, case.target_rc)
    coverage = route_coverage(result.route_rc, case.true_route_rc)
    disamb = disambiguation_success(
        result.route_rc, inputs.label_map, case.crossings, set(case.route_labels), case.related_pairs()
    )
    flagged = sum(c.uncertain or c.unlikely for c in result.crossings)
    return (
        f"{planner:>15}: {result.length:6.1f} {result.length_unit}, {len(result.crossings)} junctions "
        f"({flagged} to check), on true route {coverage:4.0%}, arrived={'yes' if arrived else 'no '} "
        f"disambiguated={'yes' if disamb else 'no '}, "
        f"{1000 * result.timings['total']:.0f} ms",
        arrived,
        disamb,
    )


def main(argv: list[str] | None = None) -> int:
    """Run the demo; returns the exit status (2 on a user error)."""
    parser = argparse.ArgumentParser(prog="python -m angionav.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--root", default="runs/demo", help="cache folder for the models and the pictures")
    parser.add_argument("--cases", type=int, default=4, help="number of phantom cases to plan")
    parser.add_argument("--retrain", action="store_true", help="train the models again even if cached")
    parser.add_argument(
        "--train",
        action="store_true",
        help="train the demo models into --root instead of using the shipped ones under models/",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(min(2, torch.get_num_threads()))
    root = Path(args.root)
    try:
        from angionav.outputs import write_outputs
        from angionav.pipeline import Pipeline
        from angionav.planning.case_generation import phantom_cases, phantom_inputs
        from angionav.reasoning.loading import Reasoner
        from angionav.segmentation.inference import Segmenter

        use_shipped = not (args.train or args.retrain)
        seg_run = (
            SHIPPED["segmentation"]
            if use_shipped and SHIPPED["segmentation"].is_dir()
            else ensure_run(root / "segmentation", SEGMENTATION, args.retrain)
        )
        gat_run = (
            SHIPPED["reasoning"]
            if use_shipped and SHIPPED["reasoning"].is_dir()
            else ensure_run(root / "reasoning", REASONING, args.retrain)
        )
        segmenter, reasoner = Segmenter.from_run(seg_run), Reasoner.from_run(gat_run)
        pipelines = {
            name: Pipeline(segmenter, reasoner.graph_cfg, reasoner, planner=name)
            for name in ("gat_transitions", "dijkstra")
        }
        cases, images = [], set()
        for case in phantom_cases(range(TEST_SEED, TEST_SEED + 20 * args.cases), PHANTOM, min_cases=5 * args.cases):
            if case.image not in images and len(cases) < args.cases:  # one route per image: varied pictures
                images.add(case.image)
                cases.append(case)
    except AngionavError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = root / "routes"
    tally = {name: [0, 0, 0] for name in pipelines}  # planned, arrived, disambiguated
    print(f"\nplanning {len(cases)} held-out phantom cases ({SIZE}x{SIZE}, source at the ostium, target distal)")
    for case in cases:
        inputs = phantom_inputs(int(case.image.split(":")[1]), PHANTOM)
        src = (case.source_rc[1], case.source_rc[0])
        tgt = (case.target_rc[1], case.target_rc[0])
        print(f"{case.id}:")
        for name, pipe in pipelines.items():
            try:
                result = pipe.plan(inputs.image, src, tgt, spacing=inputs.spacing)
            except AngionavError as err:
                print(f"{name:>15}: not planned: {err}")
                continue
            png, _ = write_outputs(result, out, f"{case.id}_{name}", reference_rc=case.true_route_rc)
            line, arrived, disamb = _case_line(case, result, inputs, name)
            print(f"{line} -> {png}")
            tally[name] = [tally[name][0] + 1, tally[name][1] + arrived, tally[name][2] + disamb]
    print("\nsummary (held-out phantom cases; 'on true route': share of the route within 2 px of the truth):")
    for name, (planned, arrived, disamb) in tally.items():
        print(
            f"{name:>15}: planned {planned}/{len(cases)}, target arrival {arrived}/{len(cases)}, "
            f"disambiguation success {disamb}/{len(cases)}"
        )
    print(f"pictures and JSON records: {out}/ (models: {seg_run}, {gat_run})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
