"""Small FISs with known answers, shared by the FIS tests."""

from __future__ import annotations

import numpy as np

from testbed.control.fis.evaluate import MamdaniFIS
from testbed.control.fis.structure import FISParams, FISStructure, Variable, grid_antecedents

# (n_inputs, terms per input, n_outputs, terms per output, shoulder input MFs)
SHAPES = [(2, 3, 2, 3, False), (1, 5, 1, 4, False), (3, 2, 1, 5, False), (2, 3, 2, 3, True)]


def names(prefix: str, n: int) -> tuple[str, ...]:
    return tuple(f"{prefix}{k}" for k in range(n))


def random_fis(rng, n_in, t_in, n_out, t_out, shoulders=False, min_side=0.1) -> MamdaniFIS:
    """Random full-grid FIS: inputs on [-1, 1], output triangles with sides >= min_side."""
    inputs = tuple(Variable(f"x{i}", -1.0, 1.0, names("t", t_in)) for i in range(n_in))
    outputs = tuple(Variable(f"y{o}", 0.0, 1.0, names("u", t_out)) for o in range(n_out))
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
        (Variable("x", 0.0, 1.0, names("t", len(in_mfs))),),
        (Variable("y", float(out_mfs[:, 0].min()), float(out_mfs[:, 2].max()), names("u", k)),),
        np.arange(len(in_mfs))[:, None],
    )
    cons = np.arange(len(in_mfs))[:, None] % k
    return MamdaniFIS(structure, FISParams.single([in_mfs], [out_mfs], cons, weights))


def speed_fis(w: float) -> MamdaniFIS:
    """Speed output with terms stop/slow/fast = (-w, 0, w), (0, w, 2w), (w, 2w, 3w)."""
    out = [[-w, 0.0, w], [0.0, w, 2 * w], [w, 2 * w, 3 * w]]
    ins = [[0.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.5, 1.0]]
    return one_input_fis(out, [1.0, 0.0, 0.0], in_mfs=ins)
