"""Tests for the exact Mamdani evaluator and its skfuzzy / MATLAB / dict exports."""

import dataclasses
import json
import warnings

import numpy as np
import pytest
import skfuzzy
from hypothesis import given, settings
from hypothesis import strategies as st
from skfuzzy import control

from testbed.fis import (
    FISParams,
    FISStructure,
    MamdaniFIS,
    Variable,
    evaluate,
    evaluate_many,
    evaluate_sampled,
    grid_antecedents,
    triangle,
)
from testbed.fis_export import (
    FISFileError,
    fis_from_dict,
    fis_to_dict,
    parse_matlab_fis,
    skfuzzy_evaluate,
    to_matlab_fis,
    to_skfuzzy,
)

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
# (n_inputs, terms per input, n_outputs, terms per output, shoulder input MFs)
_SHAPES = [(2, 3, 2, 3, False), (1, 5, 1, 4, False), (3, 2, 1, 5, False), (2, 3, 2, 3, True)]


def _names(prefix: str, n: int) -> tuple[str, ...]:
    return tuple(f"{prefix}{k}" for k in range(n))


def random_fis(rng, n_in, t_in, n_out, t_out, shoulders=False, min_side=0.1) -> MamdaniFIS:
    """Random full-grid FIS: inputs on [-1, 1], output triangles with sides >= min_side."""
    inputs = tuple(Variable(f"x{i}", -1.0, 1.0, _names("t", t_in)) for i in range(n_in))
    outputs = tuple(Variable(f"y{o}", 0.0, 1.0, _names("u", t_out)) for o in range(n_out))
    structure = FISStructure(inputs, outputs, grid_antecedents(n_in, t_in))
    in_mfs = np.sort(rng.uniform(-1.5, 1.5, (n_in, t_in, 3)), axis=-1)
    if shoulders:
        in_mfs[:, 0, :2] = -1.0
        in_mfs[:, -1, 1:] = 1.0
    sides = rng.uniform(min_side, 0.5, (n_out, t_out, 2))
    a = rng.uniform(-0.25, 1.0, (n_out, t_out))
    out_mfs = np.stack([a, a + sides[..., 0], a + sides.sum(-1)], axis=-1)
    cons = rng.integers(0, t_out, (structure.n_rules, n_out))
    weights = rng.uniform(0.05, 1.0, structure.n_rules)
    return MamdaniFIS(structure, FISParams.single(in_mfs, out_mfs, cons, weights))


def one_input_fis(out_mfs, weights, in_mfs=((0.0, 0.0, 1.0), (0.0, 1.0, 1.0))) -> MamdaniFIS:
    """Input x in [0, 1] with terms lo/hi (rule r uses input term r and output term r)."""
    out_mfs = np.asarray(out_mfs, dtype=float)
    k = out_mfs.shape[0]
    structure = FISStructure(
        (Variable("x", 0.0, 1.0, _names("t", len(in_mfs))),),
        (Variable("y", float(out_mfs[:, 0].min()), float(out_mfs[:, 2].max()), _names("u", k)),),
        np.arange(len(in_mfs))[:, None],
    )
    cons = np.arange(len(in_mfs))[:, None] % k
    return MamdaniFIS(structure, FISParams.single([in_mfs], [out_mfs], cons, weights))


def speed_fis(w: float) -> MamdaniFIS:
    """Speed output with terms stop/slow/fast = (-w, 0, w), (0, w, 2w), (w, 2w, 3w)."""
    out = [[-w, 0.0, w], [0.0, w, 2 * w], [w, 2 * w, 3 * w]]
    ins = [[0.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.5, 1.0]]
    return one_input_fis(out, [1.0, 0.0, 0.0], in_mfs=ins)


# --- membership and analytic cases -------------------------------------------------------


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


# --- agreement with the references ---------------------------------------------------------


def test_agrees_with_skfuzzy_control_system_simulation():
    rng = np.random.default_rng(0)
    worst, n_rows = 0.0, 0
    for shape in _SHAPES:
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
    for shape in _SHAPES:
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


# --- batching ------------------------------------------------------------------------------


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
        tuple(Variable(f"w{i}", -0.5, 0.5, _names("t", 3)) for i in range(2)),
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


# --- no rule fires -------------------------------------------------------------------------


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


# --- MATLAB .fis -----------------------------------------------------------------------------


