"""Tracking an image sequence: synthetic frames of five square nail markers, drawn here."""

import json

import numpy as np
import pytest

import handsynth as hs

F, W, H = 800.0, 640, 480
CX, CY = (W - 1) / 2, (H - 1) / 2
Z = 400.0  # mm
SIDE = 15.0  # black square, mm
# marker centres (mm, camera frame at depth Z): four fingers in a row, the thumb below
CENTRES = {
    "index": (-45.0, -20.0),
    "middle": (-15.0, -28.0),
    "third": (15.0, -26.0),
    "fourth": (45.0, -18.0),
    "thumb": (-70.0, 40.0),
}


def draw(shift_mm):
    """A frame: grey background, each marker a white square (border SIDE/4) with a black
    square inside, fronto-parallel at depth Z, supersampled 4x."""
    s = 4
    v, u = np.mgrid[0:H * s, 0:W * s]
    u = (u + 0.5) / s - 0.5
    v = (v + 0.5) / s - 0.5
    x = (u - CX) * Z / F
    y = (v - CY) * Z / F
    img = np.full((H * s, W * s), 0.45)
    for cx, cy in CENTRES.values():
        dx, dy = np.abs(x - cx - shift_mm[0]), np.abs(y - cy - shift_mm[1])
        img[(dx < SIDE * 0.75) & (dy < SIDE * 0.75)] = 0.95
        img[(dx < SIDE * 0.5) & (dy < SIDE * 0.5)] = 0.05
    img = img.reshape(H, s, W, s).mean(axis=(1, 3))
    return np.clip(np.round(img * 255), 0, 255).astype(np.uint8)


def write_pgm(path, img):
    with open(path, "wb") as f:
        f.write(b"P5\n%d %d\n255\n" % (img.shape[1], img.shape[0]))
        f.write(img.tobytes())


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    d = tmp_path_factory.mktemp("frames")
    shifts = [(0.0, 0.0), (1.0, 0.5), (2.0, 1.0), (3.0, 1.0)]
    for i, sh in enumerate(shifts):
        write_pgm(d / f"frame{i + 1}.pgm", draw(sh))
    cam = d / "camera.json"
    cam.write_text(json.dumps({
        "image_width": W, "image_height": H,
        "camera_matrix": [[F, 0, CX], [0, F, CY], [0, 0, 1]],
        "distortion_coefficients": [0, 0, 0, 0, 0],
    }))
    return d, cam, shifts


def test_track_finds_every_nail_pose(sequence):
    d, cam, shifts = sequence
    seen = []
    tr = hs.track(d, cam, marker_size=SIDE, progress=lambda i, n: seen.append((i, n)))
    assert seen == [(i, 4) for i in range(4)]
    assert tr.frames_read == 4 and tr.frame_names == [f"frame{i}.pgm" for i in range(1, 5)]
    task = tr.task
    assert task.pose_frame == "camera"
    assert task.branches == ["index", "middle", "third", "fourth", "thumb"]
    obs = tr.observations
    quality = {(o["frame"], o["finger"]): o["quality"] for o in obs}
    assert len(quality) == 20  # every marker found in every frame
    # a fronto-parallel square has two pose minima; without a prior (frame 1) the tracker
    # may flag it ambiguous, and only good observations become poses
    for f in range(4):
        for k, name in enumerate(task.branches):
            assert task.observed[f, k] == (quality[(f, name)] == "good"), (f, name, quality)
    assert task.observed[1:].all(), quality
    for f, sh in enumerate(shifts):
        for k, name in enumerate(task.branches):
            if not task.observed[f, k]:
                continue
            m = task.poses[f, k]
            cx, cy = CENTRES[name]
            np.testing.assert_allclose(m[:3, 3], [cx + sh[0], cy + sh[1], Z], rtol=0, atol=0.02 * Z)
            # the marker faces the camera: its z axis points back along the optical axis
            assert m[2, 2] < -0.99, m
    assert {o["finger"] for o in obs} == set(CENTRES)
    assert all(o["corners_px"].shape == (4, 2) and o["camera_from_nail"].shape == (4, 4) for o in obs)
    kept = hs.track(d, cam, marker_size=SIDE, keep_flagged=True).task
    assert kept.observed.all()
    assert "frames_read=4" in repr(tr)


def test_track_errors_name_the_file(sequence, tmp_path):
    d, cam, _ = sequence
    with pytest.raises(FileNotFoundError, match="nope.yml"):
        hs.track(d, tmp_path / "nope.yml", marker_size=SIDE)
    bad = tmp_path / "bad.json"
    bad.write_text('{"image_width": 640}')
    with pytest.raises(hs.HandsynthError, match="bad.json"):
        hs.track(d, bad, marker_size=SIDE)
    with pytest.raises(hs.HandsynthError, match="marker_size: must be a positive"):
        hs.track(d, cam, marker_size=-1)
    with pytest.raises(hs.HandsynthError, match='method: expected "ippe", "rpp" or "oi"'):
        hs.track(d, cam, marker_size=SIDE, method="epnp")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(hs.HandsynthError, match="empty"):
        hs.track(empty, cam, marker_size=SIDE)


def test_thesis_mode_with_an_area_for_the_camera(sequence, tmp_path):
    d, cam, _ = sequence
    # the markers are 30 px wide: below Alg. 1's 50² px² default, inside 20²..150²
    tr = hs.track(d, cam, marker_size=SIDE, mode="thesis", thesis_area=(20.0**2, 150.0**2))
    assert len({(o["frame"], o["finger"]) for o in tr.observations}) == 20
    assert tr.task.observed[1:].all()
    with pytest.raises(hs.HandsynthError, match="thesis_area: needs 0 <= min < max"):
        hs.track(d, cam, marker_size=SIDE, mode="thesis", thesis_area=(900.0, 100.0))
