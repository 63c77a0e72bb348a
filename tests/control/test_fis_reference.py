"""The exact evaluator against scikit-fuzzy's ControlSystem and a sampled centroid."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from skfuzzy import control

from _fis_cases import SHAPES, one_input_fis, random_fis
from testbed.control.fis.evaluate import MamdaniFIS, evaluate
from testbed.control.fis.reference import evaluate_sampled, skfuzzy_evaluate, to_skfuzzy
from testbed.control.fis.structure import FISParams

# Measured max |ours - skfuzzy| over the 200 inputs below: 1.9e-08 (n_points=20001; skfuzzy's
# sampled universe misses the kinks where one term's edge crosses another's plateau, so its
# error is O(dx^2)); with seeds 0..10 the worst was 4.0e-07. 2001 points give ~1e-5.
_SKFUZZY_ATOL = 1e-6


_SKFUZZY_POINTS = 20001


# evaluate_sampled on a 400001-point universe is exact up to its own O(dx^2) sampling error;
# measured max difference 1.5e-10.
_SAMPLED_ATOL = 2e-9


_SAMPLED_POINTS = 400001


# skfuzzy 0.5.0 calls np.maximum(a, b, out) positionally, deprecated in NumPy 2.4.
pytestmark = pytest.mark.filterwarnings("ignore:Passing more than 2 positional:DeprecationWarning")


def test_agrees_with_skfuzzy_control_system_simulation():
    rng = np.random.default_rng(0)
    worst, n_rows = 0.0, 0
    for shape in SHAPES:
        fis = random_fis(rng, *shape)
        x = rng.uniform(-1.2, 1.2, (50, fis.structure.n_inputs))
        ours, fired = evaluate(fis.structure, fis.params, x)
        ref = skfuzzy_evaluate(fis, x, n_points=_SKFUZZY_POINTS)
        np.testing.assert_array_equal(np.isnan(ref).any(axis=1), ~fired)
        assert fired.mean() > 0.5
        worst = max(worst, float(np.abs(ours[fired] - ref[fired]).max()))
        n_rows += len(x)
    assert n_rows >= 200
    assert worst <= _SKFUZZY_ATOL


@pytest.mark.parametrize("seed", range(3))
def test_agrees_with_sampled_reference_on_a_fine_universe(seed):
    rng = np.random.default_rng(100 + seed)
    for shape in SHAPES:
        fis = random_fis(rng, *shape, min_side=0.02)
        x = rng.uniform(-1.2, 1.2, (8, fis.structure.n_inputs))
        mfs = fis.params.output_mfs[0]
        universes = [np.linspace(m[:, 0].min(), m[:, 2].max(), _SAMPLED_POINTS) for m in mfs]
        ours, fired = evaluate(fis.structure, fis.params, x, default=-1.0)
        ref, ref_fired = evaluate_sampled(fis.structure, fis.params, x, universes, default=-1.0)
        np.testing.assert_array_equal(fired, ref_fired)
        np.testing.assert_allclose(ours, ref, rtol=0.0, atol=_SAMPLED_ATOL)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 5), st.integers(1, 4))
def test_property_exact_equals_sampled_for_many_output_terms(seed, n_terms, n_in_terms):
    rng = np.random.default_rng(seed)
    fis = random_fis(rng, 1, n_in_terms, 1, n_terms, min_side=0.05)
    x = rng.uniform(-1.0, 1.0, (4, 1))
    mfs = fis.params.output_mfs[0, 0]
    universe = np.linspace(mfs[:, 0].min(), mfs[:, 2].max(), 100001)
    ours, fired = evaluate(fis.structure, fis.params, x)
    ref, _ = evaluate_sampled(fis.structure, fis.params, x, universe)
    np.testing.assert_allclose(ours[fired], ref[fired], rtol=0.0, atol=1e-6)


def test_all_weights_zero_gives_default_and_skfuzzy_nan():
    rng = np.random.default_rng(3)
    fis = random_fis(rng, 2, 3, 2, 3)
    p = fis.params
    zero = MamdaniFIS(
        fis.structure,
        FISParams(p.input_mfs, p.output_mfs, p.consequents, np.zeros_like(p.weights)),
    )
    x = rng.uniform(-1.0, 1.0, (6, 2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        y, fired = evaluate(zero.structure, zero.params, x, default=[0.25, -3.0])
    assert not fired.any()
    np.testing.assert_array_equal(y, np.tile([0.25, -3.0], (6, 1)))
    assert np.isnan(skfuzzy_evaluate(zero, x, n_points=201)).all()


def test_input_outside_every_antecedent_gives_default_and_skfuzzy_raises():
    # Terms cover only [0, 0.4]; x = 0.9 has zero membership everywhere.
    fis = one_input_fis(
        [[0.0, 1.0, 2.0], [1.0, 2.0, 3.0]], [1.0, 1.0], in_mfs=((0.0, 0.1, 0.2), (0.2, 0.3, 0.4))
    )
    x = np.array([[0.9], [0.15], [0.9]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        y, fired = evaluate(fis.structure, fis.params, x, default=7.0)
    np.testing.assert_array_equal(fired, [False, True, False])
    assert y[0, 0] == y[2, 0] == 7.0
    assert y[1, 0] == pytest.approx(1.0)
    ref = skfuzzy_evaluate(fis, x, n_points=201)
    np.testing.assert_array_equal(np.isnan(ref[:, 0]), [True, False, True])
    # A strict skfuzzy simulation raises instead of returning NaN.
    sim = control.ControlSystemSimulation(to_skfuzzy(fis, 201), lenient=False)
    sim.input["x"] = 0.9
    with pytest.raises(ValueError, match="empty"):
        sim.compute()
