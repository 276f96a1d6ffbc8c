import numpy as np

from synth_render.hand import point_segment_distance
from synth_render.visibility import _segment_hits_box, _segment_segment_distance


def _brute(p0, p1, q0, q1, n=801):
    s = np.linspace(0, 1, n)
    a = p0 + s[:, None] * (p1 - p0)
    b = q0 + s[:, None] * (q1 - q0)
    return np.linalg.norm(a[:, None] - b[None], axis=2).min()


def test_segment_distances_match_brute_force(rng):
    for _ in range(30):
        p0, p1, q0, q1 = rng.normal(size=(4, 3))
        d = _segment_segment_distance(p0, p1, q0, q1)
        assert abs(d - _brute(p0, p1, q0, q1)) < 5e-3
    # parallel segments
    d = _segment_segment_distance(
        np.zeros(3), np.array([1.0, 0, 0]), np.array([0.5, 1, 0]), np.array([2.0, 1, 0])
    )
    assert abs(d - 1.0) < 1e-12
    assert (
        abs(point_segment_distance(np.array([0.5, 2, 0]), np.zeros(3), np.array([1.0, 0, 0])) - 2.0)
        < 1e-12
    )


def test_segment_box_slab_test():
    half = np.array([1.0, 2.0, 3.0])
    assert _segment_hits_box(np.array([-5.0, 0, 0]), np.array([5.0, 0, 0]), half)
    assert not _segment_hits_box(np.array([-5.0, 2.5, 0]), np.array([5.0, 2.5, 0]), half)
    assert not _segment_hits_box(np.array([-5.0, 0, 0]), np.array([-2.0, 0, 0]), half)
    assert _segment_hits_box(np.array([0.0, 0, 0]), np.array([0.0, 0, 9]), half)  # from inside
