"""Step-based batches: a pure function of (seed, step), resumable mid-epoch, split exactly across ranks."""

from __future__ import annotations

import numpy as np

from train.data.sampler import StepBatches, fixed_batches


def test_the_same_seed_gives_the_same_batches_and_another_seed_others():
    a = list(StepBatches(10, 4, seed=1, steps=6))
    assert a == list(StepBatches(10, 4, seed=1, steps=6))
    assert a != list(StepBatches(10, 4, seed=2, steps=6))


def test_each_epoch_is_a_permutation_of_the_items():
    keys = [k for batch in StepBatches(10, 5, seed=0, steps=4) for k in batch]
    items = [item for item, _ in keys]
    assert sorted(items[:10]) == list(range(10)) and sorted(items[10:]) == list(range(10))
    assert [p for _, p in keys] == list(range(20))


def test_starting_at_a_step_gives_the_remaining_batches():
    whole = list(StepBatches(7, 3, seed=5, steps=9))
    assert list(StepBatches(7, 3, seed=5, steps=9, start=4)) == whole[4:]


def test_ranks_share_each_global_batch_without_overlap():
    whole = list(StepBatches(11, 4, seed=3, steps=5))
    ranks = [list(StepBatches(11, 4, seed=3, steps=5, rank=r, world=2)) for r in range(2)]
    for step, batch in enumerate(whole):
        assert sorted(ranks[0][step] + ranks[1][step]) == sorted(batch)
        assert len(ranks[0][step]) == len(ranks[1][step]) == 2


def test_validation_batches_cover_the_items_or_an_even_spread():
    assert [k for b in fixed_batches(5, 2) for k in b] == [(i, -1) for i in range(5)]
    spread = [i for b in fixed_batches(100, 8, limit=10) for i, _ in b]
    assert len(spread) == 10 and spread[0] == 0 and spread[-1] == 99


def test_a_share_of_extra_items_in_every_stretch_of_the_stream():
    extra = np.arange(10, 50)  # 40 simulated items beside 10 real ones
    sampler = StepBatches(50, 8, seed=3, steps=50, extra=extra, share=0.25)
    items = [sampler.item(p) for p in range(400)]
    flags = np.isin(items, extra)
    assert flags.sum() == 100 and all(flags[k : k + 40].sum() == 10 for k in range(0, 400, 40))
    real = [i for i in items if i < 10]
    assert all(sorted(real[k : k + 10]) == list(range(10)) for k in range(0, len(real) - 9, 10))  # epochs
    again = StepBatches(50, 8, seed=3, steps=50, start=20, extra=extra, share=0.25)
    assert [k for batch in again for k, _ in batch][:16] == items[160:176]  # resume: the same stream


def test_no_share_or_no_extra_items_is_the_plain_stream():
    plain = StepBatches(20, 4, seed=1, steps=5)
    for sampler in (StepBatches(20, 4, seed=1, steps=5, extra=np.arange(5), share=0.0),
                    StepBatches(20, 4, seed=1, steps=5, extra=np.zeros(0, int), share=0.5)):  # fmt: skip
        assert list(sampler) == list(plain)
