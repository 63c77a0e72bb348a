"""Plain references for the exact evaluator: a sampled centroid with scikit-fuzzy's memberships,
and scikit-fuzzy's own ControlSystem built from a FIS (tests and cross-checks only).

scikit-fuzzy 0.5.0 notes (read from ``skfuzzy/control``): AND is ``np.fmin``, accumulation is
``np.fmax``, implication clips each term at its activation (``np.minimum``), and a weighted
consequent ``term % w`` activates with ``rule strength * w``: the same semantics as ours.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from testbed.control.fis.evaluate import MamdaniFIS, _default_row, _prepare_x
from testbed.control.fis.structure import (
    FISParams,
    FISStructure,
    _check_compatible,
    output_span,
)


def _sampled_centroid(u: np.ndarray, mu: np.ndarray) -> float:
    """Centroid of the piecewise-linear interpolant of samples (skfuzzy's formula)."""
    du = np.diff(u)
    f0, f1, y0, y1 = mu[:-1], mu[1:], u[:-1], u[1:]
    area = np.sum((f0 + f1) * du) / 2.0
    moment = np.sum(du * (f0 * (2.0 * y0 + y1) + f1 * (y0 + 2.0 * y1))) / 6.0
    return float(moment / area)


def _sampled_strengths(structure: FISStructure, p: FISParams, xr: np.ndarray) -> list[float]:
    """Rule strengths of one row with ``skfuzzy.trimf`` memberships (``p`` has R == 1)."""
    import skfuzzy

    strengths = []
    for rule, ant in enumerate(structure.antecedents):
        mus = [skfuzzy.trimf(xr[i : i + 1], p.input_mfs[0, i, t])[0] for i, t in enumerate(ant)]
        strengths.append(min(mus) * float(p.weights[0, rule]))
    return strengths


def _sampled_aggregate(p: FISParams, o: int, strengths: list[float], u: np.ndarray) -> np.ndarray:
    """Aggregated membership of output ``o`` sampled on ``u``: max of the clipped terms."""
    import skfuzzy

    mu = np.zeros_like(u)
    for k in range(p.output_mfs.shape[2]):
        uses_k = p.consequents[0, :, o] == k
        h = max((s for s, use in zip(strengths, uses_k, strict=True) if use), default=0.0)
        mu = np.maximum(mu, np.minimum(h, skfuzzy.trimf(u, p.output_mfs[0, o, k])))
    return mu


def evaluate_sampled(
    structure: FISStructure,
    params: FISParams,
    x: np.ndarray,
    universe: np.ndarray | Sequence[np.ndarray],
    default: np.ndarray | float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Slow, plain reference: sample ``mu`` on a universe and take the trapezoid centroid.

    Loops over rows and rules in Python and uses ``skfuzzy.trimf``; meant for tests only.

    Args:
        structure: Shared structure.
        params: Parameters, batch R (or 1).
        x: ``(R, n_inputs)`` crisp inputs.
        universe: 1-D sample points used for every output, or one 1-D array per output.
            It should cover the full output triangles.
        default: Output used where no rule fires.

    Returns:
        ``(y, fired)`` as for :func:`evaluate`.
    """
    _check_compatible(structure, params)
    default_row = _default_row(structure, default)
    xc = _prepare_x(structure, x).T
    rows = max(xc.shape[0], params.batch)
    if isinstance(universe, np.ndarray) and universe.ndim == 1:
        universes = [universe] * structure.n_outputs
    else:
        universes = [np.asarray(u, dtype=np.float64) for u in universe]
    y = np.empty((rows, structure.n_outputs))
    fired = np.zeros(rows, dtype=bool)
    for r in range(rows):
        p = params.row(r if params.batch > 1 else 0)
        strengths = _sampled_strengths(structure, p, xc[r if xc.shape[0] > 1 else 0])
        fired[r] = max(strengths) > 0.0
        for o, u in enumerate(universes):
            mu = _sampled_aggregate(p, o, strengths, u)
            y[r, o] = _sampled_centroid(u, mu) if fired[r] else default_row[o]
    return y, fired


def _universe(lo: float, hi: float, n_points: int, breakpoints: np.ndarray) -> np.ndarray:
    """``linspace(lo, hi, n_points)`` united with the breakpoints that lie in ``[lo, hi]``."""
    inside = breakpoints[(breakpoints >= lo) & (breakpoints <= hi)]
    return np.union1d(np.linspace(lo, hi, n_points), inside)


def _input_breakpoints(mfs: np.ndarray) -> np.ndarray:
    """Corners of the input triangles, plus the float just outside each vertical side.

    The extra points make skfuzzy's linear interpolation exact next to a vertical side.
    """
    a, b, c = mfs[:, 0], mfs[:, 1], mfs[:, 2]
    extra = [np.nextafter(a[a == b], -np.inf), np.nextafter(c[b == c], np.inf)]
    return np.concatenate([mfs.ravel(), *extra])


def to_skfuzzy(fis: MamdaniFIS, n_points: int = 2001):
    """Build the equivalent ``skfuzzy.control.ControlSystem``.

    Input universes are ``linspace(lo, hi, n_points)`` united with the MF breakpoints, so the
    input memberships skfuzzy interpolates are exact. Output universes span the full triangles
    (skfuzzy would otherwise truncate them) united with their breakpoints. Rules of weight 0
    are kept (``term % 0.0``) so that the structure is the same.

    Args:
        fis: The FIS to export.
        n_points: Points of the linspace part of each universe.

    Returns:
        A ``skfuzzy.control.ControlSystem``.
    """
    import skfuzzy
    from skfuzzy import control

    st, p = fis.structure, fis.params
    antecedents = []
    for i, var in enumerate(st.inputs):
        mfs = p.input_mfs[0, i]
        universe = _universe(var.lo, var.hi, n_points, _input_breakpoints(mfs))
        ant = control.Antecedent(universe, var.name)
        for t, term in enumerate(var.terms):
            ant[term] = skfuzzy.trimf(ant.universe, mfs[t])
        antecedents.append(ant)
    consequents = []
    for o, var in enumerate(st.outputs):
        mfs = p.output_mfs[0, o]
        lo, hi = output_span(mfs)
        universe = _universe(lo, hi, n_points, mfs.ravel())
        con = control.Consequent(universe, var.name, defuzzify_method="centroid")
        for t, term in enumerate(var.terms):
            con[term] = skfuzzy.trimf(con.universe, mfs[t])
        consequents.append(con)
    rules = [_skfuzzy_rule(control, st, p, r, antecedents, consequents) for r in range(st.n_rules)]
    return control.ControlSystem(rules)


def _skfuzzy_rule(control, st: FISStructure, p: FISParams, r: int, antecedents, consequents):
    clause = None
    for i, t in enumerate(st.antecedents[r]):
        term = antecedents[i][st.inputs[i].terms[t]]
        clause = term if clause is None else clause & term
    weight = float(p.weights[0, r])
    then = tuple(
        consequents[o][st.outputs[o].terms[k]] % weight for o, k in enumerate(p.consequents[0, r])
    )
    return control.Rule(clause, then, label=f"rule{r + 1}")


def skfuzzy_evaluate(fis: MamdaniFIS, x: np.ndarray, n_points: int = 2001) -> np.ndarray:
    """Run ``ControlSystemSimulation`` one row at a time.

    Args:
        fis: The FIS.
        x: ``(M, n_inputs)`` crisp inputs.
        n_points: Universe resolution passed to :func:`to_skfuzzy`.

    Returns:
        ``(M, n_outputs)``; NaN where skfuzzy cannot defuzzify (no rule fires).
    """
    from skfuzzy import control

    sim = control.ControlSystemSimulation(to_skfuzzy(fis, n_points))
    return simulate_rows(sim, fis.structure, x)


def simulate_rows(sim, structure: FISStructure, x: np.ndarray) -> np.ndarray:
    """Feed rows of ``x`` to a prepared ``ControlSystemSimulation`` one at a time.

    Args:
        sim: A ``skfuzzy.control.ControlSystemSimulation``.
        structure: Gives the input and output names.
        x: ``(M, n_inputs)`` crisp inputs.

    Returns:
        ``(M, n_outputs)``; NaN where skfuzzy produced no output.
    """
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    out = np.full((x.shape[0], structure.n_outputs), np.nan)
    in_names = [v.name for v in structure.inputs]
    out_names = [v.name for v in structure.outputs]
    for m, row in enumerate(x):
        for name, value in zip(in_names, row, strict=True):
            sim.input[name] = float(value)
        # skfuzzy 0.5.0 (lenient) drops outputs whose aggregated membership is empty, and its
        # cache shortcut for a repeated input only overwrites the outputs it has: without
        # this reset a repeated no-fire input would return the previous row's outputs.
        sim.output = {}
        sim.compute()
        out[m] = [sim.output.get(name, np.nan) for name in out_names]
    return out
