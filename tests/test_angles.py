"""The angle wrap (epuck_swarm/angles.py): one formula for floats and arrays."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from epuck_swarm.angles import wrap, wrap_array

_angles = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


def test_known_values():
    assert wrap(0.0) == 0.0
    assert wrap(math.pi) == -math.pi  # [-pi, pi): pi folds to -pi
    assert wrap(-math.pi) == -math.pi
    assert wrap(3 * math.pi / 2) == -math.pi / 2
    assert wrap_array(np.array([math.pi, -3 * math.pi / 2])).tolist() == [-math.pi, math.pi / 2]


@given(st.lists(_angles, min_size=1, max_size=20))
def test_float_and_array_fold_to_the_same_bits_as_the_old_formula(values):
    old = [(a + math.pi) % (2 * math.pi) - math.pi for a in values]
    assert [wrap(a) for a in values] == old
    assert wrap_array(np.array(values)).tolist() == old
    for a, w in zip(values, old, strict=True):
        assert -math.pi <= w <= math.pi
        assert math.isclose(math.remainder(a - w, 2 * math.pi), 0.0, abs_tol=1e-6)
