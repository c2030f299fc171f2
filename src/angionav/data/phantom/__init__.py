"""Synthetic DSA phantom: 3D coronary trees, C-arm projection, DSA-like images and exact ground truth."""

from angionav.data.phantom.config import PhantomConfig
from angionav.data.phantom.dataset import PhantomSegmentationDataset
from angionav.data.phantom.generate import generate_phantom
from angionav.data.phantom.io import (
    load_phantom_ground_truth,
    sample_from_dict,
    sample_to_dict,
    write_phantom_dataset,
)
from angionav.data.phantom.projection import CArm
from angionav.data.phantom.render import render_tubes
from angionav.data.phantom.truth import centreline_graph
from angionav.data.phantom.types import Bifurcation, Crossing, PhantomSample, TrueRoute, Vessel

__all__ = [
    "Bifurcation",
    "CArm",
    "Crossing",
    "PhantomConfig",
    "PhantomSample",
    "PhantomSegmentationDataset",
    "TrueRoute",
    "Vessel",
    "centreline_graph",
    "generate_phantom",
    "load_phantom_ground_truth",
    "render_tubes",
    "sample_from_dict",
    "sample_to_dict",
    "write_phantom_dataset",
]
