"""scripts/calibrate_camera.py on checkerboard photos rendered here from a known camera: it
recovers the camera, and handsynth reads the YAML it writes."""

import os
import subprocess
import sys

import numpy as np
import pytest

import handsynth as hs

# opencv-python-headless comes with the package's [test] extra; without it this module fails
# to import (an error, never a skip).
import cv2

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
SCRIPT = os.path.join(ROOT, "scripts", "calibrate_camera.py")
W, H = 640, 480
K = np.array([[820.0, 0.0, 322.0], [0.0, 815.0, 236.0], [0.0, 0.0, 1.0]])
COLS, ROWS, SQUARE = 9, 6, 20.0  # inner corners, mm


def rodrigues(rx, ry, rz):
    r, _ = cv2.Rodrigues(np.array([rx, ry, rz], float))
    return r


def render_board(r, t, px_per_mm=8.0):
    """A (COLS+1) x (ROWS+1) checkerboard with a one-square white margin, seen by K at
    board->camera pose (r, t): warpPerspective of a fine texture by K [r1 r2 t]."""
    nx, ny = COLS + 1, ROWS + 1
    margin = SQUARE
    tw = int((nx * SQUARE + 2 * margin) * px_per_mm)
    th = int((ny * SQUARE + 2 * margin) * px_per_mm)
    v, u = np.mgrid[0:th, 0:tw]
    x = u / px_per_mm - margin
    y = v / px_per_mm - margin
    inside = (x >= 0) & (x < nx * SQUARE) & (y >= 0) & (y < ny * SQUARE)
    black = ((np.floor(x / SQUARE) + np.floor(y / SQUARE)) % 2 == 0) & inside
    tex = np.where(black, 20, 235).astype(np.uint8)
    # texture px -> board mm (corner (0,0) of the inner grid is the first square's far corner)
    s = np.array([[1 / px_per_mm, 0, -margin - SQUARE], [0, 1 / px_per_mm, -margin - SQUARE], [0, 0, 1]])
    hmat = K @ np.column_stack([r[:, 0], r[:, 1], t]) @ s
    img = cv2.warpPerspective(tex, hmat, (W, H), flags=cv2.INTER_AREA, borderValue=128)
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    noise = np.random.default_rng(int(abs(t[0] * 100))).normal(0, 2.0, img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    d = tmp_path_factory.mktemp("board")
    cx, cy = (COLS - 1) * SQUARE / 2, (ROWS - 1) * SQUARE / 2
    paths = []
    poses = [(0.35, 0.0, 0.05), (-0.35, 0.1, 0.0), (0.0, 0.4, -0.1), (0.1, -0.4, 0.1),
             (0.3, 0.3, 0.2), (-0.3, -0.3, -0.2), (0.0, 0.0, 0.3), (0.25, -0.2, -0.3)]
    for i, (rx, ry, rz) in enumerate(poses):
        r = rodrigues(rx, ry, rz)
        # board centre 420-520 mm in front, a little off the axis
        t = np.array([-15.0 + 10 * (i % 3), -10.0 + 8 * (i % 2), 420.0 + 15 * i]) - r @ np.array([cx, cy, 0.0])
        p = d / f"board_{i:02d}.png"
        cv2.imwrite(str(p), render_board(r, t))
        paths.append(str(p))
    blank = d / "blank.png"  # no board: listed and left out
    cv2.imwrite(str(blank), np.full((H, W), 128, np.uint8))
    return d, paths, str(blank)


def run(*args):
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True)


def test_calibration_recovers_the_camera_and_handsynth_reads_it(photos, tmp_path):
    d, paths, blank = photos
    out = tmp_path / "calib.yml"
    r = run("--board", f"{COLS}x{ROWS}", "--square", str(SQUARE), "--fix-k3", "-o", str(out),
            *paths, blank)
    assert r.returncode == 0, r.stderr
    assert "blank.png" in r.stdout  # the photo without a board is named, not silently used
    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)
    k = fs.getNode("camera_matrix").mat()
    assert fs.getNode("image_width").real() == W and fs.getNode("image_height").real() == H
    assert fs.getNode("avg_reprojection_error").real() < 0.5
    np.testing.assert_allclose(k[0, 0], K[0, 0], rtol=0.01)
    np.testing.assert_allclose(k[1, 1], K[1, 1], rtol=0.01)
    np.testing.assert_allclose(k[:2, 2], K[:2, 2], atol=4.0)
    # handsynth reads the file: tracking a board photo with it gets past the camera and the
    # image-size check (no markers: the fingers cannot be labelled).
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "frame_0000.png"), cv2.imread(paths[0], cv2.IMREAD_GRAYSCALE))
    # (the board's squares may be taken for markers; labelling them then fails instead)
    with pytest.raises(ValueError, match="no frame shows all five markers|cannot label fingers"):
        hs.track(str(frames), str(out), marker_size=9.0)
    # Negative control: the same file with another image size is refused on that frame.
    wrong = tmp_path / "wrong.yml"
    wrong.write_text(out.read_text().replace(f"image_width: {W}", "image_width: 1280"))
    assert wrong.read_text() != out.read_text()
    with pytest.raises(Exception) as e:
        hs.track(str(frames), str(wrong), marker_size=9.0)
    assert "no frame shows all five markers" not in str(e.value)
    assert "cannot label fingers" not in str(e.value)


def test_bad_input_is_named(photos, tmp_path):
    d, paths, blank = photos
    out = str(tmp_path / "c.yml")
    r = run("--board", "9x6", "--square", "20", "-o", out, str(d / "missing.png"))
    assert r.returncode == 1 and "not found: " in r.stderr and "missing.png" in r.stderr
    r = run("--board", "9x6", "--square", "20", "-o", out, blank, blank, blank)
    assert r.returncode == 1 and "found in 0 of 3" in r.stderr
    r = run("--board", "9", "--square", "20", "-o", out, blank)
    assert r.returncode == 2 and "COLSxROWS" in r.stderr
    r = run("--board", "9x6", "--square", "-1", "-o", out, blank)
    assert r.returncode == 2 and "positive" in r.stderr
    assert not os.path.exists(out)
