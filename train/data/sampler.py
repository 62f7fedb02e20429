"""Step-based, seeded batches: the data order is a pure function of (seed, step), so runs reproduce and resume.

The stream of a run is the concatenation of per-epoch permutations (`default_rng([seed, epoch])`). Step s reads
positions s*B .. s*B+B-1 of it; each key handed to the dataset is (item, position), and datasets draw their
augmentation from `default_rng([seed, position])`, so a sample looks the same whichever worker loads it. Under
DDP, rank r of w takes positions r, r+w, ... of each global batch.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from torch.utils.data import Sampler

Key = tuple[int, int]  # (item index, stream position); position -1 = no augmentation


class StepBatches(Sampler[list[Key]]):
    def __init__(
        self, n: int, batch_size: int, seed: int, steps: int, start: int = 0, rank: int = 0, world: int = 1
    ):
        if n <= 0:
            raise ValueError("no training samples")
        self.n, self.batch_size, self.seed = n, batch_size, seed
        self.steps, self.start, self.rank, self.world = steps, start, rank, world
        self._epoch, self._order = -1, np.zeros(0, np.int64)

    def __len__(self) -> int:
        return max(self.steps - self.start, 0)

    def item(self, position: int) -> int:
        epoch, k = divmod(position, self.n)
        if epoch != self._epoch:
            self._epoch, self._order = epoch, np.random.default_rng([self.seed, epoch]).permutation(self.n)
        return int(self._order[k])

    def __iter__(self) -> Iterator[list[Key]]:
        b = self.batch_size
        for step in range(self.start, self.steps):
            yield [(self.item(p), p) for p in range(step * b + self.rank, (step + 1) * b, self.world)]


def fixed_batches(n: int, batch_size: int, limit: int = 0) -> list[list[Key]]:
    """Validation batches: items 0..n-1 (the first `limit` of an even spread when limit > 0), in order."""
    items = np.arange(n)
    if 0 < limit < n:
        items = np.unique(np.linspace(0, n - 1, limit).round().astype(np.int64))
    return [[(int(i), -1) for i in items[k : k + batch_size]] for k in range(0, len(items), batch_size)]
