"""Benchmark: exact vectorized Mamdani ``evaluate`` vs skfuzzy's ControlSystemSimulation."""

import argparse
import os
import platform
import time
import warnings

import numpy as np
import skfuzzy
from skfuzzy import control

from testbed.control.fis.evaluate import MamdaniFIS, evaluate
from testbed.control.fis.reference import simulate_rows, to_skfuzzy
from testbed.control.fis.structure import FISParams, FISStructure, Variable, grid_antecedents

_BATCHES = (1, 64, 256, 512, 1024)
_TERMS = ("low", "mid", "high")
_MIN_SKFUZZY_ROWS = 50


def bench_fis() -> MamdaniFIS:
    """A controller-like FIS: (distance, angle) -> (speed, turn), 9 rules, 3 terms each."""
    structure = FISStructure(
        (Variable("distance", 0.0, 5.0, _TERMS), Variable("angle", 0.0, np.pi, _TERMS)),
        (Variable("speed", 0.0, 1.0, _TERMS), Variable("turn", 0.0, np.pi, _TERMS)),
        grid_antecedents(2, 3),
    )
    in_mfs = [
        [[0.0, 0.0, 2.0], [0.5, 2.0, 4.0], [2.5, 5.0, 5.0]],
        [[0.0, 0.0, 1.2], [0.4, 1.5, 2.6], [1.8, np.pi, np.pi]],
    ]
    out_mfs = [
        [[-0.5, 0.0, 0.5], [0.1, 0.5, 0.9], [0.5, 1.0, 1.5]],  # "low" speed can stop exactly
        [[-1.0, 0.0, 1.0], [0.6, 1.6, 2.6], [2.1, np.pi, 4.2]],
    ]
    rng = np.random.default_rng(0)
    cons = rng.integers(0, 3, (9, 2))
    weights = rng.uniform(0.3, 1.0, 9)
    return MamdaniFIS(structure, FISParams.single(in_mfs, out_mfs, cons, weights))


def _inputs(fis: MamdaniFIS, n: int, rng) -> np.ndarray:
    lo = np.array([v.lo for v in fis.structure.inputs])
    hi = np.array([v.hi for v in fis.structure.inputs])
    return rng.uniform(lo, hi, (n, len(lo)))


def _time_per_call(fn, min_seconds: float) -> float:
    """Best mean time per call over several rounds of at least ``min_seconds / 5`` each."""
    fn()
    best = np.inf
    for _ in range(5):
        n, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < min_seconds / 5 or n < 3:
            fn()
            n += 1
        best = min(best, elapsed / n)
    return best


def _skfuzzy_per_eval(fis: MamdaniFIS, x: np.ndarray, n_points: int) -> tuple[float, np.ndarray]:
    sim = control.ControlSystemSimulation(to_skfuzzy(fis, n_points))
    simulate_rows(sim, fis.structure, x[:2] * 0.5)  # warm-up on other inputs (skfuzzy caches)
    start = time.perf_counter()
    y = simulate_rows(sim, fis.structure, x)
    return (time.perf_counter() - start) / len(x), y


def _batched_params(fis: MamdaniFIS, r: int, rng) -> FISParams:
    """``r`` perturbed copies of the FIS (a GA population evaluated in one call)."""
    p = fis.params
    weights = np.clip(p.weights + rng.normal(0.0, 0.1, (r, p.weights.shape[1])), 0.0, 1.0)
    cons = rng.integers(0, 3, (r, *p.consequents.shape[1:]))
    return FISParams(np.repeat(p.input_mfs, r, 0), np.repeat(p.output_mfs, r, 0), cons, weights)


def _table_row(fis: MamdaniFIS, rows: int, label: str, params: FISParams, args, rng) -> str:
    """Time ``evaluate`` on ``rows`` inputs and skfuzzy on (at least 50 of) the same inputs."""
    m = min(max(rows, _MIN_SKFUZZY_ROWS), args.skfuzzy_rows)
    x_all = _inputs(fis, max(rows, m), rng)
    x = x_all[:rows]
    t_ours = _time_per_call(lambda: evaluate(fis.structure, params, x), args.seconds)
    t_sk, y_sk = _skfuzzy_per_eval(fis, x_all[:m], args.n_points)
    y, fired = evaluate(fis.structure, fis.params, x_all[:m])
    diff = np.abs(y - y_sk)[fired].max() if fired.any() else float("nan")
    ours_rate, sk_rate = rows / t_ours, 1.0 / t_sk
    return (
        f"| {label} | {t_ours * 1e6:.0f} | {ours_rate:,.0f} | {t_sk * 1e3:.2f} | "
        f"{sk_rate:,.0f} | {ours_rate / sk_rate:,.0f}x | {diff:.1e} |"
    )


def main() -> None:
    """Print a Markdown table of evaluations per second."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--skfuzzy-rows", type=int, default=200, help="rows run through skfuzzy")
    parser.add_argument("--n-points", type=int, default=2001, help="skfuzzy universe points")
    parser.add_argument("--seconds", type=float, default=1.0, help="timing budget per batch")
    args = parser.parse_args()
    warnings.filterwarnings("ignore", "Passing more than 2 positional", DeprecationWarning)
    rng = np.random.default_rng(1)
    fis = bench_fis()
    print(f"# evaluate vs skfuzzy {skfuzzy.__version__} ControlSystemSimulation")
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, numpy "
        f"{np.__version__}, load {os.getloadavg()[0]:.2f}; skfuzzy universes "
        f"{args.n_points} points, one row at a time, default cache"
    )
    print()
    print(
        "| batch | evaluate µs/call | evaluate evals/s | skfuzzy ms/eval | skfuzzy evals/s "
        "| speedup | max abs diff |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    cases = [(b, str(b), fis.params) for b in _BATCHES]
    cases.append((512, "512 (512 FISs)", _batched_params(fis, 512, rng)))
    for rows, label, params in cases:
        print(_table_row(fis, rows, label, params, args, rng))


if __name__ == "__main__":
    main()
