"""FIS structures and parameters: variables, rule antecedents, batched triangle parameters.

Validation happens here, once, so that evaluation (`testbed.control.fis.evaluate`) can trust
its inputs.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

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
    def single(cls, input_mfs, output_mfs, consequents, weights) -> FISParams:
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
    def stack(cls, params: Sequence[FISParams]) -> FISParams:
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

    def row(self, i: int) -> FISParams:
        """Parameters of batch member ``i`` (with ``R == 1``)."""
        if not -self.batch <= i < self.batch:
            raise IndexError(f"row {i} out of range for batch {self.batch}")

        i %= self.batch
        arrays = (self.input_mfs, self.output_mfs, self.consequents, self.weights)
        return FISParams(*(a[i : i + 1] if a.shape[0] > 1 else a for a in arrays))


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


def output_span(output_mfs: np.ndarray) -> tuple[float, float]:
    """Span ``(min a, max c)`` of one output's full triangles ``(n_terms, 3)``."""
    return float(output_mfs[:, 0].min()), float(output_mfs[:, 2].max())
