"""``angionav-phantom``: write a phantom dataset (images, masks, ground-truth JSON) to disk."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

from angionav.data.phantom.config import PhantomConfig
from angionav.data.phantom.io import write_phantom_dataset


def main(argv: Sequence[str] | None = None) -> int:
    """Parse arguments, write the dataset, print where it went and its crossing count."""
    parser = argparse.ArgumentParser(prog="angionav-phantom", description=__doc__)
    parser.add_argument("--out", required=True, help="output folder (created if missing)")
    parser.add_argument("--num", type=int, default=100, help="number of images")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first image; image i uses seed + i")
    parser.add_argument("--size", type=int, default=512, help="image side in pixels")
    parser.add_argument("--difficulty", type=float, default=0.5, help="0 (easy) .. 1 (hard)")
    parser.add_argument("--trees", nargs="+", choices=("left", "right"), default=["left", "right"])
    args = parser.parse_args(argv)
    config = PhantomConfig(size=args.size, difficulty=args.difficulty, trees=tuple(args.trees))
    root = write_phantom_dataset(args.out, args.num, seed=args.seed, config=config)
    index = json.loads((root / "index.json").read_text())
    crossings = sum(s["num_crossings"] for s in index["samples"])
    print(f"wrote {args.num} phantom images to {root} ({crossings} apparent crossings)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
