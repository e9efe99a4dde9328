"""Dual quaternions, lines and screws through the Python API."""

import math
import pickle

import numpy as np
import pytest

import handsynth as hs

RNG = np.random.default_rng(7)


def random_pose(rng=RNG):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    t = rng.uniform(-100, 100, size=3)
    return hs.DualQuat.from_rotation_translation(q, t)


def quat_to_matrix(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_identity_and_components():
    i = hs.DualQuat()
    np.testing.assert_array_equal(i.to_array(), [1, 0, 0, 0, 0, 0, 0, 0])
    assert i == hs.DualQuat.identity()
    q = hs.DualQuat([1, 2, 3, 4, 5, 6, 7, 8])
    np.testing.assert_array_equal(q.real, [1, 2, 3, 4])
    np.testing.assert_array_equal(q.dual, [5, 6, 7, 8])
    # thesis order {q1, q2, q3, q0} + ε{q4, q5, q6, q7}
    np.testing.assert_array_equal(q.to_thesis(), [2, 3, 4, 1, 6, 7, 8, 5])
    assert hs.DualQuat.from_thesis(q.to_thesis()) == q


def test_rotation_translation_matrix_round_trip():
    for _ in range(20):
        p = random_pose()
        m = p.to_matrix()
        assert m.shape == (4, 4) and m.dtype == np.float64
        np.testing.assert_allclose(m[3], [0, 0, 0, 1])
        np.testing.assert_allclose(m[:3, :3], quat_to_matrix(p.rotation()), atol=1e-12)
        np.testing.assert_allclose(m[:3, 3], p.translation(), atol=1e-12)
        np.testing.assert_allclose(p.rotation_matrix(), m[:3, :3], atol=1e-15)
        back = hs.DualQuat.from_matrix(m)
        ang, dist = hs.pose_distance(p, back)
        assert ang < 1e-7 and dist < 1e-9
        assert p.is_unit()
        # from a rotation matrix as well as a quaternion
        r = hs.DualQuat.from_rotation_translation(m[:3, :3], m[:3, 3])
        assert max(hs.pose_distance(p, r)) < 1e-7


def test_points_single_and_batch_match_the_matrix():
    p = random_pose()
    m = p.to_matrix()
    pts = RNG.uniform(-50, 50, size=(100, 3))
    out = p.transform_points(pts)
    assert out.shape == (100, 3)
    np.testing.assert_allclose(out, pts @ m[:3, :3].T + m[:3, 3], atol=1e-10)
    one = p.transform_points(pts[0])
    assert one.shape == (3,)
    np.testing.assert_allclose(one, out[0], atol=1e-12)
    # lists and integer arrays are accepted
    np.testing.assert_allclose(p.transform_points([1, 2, 3]), p.transform_points(np.array([1, 2, 3])))
    np.testing.assert_allclose(p.transform_vectors(pts), pts @ m[:3, :3].T, atol=1e-10)


def test_product_composes_right_to_left():
    a, b = random_pose(), random_pose()
    np.testing.assert_allclose((a * b).to_matrix(), a.to_matrix() @ b.to_matrix(), atol=1e-9)
    x = np.array([3.0, -1.0, 2.0])
    np.testing.assert_allclose(
        (a * b).transform_points(x), a.transform_points(b.transform_points(x)), atol=1e-9
    )
    inv = a.inverse()
    assert max(hs.pose_distance(a * inv, hs.DualQuat())) < 1e-9
    assert max(hs.pose_distance(a.conjugate(), inv)) < 1e-9
    np.testing.assert_allclose((2.0 * a).to_array(), 2.0 * a.to_array())
    np.testing.assert_allclose((a * 2.0).to_array(), 2.0 * a.to_array())
    np.testing.assert_allclose((a + b - b).to_array(), a.to_array(), atol=1e-12)


def test_double_cover_and_alignment():
    a = random_pose()
    neg = -a
    assert neg != a
    assert hs.pose_distance(a, neg) == pytest.approx((0.0, 0.0), abs=1e-7)
    assert neg.aligned_to(a) == a


def test_revolute_exponential_rotates_about_its_axis():
    axis = hs.Line([10.0, 0.0, 0.0], [0.0, 0.0, 2.0])
    q = hs.exp_revolute(axis, math.pi / 2)
    # a point on the axis stays; a point 1 mm off in x goes 1 mm off in y
    np.testing.assert_allclose(q.transform_points([10.0, 0.0, 5.0]), [10, 0, 5], atol=1e-12)
    np.testing.assert_allclose(q.transform_points([11.0, 0.0, 0.0]), [10, 1, 0], atol=1e-12)
    s = q.log()
    assert s.angle == pytest.approx(math.pi / 2)
    assert s.translation == pytest.approx(0.0, abs=1e-12)
    assert s.axis.same_line(axis, 1e-9, 1e-9)
    assert max(hs.pose_distance(s.exp(), q)) < 1e-12


def test_log_exp_round_trip_and_powf():
    for _ in range(20):
        p = random_pose()
        s = p.log()
        assert 0.0 <= s.angle <= math.pi
        assert max(hs.pose_distance(s.exp(), p)) < 1e-8
        half = p.powf(0.5)
        assert max(hs.pose_distance(half * half, p)) < 1e-8


def test_screw_motion():
    axis = hs.Line([0, 0, 0], [0, 1, 0])
    s = hs.ScrewMotion(axis, 0.5, 2.0)
    assert s.pitch == pytest.approx(4.0)
    np.testing.assert_allclose(s.exp().transform_points([0, 0, 0]), [0, 2, 0], atol=1e-12)
    assert s.scaled(2).angle == pytest.approx(1.0)
    assert math.isinf(hs.ScrewMotion(axis, 0.0, 1.0).pitch)


def test_sclerp_endpoints_and_midpoint():
    a, b = random_pose(), random_pose()
    assert max(hs.pose_distance(hs.sclerp(a, b, 0.0), a)) < 1e-9
    assert max(hs.pose_distance(hs.sclerp(a, b, 1.0), b)) < 1e-8
    mid = hs.sclerp(a, b, 0.5)
    ang_am, _ = hs.pose_distance(a, mid)
    ang_mb, _ = hs.pose_distance(mid, b)
    assert ang_am == pytest.approx(ang_mb, abs=1e-9)


def test_product_of_exponentials_matches_the_product():
    axes = [hs.Line(RNG.normal(size=3), RNG.normal(size=3)) for _ in range(4)]
    angles = RNG.uniform(-1, 1, size=4)
    want = hs.DualQuat()
    for l, t in zip(axes, angles):
        want = want * hs.exp_revolute(l, t)
    got = hs.product_of_exponentials(np.array([l.to_array() for l in axes]), angles)
    np.testing.assert_allclose(got.to_array(), want.to_array(), atol=1e-12)


def test_line_queries():
    a = hs.Line([0, 0, 0], [1, 0, 0])
    b = hs.Line([0, 0, 5], [0, 1, 0])
    assert a.distance_to(b) == pytest.approx(5.0)
    assert a.angle_to(b) == pytest.approx(math.pi / 2)
    p, q = a.common_normal(b)
    np.testing.assert_allclose(p, [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(q, [0, 0, 5], atol=1e-12)
    assert a.distance_to_point([3, 4, 0]) == pytest.approx(4.0)
    d = a.distance_to_point([[3, 4, 0], [0, 0, 2]])
    np.testing.assert_allclose(d, [4, 2])
    np.testing.assert_allclose(a.closest_point([[3, 4, 0]]), [[3, 0, 0]])
    l = hs.Line.from_points([1, 2, 3], [1, 2, 4])
    np.testing.assert_allclose(l.point, [1, 2, 0], atol=1e-12)
    np.testing.assert_allclose(l.direction, [0, 0, 1])
    assert l.flipped().same_line(l)
    assert l.flipped().aligned_to(l) == l
    # from_plucker projects onto the Plücker constraints
    m = hs.Line.from_plucker([0, 0, 2], [2, 0, 1])
    assert np.dot(m.direction, m.moment) == pytest.approx(0.0)
    moved = random_pose().transform_line(l)
    assert np.linalg.norm(moved.direction) == pytest.approx(1.0)


def test_transform_line_moves_points_of_the_line():
    p = random_pose()
    l = hs.Line(RNG.normal(size=3) * 10, RNG.normal(size=3))
    on = l.point + 7.0 * l.direction
    moved = p.transform_line(l)
    assert moved.distance_to_point(p.transform_points(on)) < 1e-9


def test_dh_matches_its_definition():
    theta, d, alpha, a = 0.3, 12.0, -0.7, 25.0
    def rz(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    def rx(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])
    def tr(x, y, z):
        m = np.eye(4)
        m[:3, 3] = [x, y, z]
        return m
    want = rz(theta) @ tr(0, 0, d) @ tr(a, 0, 0) @ rx(alpha)
    np.testing.assert_allclose(hs.DualQuat.dh(theta, d, alpha, a).to_matrix(), want, atol=1e-12)


def test_pickle_round_trip():
    p = random_pose()
    assert pickle.loads(pickle.dumps(p)) == p


@pytest.mark.parametrize(
    "bad, words",
    [
        (np.diag([1.0, 1.0, -1.0, 1.0]), "determinant"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "orthonormal"),
        (np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1.0]]), "last row"),
        (np.full((4, 4), np.nan), "finite"),
    ],
)
def test_from_matrix_refuses_non_rigid(bad, words):
    with pytest.raises(hs.HandsynthError, match=words):
        hs.DualQuat.from_matrix(bad)


def test_errors_name_the_argument_and_shape():
    p = hs.DualQuat()
    with pytest.raises(hs.HandsynthError, match=r"points: expected shape \(3,\) or \(N, 3\), got \(2, 4\)"):
        p.transform_points(np.zeros((2, 4)))
    with pytest.raises(hs.HandsynthError, match=r"row 1, column 2 is NaN"):
        p.transform_points([[0, 0, 0], [0, 0, np.nan]])
    with pytest.raises(ValueError, match="zero"):
        hs.Line([0, 0, 0], [0, 0, 0])
    with pytest.raises(hs.HandsynthError, match="components"):
        hs.DualQuat([1, 2, 3])
    with pytest.raises(hs.HandsynthError, match="no inverse"):
        hs.DualQuat([0, 0, 0, 0, 1, 0, 0, 0]).inverse()
    with pytest.raises(hs.HandsynthError, match="quaternion is zero"):
        hs.DualQuat.from_rotation_translation([0, 0, 0, 0])
    with pytest.raises(hs.HandsynthError, match="not a Plücker line"):
        hs.product_of_exponentials([[1, 0, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0]], [0, 0])
    assert issubclass(hs.HandsynthError, ValueError)
