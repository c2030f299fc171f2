"""Batch vessel segmentation: ``python segment.py input=<file or folder> output=<folder>`` (see conf/segment.yaml).

Writes ``<output>/<stem>_mask.png`` (0/255, the image's own size) per image, and with ``save_prob=true``
``<stem>_prob.png`` (16-bit) or ``<stem>_prob.npy``. A bad file prints ``error: <file>: <one line>`` and the
batch goes on; the exit status is 2 when any image failed (or for a bad configuration).
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig

from angionav.config import conf_dir

CONF = conf_dir()  # the repository's conf/ in a checkout, the installed angionav.conf otherwise
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".dcm", ".dicom")
EXIT_USER_ERROR = 2


def fail(message: str) -> None:
    """Print ``error: <message>`` (one line) to stderr and exit with status 2."""
    print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
    raise SystemExit(EXIT_USER_ERROR)


def check_overrides(overrides: list[str]) -> None:
    """Compose conf/segment.yaml with the command line's overrides; a bad key or syntax fails in one line."""
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            compose("segment", overrides=[o for o in overrides if not o.startswith("-")], return_hydra_config=True)
    except (HydraException, OmegaConfBaseException) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        fail(f"config: {first} (valid keys are in {CONF.name}/segment.yaml)")


def list_inputs(path: Path) -> list[Path]:
    """The file itself, or a folder's files with an image suffix (sorted); one-line error when none."""
    from angionav.errors import ConfigError

    if not path.exists():
        raise ConfigError(f"input not found: {path}")
    if path.is_file():
        return [path]
    files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise ConfigError(f"no image files ({', '.join(IMAGE_SUFFIXES)}) in folder {path}")
    return files


def write_outputs(stem: str, probs, threshold: float, out: Path, save_prob: bool, prob_format: str) -> list[Path]:
    """Mask PNG (and probability map) of one image; returns the paths written."""
    import cv2
    import numpy as np

    written = [out / f"{stem}_mask.png"]
    cv2.imwrite(str(written[0]), np.where(probs >= threshold, 255, 0).astype(np.uint8))
    if save_prob and prob_format == "npy":
        written.append(out / f"{stem}_prob.npy")
        np.save(written[-1], probs.astype(np.float32))
    elif save_prob:
        written.append(out / f"{stem}_prob.png")
        cv2.imwrite(str(written[-1]), np.round(np.clip(probs, 0, 1) * 65535).astype(np.uint16))
    return written


def run(cfg: DictConfig) -> int:
    """Segment every input of ``cfg``; returns the exit status (0, or 2 when an image failed)."""
    from tqdm import tqdm

    from angionav.data.io import load_image
    from angionav.errors import AngionavError, ConfigError
    from angionav.segmentation.inference import Segmenter

    try:
        if cfg.input is None:
            raise ConfigError("give input=<image file or folder> (and output=<folder>)")
        if cfg.prob_format not in ("png", "npy"):
            raise ConfigError(f"prob_format must be png or npy, got {cfg.prob_format!r}")
        files = list_inputs(Path(str(cfg.input)))
        if cfg.num_threads:
            import torch

            torch.set_num_threads(int(cfg.num_threads))
        segmenter = Segmenter.from_run(
            cfg.segmentation_run,
            str(cfg.device),
            cfg.threshold,
            cfg.tile_size,
            cfg.get("runtime") or "torch",
            cfg.get("tta"),
        )
    except AngionavError as err:
        fail(str(err))
    out = Path(str(cfg.output))
    out.mkdir(parents=True, exist_ok=True)
    failed = 0
    bar = tqdm(files, unit="image", disable=len(files) == 1, file=sys.stderr)
    for path in bar:
        try:
            image = load_image(path, cfg.frame).image
            probs = segmenter.probs_at_image_size(image, cfg.input_size)
        except AngionavError as err:
            tqdm.write(f"error: {path.name}: {' '.join(str(err).split())}", file=sys.stderr)
            failed += 1
            continue
        written = write_outputs(path.stem, probs, segmenter.threshold, out, cfg.save_prob, cfg.prob_format)
        if len(files) == 1:
            print(" ".join(str(p) for p in written))
    if len(files) > 1:
        print(f"segmented {len(files) - failed} of {len(files)} images; masks in {out}")
    return EXIT_USER_ERROR if failed else 0


@hydra.main(version_base="1.3", config_path=str(CONF), config_name="segment")
def main(cfg: DictConfig) -> None:
    status = run(cfg)
    if status:
        raise SystemExit(status)


def console() -> None:
    """The console script (and the root script): check the command line's overrides, then run."""
    check_overrides(sys.argv[1:])
    main()


if __name__ == "__main__":
    console()
