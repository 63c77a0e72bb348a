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

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = [
    "FISParams",
    "FISStructure",
    "MamdaniFIS",
    "Variable",
    "evaluate",
    "evaluate_sampled",
    "grid_antecedents",
    "triangle",
]

_TRI_LAST = 3


@dataclass(frozen=True)
class Variable:
    """A linguistic variable.

    Attributes:
        name: Variable name (unique within a structure).
        lo: Universe lower bound; inputs are clipped into ``[lo, hi]`` before evaluation.
        hi: Universe upper bound.
        terms: Linguistic term names, e.g. ``("low", "mid", "high")``.
    """

    name: str
    lo: float
    hi: float
    terms: tuple[str, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "terms", tuple(self.terms))
        object.__setattr__(self, "lo", float(self.lo))
        object.__setattr__(self, "hi", float(self.hi))
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Variable name must be a non-empty string, got {self.name!r}")
        if not (np.isfinite(self.lo) and np.isfinite(self.hi) and self.lo < self.hi):
            raise ValueError(
                f"Variable {self.name!r}: need finite lo < hi, got [{self.lo}, {self.hi}]"
            )
        if not self.terms or not all(isinstance(t, str) and t for t in self.terms):
            raise ValueError(f"Variable {self.name!r}: terms must be non-empty strings")
        if len(set(self.terms)) != len(self.terms):
            raise ValueError(f"Variable {self.name!r}: duplicate term names {self.terms}")


def grid_antecedents(n_inputs: int, n_terms: int) -> np.ndarray:
    """Full grid of rule antecedents, last input varying fastest.

    Args:
        n_inputs: Number of input variables.
        n_terms: Number of terms per input.

    Returns:
        ``(n_terms ** n_inputs, n_inputs)`` int array of term indices.
    """
    rows = list(itertools.product(range(n_terms), repeat=n_inputs))
    return np.array(rows, dtype=np.intp).reshape(len(rows), n_inputs)


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _int_array(value, name: str, ndim: int) -> np.ndarray:
    arr = np.array(value)
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must be an integer array, got dtype {arr.dtype}")
    if arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    return _readonly(arr.astype(np.intp))


def _float_array(value, name: str, ndim: int) -> np.ndarray:
    arr = np.array(value, dtype=np.float64)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return _readonly(arr)


@dataclass(frozen=True, eq=False)
class FISStructure:
    """Fixed structure shared by a family of FISs: variables and rule antecedents.

    All inputs must have the same number of terms, and so must all outputs.

    Attributes:
        inputs: Input variables.
        outputs: Output variables (their ``[lo, hi]`` is for display/export only).
        antecedents: ``(n_rules, n_inputs)`` int, term index per input.
    """

    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    antecedents: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "outputs", tuple(self.outputs))
        _check_variables(self.inputs, "inputs")
        _check_variables(self.outputs, "outputs")
        names = [v.name for v in self.inputs + self.outputs]
        if len(set(names)) != len(names):
            raise ValueError(f"variable names must be unique, got {names}")
        ant = _int_array(self.antecedents, "antecedents", 2)
        if ant.shape[0] < 1 or ant.shape[1] != len(self.inputs):
            raise ValueError(
                f"antecedents must have shape (n_rules >= 1, {len(self.inputs)}), got {ant.shape}"
            )
        if ant.min() < 0 or ant.max() >= self.n_terms_in:
            raise ValueError(f"antecedents must be term indices in [0, {self.n_terms_in})")
        object.__setattr__(self, "antecedents", ant)

    @property
    def n_inputs(self) -> int:
        """Number of input variables."""
        return len(self.inputs)

    @property
    def n_outputs(self) -> int:
        """Number of output variables."""
        return len(self.outputs)

    @property
    def n_rules(self) -> int:
        """Number of rules."""
        return int(self.antecedents.shape[0])

    @property
    def n_terms_in(self) -> int:
        """Number of terms of every input."""
        return len(self.inputs[0].terms)

    @property
    def n_terms_out(self) -> int:
        """Number of terms of every output."""
        return len(self.outputs[0].terms)

    @cached_property
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([v.lo for v in self.inputs])
        hi = np.array([v.hi for v in self.inputs])
        return _readonly(lo), _readonly(hi)

    @cached_property
    def _flat_index(self) -> np.ndarray:
        """``(n_inputs, n_rules)`` indices into the flattened ``(n_inputs * n_terms)`` axis."""
        offsets = np.arange(self.n_inputs)[:, None] * self.n_terms_in
        return _readonly(np.ascontiguousarray(self.antecedents.T + offsets))


