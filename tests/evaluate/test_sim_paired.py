"""Paired comparisons of trial methods on the same scenes: McNemar's exact p and clutter's paired bootstrap."""

from __future__ import annotations

import pytest
from scipy.stats import binomtest

from evaluate.sim import paired


@pytest.mark.parametrize("a, b", [(0, 0), (0, 1), (8, 6), (5, 9), (10, 2), (20, 5), (0, 12), (30, 31)])
def test_mcnemar_p_is_scipys_exact_binomial_test(a, b):
    expected = 1.0 if a + b == 0 else binomtest(a, a + b, 0.5).pvalue
    assert paired.mcnemar_p(a, b) == pytest.approx(expected, rel=1e-12)


def trial(kind, index, method, success, attempt=0, camera="true"):
    return {
        "kind": kind,
        "index": index,
        "method": method,
        "success": success,
        "attempt": attempt,
        "camera": camera,
    }


def scenes(kind, method, outcomes):
    return [trial(kind, i, method, bool(s)) for i, s in enumerate(outcomes)]


def test_per_scene_kinds_count_the_discordant_scenes():
    trials = scenes("single", "cascade", [1, 1, 1, 0, 0, 1]) + scenes("single", "centre", [1, 0, 0, 1, 0, 1])
    out = paired.compare(trials, ["single"], ["cascade", "centre"], "true")
    assert out["reference"] == "cascade"
    assert out["single"]["centre"] == {"scenes": 6, "only_reference": 2, "only_method": 1,
                                       "p": paired.mcnemar_p(2, 1)}  # fmt: skip


def test_an_occluded_scene_counts_by_its_last_attempt_the_retrieval():
    retrieved_late = [trial("occluded", 0, "cascade", False, 0), trial("occluded", 0, "cascade", True, 1)]
    first_time = [trial("occluded", 0, "centre", True, 0)]
    failed_late = [
        trial("occluded", 1, "cascade", True, 0) | {"success": False},
        trial("occluded", 1, "cascade", False, 1),
    ]
    lifted = [trial("occluded", 1, "centre", True, 0)]
    out = paired.compare(
        retrieved_late + first_time + failed_late + lifted, ["occluded"], ["cascade", "centre"], "true"
    )
    assert out["occluded"]["centre"]["only_reference"] == 0 and out["occluded"]["centre"]["only_method"] == 1


def rounds(method, counts, objects=6):
    """Clutter rounds of (successes, attempts), the successes first in each, `objects` placed in each."""
    rows = []
    for i, (s, n) in enumerate(counts):
        rows += [trial("cluttered", i, method, k < s, k) | {"objects": objects} for k in range(n)]
    return rows


def test_clutter_gives_the_pooled_differences_inside_reproducible_intervals():
    a = [(5, 5), (4, 6), (5, 5), (3, 6), (5, 5), (4, 5)] * 2
    b = [(4, 6), (3, 7), (5, 6), (2, 7), (4, 6), (4, 6)] * 2
    trials = rounds("cascade", a) + rounds("centre", b)
    out = paired.compare(trials, ["cluttered"], ["cascade", "centre"], "true")["cluttered"]["centre"]
    assert out["rounds"] == 12
    assert out["difference"] == pytest.approx(52 / 64 - 44 / 76)
    assert out["cleared"] == pytest.approx((52 - 44) / 72)  # the same objects placed for both
    for value, (lo, hi) in ((out["difference"], out["ci"]), (out["cleared"], out["cleared_ci"])):
        assert lo <= value <= hi and lo >= 0  # the cascade is never behind in a round
    assert paired.compare(trials, ["cluttered"], ["cascade", "centre"], "true")["cluttered"]["centre"] == out


def test_the_bootstrap_resamples_whole_rounds():
    """Half the rounds go all to the cascade, half are ties: resampling rounds sees that spread (about +-0.3),
    resampling attempts one by one would not (about +-0.14)."""
    a = [(5, 5)] * 10
    b = [(0, 5)] * 5 + [(5, 5)] * 5
    out = paired.compare(
        rounds("cascade", a) + rounds("centre", b), ["cluttered"], ["cascade", "centre"], "true"
    )
    lo, hi = out["cluttered"]["centre"]["ci"]
    assert out["cluttered"]["centre"]["difference"] == 0.5 and lo < 0.3 and hi > 0.7


def test_too_few_rounds_give_the_difference_without_an_interval():
    trials = rounds("cascade", [(3, 5), (4, 4)]) + rounds("copy", [(3, 5), (4, 4)])
    out = paired.compare(trials, ["cluttered"], ["cascade", "copy"], "true")["cluttered"]["copy"]
    assert out["difference"] == 0 and out["ci"] is None and out["cleared_ci"] is None


def test_only_the_named_camera_counts_and_the_first_method_is_the_reference_without_a_cascade():
    trials = scenes("single", "random", [1, 1]) + scenes("single", "oracle", [0, 0])
    trials += [trial("single", i, "oracle", True, camera="calibrated") for i in range(2)]
    out = paired.compare(trials, ["single"], ["random", "oracle"], "true")
    assert out["reference"] == "random" and out["single"]["oracle"]["only_reference"] == 2
    assert paired.compare(trials, ["single"], ["random"], "true") == {}


def test_a_method_absent_from_a_kind_is_left_out_of_it():
    trials = (
        scenes("single", "cascade", [1])
        + scenes("single", "centre", [0])
        + scenes("occluded", "cascade", [1])
    )
    out = paired.compare(trials, ["single", "occluded"], ["cascade", "centre"], "true")
    assert out["occluded"] == {} and "centre" in out["single"]


def test_the_markdown_section_gives_each_cell():
    trials = scenes("single", "cascade", [1, 1, 0]) + scenes("single", "centre", [0, 1, 1])
    trials += rounds("cascade", [(2, 2)], objects=4) + rounds("centre", [(1, 2)], objects=4)
    out = paired.compare(trials, ["single", "cluttered"], ["cascade", "centre"], "true")
    lines = paired.markdown(out)
    assert lines[0] == "## Paired against cascade (the same scenes)"
    cell = "+50.0 per attempt, +25.0 cleared (1 rounds, too few for an interval)"
    assert f"| centre | 1 / 1, p = 1 | {cell} |" in lines
    assert paired.markdown({}) == []
