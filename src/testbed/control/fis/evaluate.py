"""Vectorized Mamdani fuzzy inference with triangular MFs and exact centroid defuzzification.

Semantics (identical for :func:`evaluate` and the sampled reference :func:`evaluate_sampled`):

* Crisp inputs are clipped into ``[lo, hi]`` of their :class:`Variable`.
* Triangle membership ``tri(x; a, b, c) = max(0, min((x - a) / (b - a), (c - x) / (c - b)))``.
  A vertical side is used where ``a == b`` (rising side is 1 for ``x >= a``) or ``b == c``
  (falling side is 1 for ``x <= c``); membership is exactly 1 at ``x == b``.  This matches
  ``skfuzzy.trimf`` evaluated on points.
* Rule strength = min over inputs of the antecedent memberships, times the rule weight.
* Clip level ``h_k`` of output term ``k`` = max strength of the rules with consequent ``k``.
* Aggregated output ``mu(y) = max_k min(h_k, tri_k(y))`` on the WHOLE real line: output
  triangles are not truncated at the output universe (which is display/export only), so a
  term ``(-w, 0, w)`` firing alone defuzzifies to 0.
* Centroid ``int y mu(y) dy / int mu(y) dy`` is computed exactly: ``mu`` is piecewise linear,
  all its possible kinks (feet, clip corners, edge/plateau and edge/edge crossings) are
  collected per row, sorted, and each linear piece is integrated in closed form.
* Rows where no rule has a nonzero strength are reported as not fired and get ``default``.
* Every row's result is bitwise independent of the other rows of its batch: candidates that
  are no kink in a row are parked where they add exact zeros, and the sums run in a fixed
  order. Lockstep episodes therefore do not depend on which episodes share their batch.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from testbed.control.fis.candidates import _Derived, derived
from testbed.control.fis.structure import FISParams, FISStructure, _check_compatible, _readonly

__all__ = ["MamdaniFIS", "evaluate", "evaluate_many", "triangle"]


def triangle(x, abc) -> np.ndarray:
    """Triangular membership with skfuzzy ``trimf`` semantics on points.

    Args:
        x: Points, broadcast against ``abc[..., 0]``.
        abc: ``(..., 3)`` triangles with ``a <= b <= c``.

    Returns:
        Membership degrees in ``[0, 1]``.
    """
    abc = np.asarray(abc, dtype=np.float64)
    a, b, c = abc[..., 0], abc[..., 1], abc[..., 2]
    left, right = b - a, c - b
    ld, rd = left == 0.0, right == 0.0
    left, right = np.where(ld, 1.0, left), np.where(rd, 1.0, right)
    return _tri(np.asarray(x, dtype=np.float64), a, c, left, right, ld, rd)


def _tri(x, a, c, left, right, left_deg, right_deg) -> np.ndarray:
    with np.errstate(over="ignore"):  # a side of width ~1e-308 gives +-inf: still correct
        rise = (x - a) / left
        fall = (c - x) / right
    if left_deg is not None:
        rise = np.where(left_deg, (x >= a).astype(np.float64), rise)
    if right_deg is not None:
        fall = np.where(right_deg, (x <= c).astype(np.float64), fall)
    np.minimum(rise, fall, out=rise)
    return np.maximum(rise, 0.0, out=rise)


def _prepare_x(structure: FISStructure, x) -> np.ndarray:
    """Clipped inputs, transposed to ``(n_inputs, R)``."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[None]
    if x.ndim != 2 or x.shape[1] != structure.n_inputs:
        raise ValueError(f"x must have shape (R, {structure.n_inputs}), got {x.shape}")
    lo, hi = structure._bounds
    return np.ascontiguousarray(np.minimum(np.maximum(x, lo), hi).T)  # clip, minus its wrapper


def _strengths(structure: FISStructure, d: _Derived, xt: np.ndarray) -> np.ndarray:
    """Rule strengths ``(n_rules, R)``: min of antecedent memberships times the weight."""
    sides = (d.in_left, d.in_right, d.in_left_deg, d.in_right_deg)
    mu = _tri(xt[:, None, :], d.in_a, d.in_c, *sides)
    flat = mu.reshape(mu.shape[0] * mu.shape[1], mu.shape[-1])
    idx = structure._flat_index
    s = np.take(flat, idx[0], axis=0)
    for i in range(1, idx.shape[0]):
        np.minimum(s, np.take(flat, idx[i], axis=0), out=s)
    return s * d.weights


def _clip_levels(d: _Derived, s: np.ndarray) -> np.ndarray:
    """Clip level per output term ``(n_out, K, R)``: max strength of the rules using it."""
    return (s[:, None, None, :] * d.onehot).max(axis=0)