def _check_variables(variables: tuple[Variable, ...], name: str) -> None:
    if not variables or not all(isinstance(v, Variable) for v in variables):
        raise ValueError(f"{name} must be a non-empty sequence of Variable")
    counts = {len(v.terms) for v in variables}
    if len(counts) != 1:
        raise ValueError(f"all {name} must have the same number of terms, got {sorted(counts)}")


@dataclass(frozen=True, eq=False)
class _Derived:
    """Per-parameter quantities precomputed once; the batch axis is last (``Rx``)."""

    in_a: np.ndarray  # (n_in, T, Ri)
    in_c: np.ndarray
    in_left: np.ndarray  # b - a, 1 where degenerate
    in_right: np.ndarray  # c - b, 1 where degenerate
    in_left_deg: np.ndarray | None  # bool mask a == b, None if there is none
    in_right_deg: np.ndarray | None
    weights: np.ndarray  # (n_rules, Rw)
    onehot: np.ndarray  # (n_rules, n_out, K, Rc) float
    out_a: np.ndarray  # (K, n_out, 1, Ro)
    out_c: np.ndarray
    out_rise: np.ndarray  # 1 / (b - a)
    out_fall: np.ndarray  # 1 / (c - b)
    rise_j: np.ndarray  # (P,) clip level index of each rising-edge candidate
    rise_a: np.ndarray  # (n_out, P, Ro) foot a_i of the rising edge
    rise_left: np.ndarray  # b_i - a_i
    rise_cross: np.ndarray  # crossing of rising edge i with falling edge j
    fall_j: np.ndarray  # (Q,)
    fall_c: np.ndarray  # (n_out, Q, Ro) foot c_i of the falling edge
    fall_right: np.ndarray  # c_i - b_i
    fall_cross: np.ndarray  # crossing of falling edge i with rising edge j
    static: np.ndarray  # (n_out, S, Ro): feet and same-direction edge crossings
    terms_i: np.ndarray  # (N,) the two terms each candidate belongs to (static, rise, fall)
    terms_j: np.ndarray
    neutral: np.ndarray  # (n_out, 1, Ro) leftmost foot: where irrelevant candidates are parked
    parked: np.ndarray  # (n_out, N, Ro) bool: candidates that cannot be a kink in that row


