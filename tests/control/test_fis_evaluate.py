"""The exact batched Mamdani evaluator: memberships, analytic centroids, batching, validation."""


import numpy as np
import pytest
import skfuzzy
from hypothesis import given, settings
from hypothesis import strategies as st

from _fis_cases import names, one_input_fis, random_fis, speed_fis
from testbed.control.fis.evaluate import MamdaniFIS, evaluate, evaluate_many, triangle
from testbed.control.fis.reference import skfuzzy_evaluate
from testbed.control.fis.structure import FISParams, FISStructure, Variable, grid_antecedents

# skfuzzy 0.5.0 calls np.maximum(a, b, out) positionally, deprecated in NumPy 2.4.
pytestmark = pytest.mark.filterwarnings("ignore:Passing more than 2 positional:DeprecationWarning")


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-5, 5), min_size=3, max_size=3).map(sorted),
    st.lists(st.floats(-6, 6), min_size=1, max_size=20),
    st.sampled_from(["none", "left", "right", "both"]),
)
def test_triangle_matches_skfuzzy_trimf(abc, xs, degenerate):
    a, b, c = abc
    if degenerate in ("left", "both"):
        a = b
    if degenerate in ("right", "both"):
        c = b
    xs = np.array(xs + [a, b, c])
    np.testing.assert_array_equal(triangle(xs, [a, b, c]), skfuzzy.trimf(xs, [a, b, c]))


def test_single_full_strength_rule_gives_the_peak():
    fis = one_input_fis([[1.0, 2.0, 3.0], [5.0, 6.0, 9.0]], [1.0, 1.0])
    assert fis.evaluate([0.0]) == pytest.approx([2.0], abs=1e-15)


def test_clipped_triangle_is_a_trapezoid_with_known_centroid():
    # (0, 1, 3) clipped at 0.5: triangles 0.125 @ 1/3 and 0.25 @ 7/3, rectangle 0.75 @ 1.25.
    fis = one_input_fis([[0.0, 1.0, 3.0], [5.0, 6.0, 9.0]], [0.5, 0.0])
    assert fis.evaluate([0.0]) == pytest.approx([25.0 / 18.0], abs=1e-15)


def test_two_disjoint_clipped_triangles_give_the_area_weighted_centroid():
    # x = 0.5 fires both rules at 0.5; weights 1 and 0.5 clip at 0.5 and 0.25.
    # (0, 1, 2) at 0.5: area 0.75 @ 1; (4, 6, 8) at 0.25: area 0.875 @ 6.
    fis = one_input_fis([[0.0, 1.0, 2.0], [4.0, 6.0, 8.0]], [1.0, 0.5])
    expected = (0.75 * 1.0 + 0.875 * 6.0) / (0.75 + 0.875)
    assert fis.evaluate([0.5]) == pytest.approx([expected], abs=1e-14)


@pytest.mark.parametrize("w", [0.3, 0.7, 1.0, 1.3, 2.5, 1 / 3, 0.1234567])
def test_lowest_speed_term_alone_gives_exactly_zero(w):
    fis = speed_fis(w)
    x = np.linspace(0.0, 0.999, 37)[:, None]  # term "stop" fires at every strength in (0, 1]
    y, fired = evaluate(fis.structure, fis.params, x)
    assert fired.all()
    assert np.all(y == 0.0)
    # skfuzzy agrees (its universe holds all kinks of a lone trapezoid)
    assert np.abs(skfuzzy_evaluate(fis, x[::6], n_points=201)).max() < 1e-12


def test_inputs_are_clipped_into_the_universe():
    fis = one_input_fis([[0.0, 1.0, 3.0], [2.0, 4.0, 5.0]], [1.0, 0.7])
    np.testing.assert_array_equal(fis.evaluate([[-3.0], [7.0]]), fis.evaluate([[0.0], [1.0]]))


def test_batched_parameters_equal_single_calls():
    rng = np.random.default_rng(7)
    fis_list = [random_fis(rng, 2, 3, 2, 3) for _ in range(16)]
    structure = FISStructure(
        fis_list[0].structure.inputs, fis_list[0].structure.outputs, grid_antecedents(2, 3)
    )
    batch = FISParams.stack([f.params for f in fis_list])
    assert batch.batch == 16
    x = rng.uniform(-1.0, 1.0, (16, 2))
    y, fired = evaluate(structure, batch, x)
    # bitwise: a row's result does not depend on the other rows of its batch
    for r, fis in enumerate(fis_list):
        y1, fired1 = evaluate(structure, fis.params, x[r : r + 1])
        assert fired1[0] == fired[r]
        np.testing.assert_array_equal(y[r], y1[0])
        np.testing.assert_array_equal(fis.evaluate(x[r]), y1[0])
    # one input row broadcast against the whole batch
    yb, _ = evaluate(structure, batch, x[:1])
    singles = [evaluate(structure, batch.row(r), x[:1])[0][0] for r in range(16)]
    np.testing.assert_array_equal(yb, np.array(singles))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rows_are_bitwise_independent_of_the_rest_of_the_batch(seed):
    """Any subset of a batch, single rows included, gives bitwise the same rows.

    This is what lets lockstep training batch episodes freely: an episode's commands, and so
    its whole trajectory, do not depend on which other episodes share its batch.
    """
    rng = np.random.default_rng(seed)
    fis_list = [random_fis(rng, 2, 3, 2, 3) for _ in range(48)]
    structure = fis_list[0].structure
    batch = FISParams.stack([f.params for f in fis_list])
    x = rng.uniform(-1.2, 1.2, (48, 2))
    y, _ = evaluate(structure, batch, x)
    for size in (1, 2, 3, 7, 20, 47):
        rows = np.sort(rng.choice(48, size, replace=False))
        sub = FISParams.stack([batch.row(int(r)) for r in rows])
        np.testing.assert_array_equal(evaluate(structure, sub, x[rows])[0], y[rows])