def _candidates(d: _Derived, h: np.ndarray) -> np.ndarray:
    """Sorted breakpoint candidates ``(n_out, N, R)``; first is min(a), last is max(c)."""
    n_static, n_rise = d.static.shape[1], d.rise_j.shape[0]
    n_out, _, rows = h.shape
    cand = np.empty((n_out, n_static + n_rise + d.fall_j.shape[0], rows))
    cand[:, :n_static] = d.static
    # Rising edge i vs the non-increasing part of term j: min(edge_i at level h_j, edge_i x fall_j)
    blk = cand[:, n_static : n_static + n_rise]
    np.multiply(np.take(h, d.rise_j, axis=1), d.rise_left, out=blk)
    blk += d.rise_a
    np.minimum(blk, d.rise_cross, out=blk)
    # Falling edge i vs the non-decreasing part of term j (diagonals: the clip corners)
    blk = cand[:, n_static + n_rise :]
    np.multiply(np.take(h, d.fall_j, axis=1), d.fall_right, out=blk)
    np.subtract(d.fall_c, blk, out=blk)
    np.maximum(blk, d.fall_cross, out=blk)
    # Candidates that are no kinks in a row (a term with clip level 0, or a pair that cannot
    # meet in that row's triangles) are parked on the leftmost foot, where they add exact
    # zeros: they cannot perturb the rounding (a symmetric term alone gives exactly its peak),
    # and a row's result does not depend on which candidates other rows of the batch need.
    idle = h <= 0.0
    irrelevant = np.take(idle, d.terms_i, axis=1)
    irrelevant |= np.take(idle, d.terms_j, axis=1)
    irrelevant |= d.parked
    cand = np.where(irrelevant, d.neutral, cand)
    by_row = np.ascontiguousarray(cand.swapaxes(1, 2))
    by_row.sort(axis=-1)
    return np.ascontiguousarray(by_row.swapaxes(1, 2))