@dataclass(frozen=True, eq=False)
class FISParams:
    """Parameters of one FIS or of a batch of R FISs (leading dim R, or 1 to broadcast).

    Each array may independently have leading dimension 1 (shared by the batch) or R.

    Attributes:
        input_mfs: ``(R, n_inputs, n_terms_in, 3)`` triangles ``(a, b, c)``, ``a <= b <= c``.
        output_mfs: ``(R, n_outputs, n_terms_out, 3)`` triangles with ``a < b < c`` strictly.
        consequents: ``(R, n_rules, n_outputs)`` int output term index per rule and output.
        weights: ``(R, n_rules)`` rule weights in ``[0, 1]``.
    """

    input_mfs: np.ndarray
    output_mfs: np.ndarray
    consequents: np.ndarray
    weights: np.ndarray

    def __post_init__(self) -> None:
        in_mfs = _float_array(self.input_mfs, "input_mfs", 4)
        out_mfs = _float_array(self.output_mfs, "output_mfs", 4)
        cons = _int_array(self.consequents, "consequents", 3)
        weights = _float_array(self.weights, "weights", 2)
        for arr, name in ((in_mfs, "input_mfs"), (out_mfs, "output_mfs")):
            if arr.shape[-1] != _TRI_LAST or min(arr.shape) < 1:
                raise ValueError(f"{name} must have shape (R, n, n_terms, 3), got {arr.shape}")
        if np.any(in_mfs[..., 0] > in_mfs[..., 1]) or np.any(in_mfs[..., 1] > in_mfs[..., 2]):
            raise ValueError("input_mfs must satisfy a <= b <= c")
        if np.any(out_mfs[..., 0] >= out_mfs[..., 1]) or np.any(out_mfs[..., 1] >= out_mfs[..., 2]):
            raise ValueError("output_mfs must satisfy a < b < c strictly")
        with np.errstate(over="ignore"):
            slopes = 1.0 / np.diff(out_mfs, axis=-1)
        if not np.all(np.isfinite(slopes)):
            raise ValueError("output_mfs sides are too narrow (1 / width overflows)")
        if cons.shape[1] != weights.shape[1] or cons.shape[2] != out_mfs.shape[1]:
            raise ValueError(
                f"consequents shape {cons.shape} must be (R, n_rules={weights.shape[1]}, "
                f"n_outputs={out_mfs.shape[1]})"
            )
        if cons.min() < 0 or cons.max() >= out_mfs.shape[2]:
            raise ValueError(f"consequents must be term indices in [0, {out_mfs.shape[2]})")
        if np.any(weights < 0.0) or np.any(weights > 1.0):
            raise ValueError("weights must lie in [0, 1]")
        leading = {a.shape[0] for a in (in_mfs, out_mfs, cons, weights)} - {1}
        if len(leading) > 1:
            raise ValueError(f"leading dimensions must be 1 or a common R, got {sorted(leading)}")
        object.__setattr__(self, "input_mfs", in_mfs)
        object.__setattr__(self, "output_mfs", out_mfs)
        object.__setattr__(self, "consequents", cons)
        object.__setattr__(self, "weights", weights)

    @classmethod
    def single(cls, input_mfs, output_mfs, consequents, weights) -> "FISParams":
        """Build ``R == 1`` parameters from unbatched arrays.

        Args:
            input_mfs: ``(n_inputs, n_terms_in, 3)``.
            output_mfs: ``(n_outputs, n_terms_out, 3)``.
            consequents: ``(n_rules, n_outputs)``.
            weights: ``(n_rules,)``.

        Returns:
            The parameters with a leading batch axis of 1.
        """
        return cls(
            np.asarray(input_mfs, dtype=np.float64)[None],
            np.asarray(output_mfs, dtype=np.float64)[None],
            np.asarray(consequents)[None],
            np.asarray(weights, dtype=np.float64)[None],
        )

    @classmethod
    def stack(cls, params: Sequence["FISParams"]) -> "FISParams":
        """Concatenate parameter batches along the leading axis (broadcasting each first)."""
        parts = [(p, p.batch) for p in params]
        fields = ("input_mfs", "output_mfs", "consequents", "weights")
        arrays = [
            np.concatenate(
                [np.broadcast_to(getattr(p, f), (n, *getattr(p, f).shape[1:])) for p, n in parts]
            )
            for f in fields
        ]
        return cls(*arrays)

    @property
    def batch(self) -> int:
        """Batch size R (max leading dimension)."""
        return max(
            a.shape[0] for a in (self.input_mfs, self.output_mfs, self.consequents, self.weights)
        )

    def row(self, i: int) -> "FISParams":
        """Parameters of batch member ``i`` (with ``R == 1``)."""
        if not -self.batch <= i < self.batch:
            raise IndexError(f"row {i} out of range for batch {self.batch}")

        i %= self.batch
        arrays = (self.input_mfs, self.output_mfs, self.consequents, self.weights)
        return FISParams(*(a[i : i + 1] if a.shape[0] > 1 else a for a in arrays))

    @cached_property
    def _derived(self) -> _Derived:
        return _derive(self)


def _rows_last(a: np.ndarray) -> np.ndarray:
    """Move the leading batch axis last, contiguous (batch-wide ops get long inner loops)."""
    return _readonly(np.ascontiguousarray(np.moveaxis(a, 0, -1)))


