"""Step-based batches: a pure function of (seed, step), resumable mid-epoch, split exactly across ranks."""

from __future__ import annotations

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
