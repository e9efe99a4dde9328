"""`handsynth mocap` on files written by independent writers: C3D by ezc3d, TRC by OpenSim's
TRCFileAdapter (the reference TRC writer; pyomeca and kineticstoolkit only read TRC).

A known hand motion (handsynth's own generated poses of the nominal hand) carries a rigid
cluster of four markers on each nail; the files hold the markers, with some occluded. The
command must give back every pose to the writer's precision (float32 in C3D, the printed
digits in TRC), the occluded frames as missing (null, not interpolated), and covariances that
match the marker noise when noise is added (mean Mahalanobis 6, the chi-square law's mean).

The `handsynth` binary is taken from $HANDSYNTH_BIN (crates/py/ci/check.sh builds it and sets
it), else from the cargo target folder; the tests fail, not skip, when it is not there.
"""

import json
import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

import ezc3d
import opensim

import handsynth as hs

ROOT = pathlib.Path(__file__).resolve().parents[3]

# Four markers in the nail frame that the command defines (origin at their centroid, x along
# M1 -> M2, z along (M2 - M1) x (M3 - M1)), so the poses it gives back are the nails' own.
CLUSTER = np.array(
    [
        [-4.0, -2.0, 0.5],
        [4.0, -2.0, 0.5],
        [0.0, 3.0, 0.5],
        [0.0, 1.0, -1.5],
    ]
)


def handsynth_bin():
    cands = [os.environ.get("HANDSYNTH_BIN")]
    target = os.environ.get("CARGO_TARGET_DIR")
    if target:
        cands.append(os.path.join(target, "debug", "handsynth"))
    cands += [str(ROOT / "target" / "debug" / "handsynth"), shutil.which("handsynth")]
    for c in cands:
        if c and os.access(c, os.X_OK):
            return c
    pytest.fail(
        "the handsynth binary was not found: build it (cargo build -p handsynth) and set "
        "HANDSYNTH_BIN, as crates/py/ci/check.sh does"
    )


def motion(frames, seed):
    """(branch names, poses (m, b, 4, 4)) of the nominal hand moving through its ranges."""
    task = hs.generate_task(hs.nominal_hand(), poses=frames, seed=seed)
    return task.branches, task.poses


def markers_of(poses):
    """Marker positions (m, b, 4, 3) in mm: the cluster carried by each nail pose."""
    r, t = poses[..., :3, :3], poses[..., :3, 3]
    return np.einsum("mbij,kj->mbki", r, CLUSTER) + t[:, :, None, :]


def labels(branches):
    return [f"{b[:3].upper()}{k + 1}" for b in branches for k in range(len(CLUSTER))]


def occlude(pts):
    """Hides markers in place; returns the (frame, branch) pairs that must come back missing
    and those that must still be posed from the markers left."""
    missing = {(10, 0), (11, 0), (12, 0), (30, 1), (31, 3)}
    partial = {(20, 0), (21, 2), (40, 4)}
    pts[10:13, 0, [0, 2]] = np.nan  # two of four left: too few
    pts[30, 1, :] = np.nan  # all hidden
    pts[31, 3, 1:] = np.nan  # one left
    pts[20, 0, 3] = np.nan  # one hidden: still posed from three
    pts[21, 2, 0] = np.nan
    pts[40, 4, 2] = np.nan
    return missing, partial


def write_c3d(path, branches, pts, units):
    """pts (m, b, 4, 3) in mm, written by ezc3d as float32 in `units`."""
    m, b = pts.shape[:2]
    scale = {"mm": 1.0, "m": 1e-3}[units]
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = labels(branches)
    c["parameters"]["POINT"]["UNITS"]["value"] = [units]
    data = np.ones((4, b * len(CLUSTER), m))
    data[:3] = (pts.reshape(m, -1, 3) * scale).transpose(2, 1, 0)
    c["data"]["points"] = data
    c.write(str(path))


