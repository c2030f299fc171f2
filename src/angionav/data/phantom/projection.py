"""Cone-beam C-arm geometry: patient-frame millimetres -> detector pixels.

Patient frame (LPS): x to the patient's left, y posterior, z superior; the isocentre is the origin.
In the AP view (both angles 0) the source is behind the patient and the detector in front, image
columns run to the patient's left and image rows run towards the feet. LAO (+primary) swings the
detector towards the patient's left, cranial (+secondary) tilts it towards the head.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# (primary, secondary) in degrees: LAO +, RAO -, cranial +, caudal -
STANDARD_VIEWS = {
    "left": [(-30.0, -25.0), (-30.0, 30.0), (0.0, 35.0), (0.0, -30.0), (45.0, 25.0), (45.0, -30.0)],
    "right": [(30.0, 0.0), (-30.0, 0.0), (0.0, 25.0), (30.0, 20.0)],
}


@dataclass(frozen=True)
class CArm:
    """One C-arm pose.

    Attributes:
        primary_deg: LAO (+) / RAO (-) angle in degrees.
        secondary_deg: cranial (+) / caudal (-) angle in degrees.
        source_detector_mm: source to detector-plane distance (SID).
        source_isocentre_mm: source to isocentre distance (SOD).
        detector_pixel_mm: detector pixel pitch in mm.
        size: detector side in pixels.
    """

    primary_deg: float
    secondary_deg: float
    source_detector_mm: float
    source_isocentre_mm: float
    detector_pixel_mm: float
    size: int

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit vectors (ray, col, row): central ray source -> detector, then image column and row axes."""
        a, b = np.deg2rad(self.primary_deg), np.deg2rad(self.secondary_deg)
        ray = np.array([np.sin(a) * np.cos(b), -np.cos(a) * np.cos(b), np.sin(b)])
        col = np.array([np.cos(a), np.sin(a), 0.0])
        row = np.cross(col, ray)
        return ray, col, row

    @property
    def source(self) -> np.ndarray:
        """(3,) source position in mm."""
        return -self.source_isocentre_mm * self.axes[0]

    @property
    def isocentre_spacing_mm(self) -> float:
        """mm per pixel at the isocentre (detector pitch divided by the isocentre magnification)."""
        return self.detector_pixel_mm * self.source_isocentre_mm / self.source_detector_mm

    def project(self, points_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project 3D points.

        Args:
            points_mm: (N, 3) patient-frame points in mm.
        Returns:
            rc: (N, 2) float pixel coordinates (row, col), (0, 0) the centre of the top-left pixel.
            depth_mm: (N,) Euclidean distance from the source.
            px_per_mm: (N,) magnification in pixels per mm of object size at each point.
        """
        ray, col, row = self.axes
        rel = np.asarray(points_mm, dtype=np.float64) - self.source
        along = rel @ ray
        scale = self.source_detector_mm / along  # detector mm per object mm
        centre = (self.size - 1) / 2.0
        rc = np.stack([(rel @ row) * scale, (rel @ col) * scale], axis=1) / self.detector_pixel_mm + centre
        return rc, np.linalg.norm(rel, axis=1), scale / self.detector_pixel_mm

    def as_dict(self) -> dict[str, float]:
        """The pose as plain numbers (for ground-truth JSON)."""
        return {
            "primary_deg": float(self.primary_deg),
            "secondary_deg": float(self.secondary_deg),
            "source_detector_mm": float(self.source_detector_mm),
            "source_isocentre_mm": float(self.source_isocentre_mm),
            "detector_pixel_mm": float(self.detector_pixel_mm),
            "size": int(self.size),
        }
