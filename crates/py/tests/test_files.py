"""Model and task files, and synthetic data generation."""

import inspect
import json
import os

import numpy as np
import pytest

import handsynth as hs


@pytest.fixture(scope="module")
def subject():
    return hs.random_subject(hs.nominal_hand(), seed=4)


def test_subject_defaults_are_the_library_defaults():
    sig = inspect.signature(hs.random_subject)
    names = ["scale_min", "scale_max", "tilt_deg", "offset_mm"]
    assert tuple(sig.parameters[n].default for n in names) == hs.subject_defaults()


def test_random_subject_is_seeded_and_differs_from_nominal(subject):
    nominal = hs.nominal_hand()
    assert subject == hs.random_subject(nominal, seed=4)
    assert subject != hs.random_subject(nominal, seed=5)
    assert subject.dof == nominal.dof and subject.branches == nominal.branches
    tilt = [
        hs.Line.from_plucker(a[:3], a[3:]).angle_to(hs.Line.from_plucker(b[:3], b[3:]))
        for a, b in zip(subject.axes, nominal.axes)
    ]
    assert 0 < max(tilt) <= np.radians(5.0) + 1e-12
    flat = hs.random_subject(nominal, scale_min=1, scale_max=1, tilt_deg=0, offset_mm=0)
    np.testing.assert_allclose(flat.axes, nominal.axes, atol=1e-9)
    with pytest.raises(hs.HandsynthError, match="tilt 120 deg must be in"):
        hs.random_subject(nominal, tilt_deg=120)


def test_generate_angles_and_task(subject):
    a = hs.generate_angles(subject, poses=20, zero=True, seed=3)
    assert a.shape == (20, 26)
    assert not a[0].any()
    assert np.all(a >= subject.lower - 1e-12) and np.all(a <= subject.upper + 1e-12)
    np.testing.assert_array_equal(a, hs.generate_angles(subject, poses=20, zero=True, seed=3))
    s = hs.generate_angles(subject, poses=3, smooth=True)
    np.testing.assert_allclose(s[0], subject.lower)
    np.testing.assert_allclose(s[2], subject.upper)
    task = hs.generate_task(subject, poses=20, zero=True, seed=3)
    assert task.n_frames == 20 and task.truth_model == subject
    np.testing.assert_array_equal(task.truth_angles, a)
    np.testing.assert_allclose(task.poses, hs.fk_all(subject, a), atol=1e-9)
    with pytest.raises(hs.HandsynthError, match="at least 1"):
        hs.generate_task(subject, poses=0)


def test_model_json_and_urdf_round_trip(subject, tmp_path):
    text = subject.to_json()
    assert json.loads(text)["schema"] == "handsynth.model/1"
    assert hs.TreeModel.from_json(text) == subject
    p = tmp_path / "subject.json"
    hs.save_model(subject, p)
    assert hs.load_model(p) == subject
    assert hs.load_model(str(p)) == subject
    u = tmp_path / "subject.urdf"
    hs.save_model(subject, u)
    assert "<robot" in u.read_text()
    back = hs.load_model(u)
    assert back.dof == subject.dof and back.branches == subject.branches
    q = hs.generate_angles(subject, poses=5)
    np.testing.assert_allclose(hs.fk_all(back, q), hs.fk_all(subject, q), atol=1e-6)
    assert hs.TreeModel.from_urdf(subject.to_urdf()).dof == 26


def test_task_json_and_thesis_round_trip(subject, tmp_path):
    task = hs.generate_task(subject, poses=6, seed=2)
    assert hs.Task.from_json(task.to_json()) == task
    p = tmp_path / "task.json"
    hs.save_task(task, p)
    assert hs.load_task(p) == task
    d = tmp_path / "thesis"
    d.mkdir()
    files = hs.save_task_thesis(task, d)
    assert all(isinstance(f, str) and os.path.exists(f) for f in files)
    assert any(f.endswith("FK.txt") for f in files)
    back = hs.load_task(d)
    assert back.n_frames == 6 and back.branches == task.branches
    np.testing.assert_allclose(back.poses, task.poses, atol=1e-6)


def test_file_errors_name_the_file(tmp_path):
    missing = tmp_path / "nope.json"
    with pytest.raises(FileNotFoundError, match="nope.json"):
        hs.load_model(missing)
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "handsynth.model/1", "name": 3}')
    with pytest.raises(hs.HandsynthError, match=r"bad.json"):
        hs.load_model(bad)
    other = tmp_path / "other.json"
    other.write_text('{"schema": "something/9"}')
    with pytest.raises(hs.HandsynthError, match=r"other.json: schema is `something/9`"):
        hs.load_model(other)
    with pytest.raises(hs.HandsynthError, match="<string>"):
        hs.Task.from_json("{")
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.raises(OSError, match="a-file"):
        hs.save_model(hs.nominal_hand(), blocker / "model.json")