def test_evaluate_many_equals_separate_calls():
    rng = np.random.default_rng(11)
    first = random_fis(rng, 2, 3, 2, 3)
    wide = FISStructure(  # same rules, other universes (inputs clipped differently)
        tuple(Variable(f"w{i}", -0.5, 0.5, names("t", 3)) for i in range(2)),
        first.structure.outputs, grid_antecedents(2, 3))
    p1 = FISParams.stack([random_fis(rng, 2, 3, 2, 3).params for _ in range(5)])
    p2 = FISParams.stack([random_fis(rng, 2, 3, 2, 3).params for _ in range(3)])
    x1, x2 = rng.uniform(-1.5, 1.5, (5, 2)), rng.uniform(-1.5, 1.5, (3, 2))
    (y1, f1), (y2, f2) = evaluate_many((first.structure, wide), FISParams.stack([p1, p2]),
                                       (x1, x2))
    np.testing.assert_array_equal(y1, evaluate(first.structure, p1, x1)[0])
    np.testing.assert_array_equal(y2, evaluate(wide, p2, x2)[0])
    np.testing.assert_array_equal(f2, evaluate(wide, p2, x2)[1])
    with pytest.raises(ValueError, match="stacked input rows"):
        evaluate_many((first.structure, wide), p1, (x1, x2))
    other = random_fis(rng, 1, 3, 2, 3).structure
    with pytest.raises(ValueError, match="same shape and rules"):
        evaluate_many((first.structure, other), FISParams.stack([p1, p2]), (x1, x2))


def test_partially_batched_parameters_broadcast():
    rng = np.random.default_rng(8)
    base = random_fis(rng, 2, 3, 2, 3)
    p = base.params
    weights = rng.uniform(0.05, 1.0, (5, 9))
    batch = FISParams(p.input_mfs, p.output_mfs, p.consequents, weights)
    x = rng.uniform(-1.0, 1.0, (5, 2))
    y, _ = evaluate(base.structure, batch, x)
    for r in range(5):
        single = FISParams(p.input_mfs, p.output_mfs, p.consequents, weights[r : r + 1])
        np.testing.assert_allclose(y[r], evaluate(base.structure, single, x[r])[0][0], atol=1e-13)


def test_params_validation():
    ok = dict(
        input_mfs=np.zeros((1, 1, 2, 3)) + [0.0, 0.5, 1.0],
        output_mfs=np.zeros((1, 1, 2, 3)) + [0.0, 0.5, 1.0],
        consequents=np.zeros((1, 2, 1), dtype=int),
        weights=np.ones((1, 2)),
    )
    FISParams(**ok)
    bad = [
        ("input_mfs", ok["input_mfs"][..., ::-1], "a <= b <= c"),
        ("output_mfs", ok["output_mfs"] * [1.0, 0.0, 1.0], "a < b < c"),
        ("consequents", ok["consequents"] + 2, "term indices"),
        ("consequents", ok["consequents"].astype(float), "integer"),
        ("weights", -ok["weights"], r"\[0, 1\]"),
        ("weights", np.ones((3, 2)), None),
        ("input_mfs", ok["input_mfs"][0], "4 dimensions"),
    ]
    for key, value, message in bad:
        if message is None:  # a batch of 3 broadcasts against leading dimensions of 1
            assert FISParams(**{**ok, key: value}).batch == 3
            continue
        with pytest.raises(ValueError, match=message):
            FISParams(**{**ok, key: value})
    with pytest.raises(ValueError, match="leading dimensions"):
        FISParams(**{**ok, "weights": np.ones((3, 2)), "consequents": np.zeros((2, 2, 1), int)})
    structure = FISStructure(
        (Variable("x", 0, 1, ("a", "b")),), (Variable("y", 0, 1, ("c", "d")),), [[0], [1]]
    )
    with pytest.raises(ValueError, match="x must have shape"):
        evaluate(structure, FISParams(**ok), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="structure needs"):
        three_rules = {**ok, "weights": np.ones((1, 3)), "consequents": np.zeros((1, 3, 1), int)}
        evaluate(structure, FISParams(**three_rules), [[0.5]])
    with pytest.raises(ValueError, match="same number of terms"):
        inputs = (Variable("x", 0, 1, ("a",)), Variable("z", 0, 1, ("a", "b")))
        FISStructure(inputs, (Variable("y", 0, 1, ("c",)),), [[0, 0]])
    with pytest.raises(ValueError, match="unique"):
        FISStructure((Variable("x", 0, 1, ("a",)),), (Variable("x", 0, 1, ("c",)),), [[0]])
    with pytest.raises(ValueError, match="R == 1"):
        MamdaniFIS(structure, FISParams.stack([FISParams(**ok)] * 2))


def test_mamdani_fis_evaluate_shapes():
    fis = random_fis(np.random.default_rng(13), 2, 3, 2, 3)
    assert fis.evaluate([0.1, 0.2]).shape == (2,)
    assert fis.evaluate(np.zeros((5, 2))).shape == (5, 2)
    y, fired = evaluate(fis.structure, fis.params, np.zeros((5, 2)))
    assert y.shape == (5, 2) and fired.shape == (5,) and y.flags.c_contiguous
    y, fired = evaluate(fis.structure, fis.params, np.zeros((0, 2)))
    assert y.shape == (0, 2) and fired.shape == (0,)
    y, fired = evaluate(fis.structure, fis.params, [[np.nan, 0.0]], default=-1.0)
    assert not fired[0] and np.all(y == -1.0)
