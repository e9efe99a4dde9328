"""Tasks built from numpy poses."""

import numpy as np
import pytest

import handsynth as hs


@pytest.fixture(scope="module")
def hand():
    return hs.nominal_hand()


def test_task_from_fk_output(hand):
    rng = np.random.default_rng(3)
    q = rng.uniform(hand.lower, hand.upper, size=(6, hand.dof))
    poses = hs.fk_all(hand, q)
    t = hs.Task(hand.branches, poses, frame_names=[f"img{i}.png" for i in range(6)])
    assert t.n_frames == 6 and t.branches == hand.branches
    assert t.pose_frame == "model"
    np.testing.assert_allclose(t.poses, poses, atol=1e-12)
    assert t.observed.shape == (6, 5) and t.observed.all()
    assert t.truth_model is None and t.truth_angles is None
    tt = t.with_truth(hand, q)
    assert tt.truth_model == hand
    np.testing.assert_array_equal(tt.truth_angles, q)
    assert "observed=30/30" in repr(t)
    # pose_frame is the third positional parameter, as the docs list it.
    cam = hs.Task(hand.branches, poses, "camera")
    assert cam.pose_frame == "camera"
    with pytest.raises(TypeError):
        hs.Task(hand.branches, poses, "camera", [f"img{i}.png" for i in range(6)])


def test_missing_poses_are_nan(hand):
    poses = hs.fk_all(hand, np.zeros((3, hand.dof)))
    poses[1, 2] = np.nan
    t = hs.Task(hand.branches, poses, pose_frame="camera")
    assert t.pose_frame == "camera"
    assert not t.observed[1, 2] and t.observed.sum() == 14
    assert np.isnan(t.poses[1, 2]).all()
    np.testing.assert_allclose(t.poses[0], poses[0], atol=1e-12)


def test_bad_tasks_are_refused_with_the_place(hand):
    poses = hs.fk_all(hand, np.zeros((3, hand.dof)))
    bad = poses.copy()
    bad[2, 1, 0, 0] = 2.0
    with pytest.raises(hs.HandsynthError, match=r"poses: frame 2, branch `middle`: rotation is not orthonormal"):
        hs.Task(hand.branches, bad)
    half = poses.copy()
    half[0, 0, 0, 0] = np.nan
    with pytest.raises(hs.HandsynthError, match=r"frame 0, branch `index`.*finite"):
        hs.Task(hand.branches, half)
    with pytest.raises(hs.HandsynthError, match=r"expected shape \(m, 4, 4, 4\).*got \(3, 5, 4, 4\)"):
        hs.Task(hand.branches[:4], poses)
    with pytest.raises(hs.HandsynthError, match="pose_frame"):
        hs.Task(hand.branches, poses, pose_frame="world")
    with pytest.raises(hs.HandsynthError, match="2 frame names for 3 frames"):
        hs.Task(hand.branches, poses, frame_names=["a", "b"])
    t = hs.Task(hand.branches, poses)
    with pytest.raises(hs.HandsynthError, match="truth has angles for 2 frames, the task has 3"):
        t.with_truth(hand, np.zeros((2, hand.dof)))
