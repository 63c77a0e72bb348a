"""FIS files: MATLAB .fis written with shoulders and read back exactly, and JSON dicts."""

import dataclasses
import json

import numpy as np
import pytest

from _fis_cases import SHAPES, random_fis
from testbed.control.fis.dicts import fis_from_dict, fis_to_dict
from testbed.control.fis.evaluate import MamdaniFIS, triangle
from testbed.control.fis.matlab import parse_matlab_fis, to_matlab_fis
from testbed.control.fis.structure import Variable
from testbed.errors import FISFileError

# skfuzzy 0.5.0 calls np.maximum(a, b, out) positionally, deprecated in NumPy 2.4.
pytestmark = pytest.mark.filterwarnings("ignore:Passing more than 2 positional:DeprecationWarning")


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
    fis = random_fis(rng, *SHAPES[seed])
    text = to_matlab_fis(fis, "controller")
    back = parse_matlab_fis(text)
    feet = _shoulder_feet(fis)
    assert feet.any() == SHAPES[seed][-1]  # the shoulder FISs have some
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


def test_dict_round_trip_through_json():
    rng = np.random.default_rng(11)
    for shape in SHAPES:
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
