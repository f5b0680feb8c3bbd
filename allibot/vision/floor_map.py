"""The floor map: pixel ↔ floor by a homography from ≥ 4 reference points, saved as JSON.

The floor frame is the course frame (metres): origin at the start, x towards the goal,
y to the left. ``python -m allibot.floormap`` makes the file (docs/hardware.md).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from allibot.core.errors import BackendFault


class FloorMapError(BackendFault, ValueError):
    """No usable floor map: the message names ``backend.floor_map``."""


@dataclass(frozen=True)
class FloorMap:
    pixel_to_floor: np.ndarray  # 3x3 homography

    @classmethod
    def from_points(cls, pixels: np.ndarray, floor: np.ndarray) -> FloorMap:
        pixels, floor = np.asarray(pixels, np.float64), np.asarray(floor, np.float64)
        if len(pixels) < 4 or len(pixels) != len(floor):
            raise ValueError("floor map: give at least 4 pixel points and as many floor points")
        matrix, _ = cv2.findHomography(pixels, floor, method=0)
        if matrix is None:
            raise ValueError("floor map: the points are degenerate (collinear?); no homography")
        return cls(matrix)

    def to_floor(self, pixel_xy: np.ndarray) -> np.ndarray:
        p = cv2.perspectiveTransform(np.asarray(pixel_xy, np.float64).reshape(1, 1, 2), self.pixel_to_floor)
        return p.reshape(2)

    def to_pixel(self, floor_xy: np.ndarray) -> np.ndarray:
        p = cv2.perspectiveTransform(
            np.asarray(floor_xy, np.float64).reshape(1, 1, 2), np.linalg.inv(self.pixel_to_floor)
        )
        return p.reshape(2)

    def save(self, path: Path) -> None:
        Path(path).write_text(json.dumps({"pixel_to_floor": self.pixel_to_floor.tolist()}, indent=2))

    @classmethod
    def load(cls, path: Path) -> FloorMap:
        try:
            data = json.loads(Path(path).read_text())
            return cls(np.array(data["pixel_to_floor"], dtype=np.float64).reshape(3, 3))
        except (OSError, ValueError, KeyError) as exc:
            raise FloorMapError(f"backend.floor_map: cannot read a floor map from '{path}' ({exc})") from None
