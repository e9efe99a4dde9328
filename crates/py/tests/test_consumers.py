"""The exported models in the programs users simulate with: MuJoCo reading the MJCF, and two
independent URDF readers (yourdfpy, MuJoCo's own URDF import) reading the URDF. Each must
reproduce handsynth's forward kinematics at random configurations within the joint ranges,
for the nominal hand, a random subject and a model fitted by ``hs.solve``.

``mujoco`` and ``yourdfpy`` come with the package's ``[test]`` extra; a missing one fails the
import (no skip). The joint-angle files test runs the `handsynth` binary from $HANDSYNTH_BIN
(check.sh sets it), else the cargo target folder's, and fails when there is none."""

import csv
import os
import pathlib
import re
import shutil
import subprocess

# Offscreen GL for the render test, chosen before mujoco is imported (EGL: Debian libegl1,
# libegl-mesa0).
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import yourdfpy  # noqa: E402

import handsynth as hs  # noqa: E402

#: Agreement asked for: mm for positions, rad (max rotation-matrix element) for orientation.
TOL_MM = 1e-9
TOL_RAD = 1e-9
N_CONFIGS = 1000


def ros_name(qualified: str) -> str:
    """The exported name of a joint: every character outside [A-Za-z0-9_] becomes `_`."""
    return re.sub(r"[^A-Za-z0-9_]", "_", qualified)


def random_configs(model: hs.TreeModel, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(model.lower, model.upper, size=(n, model.dof))


@pytest.fixture(scope="module")
def models(synthetic):
    """(label, model): the nominal hand, a random subject, and a model fitted by hs.solve to
    a subject's task."""
    hand = hs.nominal_hand()
    _, _, task = synthetic
    fitted = hs.solve(task, hand, restarts=0, restart_scales=[], max_iterations=10).model
    return [
        ("nominal", hand),
        ("subject", hs.random_subject(hand, seed=7)),
        ("fitted", fitted),
    ]


def assert_poses_equal(label, got_mm_rot, want):
    """`got_mm_rot`: (pos (n, b, 3) mm, rot (n, b, 3, 3)); `want`: (n, b, 4, 4) mm."""
    pos, rot = got_mm_rot
    dp = np.abs(pos - want[..., :3, 3]).max()
    dr = np.abs(rot - want[..., :3, :3]).max()
    assert dp < TOL_MM and dr < TOL_RAD, f"{label}: position {dp:.3e} mm, rotation {dr:.3e}"


def mujoco_frames(m, q, names, joint_names, kind):
    """Poses (mm, rotation matrices) of the named sites or bodies at each configuration."""
    d = mujoco.MjData(m)
    obj = mujoco.mjtObj.mjOBJ_SITE if kind == "site" else mujoco.mjtObj.mjOBJ_BODY
    ids = [mujoco.mj_name2id(m, obj, n) for n in names]
    assert min(ids) >= 0, f"missing {kind}s among {names}"
    adr = []
    for n in joint_names:
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)
        assert j >= 0, f"missing joint {n}"
        assert m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        adr.append(m.jnt_qposadr[j])
    assert m.nq == len(joint_names)
    pos = np.empty((len(q), len(names), 3))
    rot = np.empty((len(q), len(names), 3, 3))
    for i, qi in enumerate(q):
        d.qpos[adr] = qi
        mujoco.mj_kinematics(m, d)
        if kind == "site":
            pos[i] = d.site_xpos[ids] * 1000.0
            rot[i] = d.site_xmat[ids].reshape(-1, 3, 3)
        else:
            pos[i] = d.xpos[ids] * 1000.0
            rot[i] = d.xmat[ids].reshape(-1, 3, 3)
    return pos, rot


