"""Step-based, seeded batches: the data order is a pure function of (seed, step), so runs reproduce and resume.

The stream of a run is the concatenation of per-epoch permutations (`default_rng([seed, epoch])`). Step s reads
positions s*B .. s*B+B-1 of it; each key handed to the dataset is (item, position), and datasets draw their
augmentation from `default_rng([seed, position])`, so a sample looks the same whichever worker loads it. Under
DDP, rank r of w takes positions r, r+w, ... of each global batch.

With a `share` s of `extra` items (for example simulated scenes beside a few real images), position p draws from
the extra items when floor((p + 1) s) > floor(p s), so a fixed share of every stretch of the stream is extra
whatever the sizes of the two groups; each group has its own per-epoch permutations
(`default_rng([seed, group, epoch])`). The stream stays a pure function of (seed, position).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from torch.utils.data import Sampler

Key = tuple[int, int]  # (item index, stream position); position -1 = no augmentation


class StepBatches(Sampler[list[Key]]):
    def __init__(
        self,
        n: int,
        batch_size: int,
        seed: int,
        steps: int,
        start: int = 0,
        rank: int = 0,
        world: int = 1,
        extra: np.ndarray | None = None,
        share: float = 0.0,
    ):
        if n <= 0:
            raise ValueError("no training samples")
        self.n, self.batch_size, self.seed = n, batch_size, seed
        self.steps, self.start, self.rank, self.world = steps, start, rank, world
        extra = np.zeros(0, np.int64) if extra is None else np.unique(np.asarray(extra, np.int64))
        main = np.setdiff1d(np.arange(n), extra)
        self.share = share if share > 0 and len(extra) and len(main) else 0.0
        self.groups = (main, extra) if self.share else (np.arange(n),)
        self._orders: dict[tuple[int, int], np.ndarray] = {}

    def __len__(self) -> int:
        return max(self.steps - self.start, 0)

    def _order(self, group: int, epoch: int) -> np.ndarray:
        key = (group, epoch)
        if key not in self._orders:
            if len(self._orders) > 8:
                self._orders.clear()
            seed = [self.seed, epoch] if not self.share else [self.seed, group, epoch]
            self._orders[key] = np.random.default_rng(seed).permutation(len(self.groups[group]))
        return self._orders[key]

    def item(self, position: int) -> int:
        group, count = 0, position
        if self.share:
            before = int(np.floor(position * self.share))
            extra = int(np.floor((position + 1) * self.share)) > before
            group, count = (1, before) if extra else (0, position - before)
        members = self.groups[group]
        epoch, k = divmod(count, len(members))
        return int(members[self._order(group, epoch)[k]])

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
