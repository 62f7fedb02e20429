"""The cascade's command-line options: each reaches CascadeOptions, and bad values are usage errors."""

from __future__ import annotations

import argparse

import pytest

from evaluate.cascade import PROPOSALS, CascadeOptions
from evaluate.cliargs import add_cascade_options, cascade_options


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="test")
    add_cascade_options(p)
    return p


def test_no_flags_give_the_default_cascade_and_each_flag_reaches_its_option():
    assert cascade_options(parser().parse_args([])) == CascadeOptions()
    argv = ["--detector", "oracle", "--point", "centre", "--angle", "sampling", "--order", "object-crop",
            "--score-threshold", "0.3", "--fallback-score", "0.05", "--proposals", "7", "--second-look", "9"]  # fmt: skip
    assert cascade_options(parser().parse_args(argv)) == CascadeOptions(
        detector="oracle", point="centre", angle="sampling", order="object-crop", score_threshold=0.3,
        fallback_score=0.05, proposals=7, second_look=9,
    )  # fmt: skip
    defaults = cascade_options(parser().parse_args([]))
    assert (defaults.proposals, defaults.second_look) == (0, PROPOSALS)
    assert cascade_options(parser().parse_args(["--second-look", "0"])).second_look == 0


@pytest.mark.parametrize("flag", ["--proposals", "--second-look"])
@pytest.mark.parametrize("bad", ["-1", "many", "2.5"])
def test_proposals_that_are_no_count_are_usage_errors(flag, bad, capsys):
    with pytest.raises(SystemExit) as refused:
        parser().parse_args([flag, bad])
    assert refused.value.code == 2 and flag in capsys.readouterr().err
