#!/usr/bin/env python3
"""Peer comparison of handsynth-vision against OpenCV on identical inputs.

Inputs come from `cargo run --release -p handsynth-vision --example export_vision_data -- DIR`:
  DIR/trials.csv       the thesis §3.6.1 simulation's noisy corners and handsynth's errors
  DIR/frames/*.pgm     rendered 1288x964 frames with five markers, frames/truth.csv
  DIR/rust_timing.json handsynth's median ms per frame (detection + pose, one thread)

1. Per (tilt, sigma) cell: median rotation error of the marker normal from OpenCV
   solvePnP(..., SOLVEPNP_IPPE_SQUARE) on the same noisy corners, beside handsynth's IPPE and
   OI+RPP; the ratio handsynth / OpenCV (target: <= 1.05 in every cell with noise).
2. OpenCV's adaptiveThreshold + findContours + approxPolyDP + cornerSubPix on the same frames,
   one thread: ms per frame and markers found, beside handsynth's.
"""
import csv
import json
import math
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

FOCAL = 1000.0  # simulate::SIM_FOCAL_PX
SIDE = 10.0  # simulate::SIM_SIDE_MM


def rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def sim_normal(tilt_deg):
    t = math.radians(tilt_deg)
    r = rot("x", math.pi) @ rot("z", t) @ rot("y", t) @ rot("x", t)
    return r[:, 2]


