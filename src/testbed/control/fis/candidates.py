"""The breakpoints of an aggregated Mamdani output: every place its piecewise-linear membership
can bend, precomputed once per parameter batch (`derived`)."""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from testbed.control.fis.structure import _TRI_LAST, FISParams, _readonly

_CACHE: weakref.WeakKeyDictionary[FISParams, _Derived] = weakref.WeakKeyDictionary()


def derived(params: FISParams) -> _Derived:
    """The quantities evaluation needs of a parameter batch, computed once per batch."""
    d = _CACHE.get(params)
    if d is None:
        d = _CACHE[params] = _derive(params)
    return d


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
