"""Marker detection on synthetic frames: noise, blur, perspective, occlusion; floor mapping."""

from __future__ import annotations

import http.server
import threading

import cv2
import numpy as np
import pytest

from allibot.vision import camera as camera_module
from allibot.vision.floor_map import FloorMap
from allibot.vision.markers import MarkerDetector

RED, GREEN = (30, 30, 220), (40, 200, 40)  # BGR


def frame(red=(400, 240), green=(250, 250), noise=0.0, blur=0, seed=0, occlude=None):
    rng = np.random.default_rng(seed)
    img = np.full((480, 640, 3), (120, 128, 135), np.uint8)  # grey floor
    cv2.rectangle(img, (200, 200), (450, 290), (60, 60, 60), -1)  # the robot's dark body
    cv2.circle(img, red, 12, RED, -1)
    cv2.circle(img, green, 12, GREEN, -1)
    if occlude is not None:
        cv2.circle(img, occlude, 20, (60, 60, 60), -1)
    if blur:
        img = cv2.GaussianBlur(img, (blur, blur), 0)
    if noise:
        img = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
    return img


@pytest.mark.parametrize("noise, blur", [(0, 0), (12, 0), (0, 7), (15, 5)])
def test_markers_are_found_within_a_pixel(noise, blur):
    red, green = MarkerDetector().detect(frame(noise=noise, blur=blur))
    assert np.linalg.norm(red - [400, 240]) < 1.0 and np.linalg.norm(green - [250, 250]) < 1.0


def test_red_is_found_on_both_sides_of_hue_zero():
    img = frame()
    cv2.circle(img, (400, 240), 12, (60, 20, 200), -1)  # a magenta-leaning red (hue ≈ 175)
    red, _ = MarkerDetector().detect(img)
    assert np.linalg.norm(red - [400, 240]) < 1.0


def test_an_occluded_marker_is_reported_lost_not_guessed():
    red, green = MarkerDetector().detect(frame(occlude=(400, 240)))
    assert red is None and green is not None


def test_specks_of_noise_are_not_markers():
    img = frame()
    cv2.circle(img, (400, 240), 12, (60, 60, 60), -1)  # no red marker at all
    img[100, 100] = RED  # a single red pixel
    img[300:302, 500:502] = RED
    red, _ = MarkerDetector().detect(img)
    assert red is None


def test_a_perspective_view_maps_back_to_the_floor():
    # Floor points (m) seen by a tilted camera: a known homography floor → pixels.
    floor_to_pixel = np.array([[420.0, 30.0, 120.0], [-10.0, -380.0, 400.0], [0.05, 0.1, 1.0]])
    calib = FloorMap(np.linalg.inv(floor_to_pixel))
    red_floor, green_floor = np.array([0.9, 0.3]), np.array([0.75, 0.28])
    img = np.full((480, 640, 3), (120, 128, 135), np.uint8)
    for xy, color in ((red_floor, RED), (green_floor, GREEN)):
        cv2.circle(img, tuple(int(v) for v in calib.to_pixel(xy).round()), 10, color, -1)
    img = cv2.GaussianBlur(img, (5, 5), 0)
    red, green = MarkerDetector().detect(img)
    assert np.linalg.norm(calib.to_floor(red) - red_floor) < 0.005
    assert np.linalg.norm(calib.to_floor(green) - green_floor) < 0.005


def test_a_floor_map_from_reference_points_round_trips_through_a_file(tmp_path):
    floor = np.array([[0, 0], [1.2, 0], [1.2, 0.8], [0, 0.8], [0.6, 0.4]])
    pixels = np.array([[100, 420], [560, 430], [540, 90], [120, 80], [330, 255]], float)
    calib = FloorMap.from_points(pixels, floor)
    calib.save(tmp_path / "floor_map.json")
    loaded = FloorMap.load(tmp_path / "floor_map.json")
    for p, f in zip(pixels[:4], floor[:4], strict=True):
        assert np.linalg.norm(loaded.to_floor(p) - f) < 0.02
    with pytest.raises(ValueError, match="at least 4"):
        FloorMap.from_points(pixels[:3], floor[:3])
    with pytest.raises(ValueError, match="backend.floor_map"):
        FloorMap.load(tmp_path / "missing.json")


def test_the_floor_map_tool_finds_aruco_markers_laid_on_the_floor(tmp_path):
    from allibot.floormap.tool import main

    floor_to_pixel = np.array([[400.0, 0.0, 80.0], [0.0, -400.0, 400.0], [0.0, 0.0, 1.0]])
    calib = FloorMap(np.linalg.inv(floor_to_pixel))
    layout = {"0": [0.0, 0.0], "1": [1.2, 0.0], "2": [1.2, 0.8], "3": [0.0, 0.8], "7": [0.6, 0.4]}
    img = np.full((480, 640, 3), 255, np.uint8)
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    for marker_id, xy in layout.items():
        tag = cv2.aruco.generateImageMarker(dictionary, int(marker_id), 40)
        u, v = (int(c) for c in calib.to_pixel(np.array(xy)).round())
        img[v - 20 : v + 20, u - 20 : u + 20] = cv2.cvtColor(tag, cv2.COLOR_GRAY2BGR)
    cv2.imwrite(str(tmp_path / "floor.png"), img)
    (tmp_path / "layout.json").write_text(__import__("json").dumps(layout))
    main(
        [
            "--camera",
            str(tmp_path / "floor.png"),
            "--aruco",
            str(tmp_path / "layout.json"),
            "--out",
            str(tmp_path / "floor_map.json"),
        ]
    )
    loaded = FloorMap.load(tmp_path / "floor_map.json")
    # Pixels away from every marker (the centre one, id 7, sits at (320, 240)), against the floor the
    # camera above sees there by hand: x = (u - 80) / 400, y = (400 - v) / 400.
    for u, v in ((100, 100), (600, 450), (250, 380), (520, 120), (320, 60), (40, 300)):
        expected = np.array([(u - 80) / 400, (400 - v) / 400])
        assert np.linalg.norm(loaded.to_floor(np.array([u, v], float)) - expected) < 0.01, (u, v)


def test_a_camera_on_a_stream_that_went_quiet_closes_without_waiting_for_its_read_timeout(monkeypatch):
    """An emulator that stops for its host sends no more frames: closing the camera ends its
    read at once, where it had waited for the read timeout (5 s at every run's end)."""
    jpeg = cv2.imencode(".jpg", frame())[1].tobytes()
    release = threading.Event()

    class OneFrame(http.server.BaseHTTPRequestHandler):
        def log_message(self, *args) -> None:
            pass

        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            self.send_response(200)
            self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
            self.end_headers()
            part = f"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n"
            self.wfile.write(part.encode() + jpeg + b"\r\n")
            self.wfile.flush()
            release.wait(120)  # then nothing more, as a stopped emulator

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), OneFrame)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    monkeypatch.setattr(camera_module, "READ_TIMEOUT_S", 600.0)  # a wait for the timeout never ends in time
    try:
        cam = camera_module.Camera(f"http://127.0.0.1:{server.server_address[1]}/stream.mjpg")
        shot, _ = cam.latest(max_age_s=float("inf"))
        assert shot.shape == (480, 640, 3)
        closing = threading.Thread(target=cam.close)
        closing.start()
        closing.join(timeout=60)
        assert not closing.is_alive(), "close() waited for the stream's read timeout"
    finally:
        release.set()
        server.shutdown()