def _aggregate_at(d: _Derived, h: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``mu(y) = max(0, max_k min(h_k, (y - a_k) / (b_k - a_k), (c_k - y) / (c_k - b_k)))``.

    The edges are anchored at the feet, so ``mu`` is exactly 0 at a foot.
    """
    acc = np.empty_like(y)
    tmp = np.empty_like(y)
    rise = np.empty_like(y)
    for k in range(h.shape[1]):
        hk = h[:, k : k + 1]
        np.subtract(y, d.out_a[k], out=rise)
        rise *= d.out_rise[k]
        np.subtract(d.out_c[k], y, out=tmp)
        tmp *= d.out_fall[k]
        np.minimum(rise, tmp, out=tmp)
        if k == 0:
            np.maximum(tmp, 0.0, out=acc)
            np.minimum(acc, hk, out=acc)
        else:
            np.minimum(tmp, hk, out=tmp)
            np.maximum(acc, tmp, out=acc)
    return acc


def _sum_over_candidates(mu: np.ndarray, mid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(sum_n mu, sum_n mu * mid)`` of ``(n_out, N, R)`` arrays, summed in candidate order.

    Every row's sums are bitwise the same whatever the other rows: with two or more rows,
    NumPy reduces the non-contiguous candidate axis one candidate at a time, elementwise over
    the rows; a single row would be reduced pairwise instead, so it is summed by hand in the
    same order (`tests/test_fis.py` checks both).
    """
    if mu.shape[-1] >= 2:
        return mu.sum(axis=1), np.einsum("onr,onr->or", mu, mid)
    area, moment = mu[:, 0].copy(), mu[:, 0] * mid[:, 0]
    for i in range(1, mu.shape[1]):
        area += mu[:, i]
        moment += mu[:, i] * mid[:, i]
    return area, moment


def _centroid(d: _Derived, h: np.ndarray) -> np.ndarray:
    """Exact centroid ``(n_out, R)`` of the aggregated output (garbage where all h == 0)."""
    cand = _candidates(d, h)
    y = cand[:, 1:-1]
    mu = _aggregate_at(d, h, y)
    # Hat-function form of the piecewise-linear integral: mu_i spans [y_{i-1}, y_{i+1}].
    span = np.subtract(cand[:, 2:], cand[:, :-2])
    mu *= span
    mid = np.add(cand[:, :-2], cand[:, 2:], out=span)
    mid += y
    twice_area, six_moment = _sum_over_candidates(mu, mid)
    return six_moment / (3.0 * np.where(twice_area > 0.0, twice_area, 1.0))


def _default_row(structure: FISStructure, default) -> np.ndarray:
    if type(default) in (float, int):  # the usual case, once per value
        return _scalar_row(structure.n_outputs, float(default))
    value = np.asarray(default, dtype=np.float64)
    try:
        return np.broadcast_to(value, (structure.n_outputs,))
    except ValueError:
        raise ValueError(
            f"default must be a scalar or have shape ({structure.n_outputs},), got {value.shape}"
        ) from None


@functools.lru_cache(maxsize=64)
def _scalar_row(n_outputs: int, value: float) -> np.ndarray:
    return _readonly(np.full(n_outputs, value))


def evaluate(
    structure: FISStructure,
    params: FISParams,
    x: np.ndarray,
    default: np.ndarray | float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Evaluate a batch of Mamdani FISs exactly.

    Args:
        structure: Shared structure.
        params: Parameters, batch R (or 1 to broadcast).
        x: ``(R, n_inputs)`` crisp inputs (rows broadcast against the params' batch);
            a 1-D ``(n_inputs,)`` array is one row.
        default: Output used where no rule fires, scalar or ``(n_outputs,)``.

    Returns:
        ``(y, fired)``: ``y`` is ``(R, n_outputs)``; ``fired`` is ``(R,)`` bool, False where no
        rule has a nonzero strength (there ``y`` is ``default``). Never raises for that case;
        a row with a NaN input is reported the same way.

    Raises:
        ValueError: On shape mismatches between structure, params, x and default.
    """
    _check_compatible(structure, params)
    return _evaluate_prepared(structure, params, _prepare_x(structure, x), default)


def evaluate_many(
    structures: Sequence[FISStructure],
    params: FISParams,
    xs: Sequence[np.ndarray],
    default: np.ndarray | float = 0.0,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Evaluate FISs of several structures that differ only in their universes, in one batch.

    One call instead of one per structure: the fixed cost of a call is paid once. Each
    structure's inputs are clipped into its own universes, so every result is bitwise the
    one :func:`evaluate` gives for that structure alone.

    Args:
        structures: Structures with the same antecedents and numbers of inputs, outputs and
            terms (their variables' names and bounds may differ).
        params: The stacked parameters (see :meth:`FISParams.stack`): ``len(xs[0])`` rows for
            the first structure, then ``len(xs[1])`` for the second, and so on.
        xs: ``(R_i, n_inputs)`` inputs of each structure.
        default: Output used where no rule fires.

    Returns:
        ``(y, fired)`` of each structure, as :func:`evaluate` returns them.

    Raises:
        ValueError: For incompatible structures or mismatched shapes.
    """
    first = structures[0]
    for other in structures[1:]:
        if not _same_rules(first, other):
            raise ValueError("evaluate_many needs structures with the same shape and rules")
    _check_compatible(first, params)
    parts = [_prepare_x(st, x) for st, x in zip(structures, xs, strict=True)]
    ends = list(itertools.accumulate(p.shape[1] for p in parts))
    if params.batch != ends[-1]:
        raise ValueError(f"params batch {params.batch} != {ends[-1]} stacked input rows")
    y, fired = _evaluate_prepared(first, params, np.concatenate(parts, axis=1), default)
    return [(y[a:b], fired[a:b]) for a, b in zip([0, *ends[:-1]], ends, strict=True)]


@functools.lru_cache(maxsize=64)
def _same_rules(a: FISStructure, b: FISStructure) -> bool:
    """Whether two structures have the same numbers of variables and terms, and rules."""
    shape = ("n_inputs", "n_outputs", "n_terms_in", "n_terms_out")
    return (all(getattr(a, k) == getattr(b, k) for k in shape)
            and np.array_equal(a.antecedents, b.antecedents))


def _broadcast_rows(a: int, b: int) -> int:
    """The broadcast length of a and b rows (`np.broadcast_shapes` of two 1-D shapes)."""
    if a == b or b == 1:
        return a
    if a == 1:
        return b
    raise ValueError(f"cannot broadcast {a} and {b} rows")


def _evaluate_prepared(structure: FISStructure, params: FISParams, xt: np.ndarray,
                       default: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """`evaluate` on inputs already clipped and transposed by `_prepare_x`."""
    default_row = _default_row(structure, default)
    try:
        rows = _broadcast_rows(xt.shape[1], params.batch)
    except ValueError:
        raise ValueError(f"x has {xt.shape[1]} rows but params batch is {params.batch}") from None
    d = derived(params)
    s = _strengths(structure, d, xt)
    fired = s.max(axis=0) > 0.0
    h = _clip_levels(d, s)
    if h.shape[-1] != rows:  # only the output MFs are batched
        h = np.broadcast_to(h, (*h.shape[:-1], rows))
        fired = np.broadcast_to(fired, (rows,)).copy()
    centroid = _centroid(d, h)
    y = np.where(fired, centroid, default_row[:, None])
    return np.ascontiguousarray(y.T), fired


@dataclass(frozen=True, eq=False)
class MamdaniFIS:
    """One Mamdani FIS: a structure plus ``R == 1`` parameters.

    Attributes:
        structure: Variables and rule antecedents.
        params: Parameters with batch size 1.
    """

    structure: FISStructure
    params: FISParams

    def __post_init__(self) -> None:
        if self.params.batch != 1:
            raise ValueError(f"MamdaniFIS needs params with R == 1, got R = {self.params.batch}")
        _check_compatible(self.structure, self.params)

    def evaluate(self, x, default: np.ndarray | float = 0.0) -> np.ndarray:
        """Crisp outputs for ``x`` of shape ``(n_inputs,)`` or ``(M, n_inputs)``.

        Args:
            x: Crisp inputs.
            default: Output used where no rule fires.

        Returns:
            ``(n_outputs,)`` for 1-D ``x``, else ``(M, n_outputs)``.
        """
        x = np.asarray(x, dtype=np.float64)
        y, _ = evaluate(self.structure, self.params, x, default)
        return y[0] if x.ndim == 1 else y
