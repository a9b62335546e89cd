"""The hand tracker's line fit (the monitor's velocity and noise estimates rest on it)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from cellbrain.hand_tracking import _fit

coordinate = st.floats(-2.0, 2.0, allow_nan=False)
readings = st.lists(
    st.tuples(st.floats(0.0, 0.2), st.tuples(coordinate, coordinate, coordinate)), min_size=2, max_size=12
).map(lambda steps: [(sum(dt for dt, _ in steps[: i + 1]), p) for i, (_, p) in enumerate(steps)])


def one_sum_per_axis(rs):
    """The fit as written before it was fused: one ``sum()`` per axis and quantity."""
    n = len(rs)
    ts = [t for t, _ in rs]
    mean_t = sum(ts) / n
    dts = [t - mean_t for t in ts]
    den = sum([d**2 for d in dts]) or 1e-12
    line, squares = [], 0.0
    for axis in range(3):
        xs = [p[axis] for _, p in rs]
        mean_x = sum(xs) / n
        k = sum([d * (x - mean_x) for d, x in zip(dts, xs, strict=True)]) / den
        line.append((mean_x, k))
        squares += sum([(x - mean_x - k * d) ** 2 for d, x in zip(dts, xs, strict=True)])
    dof = 3 * (n - 2)
    return line, math.sqrt(squares / dof) * math.sqrt(3) if dof > 0 else 0.0


@given(readings)
def test_the_fused_fit_gives_the_figures_of_one_sum_per_axis_to_the_last_bit(rs):
    assert _fit(rs) == one_sum_per_axis(rs)


@given(readings)
def test_the_fit_is_the_least_squares_line(rs):
    line, scatter = _fit(rs)
    t = np.array([r[0] for r in rs])
    p = np.array([r[1] for r in rs])
    if np.ptp(t) < 1e-3:  # one instant: no slope to compare
        return
    design = np.column_stack([np.ones_like(t), t - t.mean()])
    coef, *_ = np.linalg.lstsq(design, p, rcond=None)
    for axis in range(3):
        assert math.isclose(line[axis][0], coef[0, axis], abs_tol=1e-9)
        assert math.isclose(line[axis][1], coef[1, axis], rel_tol=1e-6, abs_tol=1e-6)
    residual = p - design @ coef
    expected = math.sqrt((residual**2).sum() / (3 * (len(rs) - 2))) * math.sqrt(3) if len(rs) > 2 else 0.0
    assert math.isclose(scatter, expected, rel_tol=1e-6, abs_tol=1e-9)