def _derive(params: FISParams) -> _Derived:
    in_a, in_b, in_c = (_rows_last(params.input_mfs[..., t]) for t in range(_TRI_LAST))
    left, right = in_b - in_a, in_c - in_b
    left_deg, right_deg = left == 0.0, right == 0.0
    n_terms = params.output_mfs.shape[2]
    onehot = params.consequents[..., None] == np.arange(n_terms)  # (Rc, n_rules, n_out, K)
    # (K, n_out, Ro) per triangle corner
    a, b, c = (_rows_last(params.output_mfs[..., t].swapaxes(1, 2)) for t in range(_TRI_LAST))
    out_left, out_right = b - a, c - b
    cross_rf = _cross_rise_fall(a, c, out_left, out_right)
    ri, rj, rise_idle, fi, fj, fall_idle = _edge_pairs(a, b, c)
    static, si, sj, static_idle = _static_candidates(a, b, c)
    return _Derived(
        in_a=in_a,
        in_c=in_c,
        in_left=np.where(left_deg, 1.0, left),
        in_right=np.where(right_deg, 1.0, right),
        in_left_deg=left_deg if left_deg.any() else None,
        in_right_deg=right_deg if right_deg.any() else None,
        weights=_rows_last(params.weights),
        onehot=_rows_last(onehot.astype(np.float64)),
        out_a=_per_term(a),
        out_c=_per_term(c),
        out_rise=_per_term(1.0 / out_left),
        out_fall=_per_term(1.0 / out_right),
        rise_j=rj,
        rise_a=_per_candidate(a[ri]),
        rise_left=_per_candidate(out_left[ri]),
        rise_cross=_per_candidate(cross_rf[ri, rj]),
        fall_j=fj,
        fall_c=_per_candidate(c[fi]),
        fall_right=_per_candidate(out_right[fi]),
        fall_cross=_per_candidate(cross_rf[fj, fi]),
        static=_per_candidate(static),
        terms_i=np.concatenate([si, ri, fi]),
        terms_j=np.concatenate([sj, rj, fj]),
        neutral=_readonly(a.min(axis=0)[:, None, :]),
        parked=_per_candidate(np.concatenate([static_idle, rise_idle, fall_idle])),
    )


def _per_term(v: np.ndarray) -> np.ndarray:
    """``(K, n_out, Ro)`` -> ``(K, n_out, 1, Ro)``: broadcasts against ``(n_out, N, R)``."""
    return _readonly(np.ascontiguousarray(v[:, :, None, :]))


def _per_candidate(v: np.ndarray) -> np.ndarray:
    """``(P, n_out, Ro)`` -> ``(n_out, P, Ro)``, the layout of the candidate array."""
    return _readonly(np.ascontiguousarray(v.swapaxes(0, 1)))


def _cross_rise_fall(a, c, left, right) -> np.ndarray:
    """``[i, j]``: crossing of rising edge i and falling edge j (a convex combination)."""
    li, ai = left[:, None], a[:, None]
    rj, cj = right[None, :], c[None, :]
    return (li * cj + rj * ai) / (li + rj)


def _edge_pairs(a, b, c) -> tuple[np.ndarray, ...]:
    """Index pairs (i, j) of edge-vs-term candidates that can matter in some batch row.

    Rising edge i (on ``(a_i, b_i)``) can only meet term j where ``a_i < c_j`` and
    ``a_j < b_i``; falling edge i (on ``(b_i, c_i)``) where ``b_i < c_j`` and ``a_j < c_i``.
    The diagonal (the clip corners) is always kept.

    Returns:
        ``(ri, rj, rise_idle, fi, fj, fall_idle)``: the kept pairs, and ``(P, n_out, Ro)``
        masks of the rows where a kept pair cannot matter (its candidate is parked there).
    """
    k = a.shape[0]
    pairs = [(i, j) for i in range(k) for j in range(k)]
    diag = np.ones_like(a[0], dtype=bool)
    rise = {(i, j): diag if i == j else (a[i] < c[j]) & (a[j] < b[i]) for i, j in pairs}
    fall = {(i, j): diag if i == j else (b[i] < c[j]) & (a[j] < c[i]) for i, j in pairs}
    out = []
    for matters in (rise, fall):
        kept = [ij for ij in pairs if np.any(matters[ij])]
        i, j = (np.array(v, dtype=np.intp) for v in zip(*kept, strict=True))
        out += [i, j, ~np.stack([matters[ij] for ij in kept])]
    return tuple(out)