def pose_comparison(d: Path):
    h = SIDE / 2
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
    k = np.array([[FOCAL, 0, 0], [0, FOCAL, 0], [0, 0, 1]], dtype=np.float64)
    cells = {}
    with open(d / "trials.csv") as f:
        for row in csv.DictReader(f):
            tilt, sigma = float(row["tilt_deg"]), float(row["sigma_px"])
            img = np.array([[float(row[f"u{i}"]), float(row[f"v{i}"])] for i in range(4)], dtype=np.float64)
            ok, rvec, _ = cv2.solvePnP(obj, img, k, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            if ok:
                r, _ = cv2.Rodrigues(rvec)
                e = math.degrees(math.acos(max(-1.0, min(1.0, float(r[:, 2] @ sim_normal(tilt))))))
            else:
                e = float("nan")
            c = cells.setdefault((tilt, sigma), {"cv": [], "ippe": [], "rpp": []})
            c["cv"].append(e)
            c["ippe"].append(float(row["ippe_rotation_deg"]))
            c["rpp"].append(float(row["oi_rpp_rotation_deg"]))
    print("\n## Pose: median rotation error of the normal [deg], same noisy corners")
    print("| tilt deg | sigma px | OpenCV IPPE_SQUARE | handsynth IPPE | ratio | handsynth OI+RPP | ratio |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    worst = {"ippe": 0.0, "rpp": 0.0}
    for (tilt, sigma), c in sorted(cells.items()):
        med = {k2: statistics.median([x for x in v if not math.isnan(x)]) for k2, v in c.items()}
        ratios = {}
        for m in ("ippe", "rpp"):
            ratios[m] = med[m] / med["cv"] if med["cv"] > 1e-6 else float("nan")
            if sigma > 0 and not math.isnan(ratios[m]):
                worst[m] = max(worst[m], ratios[m])
        print(f"| {tilt:g} | {sigma:g} | {med['cv']:.4f} | {med['ippe']:.4f} | {ratios['ippe']:.3f} | {med['rpp']:.4f} | {ratios['rpp']:.3f} |")
    print(f"\nworst ratio over cells with noise: IPPE {worst['ippe']:.3f}, OI+RPP {worst['rpp']:.3f} (target <= 1.05)")
    return worst


def opencv_detect(gray, half):
    block = 2 * half + 1
    th = cv2.adaptiveThreshold(gray, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, block, 0.05 * 255)
    contours, _ = cv2.findContours(th, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    quads = []
    for c in contours:
        if len(c) < 40:
            continue
        approx = cv2.approxPolyDP(c, 0.03 * cv2.arcLength(c, True), True)
        if len(approx) == 4 and cv2.isContourConvex(approx):
            quads.append(approx.reshape(4, 2).astype(np.float32))
    if quads:
        pts = np.concatenate(quads).reshape(-1, 1, 2)
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.01)
        cv2.cornerSubPix(gray, pts, (5, 5), (-1, -1), crit)
        quads = [pts[4 * i:4 * i + 4].reshape(4, 2) for i in range(len(quads))]
    return quads


def timing_comparison(d: Path):
    cv2.setNumThreads(1)
    frames = sorted((d / "frames").glob("frame_*.pgm"))
    imgs = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in frames]
    half = max(5, min(40, min(imgs[0].shape) // 40))  # the contour detector's default window
    truth = {}
    with open(d / "frames" / "truth.csv") as f:
        for row in csv.DictReader(f):
            truth.setdefault(int(row["frame"]), []).append(
                np.array([[float(row[f"u{i}"]), float(row[f"v{i}"])] for i in range(4)]))
    def hit(t, q):
        # Every corner within 1.5 px, for some cyclic shift and either winding.
        for qq in (q, q[::-1]):
            for k in range(4):
                if all(np.linalg.norm(qq[(i + k) % 4] - t[i]) < 1.5 for i in range(4)):
                    return True
        return False

    times, cpu, found, extra = [], [], 0, 0
    for rep in range(5):
        for i, g in enumerate(imgs):
            c0 = time.thread_time()
            t0 = time.perf_counter()
            q = opencv_detect(g, half)
            times.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.thread_time() - c0) * 1e3)
            if rep == 0:
                ts = truth.get(i, [])
                found += sum(1 for t in ts if any(hit(t, qq) for qq in q))
                extra += sum(1 for qq in q if not any(hit(t, qq) for t in ts))
    rust = json.loads((d / "rust_timing.json").read_text())
    cv_ms = statistics.median(times)
    print("\n## Detection time per 1288x964 frame, 5 markers, one thread (median of 5 x %d frames)" % len(imgs))
    print("| pipeline | ms/frame | markers found (all corners < 1.5 px) | other quads |")
    print("|---|---:|---:|---:|")
    print(f"| handsynth contour (detect + sub-pixel + IPPE pose) | {rust['contour_ms_per_frame']:.2f} | {rust['contour_found']}/{rust['markers']} | {rust['contour_extra']} |")
    print(f"| handsynth thesis Alg. 1 (Harris + heuristic + pose) | {rust['thesis_ms_per_frame']:.2f} | {rust['thesis_found']}/{rust['markers']} | {rust['thesis_extra']} |")
    if "thesis_area900_found" in rust:
        print(f"| handsynth thesis Alg. 1, area bounds 30²..150² px² for these markers (`--thesis-area 900,22500`) | {rust['thesis_area900_ms_per_frame']:.2f} | {rust['thesis_area900_found']}/{rust['markers']} | {rust['thesis_area900_extra']} |")
    print(f"| OpenCV adaptiveThreshold+findContours+approxPolyDP+cornerSubPix (no pose) | {cv_ms:.2f} | {found}/{rust['markers']} | {extra} |")
    print(f"\nratio handsynth contour / OpenCV: {rust['contour_ms_per_frame'] / cv_ms:.2f} (wall)")
    if "contour_cpu_ms_per_frame" in rust:
        cv_cpu = statistics.median(cpu)
        print("\nThread CPU time per frame (median; not inflated by waiting for a core):")
        print(f"handsynth contour {rust['contour_cpu_ms_per_frame']:.2f} ms, thesis {rust['thesis_cpu_ms_per_frame']:.2f} ms, thesis (area 900) {rust.get('thesis_area900_cpu_ms_per_frame', float('nan')):.2f} ms, OpenCV {cv_cpu:.2f} ms")
        print(f"ratio handsynth contour / OpenCV: {rust['contour_cpu_ms_per_frame'] / cv_cpu:.2f} (CPU)")


def main():
    d = Path(sys.argv[1] if len(sys.argv) > 1 else "bench/data/vision")
    print(f"OpenCV {cv2.__version__}, numpy {np.__version__}")
    pose_comparison(d)
    timing_comparison(d)


if __name__ == "__main__":
    main()
