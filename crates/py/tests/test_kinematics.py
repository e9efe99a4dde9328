"""Tree models and forward kinematics through the Python API."""

import threading
import time

import numpy as np
import pytest

import handsynth as hs

RNG = np.random.default_rng(11)


@pytest.fixture(scope="module")
def hand():
    return hs.nominal_hand()


def random_q(model, n=None, rng=RNG):
    shape = (model.dof,) if n is None else (n, model.dof)
    return rng.uniform(model.lower, model.upper, size=shape)


def test_nominal_hand_shape(hand):
    assert hand.dof == 26
    assert hand.branches == ["index", "middle", "third", "fourth", "thumb"]
    assert hand.n_common == 3
    assert hand.joints_per_branch == [4, 4, 5, 5, 5]
    assert len(hand.joint_names) == 26 and hand.joint_names[0].startswith("common/")
    assert hand.axes.shape == (26, 6)
    np.testing.assert_allclose(np.linalg.norm(hand.axes[:, :3], axis=1), 1.0)
    np.testing.assert_allclose(np.einsum("ij,ij->i", hand.axes[:, :3], hand.axes[:, 3:]), 0.0, atol=1e-9)
    assert hand.lower.shape == hand.upper.shape == (26,)
    assert np.all(hand.lower <= hand.upper)
    assert hand.tools.shape == (5, 4, 4)
    hand.validate()
    assert hand == hs.nominal_hand()
    assert "dof=26" in repr(hand)


def test_fk_at_zero_is_the_tools(hand):
    np.testing.assert_allclose(hs.fk_all(hand, np.zeros(26)), hand.tools, atol=1e-12)


def test_fk_equals_the_chain_product(hand):
    """Each branch's pose is the product of its chain's exponentials times its tool."""
    axes = [hs.Line.from_plucker(a[:3], a[3:]) for a in hand.axes]
    for q in random_q(hand, 5):
        poses = hand.fk_all(q)
        for k, name in enumerate(hand.branches):
            g = hs.DualQuat()
            for i in hand.chain_indices(name):
                g = g * hs.exp_revolute(axes[i], q[i])
            g = g * hand.tool(k)
            np.testing.assert_allclose(poses[k], g.to_matrix(), atol=1e-9)


def test_batch_equals_single(hand):
    qs = random_q(hand, 7)
    batch = hs.fk_all(hand, qs)
    assert batch.shape == (7, 5, 4, 4)
    for i, q in enumerate(qs):
        np.testing.assert_allclose(batch[i], hs.fk_all(hand, q), atol=0)
    ax = hs.axes_at(hand, qs)
    assert ax.shape == (7, 26, 6)
    np.testing.assert_allclose(ax[3], hand.axes_at(qs[3]), atol=0)


def test_axes_at_zero_and_invariance(hand):
    np.testing.assert_allclose(hs.axes_at(hand, np.zeros(26)), hand.axes, atol=1e-12)
    # the first joint's axis never moves; turning it keeps every nail's distance to it
    q = np.zeros(26)
    q[0] = 0.4
    first = hs.Line.from_plucker(hand.axes[0, :3], hand.axes[0, 3:])
    np.testing.assert_allclose(hs.axes_at(hand, q)[0], hand.axes[0], atol=1e-12)
    moved = hs.fk_all(hand, q)
    for k in range(5):
        before = first.distance_to_point(hand.tools[k, :3, 3])
        after = first.distance_to_point(moved[k, :3, 3])
        assert after == pytest.approx(before, abs=1e-9)
        # and rotates it by exactly the joint angle
        ang, _ = hs.pose_distance(hs.DualQuat.from_matrix(hand.tools[k]), hs.DualQuat.from_matrix(moved[k]))
        assert ang == pytest.approx(0.4, abs=1e-9)


def test_reconfigured_keeps_relative_motion(hand):
    q0, dq = random_q(hand), RNG.uniform(-0.05, 0.05, size=26)
    r = hand.reconfigured(q0)
    np.testing.assert_allclose(r.fk_all(np.zeros(26)), hand.fk_all(q0), atol=1e-9)
    np.testing.assert_allclose(r.fk_all(dq), hand.fk_all(q0 + dq), atol=1e-9)
    np.testing.assert_allclose(r.lower, hand.lower - q0)


def test_with_axes_and_select(hand):
    axes = hand.axes.copy()
    axes[0] = [0, 0, 1, 5, 0, 0]
    m = hand.with_axes(axes)
    np.testing.assert_allclose(m.axes[0], axes[0])
    assert m != hand
    sub = hand.select_branches(["thumb", "index"])
    assert sub.branches == ["thumb", "index"] and sub.dof == 3 + 5 + 4
    with pytest.raises(hs.HandsynthError, match="unknown branch `pinky`.*index, middle"):
        hand.select_branches(["pinky"])
    with pytest.raises(hs.HandsynthError, match="unknown branch"):
        hand.tool("pinky")
    with pytest.raises(hs.HandsynthError, match="out of range"):
        hand.tool(9)
    with pytest.raises(hs.HandsynthError, match=r"25 rows for a model of 26"):
        hand.with_axes(axes[:25])
    bad = axes.copy()
    bad[4, :3] = [0, 0, 2]
    with pytest.raises(hs.HandsynthError, match="row 4 is not a Plücker line"):
        hand.with_axes(bad)


def test_fk_refuses_bad_configurations(hand):
    with pytest.raises(hs.HandsynthError, match=r"q: expected shape \(26,\) or \(N, 26\), got \(25,\)"):
        hs.fk_all(hand, np.zeros(25))
    with pytest.raises(hs.HandsynthError, match=r"got \(2, 3, 26\)"):
        hs.fk_all(hand, np.zeros((2, 3, 26)))
    q = np.zeros((3, 26))
    q[2, 5] = np.inf
    with pytest.raises(hs.HandsynthError, match="row 2, column 5 is inf"):
        hs.axes_at(hand, q)
    # an empty batch is a valid batch
    assert hs.fk_all(hand, np.zeros((0, 26))).shape == (0, 5, 4, 4)


def test_fk_releases_the_gil(hand):
    """While a long batched FK runs in a thread, this thread keeps running Python code."""
    qs = random_q(hand, 200_000)
    state = {"inside": False, "done": False, "ticks": 0}

    def work():
        state["inside"] = True
        hs.fk_all(hand, qs)
        state["done"] = True

    t = threading.Thread(target=work)
    t.start()
    while not state["inside"]:
        time.sleep(0)
    ticks = 0
    while not state["done"]:
        ticks += 1
    t.join()
    # with the GIL held for the whole call this loop could only run between the flag and
    # the call; released, it spins for the whole computation
    assert ticks > 10_000