def _assert_same_fis(a: MamdaniFIS, b: MamdaniFIS, outputs_equal: bool = True) -> None:
    assert a.structure.inputs == b.structure.inputs
    if outputs_equal:
        assert a.structure.outputs == b.structure.outputs
    assert [v.terms for v in a.structure.outputs] == [v.terms for v in b.structure.outputs]
    np.testing.assert_array_equal(a.structure.antecedents, b.structure.antecedents)
    for name in ("input_mfs", "output_mfs", "consequents", "weights"):
        got, expected = getattr(b.params, name), getattr(a.params, name)
        assert got.dtype.kind == expected.dtype.kind
        np.testing.assert_array_equal(got, expected)


def _shoulder_feet(fis: MamdaniFIS) -> np.ndarray:
    """(n_inputs, n_terms, 3) bool: the outer feet of the input terms that peak at an end of
    their range (written as trapmf shoulders, read back at a canonical place)."""
    mask = np.zeros(fis.params.input_mfs.shape[1:], dtype=bool)
    for i, var in enumerate(fis.structure.inputs):
        mfs = fis.params.input_mfs[0, i]
        mask[i, :, 0] = [triangle(var.lo, abc) == 1.0 for abc in mfs]
        mask[i, :, 2] = [triangle(var.hi, abc) == 1.0 for abc in mfs]
    return mask


@pytest.mark.parametrize("seed", range(4))
def test_matlab_round_trip_is_exact(seed):
    rng = np.random.default_rng(seed)
    fis = random_fis(rng, *_SHAPES[seed])
    text = to_matlab_fis(fis, "controller")
    back = parse_matlab_fis(text)
    feet = _shoulder_feet(fis)
    assert feet.any() == _SHAPES[seed][-1]  # the shoulder FISs have some
    trimmed = MamdaniFIS(fis.structure, dataclasses.replace(
        fis.params, input_mfs=np.where(feet, back.params.input_mfs, fis.params.input_mfs)))
    _assert_same_fis(trimmed, back, outputs_equal=False)
    # output Range is widened to the full triangles; a second round trip is the identity
    for var, mfs in zip(back.structure.outputs, fis.params.output_mfs[0], strict=True):
        assert var.lo == min(0.0, mfs[:, 0].min()) and var.hi == max(1.0, mfs[:, 2].max())
    assert to_matlab_fis(back, "controller") == text
    x = rng.uniform(-3.0, 3.0, (40, fis.structure.n_inputs))  # inside and beyond [-1, 1]
    np.testing.assert_array_equal(back.evaluate(x), fis.evaluate(x))


def test_shoulders_are_written_only_where_a_term_peaks_at_the_range_end():
    """A term that is 1 at an end of the range becomes a trapmf plateau reaching far beyond
    it (MATLAB and fuzzylite do not clip inputs); the others stay trimf."""
    fis = random_fis(np.random.default_rng(5), 1, 3, 1, 2, shoulders=True)
    lines = [ln for ln in to_matlab_fis(fis, "f").splitlines() if ln.startswith("MF")][:3]
    assert "'trapmf',[-4000001.0 -2000001.0 -1.0 " in lines[0]
    assert "'trimf'" in lines[1]
    assert lines[2].endswith(" 1.0 2000001.0 4000001.0]") and "'trapmf'" in lines[2]


@pytest.mark.parametrize(("mf", "message"), [
    ("'trapmf',[0 0 2 5]", "not a shoulder beyond the range"),  # a plateau inside
    ("'trapmf',[-5 -2 1 5]", "not a shoulder beyond the range"),
    ("'trapmf',[0 5 3 9]", "a <= b <= c <= d"),
])
def test_other_trapezoids_are_refused(mf, message):
    with pytest.raises(FISFileError, match=message):
        parse_matlab_fis(_MATLAB_TEXT.replace("'trimf',[0 0 5]", mf))


_MATLAB_TEXT = """[System]
Name='tipper'
Type='mamdani'
Version=2.0
NumInputs=2
NumOutputs=1
NumRules=3
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='service'
Range=[0 10]
NumMFs=2
MF1='poor':'trimf',[0 0 5]
MF2='good':'trimf',[5 10 10]

[Input2]
Name='food'
Range=[0 10]
NumMFs=2
MF1='rancid':'trimf',[0 0 6]
MF2='delicious':'trimf',[4 10 10]

[Output1]
Name='tip'
Range=[0 30]
NumMFs=2
MF1='cheap':'trimf',[0 5 10]
MF2='generous':'trimf',[15 22.5 30]

[Rules]
1 1, 1 (1) : 1
2 2, 2 (0.5) : 1
1 2, 2 (1) : 1
"""