def write_trc(path, branches, pts, units):
    """pts (m, b, 4, 3) in mm, written by OpenSim's TRCFileAdapter in `units`."""
    m = pts.shape[0]
    scale = {"mm": 1.0, "m": 1e-3}[units]
    flat = pts.reshape(m, -1, 3) * scale
    table = opensim.TimeSeriesTableVec3()
    table.setColumnLabels(labels(branches))
    for f in range(m):
        row = opensim.RowVectorVec3(flat.shape[1])
        for k in range(flat.shape[1]):
            row[k] = opensim.Vec3(*(float(x) for x in flat[f, k]))
        table.appendRow(f / 100.0, row)
    table.addTableMetaDataString("DataRate", "100")
    table.addTableMetaDataString("Units", units)
    opensim.TRCFileAdapter().write(table, str(path))


def run_mocap(path, branches, out, report=None):
    cmd = [handsynth_bin(), "mocap", str(path), "-o", str(out)]
    for b, k in zip(branches, range(0, len(branches) * len(CLUSTER), len(CLUSTER))):
        cmd += ["--cluster", f"{b}=" + ",".join(labels(branches)[k : k + len(CLUSTER)])]
    if report:
        cmd += ["--report", str(report)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return hs.Task.from_json(pathlib.Path(out).read_text()), p.stdout


def pose_errors(truth, got):
    """Rotation (rad) and translation (mm) differences, (m, b), NaN where `got` is missing."""
    rel = np.einsum("mbji,mbjk->mbik", truth[..., :3, :3], got[..., :3, :3])
    skew = np.stack([rel[..., 2, 1] - rel[..., 1, 2], rel[..., 0, 2] - rel[..., 2, 0],
                     rel[..., 1, 0] - rel[..., 0, 1]], axis=-1) / 2
    return np.linalg.norm(skew, axis=-1), np.linalg.norm(got[..., :3, 3] - truth[..., :3, 3], axis=-1)


# (format, units, max rotation error rad, max translation error mm): float32 in C3D holds a
# coordinate of a few hundred mm to ~3e-5 mm; OpenSim prints TRC numbers to 16 significant
# digits (~1e-13 mm here; the bound is the geometry estimate's stopping tolerance).
CASES = [
    ("c3d", "mm", 5e-5, 2e-4),
    ("c3d", "m", 5e-5, 2e-4),
    ("trc", "mm", 1e-9, 1e-8),
    ("trc", "m", 1e-9, 1e-8),
]


@pytest.mark.parametrize("fmt,units,max_rot,max_mm", CASES)
def test_mocap_gives_back_the_poses_and_the_gaps(tmp_path, fmt, units, max_rot, max_mm):
    branches, truth = motion(60, seed=5)
    pts = markers_of(truth)
    missing, partial = occlude(pts)
    path = tmp_path / f"hand.{fmt}"
    (write_c3d if fmt == "c3d" else write_trc)(path, branches, pts, units)
    task, stdout = run_mocap(path, branches, tmp_path / "task.json", tmp_path / "report.json")

    assert task.branches == branches
    assert task.pose_frame == "camera"
    assert task.n_frames == 60
    observed = task.observed
    for f in range(60):
        for b in range(len(branches)):
            assert observed[f, b] == ((f, b) not in missing), (f, b)
    rot, mm = pose_errors(truth, task.poses)
    seen = observed
    assert np.nanmax(rot[seen]) < max_rot, np.nanmax(rot[seen])
    assert np.nanmax(mm[seen]) < max_mm, np.nanmax(mm[seen])
    # Missing poses are missing, not interpolated; their covariances too.
    assert np.all(np.isnan(task.poses[~seen]))
    cov = task.covariances
    assert np.all(np.isnan(cov[~seen]))
    assert np.all(np.isfinite(cov[seen]))
    assert np.all(np.linalg.eigvalsh(cov[seen]) > 0)
    # The covariance is of the order of the file's rounding: at most a few float32 or printed
    # digit steps in translation.
    assert np.sqrt(cov[seen][:, 3:, 3:].diagonal(axis1=1, axis2=2)).max() < max_mm

    rep = {r["name"]: r for r in json.loads((tmp_path / "report.json").read_text())}
    for b, name in enumerate(branches):
        r = rep[name]
        assert r["posed"] == 60 - sum(1 for f, k in missing if k == b)
        assert r["partial"] == sum(1 for f, k in partial if k == b)
        assert r["missing_too_few_markers"] == sum(1 for f, k in missing if k == b)
        np.testing.assert_allclose(r["geometry_mm"], CLUSTER, atol=max_mm)
    assert rep[branches[0]]["gaps"] == [[11, 13]]  # frames 10-12, numbered from 1
    assert f"{branches[0]}: 57 of 60 frames posed (1 with markers hidden), 3 missing" in stdout


def test_covariance_matches_the_marker_noise(tmp_path):
    """Gaussian noise of 0.1 mm on every marker coordinate, written by ezc3d: the pooled
    noise comes back and the poses' errors, normalised by their covariances, have the mean of
    chi-square with 6 degrees of freedom (6 +- 10 %)."""
    rng = np.random.default_rng(8)
    branches, truth = motion(400, seed=9)
    pts = markers_of(truth) + rng.normal(0.0, 0.1, size=(400, len(branches), len(CLUSTER), 3))
    pts[::3, :, 1] = np.nan  # a third of the frames posed from three markers
    path = tmp_path / "noisy.c3d"
    write_c3d(path, branches, pts, "mm")
    task, _ = run_mocap(path, branches, tmp_path / "task.json", tmp_path / "report.json")
    for r in json.loads((tmp_path / "report.json").read_text()):
        assert abs(r["sigma_mm"] / 0.1 - 1) < 0.05, r
    got, cov = task.poses, task.covariances
    d2 = []
    for f in range(400):
        for b in range(len(branches)):
            # D = true^-1 measured; d = (log R_D, t_D), in the nail frame.
            dd = np.linalg.inv(truth[f, b]) @ got[f, b]
            r = dd[:3, :3]
            axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
            n = np.linalg.norm(axis)
            angle = np.arctan2(n / 2, (np.trace(r) - 1) / 2)
            w = axis / n * angle if n > 0 else np.zeros(3)
            d = np.concatenate([w, dd[:3, 3]])
            d2.append(d @ np.linalg.solve(cov[f, b], d))
    mean = float(np.mean(d2))
    assert abs(mean / 6 - 1) < 0.1, mean


def test_bad_clusters_and_files_are_reported(tmp_path):
    branches, truth = motion(5, seed=1)
    path = tmp_path / "hand.c3d"
    write_c3d(path, branches, markers_of(truth), "mm")
    exe = handsynth_bin()
    p = subprocess.run([exe, "mocap", str(path), "--cluster", "index=XX1,XX2,XX3", "-o",
                        str(tmp_path / "t.json")], capture_output=True, text=True)
    assert p.returncode == 1
    assert "no marker named `XX1`" in p.stderr, p.stderr
    p = subprocess.run([exe, "mocap", str(path), "--cluster", "index=A,B", "-o",
                        str(tmp_path / "t.json")], capture_output=True, text=True)
    assert p.returncode == 1 and "at least 3" in p.stderr, p.stderr
    bad = tmp_path / "bad.trc"
    bad.write_text("PathFileType\t4\t(X/Y/Z)\tbad.trc\nDataRate\tNumFrames\tNumMarkers\tUnits\n"
                   "100\t1\t3\tfeet\nFrame#\tTime\tA\t\t\tB\t\t\tC\n\t\tX1\n1\t0\t1\t2\t3\n")
    p = subprocess.run([exe, "mocap", str(bad), "--cluster", "index=A,B,C", "-o",
                        str(tmp_path / "t.json")], capture_output=True, text=True)
    assert p.returncode == 1 and "bad.trc:3:" in p.stderr and "feet" in p.stderr, p.stderr
    assert not (tmp_path / "t.json").exists()
