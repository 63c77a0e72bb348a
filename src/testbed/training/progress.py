"""A progress bar over a training run's generations."""

from __future__ import annotations

import sys

from testbed.training.ga.config import GenerationRecord


class Progress:
    """A tqdm progress bar over generations: best and mean fitness, evaluations/s, ETA."""

    def __init__(self, total: int, start: int = 0, desc: str = "training") -> None:
        from tqdm import tqdm

        # shown after a second, so that an input error raised at once prints only itself
        self.bar = tqdm(total=total + 1, initial=start, unit="gen", dynamic_ncols=True,
                        file=sys.stderr, desc=desc, delay=1.0)

    def __call__(self, rec: GenerationRecord) -> None:
        """Update after a generation."""
        if self.bar.n == 0 and rec.generation > 0:  # a resumed run: count the earlier ones
            self.bar.n = self.bar.last_print_n = self.bar.initial = rec.generation
        self.bar.set_postfix_str(f"gen {rec.generation} best {rec.best_fitness:.2f} "
                                 f"mean {rec.mean_fitness:.1f} {rec.evals_per_s:.1f} eval/s")
        self.bar.update(1)

    def close(self) -> None:
        """Finish the bar."""
        self.bar.close()
