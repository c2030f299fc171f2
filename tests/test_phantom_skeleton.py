"""What a crossing of two projected tubes looks like after skeletonisation (the graph stage's input).

Two straight tubes rendered by the phantom's rasteriser: crossing at 90 deg they skeletonise into one
junction of degree 4; crossing obliquely the skeleton splits the crossing into two degree-3 junctions
joined by a short bridge, the case the graph stage must merge back into one crossing.
"""

import cv2
import numpy as np
import pytest
from skimage.morphology import skeletonize

from angionav.data.phantom import render_tubes

SIZE = 96


def _tube(angle_deg: float, radius_px: float, length_px: float = 80.0) -> tuple[np.ndarray, np.ndarray]:
    """A straight tube through the image centre at ``angle_deg`` from the row axis."""
    c = (SIZE - 1) / 2.0
    a = np.deg2rad(angle_deg)
    t = np.linspace(-length_px / 2, length_px / 2, 81)
    points = np.stack([c + t * np.cos(a), c + t * np.sin(a)], axis=1)
    return points, np.full(len(t), radius_px)


def junctions(skeleton: np.ndarray) -> list[int]:
    """Degrees of the junction clusters of a skeleton (8-connected), sorted.

    Junction pixels have 3 or more skeleton neighbours; touching junction pixels form one cluster, whose
    degree is the number of skeleton branches (components of skeleton minus junctions) that touch it.
    """
    sk = skeleton.astype(np.uint8)
    neighbours = cv2.filter2D(sk, -1, np.ones((3, 3), np.float32), borderType=cv2.BORDER_CONSTANT) - sk
    junction = (sk > 0) & (neighbours >= 3)
    n_clusters, clusters = cv2.connectedComponents(junction.astype(np.uint8), connectivity=8)
    _, branches = cv2.connectedComponents((sk > 0) & ~junction, connectivity=8)
    degrees = []
    for k in range(1, n_clusters):
        ring = cv2.dilate((clusters == k).astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        degrees.append(len(set(branches[ring].tolist()) - {0}))
    return sorted(degrees)


def test_junction_degrees_of_hand_drawn_skeletons():
    plus = np.zeros((9, 9), bool)
    plus[4, :] = plus[:, 4] = True
    assert junctions(plus) == [4]
    tee = np.zeros((9, 9), bool)
    tee[4, :] = True
    tee[4:, 4] = True
    assert junctions(tee) == [3]


@pytest.mark.parametrize("radius_px", [3.0, 4.5])
def test_right_angle_crossing_is_one_degree_four_junction(radius_px):
    _, mask = render_tubes([_tube(0.0, radius_px), _tube(90.0, radius_px)], (SIZE, SIZE))
    assert junctions(skeletonize(mask)) == [4]


@pytest.mark.parametrize("angle_deg", [25.0, 35.0])
def test_oblique_crossing_is_two_degree_three_junctions(angle_deg):
    _, mask = render_tubes([_tube(0.0, 4.0), _tube(angle_deg, 4.0)], (SIZE, SIZE))
    assert junctions(skeletonize(mask)) == [3, 3]


def test_chord_length_is_the_tube_profile():
    # chord through a tube of radius r at distance d from its axis: 2 sqrt(r^2 - d^2)
    chord, mask = render_tubes([_tube(90.0, 5.0)], (SIZE, SIZE))
    c = (SIZE - 1) / 2.0  # the axis runs along row 47.5 (between pixel rows 47 and 48)
    col = SIZE // 2
    for row in (47, 45, 44, 43):
        d = abs(row - c)
        assert chord[row, col] == pytest.approx(2 * np.sqrt(25 - d**2), abs=1e-3)
    assert chord[42, col] == 0.0 and not mask[42, col]  # d = 5.5 > r
    # where the tubes cross the chords add up (Beer-Lambert darkens overlaps)
    both, _ = render_tubes([_tube(0.0, 5.0), _tube(90.0, 5.0)], (SIZE, SIZE))
    assert both[47, 47] == pytest.approx(2 * 2 * np.sqrt(25 - 0.25), abs=1e-3)
