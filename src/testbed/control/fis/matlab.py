"""MATLAB Fuzzy Logic Toolbox ``.fis`` files: written so that MATLAB and fuzzylite compute what
this package computes, and read back exactly."""

from __future__ import annotations

import re

import numpy as np

from testbed.control.fis.evaluate import MamdaniFIS, triangle
from testbed.control.fis.structure import FISParams, FISStructure, Variable, output_span
from testbed.errors import FISFileError

__all__ = ["SHOULDER_SPANS", "parse_matlab_fis", "to_matlab_fis"]

_SYSTEM_METHODS = {
    "Type": "mamdani",
    "AndMethod": "min",
    "ImpMethod": "min",
    "AggMethod": "max",
    "DefuzzMethod": "centroid",
}
_SECTION_RE = re.compile(r"^\[(\w+)\]$")
_MF_RE = re.compile(r"^'(?P<name>[^']*)'\s*:\s*'(?P<kind>[^']*)'\s*,\s*\[(?P<params>[^\]]*)\]$")
_RULE_RE = re.compile(
    r"^(?P<ante>[-\d\s]+),(?P<cons>[-\d\s]+)\((?P<weight>[^)]*)\)\s*:\s*(?P<conn>\d+)$"
)
_AND_CONNECTION = 1


def _num(v: float) -> str:
    """Shortest repr that round-trips exactly."""
    return repr(float(v))


def _check_name(name: str) -> str:
    if "'" in name or "\n" in name:
        raise ValueError(f"name {name!r} cannot be written to a .fis file")
    return name


SHOULDER_SPANS = 1e6  # a shoulder's plateau reaches this many ranges beyond the range [-]


def _input_terms(var: Variable, mfs: np.ndarray) -> list[tuple[str, list[float]]]:
    """The .fis MFs of an input's triangles: what the controller evaluates, for every input.

    The controller clips an input into ``[lo, hi]`` first, so a triangle that is 1 at an end of
    the range (its peak there) stays 1 beyond it: it is written as a ``trapmf`` whose plateau
    reaches ``SHOULDER_SPANS`` ranges further (MATLAB's ``evalfis`` and fuzzylite evaluate the
    raw input and would otherwise fall to 0). A triangle that is 0 at an end and ends there or
    inside is exact as a ``trimf``. Any other triangle (one that is between 0 and 1 at an end,
    or reaches past it at 0) is written as it is: exact inside the range only. Every
    controller genome decodes to terms of the first two kinds (`testbed.genome`).
    """
    span = var.hi - var.lo
    far = SHOULDER_SPANS * span
    out = []
    for a, b, c in mfs:
        left = float(triangle(var.lo, (a, b, c))) == 1.0
        right = float(triangle(var.hi, (a, b, c))) == 1.0
        if left and b == var.lo:
            out.append(("trapmf", [var.lo - 2 * far, var.lo - far, var.lo, float(c)]))
        elif right and b == var.hi:
            out.append(("trapmf", [float(a), var.hi, var.hi + far, var.hi + 2 * far]))
        else:
            out.append(("trimf", [float(a), float(b), float(c)]))
    return out


def _variable_section(kind: str, idx: int, var: Variable, lo, hi,
                      terms: list[tuple[str, list[float]]]) -> list[str]:
    lines = [
        f"[{kind}{idx}]",
        f"Name='{_check_name(var.name)}'",
        f"Range=[{_num(lo)} {_num(hi)}]",
        f"NumMFs={len(var.terms)}",
    ]
    for t, (term, (shape, params)) in enumerate(zip(var.terms, terms, strict=True)):
        lines.append(f"MF{t + 1}='{_check_name(term)}':'{shape}',"
                     f"[{' '.join(_num(v) for v in params)}]")
    return [*lines, ""]


def to_matlab_fis(fis: MamdaniFIS, name: str) -> str:
    """Write MATLAB Fuzzy Logic Toolbox classic ``.fis`` text.

    Numbers use the shortest exact repr, so :func:`parse_matlab_fis` round-trips the arrays
    exactly (but the outer foot of a shoulder term, which no clipped input reaches; see
    `_input_terms`). Input terms at the ends of their range are written as shoulders, so that
    MATLAB and fuzzylite, which do not clip inputs, compute what this package computes for
    inputs beyond the range too.

    Args:
        fis: The FIS.
        name: System name.

    Returns:
        The file contents.
    """
    st, p = fis.structure, fis.params
    lines = [
        "[System]",
        f"Name='{_check_name(name)}'",
        "Type='mamdani'",
        "Version=2.0",
        f"NumInputs={st.n_inputs}",
        f"NumOutputs={st.n_outputs}",
        f"NumRules={st.n_rules}",
        "AndMethod='min'",
        "OrMethod='max'",
        "ImpMethod='min'",
        "AggMethod='max'",
        "DefuzzMethod='centroid'",
        "",
    ]
    for i, var in enumerate(st.inputs):
        lines += _variable_section("Input", i + 1, var, var.lo, var.hi,
                                   _input_terms(var, p.input_mfs[0, i]))
    for o, var in enumerate(st.outputs):
        # MATLAB truncates output MFs at Range; we do not. Widening Range to cover the full
        # triangles makes MATLAB aggregate (and defuzzify) the same membership function.
        lo, hi = output_span(p.output_mfs[0, o])
        terms = [("trimf", [float(v) for v in abc]) for abc in p.output_mfs[0, o]]
        lines += _variable_section("Output", o + 1, var, min(var.lo, lo), max(var.hi, hi),
                                   terms)
    lines.append("[Rules]")
    for r in range(st.n_rules):
        ante = " ".join(str(t + 1) for t in st.antecedents[r])
        cons = " ".join(str(k + 1) for k in p.consequents[0, r])
        lines.append(f"{ante}, {cons} ({_num(p.weights[0, r])}) : {_AND_CONNECTION}")
    return "\n".join(lines) + "\n"