def test_parses_matlab_written_text():
    fis = parse_matlab_fis(_MATLAB_TEXT)
    assert [v.name for v in fis.structure.inputs] == ["service", "food"]
    assert fis.structure.outputs[0] == Variable("tip", 0.0, 30.0, ("cheap", "generous"))
    np.testing.assert_array_equal(fis.structure.antecedents, [[0, 0], [1, 1], [0, 1]])
    np.testing.assert_array_equal(fis.params.consequents[0], [[0], [1], [1]])
    np.testing.assert_array_equal(fis.params.weights[0], [1.0, 0.5, 1.0])
    assert fis.evaluate([0.0, 0.0]) == pytest.approx([5.0])


def _replace(old: str, new: str) -> str:
    assert old in _MATLAB_TEXT
    return _MATLAB_TEXT.replace(old, new)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (_MATLAB_TEXT.split("[Input1]")[1], "line outside any section"),
        (_replace("[System]", "[Sys]"), r"missing section \[System\]"),
        (_replace("[Input2]", "[Input3]"), r"missing section \[Input2\]"),
        (_replace("[Rules]", "[Ruls]"), r"missing section \[Rules\]"),
        (_replace("NumInputs=2", "NumInputs=1"), r"NumInputs=1 but found \[Input2\]"),
        (_replace("NumRules=3", "NumRules=4"), "NumRules=4 but found 3"),
        (_replace("NumMFs=2\nMF1='rancid'", "NumMFs=3\nMF1='rancid'"), "missing MF3"),
        (_replace("'trimf',[0 5 10]", "'gaussmf',[2 5]"), "only 'trimf'"),
        (_replace("[0 5 10]", "[0 5]"), "needs 3 finite numbers"),
        (_replace("[0 5 10]", "[0 x 10]"), "bad number"),
        (_replace("[0 5 10]", "[5 5 10]"), "a < b < c"),
        (_replace("1 1, 1 (1) : 1", "1 1 1 (1) : 1"), "cannot parse rule line"),
        (_replace("1 1, 1 (1) : 1", "1, 1 (1) : 1"), "needs 2 antecedents"),
        (_replace("1 1, 1 (1) : 1", "0 1, 1 (1) : 1"), "don't care"),
        (_replace("1 1, 1 (1) : 1", "1 1, 1 (1) : 2"), "not an AND"),
        (_replace("1 1, 1 (1) : 1", "1 3, 1 (1) : 1"), "antecedents must be term indices"),
        (_replace("1 1, 1 (1) : 1", "1 1, 1 (1.5) : 1"), "weights must lie in"),
        (_replace("DefuzzMethod='centroid'", "DefuzzMethod='mom'"), "DefuzzMethod='mom'"),
        (_replace("Type='mamdani'", "Type='sugeno'"), "Type='sugeno'"),
        (_replace("Range=[0 30]", "Range=[30 0]"), "lo < hi"),
        (_replace("Name='food'", "Name=food"), "quoted string"),
        (_replace("NumRules=3", "NumRules=three"), "must be an integer"),
        (_replace("[Output1]", "[Output1]\n[Output1]"), "duplicate section"),
        (_replace("NumInputs=2", "NumInputs=300000000"), "must be 1 to 10,000"),
        (_replace("NumRules=3", "NumRules=1_0"), "must be an integer"),
        (_replace("NumRules=3", "NumRules=\u0663"), "must be an integer"),  # Arabic-Indic 3
    ],
)
def test_malformed_matlab_text_raises(text, message):
    with pytest.raises(FISFileError, match=message):
        parse_matlab_fis(text)


# --- dict round trip and validation --------------------------------------------------------


def test_dict_round_trip_through_json():
    rng = np.random.default_rng(11)
    for shape in _SHAPES:
        fis = random_fis(rng, *shape)
        d = json.loads(json.dumps(fis_to_dict(fis)))
        _assert_same_fis(fis, fis_from_dict(d))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.pop("weights"), "missing key 'weights'"),
        (lambda d: d.pop("inputs"), "missing key 'inputs'"),
        (lambda d: d["weights"].__setitem__(0, 2.0), "weights"),
        (lambda d: d["consequents"][0].__setitem__(0, 1.5), "consequents"),
        (lambda d: d["input_mfs"][0].pop(), "input_mfs"),
        (lambda d: d["output_mfs"][0][0].__setitem__(0, 99.0), "output_mfs"),
        (lambda d: d["inputs"][0].pop("lo"), r"inputs\[0\]"),
        (lambda d: d["antecedents"][0].__setitem__(0, 7), "antecedents"),
    ],
)
def test_dict_validation_names_the_bad_key(edit, message):
    d = fis_to_dict(random_fis(np.random.default_rng(12), 2, 3, 2, 3))
    edit(d)
    with pytest.raises(ValueError, match=message):
        fis_from_dict(d)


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