def test_mujoco_mjcf_sites_equal_handsynth_fk(models, tmp_path):
    for k, (label, model) in enumerate(models):
        path = tmp_path / f"{label}.mjcf.xml"
        hs.save_model(model, path)
        m = mujoco.MjModel.from_xml_path(str(path))
        joints = [ros_name(n) for n in model.joint_names]
        sites = [f"{b}_nail" for b in model.branches]
        assert m.nsite == len(sites) and m.njnt == model.dof
        # Limits are the model's, geometry is there (capsules, palm box, marker boxes), and
        # every moving body has a mass from it.
        for n, lo, hi in zip(joints, model.lower, model.upper):
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)
            assert m.jnt_limited[j] and tuple(m.jnt_range[j]) == (lo, hi)
        types = set(m.geom_type)
        assert {mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_BOX} <= types
        assert (m.body_mass[1:] > 0).all()
        q = random_configs(model, N_CONFIGS, seed=100 + k)
        assert_poses_equal(
            f"MJCF {label}", mujoco_frames(m, q, sites, joints, "site"), hs.fk_all(model, q)
        )


def urdf_for_mujoco(text: str) -> str:
    """MuJoCo's URDF import merges fixed links into their parents by default; its documented
    `<mujoco><compiler fusestatic="false"/>` extension keeps the nail links as bodies."""
    ext = '<mujoco><compiler fusestatic="false" discardvisual="false"/></mujoco>'
    return re.sub(r"(<robot[^>]*>)", r"\1" + ext, text, count=1)


def test_urdf_readers_equal_handsynth_fk(models, tmp_path):
    for k, (label, model) in enumerate(models):
        path = tmp_path / f"{label}.urdf"
        hs.save_model(model, path)
        text = path.read_text()
        assert "/" not in "".join(re.findall(r'name="([^"]*)"', text)[1:]), "ROS-safe names"
        joints = [ros_name(n) for n in model.joint_names]
        nails = [f"{b}_nail" for b in model.branches]
        q = random_configs(model, 200, seed=200 + k)
        want = hs.fk_all(model, q)

        # Reader 1: yourdfpy.
        robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
        assert sorted(robot.actuated_joint_names) == sorted(joints)
        assert all(robot.link_map[n].visuals and robot.link_map[n].collisions for n in nails)
        assert all(robot.link_map[n].inertial.mass > 0 for n in robot.link_map)
        pos = np.empty((len(q), len(nails), 3))
        rot = np.empty((len(q), len(nails), 3, 3))
        for i, qi in enumerate(q):
            robot.update_cfg(dict(zip(joints, qi)))
            for b, n in enumerate(nails):
                t = robot.get_transform(n, "base")
                pos[i, b] = t[:3, 3] * 1000.0
                rot[i, b] = t[:3, :3]
        assert_poses_equal(f"yourdfpy {label}", (pos, rot), want)

        # Reader 2: MuJoCo's URDF import.
        mj_path = tmp_path / f"{label}.mujoco.urdf"
        mj_path.write_text(urdf_for_mujoco(text))
        m = mujoco.MjModel.from_xml_path(str(mj_path))
        assert m.ngeom > 0 and (m.body_mass[1:] > 0).all()
        assert_poses_equal(
            f"MuJoCo URDF {label}", mujoco_frames(m, q, nails, joints, "body"), want
        )


def test_mujoco_reads_the_urdf_as_written(tmp_path):
    """Without the extension (fixed links merged), the URDF still compiles in MuJoCo with
    every joint, its limits and its collision geometry."""
    hand = hs.nominal_hand()
    path = tmp_path / "hand.urdf"
    hs.save_model(hand, path)
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.njnt == 26 and m.ngeom >= 26
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "index_MCP_FE")
    assert tuple(m.jnt_range[j]) == (hand.lower[4], hand.upper[4])