def _sections(text: str) -> dict[str, list[str]]:
    sections: dict[str, list[str]] = {}
    current = None
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith(("%", "#")):
            continue
        match = _SECTION_RE.match(line)
        if match:
            current = match.group(1)
            if current in sections:
                raise FISFileError(f"duplicate section [{current}]")
            sections[current] = []
        elif current is None:
            raise FISFileError(f"line outside any section: {line!r}")
        else:
            sections[current].append(line)
    return sections


def _key_values(section: str, lines: list[str]) -> dict[str, str]:
    values = {}
    for line in lines:
        key, sep, value = line.partition("=")
        if not sep:
            raise FISFileError(f"[{section}]: expected key=value, got {line!r}")
        values[key.strip()] = value.strip()
    return values


def _get(section: str, values: dict[str, str], key: str) -> str:
    if key not in values:
        raise FISFileError(f"[{section}]: missing {key}")
    return values[key]


def _string(section: str, values: dict[str, str], key: str) -> str:
    value = _get(section, values, key)
    if len(value) < 2 or value[0] != "'" or value[-1] != "'":
        raise FISFileError(f"[{section}]: {key} must be a quoted string, got {value}")
    return value[1:-1]


FIS_MAX_COUNT = 10_000  # most inputs, outputs, terms or rules a .fis file may declare


def _count(section: str, values: dict[str, str], key: str) -> int:
    value = _get(section, values, key).strip()
    if not (value.isascii() and value.isdigit()):  # int() would also take "1_0" and other digits
        raise FISFileError(f"[{section}]: {key} must be an integer, got {value!r}")
    n = int(value)
    if not 1 <= n <= FIS_MAX_COUNT:
        raise FISFileError(f"[{section}]: {key} must be 1 to {FIS_MAX_COUNT:,}, got {n}")
    return n


def _floats(section: str, what: str, text: str, n: int) -> list[float]:
    parts = text.replace(",", " ").split()
    try:
        vals = [float(v) for v in parts]
    except ValueError:
        raise FISFileError(f"[{section}]: bad number in {what} [{text}]") from None
    if len(vals) != n or not all(np.isfinite(vals)):
        raise FISFileError(f"[{section}]: {what} needs {n} finite numbers, got [{text}]")
    return vals


def _parse_variable(section: str, lines: list[str]) -> tuple[Variable, np.ndarray]:
    values = _key_values(section, lines)
    name = _string(section, values, "Name")
    lo, hi = _floats(section, "Range", _get(section, values, "Range").strip("[]"), 2)
    n_mfs = _count(section, values, "NumMFs")
    terms, mfs = [], []
    for t in range(1, n_mfs + 1):
        spec = _get(section, values, f"MF{t}")
        match = _MF_RE.match(spec)
        if not match:
            raise FISFileError(f"[{section}]: cannot parse MF{t}={spec}")
        kind = match.group("kind")
        if kind == "trimf":
            mf = _floats(section, f"MF{t}", match.group("params"), 3)
        elif kind == "trapmf":
            mf = _shoulder(section, f"MF{t}", _floats(section, f"MF{t}", match.group("params"),
                                                      4), lo, hi)
        else:
            raise FISFileError(f"[{section}]: MF{t} is {kind!r}, only 'trimf' (and 'trapmf' "
                               "shoulders beyond the range)")
        terms.append(match.group("name"))
        mfs.append(mf)
    extra = sorted(k for k in values if re.fullmatch(r"MF\d+", k) and int(k[2:]) > n_mfs)
    if extra:
        raise FISFileError(f"[{section}]: NumMFs={n_mfs} but found {extra[0]}")
    try:
        var = Variable(name, lo, hi, tuple(terms))
    except ValueError as err:
        raise FISFileError(f"[{section}]: {err}") from None
    return var, np.array(mfs)


