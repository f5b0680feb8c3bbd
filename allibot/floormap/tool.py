"""``python -m allibot.floormap``: the overhead camera's pixel → floor homography, saved for backend=robot.

Two ways, both from one frame of the camera (``--camera``, as ``backend.camera``):

- ``--aruco FILE``: print ArUco markers (DICT_4X4_50) and lay them on the floor; FILE
  (JSON) maps each marker id to its centre on the floor in metres, course frame (origin
  at the start, x towards the goal, y to the left), e.g. ``{"0": [0, -0.4], "1": [1.2, -0.4], ...}``;
  at least 4 must be seen.
- ``--points "u,v=x,y" ...``: at least 4 pairs of pixel and floor coordinates you
  measured yourself (a frame is saved with ``--save-frame`` to read pixels from).

Put the reference points at the height of the robot's markers (on a board of that
height) so that the markers map without parallax.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

from allibot.backends.config import RobotBackendConfig
from allibot.core.errors import exit_with
from allibot.vision.floor_map import FloorMap

TOOL = "allibot.floormap"


def aruco_points(frame: np.ndarray, layout: dict[str, list[float]]) -> tuple[np.ndarray, np.ndarray]:
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    detector = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters())
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
    pixels, floor = [], []
    for marker_corners, marker_id in zip(corners, [] if ids is None else ids.ravel(), strict=True):
        if str(int(marker_id)) in layout:
            pixels.append(marker_corners.reshape(4, 2).mean(axis=0))
            floor.append(layout[str(int(marker_id))])
    return np.array(pixels), np.array(floor)


def parse_pairs(pairs: list[str]) -> tuple[np.ndarray, np.ndarray]:
    pixels, floor = [], []
    for pair in pairs:
        try:
            left, right = pair.split("=")
            pixels.append([float(v) for v in left.split(",")])
            floor.append([float(v) for v in right.split(",")])
        except ValueError:
            exit_with(TOOL, f"--points: '{pair}' is not 'u,v=x,y'")
    return np.array(pixels), np.array(floor)


def grab(source: str) -> np.ndarray:
    capture = cv2.VideoCapture(int(source) if source.isdigit() else source)
    ok, frame = capture.read()
    capture.release()
    if not ok:
        exit_with(TOOL, f"--camera: no frame from '{source}'")
    return frame


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog=f"python -m {TOOL}", description=__doc__.splitlines()[0])
    parser.add_argument("--camera", default="0", help="device index, video file or stream URL")
    parser.add_argument("--aruco", type=Path, help="JSON: ArUco id -> [x, y] on the floor (m)")
    parser.add_argument("--points", nargs="+", help="pixel=floor pairs 'u,v=x,y' (at least 4)")
    parser.add_argument("--out", type=Path, default=Path(RobotBackendConfig.floor_map))
    parser.add_argument("--save-frame", type=Path, help="also save the frame used, to read pixels from")
    args = parser.parse_args(argv)
    if (args.aruco is None) == (args.points is None):
        exit_with(TOOL, "give either --aruco FILE or --points ...")
    if args.points:
        pixels, floor = parse_pairs(args.points)
    else:
        frame = grab(args.camera)
        if args.save_frame:
            cv2.imwrite(str(args.save_frame), frame)
        pixels, floor = aruco_points(frame, json.loads(args.aruco.read_text()))
    try:
        floor_map = FloorMap.from_points(pixels, floor)
    except ValueError as exc:
        exit_with(TOOL, f"{exc} ({len(pixels)} point(s) found)")
    floor_map.save(args.out)
    error = max(float(np.linalg.norm(floor_map.to_floor(p) - f)) for p, f in zip(pixels, floor, strict=True))
    print(f"wrote {args.out} from {len(pixels)} points; largest residual {1000 * error:.1f} mm", file=sys.stderr)
