#!/usr/bin/env python3
"""Camera calibration from checkerboard photos, for users without an OpenCV calibration file.

Runs OpenCV's ``findChessboardCorners`` + ``cornerSubPix`` on every photo and
``calibrateCamera`` on the corners found, then writes the OpenCV FileStorage YAML that
``handsynth track --camera`` and ``handsynth detect --camera`` read (``image_width``,
``image_height``, ``camera_matrix``, ``distortion_coefficients``; written by OpenCV's own
``cv2.FileStorage``), plus ``avg_reprojection_error`` (px).

Usage::

    pip install opencv-python-headless
    python3 scripts/calibrate_camera.py --board 9x6 --square 25 -o calib.yml photos/*.jpg

``--board COLSxROWS`` counts the board's INNER corners (a board of 10 x 7 squares has 9 x 6),
``--square`` is the side of one square in mm. Use 10 to 30 sharp photos of the flat board
at different tilts filling different parts of the image, all at the camera's final focus
and resolution. Photos where the board is not found are listed and left out; at least 3
must remain. Exit status 1 with a message naming the file on any error.
"""

from __future__ import annotations

import argparse
import os
import sys


def parse_board(text: str) -> tuple[int, int]:
    try:
        cols, rows = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--board {text!r}: expected COLSxROWS, e.g. 9x6")
    if cols < 2 or rows < 2:
        raise argparse.ArgumentTypeError(f"--board {text!r}: at least 2x2 inner corners")
    return cols, rows


def positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number")
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description="Calibrate a camera from checkerboard photos (OpenCV calibrateCamera) and "
        "write the YAML handsynth track/detect read.",
    )
    ap.add_argument("photos", nargs="+", help="checkerboard photos (any format OpenCV reads)")
    ap.add_argument("--board", type=parse_board, required=True,
                    help="inner corners per row and column, COLSxROWS (e.g. 9x6)")
    ap.add_argument("--square", type=positive, required=True, help="square side, mm")
    ap.add_argument("-o", "--output", required=True, help="the YAML file to write")
    ap.add_argument("--fix-k3", action="store_true",
                    help="fix the third radial coefficient at 0 (advised for few photos)")
    ap.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    a = ap.parse_args(argv)

    try:
        import cv2
        import numpy as np
    except ImportError as e:
        print(f"calibrate_camera: {e}; install it with: pip install opencv-python-headless",
              file=sys.stderr)
        return 1

    cols, rows = a.board
    board = np.zeros((cols * rows, 3), np.float32)
    board[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * a.square
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    obj, img, used, missed = [], [], [], []
    size = None
    for path in a.photos:
        if not os.path.isfile(path):
            print(f"calibrate_camera: not found: {path}", file=sys.stderr)
            return 1
        gray = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if gray is None:
            print(f"calibrate_camera: {path}: not an image OpenCV can read", file=sys.stderr)
            return 1
        here = (gray.shape[1], gray.shape[0])
        if size is None:
            size = here
        elif here != size:
            print(f"calibrate_camera: {path}: {here[0]}x{here[1]} px, but {a.photos[0]} is "
                  f"{size[0]}x{size[1]}: every photo must come from the same camera setting",
                  file=sys.stderr)
            return 1
        found, corners = cv2.findChessboardCorners(
            gray, (cols, rows), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not found:
            missed.append(path)
            continue
        corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria)
        obj.append(board)
        img.append(corners)
        used.append(path)
    if missed and not a.quiet:
        print(f"calibrate_camera: no {cols}x{rows} board found in {len(missed)} photo(s), "
              f"left out: {', '.join(missed)}")
    if len(used) < 3:
        print(f"calibrate_camera: the board was found in {len(used)} of {len(a.photos)} photos; "
              f"at least 3 are needed (is --board {cols}x{rows} the count of INNER corners?)",
              file=sys.stderr)
        return 1
    flags = cv2.CALIB_FIX_K3 if a.fix_k3 else 0
    rms, k, dist, _, _ = cv2.calibrateCamera(obj, img, size, None, None, flags=flags)
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(dist)) and k[0, 0] > 0 and k[1, 1] > 0):
        print("calibrate_camera: calibrateCamera gave no valid camera matrix", file=sys.stderr)
        return 1
    fs = cv2.FileStorage(a.output, cv2.FILE_STORAGE_WRITE)
    if not fs.isOpened():
        print(f"calibrate_camera: cannot write {a.output}", file=sys.stderr)
        return 1
    fs.write("image_width", int(size[0]))
    fs.write("image_height", int(size[1]))
    fs.write("camera_matrix", k)
    fs.write("distortion_coefficients", dist.reshape(1, -1))
    fs.write("avg_reprojection_error", float(rms))
    fs.release()
    if not a.quiet:
        print(f"calibrate_camera: {len(used)} photos, RMS reprojection error {rms:.3f} px; "
              f"fx {k[0, 0]:.1f}, fy {k[1, 1]:.1f}, cx {k[0, 2]:.1f}, cy {k[1, 2]:.1f} px; "
              f"wrote {a.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
