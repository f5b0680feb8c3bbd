"""Find the red (front) and green (rear) markers in a BGR frame (thesis 5.6).

HSV thresholds (red wraps around hue 0, so it is two ranges), a morphological opening
and closing against noise, then the centroid of the largest blob. A marker that is not
seen (no blob of at least ``min_area`` pixels) is reported as lost (None), never guessed.

For speed the blobs are found on a frame downsampled by 2 (INTER_AREA), and each
centroid is then refined from the full-resolution mask in a window around it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np


@dataclass(frozen=True)
class HsvRange:
    low: tuple[int, int, int]
    high: tuple[int, int, int]


@dataclass(frozen=True)
class MarkerColors:
    # OpenCV hue is 0..179. Red sits at both ends of the hue circle.
    red: tuple[HsvRange, ...] = (HsvRange((0, 120, 80), (10, 255, 255)), HsvRange((170, 120, 80), (179, 255, 255)))
    green: tuple[HsvRange, ...] = (HsvRange((40, 80, 60), (85, 255, 255)),)


@dataclass
class MarkerDetector:
    colors: MarkerColors = field(default_factory=MarkerColors)
    min_area: int = 30  # pixels at full resolution
    kernel_size: int = 3  # at half resolution
    refine_radius: int = 24  # full-resolution window half size for the centroid

    def __post_init__(self) -> None:
        self._kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (self.kernel_size, self.kernel_size))

    def mask(self, hsv: np.ndarray, ranges: tuple[HsvRange, ...]) -> np.ndarray:
        mask = cv2.inRange(hsv, ranges[0].low, ranges[0].high)
        for extra in ranges[1:]:
            mask |= cv2.inRange(hsv, extra.low, extra.high)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, self._kernel)
        return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self._kernel)

    def largest_blob(self, mask: np.ndarray, min_area: float) -> np.ndarray | None:
        # Labelled within the box around every set pixel: the same blobs, in a fraction of the frame.
        x, y, w, h = cv2.boundingRect(mask)
        if w == 0:
            return None
        count, _, stats, centroids = cv2.connectedComponentsWithStats(mask[y : y + h, x : x + w], connectivity=8)
        areas = stats[1:, cv2.CC_STAT_AREA]
        best = int(np.argmax(areas))
        return centroids[1 + best] + (x, y) if areas[best] >= min_area else None

    def refine(self, frame_bgr: np.ndarray, rough_xy: np.ndarray, ranges: tuple[HsvRange, ...]) -> np.ndarray:
        """Centroid of the colour mask, at full resolution, in a window around a rough position."""
        h, w = frame_bgr.shape[:2]
        x, y = int(round(rough_xy[0])), int(round(rough_xy[1]))
        r = self.refine_radius
        x0, y0, x1, y1 = max(x - r, 0), max(y - r, 0), min(x + r + 1, w), min(y + r + 1, h)
        window = cv2.cvtColor(frame_bgr[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
        moments = cv2.moments(self.mask(window, ranges), binaryImage=True)
        if moments["m00"] == 0:
            return rough_xy
        return np.array([x0 + moments["m10"] / moments["m00"], y0 + moments["m01"] / moments["m00"]])

    def detect(self, frame_bgr: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Pixel centroids (x, y) of the red and green markers; None where a marker is lost."""
        small = cv2.resize(frame_bgr, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
        hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
        found = []
        for ranges in (self.colors.red, self.colors.green):
            rough = self.largest_blob(self.mask(hsv, ranges), self.min_area / 4)
            # Half-resolution pixel centres sit at 2x + 0.5 in the full frame.
            found.append(None if rough is None else self.refine(frame_bgr, 2 * rough + 0.5, ranges))
        return found[0], found[1]
