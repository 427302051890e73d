"""Paden-Kahan subproblems and angle wrapping: the fast paths give the same numbers as the plain
definitions (bit for bit where the docstrings say so)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from ikservo.ik.subproblems import rotate, sp1, sp1_cs, sp2, sp2_points, wrap_to_pi


def _edges() -> np.ndarray:
    """Angles at and next to every boundary of wrap_to_pi's exact steps, plus random ones."""
    values = []
    for b in (-5 * np.pi, -3 * np.pi, -np.pi, 0.0, np.pi, 3 * np.pi, 5 * np.pi):
        for direction in (np.inf, -np.inf):
            v = b
            for _ in range(40):
                values.append(v)
                v = np.nextafter(v, direction)
    rng = np.random.default_rng(0)
    values += [*rng.uniform(-12.0, 12.0, 20000), 1e300, -1e300, 1e-300, -0.0]
    return np.array(values)


def test_wrap_to_pi_is_the_modulo_bit_for_bit() -> None:
    for a in _edges():
        expected = float(np.mod(a + np.pi, 2 * np.pi) - np.pi)
        got = wrap_to_pi(float(a))
        assert got == expected, (a, got, expected)
        assert -np.pi <= got <= np.pi  # π itself only by rounding (x mod 2π → 2π)
    assert np.isnan(wrap_to_pi(float("nan")))


def _vec(v: np.ndarray) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


@given(st.integers(0, 2**32 - 1))
def test_sp2_points_are_the_points_of_sp2(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=3), rng.normal(size=3)
    w1, w2 = _vec(a / np.linalg.norm(a)), _vec(b / np.linalg.norm(b))
    u = _vec(rng.normal(size=3))
    t1, t2 = rng.uniform(-np.pi, np.pi, 2)
    v = rotate(w1, t1, rotate(w2, t2, u))  # reachable by construction
    count, c_a, c_b = sp2_points(w1, w2, u, v, 1e-12)
    n, t1a, t2a, t1b, t2b = sp2(w1, w2, u, v, 1e-12)
    assert count == n == 2
    assert (sp1(w1, c_a, v), sp1(w2, u, c_a), sp1(w1, c_b, v), sp1(w2, u, c_b)) == (
        t1a, t2a, t1b, t2b,
    )  # fmt: skip
    for s1, s2 in ((t1a, t2a), (t1b, t2b)):  # each pair solves the subproblem
        np.testing.assert_allclose(rotate(w1, s1, rotate(w2, s2, u)), np.array(v), atol=1e-12)
    assert min(abs(wrap_to_pi(t1a - t1)), abs(wrap_to_pi(t1b - t1))) < 1e-9


@given(st.integers(0, 2**32 - 1))
def test_sp1_cs_is_sp1_with_its_cosine_and_sine(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=3)
    w, u = _vec(a / np.linalg.norm(a)), _vec(rng.normal(size=3))
    v = rotate(w, float(rng.uniform(-np.pi, np.pi)), u)
    theta, c, s = sp1_cs(w, u, v)
    assert theta == sp1(w, u, v)
    assert abs(c - np.cos(theta)) < 4e-16 and abs(s - np.sin(theta)) < 4e-16


def test_sp1_cs_on_the_axis() -> None:
    w = (0.0, 0.0, 1.0)
    assert sp1_cs(w, (0.0, 0.0, 2.0), (1.0, 0.0, 0.0)) == (0.0, 1.0, 0.0)  # any θ: 0