def _shoulder(section: str, what: str, abcd: list[float], lo: float, hi: float
              ) -> list[float]:
    """The triangle of a ``trapmf`` shoulder as `to_matlab_fis` writes it: a plateau from
    beyond the range to its low end (the triangle ``(2 lo - hi, lo, d)``), or from its high end
    to beyond it (``(a, hi, 2 hi - lo)``); both agree with the trapezoid for clipped inputs."""
    a, b, c, d = abcd
    if not a <= b <= c <= d:
        raise FISFileError(f"[{section}]: {what} trapmf needs a <= b <= c <= d, got {abcd}")
    if b < lo and c == lo:
        return [lo - (hi - lo), lo, d]
    if b == hi and c > hi:
        return [a, hi, hi + (hi - lo)]
    raise FISFileError(f"[{section}]: {what} trapmf {abcd} is not a shoulder beyond the range "
                       f"[{lo:g} {hi:g}] (a plateau from below lo to lo, or from hi to above "
                       "hi); only those are read")


def _parse_rule(line: str, n_in: int, n_out: int) -> tuple[list[int], list[int], float]:
    match = _RULE_RE.match(line)
    if not match:
        raise FISFileError(f"[Rules]: cannot parse rule line {line!r}")
    try:
        ante = [int(v) for v in match.group("ante").split()]
        cons = [int(v) for v in match.group("cons").split()]
        weight = float(match.group("weight"))
    except ValueError:
        raise FISFileError(f"[Rules]: bad number in rule line {line!r}") from None
    if len(ante) != n_in or len(cons) != n_out:
        raise FISFileError(
            f"[Rules]: rule {line!r} needs {n_in} antecedents and {n_out} consequents"
        )
    if min(ante) < 1 or min(cons) < 1:
        raise FISFileError(
            f"[Rules]: rule {line!r} uses 0 (don't care) or negation (NOT), which is unsupported"
        )
    if int(match.group("conn")) != _AND_CONNECTION:
        raise FISFileError(f"[Rules]: rule {line!r} is not an AND (connection 1) rule")
    return [v - 1 for v in ante], [v - 1 for v in cons], weight


def parse_matlab_fis(text: str) -> MamdaniFIS:
    """Parse MATLAB classic ``.fis`` text written for a Mamdani, triangular, min/max FIS.

    Args:
        text: File contents.

    Returns:
        The FIS. Output variable ranges are taken from ``Range`` (see :func:`to_matlab_fis`).

    Raises:
        FISFileError: On a missing section or key, wrong counts, a non-``trimf`` MF, an
            unsupported method, or a bad rule line.
    """
    sections = _sections(text)
    if "System" not in sections:
        raise FISFileError("missing section [System]")
    system = _key_values("System", sections["System"])
    for key, expected in _SYSTEM_METHODS.items():
        got = _string("System", system, key)
        if got != expected:
            raise FISFileError(f"[System]: {key}={got!r} is unsupported, need {expected!r}")
    counts = [_count("System", system, k) for k in ("NumInputs", "NumOutputs", "NumRules")]
    n_in, n_out, n_rules = counts
    inputs = [_parse_variable(s, _section(sections, s)) for s in _names("Input", n_in)]
    outputs = [_parse_variable(s, _section(sections, s)) for s in _names("Output", n_out)]
    for kind, n in (("Input", n_in), ("Output", n_out)):
        if f"{kind}{n + 1}" in sections:
            raise FISFileError(f"[System]: Num{kind}s={n} but found [{kind}{n + 1}]")
    rules = [_parse_rule(line, n_in, n_out) for line in _section(sections, "Rules")]
    if len(rules) != n_rules:
        raise FISFileError(f"[Rules]: NumRules={n_rules} but found {len(rules)} rule lines")
    try:
        structure = FISStructure(
            tuple(v for v, _ in inputs), tuple(v for v, _ in outputs), [r[0] for r in rules]
        )
        params = FISParams.single(
            _stack_mfs(inputs), _stack_mfs(outputs), [r[1] for r in rules], [r[2] for r in rules]
        )
        return MamdaniFIS(structure, params)
    except ValueError as err:
        raise FISFileError(f"inconsistent FIS: {err}") from None


def _names(kind: str, n: int) -> list[str]:
    return [f"{kind}{i}" for i in range(1, n + 1)]


def _section(sections: dict[str, list[str]], name: str) -> list[str]:
    if name not in sections:
        raise FISFileError(f"missing section [{name}]")
    return sections[name]


def _stack_mfs(variables: list[tuple[Variable, np.ndarray]]) -> np.ndarray:
    shapes = {mfs.shape for _, mfs in variables}
    if len(shapes) != 1:
        raise FISFileError("all inputs (and all outputs) must have the same number of MFs")
    return np.stack([mfs for _, mfs in variables])
