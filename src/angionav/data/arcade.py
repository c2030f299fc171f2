"""ARCADE (SYNTAX task) angiograms with per-segment polygon labels.

Layout under ``root`` (as shipped in ``../shared/data/arcade`` and on Zenodo, record 10390295)::

    <root>/syntax/<split>/images/<n>.png
    <root>/syntax/<split>/labels/<n>.txt    # YOLO-seg: "cls x1 y1 x2 y2 ..." normalised by the image size

The binary vessel mask is the union of all segment polygons; ``segment_map`` keeps which SYNTAX segment
(YOLO class index) covers each pixel.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from angionav.data.errors import DatasetError

SYNTAX_NAMES: tuple[str, ...] = (
    "1",
    "2",
    "3",
    "4",
    "5",
    "6",
    "7",
    "8",
    "9",
    "9a",
    "10",
    "10a",
    "11",
    "12",
    "12a",
    "13",
    "14",
    "14a",
    "15",
    "16",
    "16a",
    "16b",
    "16c",
    "12b",
    "14b",
)
"""YOLO class index -> SYNTAX segment name (class 25, stenosis, is not a vessel segment)."""

SYNTAX_PARENT: dict[str, tuple[str, ...]] = {
    "1": (),
    "2": ("1",),
    "3": ("2",),
    "4": ("3",),
    "5": (),
    "6": ("5",),
    "7": ("6",),
    "8": ("7",),
    "9": ("6", "7"),
    "9a": ("9",),
    "10": ("7",),
    "10a": ("10",),
    "11": ("5",),
    "12": ("5",),
    "12a": ("11",),
    "13": ("11",),
    "14": ("13",),
    "14a": ("14",),
    "15": ("13",),
    "16": ("3",),
    "16a": ("16",),
    "16b": ("16",),
    "16c": ("16",),
    "12b": ("11", "13"),
    "14b": ("14",),
}
"""SYNTAX segment -> its typical parent segment(s); roots (ostia: RCA 1, left main 5) map to ().
From the table in the ARCADE README; ARCADE itself does not encode topology."""

RIGHT_SEGMENTS = frozenset({"1", "2", "3", "4", "16", "16a", "16b", "16c"})


@dataclass
class ArcadeSample:
    """One ARCADE image with its rasterised labels.

    Attributes:
        image: (H, W) float32 in [0, 1].
        mask: (H, W) bool, union of the segment polygons.
        segment_map: (H, W) int16, -1 background, else the YOLO class index (0..24); later polygons win.
        name: image stem, e.g. "17".
    """

    image: np.ndarray
    mask: np.ndarray
    segment_map: np.ndarray
    name: str


def split_dir(root: str | Path, split: str) -> Path:
    """``<root>/syntax/<split>``, with a one-line error naming the path when it is missing."""
    path = Path(root) / "syntax" / split
    if not (path / "images").is_dir() or not (path / "labels").is_dir():
        raise DatasetError(f"ARCADE split '{split}' not found: expected {path}/images and {path}/labels")
    return path


def list_arcade_names(root: str | Path, split: str) -> list[str]:
    """Image stems of ``split`` that have both an image and a label file, in numeric order."""
    path = split_dir(root, split)
    labels = {p.stem for p in (path / "labels").glob("*.txt")}
    names = [p.stem for p in (path / "images").glob("*.png") if p.stem in labels]
    if not names:
        raise DatasetError(f"no ARCADE image/label pairs in {path}")
    return sorted(names, key=lambda s: (len(s), s))


def read_image(path: Path) -> np.ndarray:
    """8-bit greyscale PNG -> (H, W) float32 in [0, 1] (RGB files with equal channels are reduced)."""
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise DatasetError(f"cannot read image {path}")
    return image.astype(np.float32) / 255.0


def rasterise_yolo_polygons(label_path: Path, shape: tuple[int, int]) -> np.ndarray:
    """YOLO-seg label file -> (H, W) int16 segment map (-1 background, class index elsewhere).

    Vertices are scaled by the image size and filled with sub-pixel precision (cv2 ``shift=4``).
    Stenosis polygons (class 25) are ignored: they are lesions, not segments.
    """
    h, w = shape
    segment_map = np.full(shape, -1, dtype=np.int16)
    try:
        lines = label_path.read_text().splitlines()
    except OSError as err:
        raise DatasetError(f"cannot read label file {label_path}: {err.strerror}") from None
    for line in lines:
        values = line.split()
        if len(values) < 7:
            continue
        cls = int(values[0])
        if cls >= len(SYNTAX_NAMES):
            continue
        xy = np.asarray(values[1:], dtype=np.float64).reshape(-1, 2) * (w, h)
        pts = np.round(xy * 16).astype(np.int32)  # 4 fractional bits
        layer = np.zeros(shape, dtype=np.uint8)
        cv2.fillPoly(layer, [pts], 1, lineType=cv2.LINE_8, shift=4)
        segment_map[layer > 0] = cls
    return segment_map


def load_arcade_sample(root: str | Path, split: str, name: str) -> ArcadeSample:
    """Read ``<root>/syntax/<split>/images/<name>.png`` and its polygons."""
    path = split_dir(root, split)
    image = read_image(path / "images" / f"{name}.png")
    segment_map = rasterise_yolo_polygons(path / "labels" / f"{name}.txt", image.shape)
    return ArcadeSample(image=image, mask=segment_map >= 0, segment_map=segment_map, name=name)
