"""Shared avoidance: each robot broadcasts its FIS2 push, and every robot drives its rigid part.

One robot that pushes away from its obstacle while the others keep their course moves the
rigid object only by the least-squares rigid motion of all the robots' commands (the motion
the object makes of them), and the rest of its push squeezes the object: energy spent on the
internal force (`testbed.sim.internal`). With the pushes shared, every robot adds the rigid
part of the team's pushes instead of its own: the same motion of the object, no squeeze.

Each robot broadcasts its FIS2 push every control step over a modelled `Link`
(`testbed.control.knowledge`): a message sent at step k reaches every robot at step
k + ``delay_steps``, a lost one is sent again the next step (so it arrives later, at every
robot at once). Every robot uses the newest delivered push of every robot (by the step it
was sent: a resent older one that arrives later does not replace it), its own included (held
back until its message is delivered), so all use the same pushes; each works out the others'
places from its own pose estimate and the team's layout. With a barrier
(`testbed.control.barrier`) each message also carries the robot's bound on its obstacle.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from testbed.control.knowledge import Link

PUSHES = "FIS2 pushes"  # what a message carries: a robot's push
BOUNDS = "FIS2 pushes and obstacle bounds"  # ... and its bound (`testbed.control.barrier`)


class PushBroadcast:
    """Every team's broadcast of its robots' pushes, one per episode.

    Args:
        links: Each episode's link.
        names: Each episode's scenario name (it seeds the losses with the link's seed).
        n: Robots per team.
        carries: What each message holds: "FIS2 pushes" (2 numbers), or "FIS2 pushes and
            obstacle bounds" (5: the push, the unit vector to the robot's obstacle and the
            room it has to close on it, `testbed.control.barrier`).
    """

    WIDTHS = {PUSHES: 2, BOUNDS: 5}

    def __init__(self, links: Sequence[Link], names: Sequence[str], n: int,
                 carries: str = PUSHES) -> None:
        self.links = list(links)
        self._rng = [np.random.default_rng([int(link.seed), *name.encode(), 2])
                     for link, name in zip(self.links, names, strict=True)]
        # per episode: (due step, sent step, robot, push)
        self._pending: list[list[tuple[int, int, int, np.ndarray]]] = [[] for _ in self.links]
        self.carries = carries
        self.latest = np.zeros((len(self.links), n, self.WIDTHS[carries]))  # newest delivered
        self.sent = np.full((len(self.links), n), -1, dtype=np.int64)  # ... sent at these steps
        self.messages = np.zeros(len(self.links), dtype=np.int64)
        self.resends = np.zeros(len(self.links), dtype=np.int64)

    def step(self, episodes: np.ndarray, steps: np.ndarray, pushes: np.ndarray) -> np.ndarray:
        """Control step ``steps[r]`` of episode ``episodes[r]``: every robot sends its message
        ((R, N, width)); the messages due arrive. Returns (R, N, width) the newest delivered
        message of every robot (0 before its first arrives)."""
        for row, (e, k) in enumerate(zip(episodes.tolist(), steps.tolist(), strict=True)):
            link, pending = self.links[e], self._pending[e]
            for i, push in enumerate(pushes[row]):
                delay = link.delay_steps
                while link.loss > 0 and self._rng[e].random() < link.loss:
                    delay += 1
                    self.resends[e] += 1
                pending.append((k + delay, k, i, push.copy()))
            due = [m for m in pending if m[0] <= k]
            self._pending[e] = [m for m in pending if m[0] > k]
            for _, sent, i, push in due:
                if sent > self.sent[e, i]:
                    self.latest[e, i], self.sent[e, i] = push, sent
            self.messages[e] += len(due)
        return self.latest[episodes].copy()

    def record(self, e: int) -> dict:
        """What episode e's broadcast carried (for metrics.json)."""
        return {**self.links[e].to_dict(), "carries": self.carries,
                "messages": int(self.messages[e]), "resends": int(self.resends[e])}
