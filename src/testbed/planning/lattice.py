"""A centralized planner for the rigid team: the yardstick every controller is measured by.

The team's pose (x, y, yaw of the object) moves on a lattice: centres on a square grid of
``spacing_m``, ``headings`` yaws over the whole turn (a square team turned by 90 deg covers
the same ground, but each robot must reach its own target, so the yaw is tracked in full). A
pose is valid when every robot is more than the clearance from the nearest point of an
obstacle cell and from the map's edge (`testbed.terrain.clearance`): decided by a fine
raster's bounds where they can, and by the exact distance at the robots' true positions where
they cannot (within half a raster diagonal of the clearance), so that a gap the team clears
by a millimetre is found. A move between two lattice poses is valid when the poses at a
quarter, half and three quarters of it are too, and it costs the exact sum of the robots'
travel along those four pieces. With a soft margin, a move's cost also grows with how far its
checked poses reach into a band of that width beyond the clearance, so the plan keeps the band
where the map allows and enters it only where it must; with an elevation map and a tilt limit,
likewise with how far the object's static tilt there (`testbed.planning.tilt`) exceeds the
limit less a margin. `scipy.sparse.csgraph.dijkstra` finds the cheapest lattice path from the
start pose to the goal pose (both joined to their nearest valid lattice poses), and a greedy
pass then straightens it: from each kept pose, the farthest later one reachable by a straight,
uniformly turning move that stays valid at fine samples, comes no nearer the obstacles than
the moves it replaces (up to the band) and tilts no more beyond the margin than they do, is
kept next. The search is deterministic (no random sampling), and the result is a polyline of
team poses whose robots' paths are feasible for the rigid team at the given clearance.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

from testbed.planning.moves import (
    fine_pieces,
    length,
    move,
    robots,
    sample,
    straighten,
    turn,
    unwrap,
)
from testbed.planning.plan import Plan
from testbed.planning.raster import ClearanceRaster
from testbed.planning.tilt import max_tilt, robot_tilt, support_fits
from testbed.sim.layout import Pose2D
from testbed.terrain.elevation import ElevationMap
from testbed.terrain.traversability import TraversabilityMap

# grid moves: the 8 short ones may also turn by one heading, the 8 long ones only translate
_SHORT = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
_LONG = ((2, 1), (1, 2), (-1, 2), (-2, 1), (-2, -1), (-1, -2), (1, -2), (2, -1))
_MOVES = tuple((dx, dy, dh) for dx, dy in _SHORT for dh in (-1, 0, 1)) + tuple(
    (dx, dy, 0) for dx, dy in _LONG) + ((0, 0, -1), (0, 0, 1))
_PIECES = 4  # a lattice move is checked and costed in this many pieces
_STEEP = 10.0  # above the tilt limit, the tilt's cost grows this much faster (per margin)


class LatticePlanner:
    """Plans for one map, team and clearance; reusable for several start and goal poses.

    Args:
        tmap: The traversability map.
        offsets: (N, 2) the robots' positions in the object frame in [m].
        clearance_m: Every robot stays more than this from obstacles and the map's edge.
        spacing_m: Lattice spacing of the object's centre in [m].
        headings: Yaws of the lattice over the whole turn.
        raster_m: Spacing of the clearance raster in [m] (its bound is low by up to half a
            raster diagonal; default an eighth of the lattice spacing; it must divide the
            spacing into a multiple of 4 steps).
        soft_m: Width of a band beyond the clearance that the plan avoids where it can, in
            [m] (0: none). A move's cost is its travel times 1 + ``soft_weight`` times the
            mean depth, as a fraction of the band, of its nearest robot in it at its checked
            poses (the ends and the quarters).
        soft_weight: How much a move deep in the band costs over its travel.
        elevation: The elevation map, for the object's static tilt (`testbed.planning.tilt`;
            None: the tilt is neither weighed nor recorded on the plan).
        tilt_limit_deg: With an elevation map, the object's tilt limit in [deg] (None: the
            tilt is recorded on the plan but not weighed). A pose tilted by more than the
            limit less ``tilt_margin_deg`` costs more: a move's cost is its travel times 1 +
            (the band's term) + ``tilt_weight`` times the mean excess at its checked poses,
            the excess being the tilt beyond limit less margin as a fraction of the margin
            (1 at the limit), growing `_STEEP` times faster above the limit. So the plan
            keeps below limit less margin where the map allows and goes above only where it
            must, as little as it can; a tilt never makes a pose invalid. The lattice's
            tilts are taken on the heights at the robots' raster points (as their clearance
            bounds are); the straightening's, and the plan's ``max_tilt_deg``, at their true
            positions.
        tilt_margin_deg: The margin below the limit, in [deg] (> 0).
        tilt_weight: How much a move at the tilt limit costs over its travel.
    """

    def __init__(self, tmap: TraversabilityMap, offsets: np.ndarray, clearance_m: float,
                 spacing_m: float = 1.0, headings: int = 32, raster_m: float | None = None,
                 soft_m: float = 0.0, soft_weight: float = 10.0,
                 elevation: ElevationMap | None = None, tilt_limit_deg: float | None = None,
                 tilt_margin_deg: float = 0.5, tilt_weight: float = 10.0) -> None:
        self.offsets = np.asarray(offsets, dtype=float)
        self.clearance_m = float(clearance_m)
        self.soft_m, self.soft_weight = float(soft_m), float(soft_weight)
        self.elevation = elevation
        self.tilt_limit = None if elevation is None or tilt_limit_deg is None else float(
            tilt_limit_deg)
        self.tilt_margin, self.tilt_weight = float(tilt_margin_deg), float(tilt_weight)
        if self.tilt_limit is not None and not self.tilt_margin > 0:
            raise ValueError(f"the tilt margin must be > 0 deg, got {tilt_margin_deg!r}")
        self.spacing = float(spacing_m)
        self.period = 2.0 * math.pi
        self.headings = int(headings)
        raster = raster_m or self.spacing / (2 * _PIECES)
        per = self.spacing / raster * 1.0
        if abs(per * _PIECES / 2 - round(per * _PIECES / 2)) > 1e-9 or per < _PIECES:
            raise ValueError(f"the raster ({raster:g} m) must divide the lattice spacing "
                             f"({self.spacing:g} m) into a multiple of {_PIECES} steps")
        self.field = ClearanceRaster(tmap, raster)
        self.exact = self.field.exact
        ny, nx = tmap.traversable.shape
        self.nx = int(math.floor((nx - 1) * tmap.dx / self.spacing)) + 1
        self.ny = int(math.floor((ny - 1) * tmap.dy / self.spacing)) + 1
        self._graph: sparse.csr_matrix | None = None
        self._valid: np.ndarray | None = None

    # --- poses and validity ---------------------------------------------------------------

    def _pose(self, idx: np.ndarray) -> np.ndarray:
        """(..., 3) poses of lattice node indices (..., 3): column, row, heading."""
        return np.stack([idx[..., 0] * self.spacing, idx[..., 1] * self.spacing,
                         idx[..., 2] * (self.period / self.headings)], axis=-1)

    def lowest(self, poses: np.ndarray) -> np.ndarray:
        """(...,) a lower bound of the nearest robot's clearance at each (..., 3) pose, exact
        where the raster's bound cannot tell it against the clearance
        (`ClearanceRaster.resolve`)."""
        pts = robots(poses, self.offsets)
        flat = pts.reshape(-1, *pts.shape[-2:])
        low = self.field.lower(flat).T  # (N, M)
        return self.field.resolve(low, lambda i, r: flat[i, r], self.clearance_m).reshape(
            pts.shape[:-2])

    def valid(self, poses: np.ndarray) -> np.ndarray:
        """(...,) whether every robot of each (..., 3) pose keeps the clearance."""
        return self.lowest(poses) > self.clearance_m

    def _depth(self, lowest: np.ndarray) -> np.ndarray:
        """How deep into the soft band a pose's nearest robot is, as a fraction of it."""
        if self.soft_m <= 0:
            return np.zeros_like(lowest)
        return np.clip((self.clearance_m + self.soft_m - lowest) / self.soft_m, 0.0, 1.0)

    def excess(self, poses: np.ndarray) -> np.ndarray:
        """(...,) how far the object's static tilt at each (..., 3) pose is beyond the limit
        less the margin, as a fraction of the margin (`_STEEP` times steeper above the
        limit; 0 everywhere without a tilt limit, and where a height is NoData)."""
        if self.tilt_limit is None:
            return np.zeros(np.shape(poses)[:-1])
        return self._excess(max_tilt(self.elevation, poses, self.offsets))

    def _excess(self, tilt: np.ndarray) -> np.ndarray:
        e = np.maximum((tilt - (self.tilt_limit - self.tilt_margin)) / self.tilt_margin, 0.0)
        e = np.nan_to_num(e, nan=0.0)  # no heights (NoData): the clearance decides alone
        return np.minimum(e, 1.0) + _STEEP * np.maximum(e - 1.0, 0.0)

    def _nodes(self) -> np.ndarray:
        """(n, 3) every lattice node (column, row, heading), in the order of `_flat`."""
        c, r, h = np.meshgrid(np.arange(self.nx), np.arange(self.ny), np.arange(self.headings),
                              indexing="ij")
        return np.stack([c, r, h], axis=-1).reshape(-1, 3)

    def _flat(self, idx: np.ndarray) -> np.ndarray:
        return (idx[..., 0] * self.ny + idx[..., 1]) * self.headings + idx[..., 2]

    def graph(self) -> sparse.csr_matrix:
        """The lattice as a sparse graph of valid moves and their costs (built once).

        A move's robot arms (offsets turned by the yaw) depend only on the heading and the
        piece, so they are tabled once for every fine heading, in raster steps; the raster
        divides the lattice's pieces, so every checked point is a whole raster point. A
        move's cost depends only on the move and the heading.
        """
        if self._graph is not None:
            return self._graph
        h_n, fine = self.headings, self.headings * _PIECES
        yaw = np.arange(fine) * (self.period / fine)
        c, s_ = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        ox, oy = self.offsets[:, 0], self.offsets[:, 1]
        arm = np.stack([c * ox - s_ * oy, s_ * ox + c * oy], axis=-1)  # (fine, N, 2) [m]
        f = self.field
        per = int(round(self.spacing / f.h))  # raster steps per lattice step
        # the raster's "clear" mask, padded so that no robot of an on-map centre falls off
        pad = int(math.ceil(np.abs(arm).max() / f.h)) + 2
        ok_mask = np.zeros((f.safe.shape[0] + 2 * pad, f.safe.shape[1] + 2 * pad), dtype=bool)
        ok_mask[pad:-pad, pad:-pad] = f.safe > self.clearance_m
        width = ok_mask.shape[1]
        flat_mask = ok_mask.ravel()
        flat_safe = np.full(ok_mask.shape, -np.inf)
        flat_safe[pad:-pad, pad:-pad] = f.safe
        flat_safe = flat_safe.ravel()
        # where a robot may keep the clearance (its raster point's upper bound is above it)
        flat_maybe = flat_safe + f.slack > self.clearance_m
        arm_r = np.rint((arm[..., 1] - f.y0) / f.h).astype(np.intp) + 1 + pad  # (fine, N)
        arm_c = np.rint((arm[..., 0] - f.x0) / f.h).astype(np.intp) + 1 + pad
        # (N, fine): a robot's offset in the flat mask; robots lead, so that the reductions
        # over them below are elementwise over long rows
        arm_lin = np.ascontiguousarray((arm_r * width + arm_c).T)

        def exact_at(cc: np.ndarray, rr: np.ndarray, fh: np.ndarray):  # noqa: ANN202
            """The true robot positions (not raster points) of poses at raster centre
            (cc, rr) and fine heading fh, as `ClearanceRaster.resolve` asks for them."""
            def points(i: np.ndarray, r: np.ndarray) -> np.ndarray:
                return np.stack([cc[i] * f.h, rr[i] * f.h], axis=-1) + arm[fh[i], r]
            return points

        def clear(cc: np.ndarray, rr: np.ndarray, fh: np.ndarray) -> np.ndarray:
            """Whether every robot keeps the clearance, at raster centre (cc, rr) and fine
            heading fh (arrays of one shape): by the raster's bounds, and where they cannot
            tell, by exact values."""
            lin = (rr * width + cc)[None, :] + arm_lin[:, fh]
            ok = np.take(flat_mask, lin).all(axis=0)
            undecided = np.flatnonzero(~ok & np.take(flat_maybe, lin).all(axis=0))
            if len(undecided):
                low = np.take(flat_safe, lin[:, undecided])
                at = exact_at(cc[undecided], rr[undecided], fh[undecided])
                ok[undecided] = f.resolve(low, at, self.clearance_m) > self.clearance_m
            return ok

        nodes = self._nodes()
        cc0, rr0 = nodes[:, 0] * per, nodes[:, 1] * per
        self._valid = clear(cc0, rr0, nodes[:, 2] * _PIECES)
        src = np.flatnonzero(self._valid)
        # grouped by heading, so that each robot's look-ups below walk the raster in order
        src = src[np.argsort(nodes[src, 2], kind="stable")]

        def lowest_at(cc: np.ndarray, rr: np.ndarray, fh: np.ndarray) -> np.ndarray:
            """The nearest robot's clearance bound at raster centre (cc, rr) and fine heading
            fh (above the clearance exactly where `clear` holds)."""
            lin = (rr * width + cc)[None, :] + arm_lin[:, fh]
            return f.resolve(np.take(flat_safe, lin), exact_at(cc, rr, fh), self.clearance_m)

        depth = np.zeros(len(nodes))
        if self.soft_m > 0:
            depth[src] = self._depth(lowest_at(cc0[src], rr0[src], nodes[src, 2] * _PIECES))
        self._node_depth = depth
        tilted = self.tilt_limit is not None
        excess = np.zeros(len(nodes))
        if tilted:
            # heights at the padded raster's points (clamped to the map), so that a checked
            # pose's tilt is a look-up like its clearance, on the robots' raster points
            xs = f.x0 + (np.arange(ok_mask.shape[1]) - 1 - pad) * f.h
            ys = f.y0 + (np.arange(ok_mask.shape[0]) - 1 - pad) * f.h
            flat_z = self.elevation.height_at(np.stack(np.meshgrid(xs, ys), axis=-1)).ravel()
            fits = support_fits(self.offsets)  # (T, 2, N)
            fit = fits.reshape(-1, fits.shape[2])  # (2T, N)

            def excess_at(cc: np.ndarray, rr: np.ndarray, fh: np.ndarray) -> np.ndarray:
                """The tilt's excess at raster centre (cc, rr) and fine heading fh, from the
                heights at the robots' raster points (the steepest plane's)."""
                lin = (rr * width + cc)[None, :] + arm_lin[:, fh]
                slopes = fit @ np.take(flat_z, lin)  # (2T, M)
                return self._excess(np.degrees(np.arctan(np.abs(slopes).max(axis=0))))

            excess[src] = excess_at(cc0[src], rr0[src], nodes[src, 2] * _PIECES)
        self._node_excess = excess
        rows, cols, costs = [], [], []
        k = np.arange(_PIECES + 1)

        def travel(dx: int, dy: int, dh: int) -> tuple[np.ndarray, np.ndarray]:
            """(h_n,) a move's exact travel from each heading, and (h_n, P + 1) the fine
            headings of its checked poses."""
            fh = (np.arange(h_n)[:, None] * _PIECES + k[None, :] * dh) % fine
            steps = np.array([dx, dy]) * self.spacing / _PIECES + arm[fh[:, 1:]] - arm[fh[:, :-1]]
            return np.hypot(steps[..., 0], steps[..., 1]).sum(axis=(1, 2)), fh

        a = nodes[src]
        # a move and its reverse check the same poses, so each pair is checked once
        for dx, dy, dh in (m for m in _MOVES if m > tuple(-v for v in m)):
            bc, br = a[:, 0] + dx, a[:, 1] + dy
            inside = (bc >= 0) & (bc < self.nx) & (br >= 0) & (br < self.ny)
            ia = src[inside]
            b = np.stack([bc[inside], br[inside], (a[inside, 2] + dh) % h_n], axis=1)
            ib = self._flat(b)
            ok = self._valid[ib]
            ia, ib = ia[ok], ib[ok]
            forward, fh = travel(dx, dy, dh)
            backward, _ = travel(-dx, -dy, -dh)
            h = nodes[ia, 2]
            valid = np.ones(len(ia), dtype=bool)
            quarters = []  # the band's depth at the checked poses between the ends
            for j in range(1, _PIECES):
                step_c, step_r = divmod(j * dx * per, _PIECES), divmod(j * dy * per, _PIECES)
                assert step_c[1] == 0 and step_r[1] == 0  # whole raster points
                cc, rr = cc0[ia] + step_c[0], rr0[ia] + step_r[0]
                if self.soft_m > 0:  # one look-up gives both the check and the depth
                    low = lowest_at(cc, rr, fh[h, j])
                    valid &= low > self.clearance_m
                    quarters.append(self._depth(low))
                else:
                    valid &= clear(cc, rr, fh[h, j])
            ia, ib = ia[valid], ib[valid]
            quarters = [q[valid] for q in quarters]
            tilts = []  # the tilt's excess at the checked poses between the ends
            if tilted:
                h = nodes[ia, 2]
                for j in range(1, _PIECES):
                    tilts.append(excess_at(cc0[ia] + j * dx * per // _PIECES,
                                           rr0[ia] + j * dy * per // _PIECES, fh[h, j]))
            for i0, i1, table, order, steep in ((ia, ib, forward, quarters, tilts),
                                                (ib, ia, backward, quarters[::-1],
                                                 tilts[::-1])):
                deep = depth[i0] + depth[i1]  # the band's depth summed over the checked poses
                for q in order:  # from the move's start, as a sum in travel order
                    deep = deep + q
                extra = self.soft_weight * deep / (_PIECES + 1)
                if tilted:
                    over = excess[i0] + excess[i1]
                    for q in steep:
                        over = over + q
                    extra = extra + self.tilt_weight * over / (_PIECES + 1)
                rows.append(i0)
                cols.append(i1)
                costs.append(table[nodes[i0, 2]] * (1.0 + extra))
        n = self.nx * self.ny * h_n
        self._graph = sparse.csr_matrix(
            (np.concatenate(costs), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        return self._graph

    # --- planning ---------------------------------------------------------------------------

    def _anchor(self, pose: np.ndarray, reverse: bool) -> list[tuple[int, float, float]]:
        """Valid lattice nodes near a pose that a straight move joins to it (with costs as
        the graph's, and travel)."""
        near = []
        pose_depth = float(self._depth(self.lowest(pose[None]))[0])
        pose_excess = float(self.excess(pose[None])[0])
        c0, r0 = int(round(pose[0] / self.spacing)), int(round(pose[1] / self.spacing))
        h0 = int(round((pose[2] % self.period) / (self.period / self.headings)))
        for dc in (-1, 0, 1):
            for dr in (-1, 0, 1):
                for dh in (-1, 0, 1):
                    idx = np.array([c0 + dc, r0 + dr, (h0 + dh) % self.headings])
                    if not (0 <= idx[0] < self.nx and 0 <= idx[1] < self.ny):
                        continue
                    node = self._pose(idx)
                    node[2] = pose[2] + turn(pose[2], node[2], self.period)
                    a, b = (node, pose) if reverse else (pose, node)
                    cost, ok = move(a[None], b[None], self.offsets, self.valid,
                                     fine_pieces(a, b, self.offsets))
                    j = int(self._flat(idx))
                    if ok[0] and self._valid[j]:
                        soft = (1.0 + self.soft_weight * 0.5 * (pose_depth + self._node_depth[j])
                                + self.tilt_weight * 0.5 * (pose_excess + self._node_excess[j]))
                        near.append((j, float(cost[0]) * soft, float(cost[0])))
        return near

    def plan(self, start: Pose2D, goal: Pose2D) -> Plan | None:
        """The team's plan from the start pose to the goal pose, or None if there is none."""
        graph = self.graph()
        s, g = np.array([start.x, start.y, start.yaw]), np.array([goal.x, goal.y, goal.yaw])
        if not (self.valid(s[None])[0] and self.valid(g[None])[0]):
            return None
        sources, sinks = self._anchor(s, reverse=False), self._anchor(g, reverse=True)
        if not sources or not sinks:
            return None
        ids = [i for i, _, _ in sources]
        dist, pred, origin = dijkstra(graph, indices=ids, return_predecessors=True,
                                      min_only=True)
        first = {i: (c, t) for i, c, t in sources}
        best = min(((first[int(origin[j])][0] + dist[j] + c, j, t) for j, c, t in sinks
                    if np.isfinite(dist[j])), default=None)
        if best is None:
            return None
        chain = [best[1]]
        while pred[chain[-1]] >= 0:
            chain.append(int(pred[chain[-1]]))
        chain.reverse()
        poses = [s, *(self._unflat_pose(j) for j in chain), g]
        poses = unwrap(np.array(poses), self.period)
        if self.soft_m > 0 or self.tilt_limit is not None:  # travel, without the extra costs
            moves, _ = move(poses[1:-2], poses[2:-1], self.offsets, self.valid, _PIECES)
            travel = first[int(origin[best[1]])][1] + float(moves.sum()) + best[2]
        else:
            travel = best[0]
        straight = straighten(poses, self.offsets, self.lowest, self.clearance_m,
                               self.clearance_m + self.soft_m,
                               self.excess if self.tilt_limit is not None else None)
        paths = sample(straight, self.offsets)
        _, d = self.exact.query(paths.reshape(1, -1, 2))
        tilt = math.nan
        if self.elevation is not None:
            roll, pitch = robot_tilt(self.elevation, paths, self.offsets)
            tilts = np.maximum(np.abs(roll), np.abs(pitch))
            tilt = float(np.nanmax(tilts)) if np.isfinite(tilts).any() else math.nan
        return Plan(poses=straight, robot_paths=paths, length_m=length(paths),
                    lattice_length_m=travel, clearance_m=self.clearance_m,
                    min_clearance_m=float(d.min()), soft_m=self.soft_m, max_tilt_deg=tilt,
                    tilt_limit_deg=math.nan if self.tilt_limit is None else self.tilt_limit)

    def _unflat_pose(self, j: int) -> np.ndarray:
        h = j % self.headings
        cr = j // self.headings
        return self._pose(np.array([cr // self.ny, cr % self.ny, h]))