def test_mjcf_is_refused_for_an_invalid_path(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(Exception, match="file"):
        hs.save_model(hs.nominal_hand(), blocker / "m.mjcf.xml")


def test_headless_render_shows_the_hand(tmp_path):
    """scripts/render-mujoco.py draws the model's geometry: skin-coloured pixels (red well
    above blue; the sky is bluish) cover a good part of the picture."""
    import importlib.util
    import pathlib

    script = pathlib.Path(__file__).resolve().parents[3] / "scripts" / "render-mujoco.py"
    spec = importlib.util.spec_from_file_location("render_mujoco", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    path = tmp_path / "hand.mjcf.xml"
    hs.save_model(hs.random_subject(hs.nominal_hand(), seed=3), path)
    img = mod.render(str(path), width=320, height=240).astype(int)
    skin = (img[..., 0] > img[..., 2] + 30).mean()
    assert 0.05 < skin < 0.9, f"skin-coloured share of the picture: {skin:.3f}"


def handsynth_bin():
    root = pathlib.Path(__file__).resolve().parents[3]
    cands = [os.environ.get("HANDSYNTH_BIN")]
    target = os.environ.get("CARGO_TARGET_DIR")
    if target:
        cands.append(os.path.join(target, "debug", "handsynth"))
    cands += [str(root / "target" / "debug" / "handsynth"), shutil.which("handsynth")]
    for c in cands:
        if c and os.access(c, os.X_OK):
            return c
    pytest.fail(
        "the handsynth binary was not found: build it (cargo build -p handsynth) and set "
        "HANDSYNTH_BIN, as crates/py/ci/check.sh does"
    )


def test_angles_npz_equals_csv_and_names_the_mjcf_joints(tmp_path):
    """`handsynth solve` writes the joint angles as angles.csv and angles.npz: np.load gives
    the CSV's numbers exactly (float64, [frames, joints]), the frame indices, and the joint
    names, which are the MJCF's hinge joints in order."""
    exe = handsynth_bin()
    task = tmp_path / "t.json"
    out = tmp_path / "fit"
    for args in (
        ["gen-data", "--subject", "--seed", "3", "--poses", "30", "-o", str(task)],
        ["solve", str(task), "-o", str(out)],
    ):
        r = subprocess.run([exe, *args], capture_output=True, text=True)
        assert r.returncode == 0, f"handsynth {args}: {r.stderr}"
    with open(out / "angles.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    assert header[0] == "frame" and len(body) == 30
    table = np.array([[float(c) if c else np.nan for c in r[1:]] for r in body])
    with np.load(out / "angles.npz") as z:
        assert sorted(z.files) == ["angles", "frame", "joint_names"]
        angles, names, frame = z["angles"], z["joint_names"], z["frame"]
    assert angles.dtype == np.float64 and angles.shape == (30, 26)
    assert frame.dtype == np.int64 and frame.tolist() == [int(r[0]) for r in body]
    assert names.dtype.kind == "U" and names.tolist() == header[1:]
    np.testing.assert_array_equal(angles, table)
    m = mujoco.MjModel.from_xml_path(str(out / "model.mjcf.xml"))
    hinges = [
        mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        for j in range(m.njnt)
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
    ]
    assert hinges == header[1:]


def test_cli_mjcf_has_geometry_and_nail_sites(tmp_path):
    """`handsynth model --format mjcf` of a subject hand opens in MuJoCo with its geometry
    (capsules and the palm box, every geom of nonzero size) and a site at each nail, where
    handsynth's forward kinematics puts the nail at the zero configuration."""
    exe = handsynth_bin()
    task, path = tmp_path / "t.json", tmp_path / "hand.mjcf.xml"
    for args in (
        ["gen-data", "--subject", "--seed", "4", "--poses", "5", "-o", str(task)],
        ["model", str(task), "--format", "mjcf", "-o", str(path)],
    ):
        r = subprocess.run([exe, *args], capture_output=True, text=True)
        assert r.returncode == 0, f"handsynth {args}: {r.stderr}"
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.ngeom >= 26 and m.njnt == 26
    assert (m.geom_size[:, 0] > 0).all(), m.geom_size
    types = set(m.geom_type.tolist())
    assert {mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_BOX} <= types, types
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    truth = hs.load_task(task).truth_model
    nails = hs.fk_all(truth, np.zeros(truth.dof))
    for k, finger in enumerate(truth.branches):
        s = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{finger}_nail")
        assert s >= 0, finger
        np.testing.assert_allclose(d.site_xpos[s] * 1000.0, nails[k, :3, 3], atol=1e-6)