def _same_direction_crossings(foot, width, lo, hi
                              ) -> tuple[list[np.ndarray], list[tuple], list[np.ndarray]]:
    """Crossings of pairs of same-direction edges ``+-(y - foot) / width`` that matter.

    A crossing is kept if, in some batch row, it lies strictly inside both edges' spans
    ``(lo, hi)``; parallel edges fall back to the foot of edge i.

    Returns:
        The kept crossings ``(n_out, Ro)``, their term pairs ``(i, j)``, and the masks of the
        rows where each lies outside (there it is parked).
    """
    kept, pairs, idle = [], [], []
    for i, j in zip(*np.triu_indices(foot.shape[0], k=1), strict=True):
        den = width[j] - width[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            y = (width[j] * foot[i] - width[i] * foot[j]) / den
        inside = (den != 0.0) & (y > np.maximum(lo[i], lo[j])) & (y < np.minimum(hi[i], hi[j]))
        if np.any(inside):
            kept.append(np.where(den != 0.0, y, foot[i]))
            pairs.append((i, j))
            idle.append(~inside)
    return kept, pairs, idle


def _static_candidates(a, b, c) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Breakpoint candidates independent of the clip levels, clamped into the support.

    Returns:
        ``(S, n_out, Ro)`` candidates, the ``(S,)`` term pair of each, and the ``(S, n_out,
        Ro)`` mask of the rows where a candidate is no kink (the feet always are kinks).
    """
    lo, hi = a.min(axis=0), c.max(axis=0)
    rise, rise_pairs, rise_idle = _same_direction_crossings(a, b - a, a, b)
    fall, fall_pairs, fall_idle = _same_direction_crossings(c, c - b, b, c)
    k = np.arange(a.shape[0])
    pairs = [*zip(k, k, strict=True), *zip(k, k, strict=True), *rise_pairs, *fall_pairs]
    rows = [*a, *c, *(np.clip(y, lo, hi) for y in rise + fall)]
    feet = np.zeros((2 * a.shape[0], *a.shape[1:]), dtype=bool)
    idle = np.concatenate([feet, *(m[None] for m in rise_idle + fall_idle)])
    ti, tj = (np.array(v, dtype=np.intp) for v in zip(*pairs, strict=True))
    return _readonly(np.stack(rows)), ti, tj, idle


def _check_compatible(structure: FISStructure, params: FISParams) -> None:
    _check_shapes(structure, params.input_mfs.shape[1:], params.output_mfs.shape[1:],
                  params.consequents.shape[1:], params.weights.shape[1:])


@functools.lru_cache(maxsize=256)  # once per structure and shapes (errors are not cached)
def _check_shapes(structure: FISStructure, *shapes: tuple[int, ...]) -> None:
    expected = {
        "input_mfs": (structure.n_inputs, structure.n_terms_in, _TRI_LAST),
        "output_mfs": (structure.n_outputs, structure.n_terms_out, _TRI_LAST),
        "consequents": (structure.n_rules, structure.n_outputs),
        "weights": (structure.n_rules,),
    }
    for (name, shape), got in zip(expected.items(), shapes, strict=True):
        if got != shape:
            raise ValueError(f"params.{name} has per-FIS shape {got}, structure needs {shape}")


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
    d = params._derived
    s = _strengths(structure, d, xt)
    fired = s.max(axis=0) > 0.0
    h = _clip_levels(d, s)
    if h.shape[-1] != rows:  # only the output MFs are batched
        h = np.broadcast_to(h, (*h.shape[:-1], rows))
        fired = np.broadcast_to(fired, (rows,)).copy()
    centroid = _centroid(d, h)
    y = np.where(fired, centroid, default_row[:, None])
    return np.ascontiguousarray(y.T), fired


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
