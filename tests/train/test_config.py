"""Configs: presets, YAML files and --set resolve to typed values; mistakes are one-line errors."""

from __future__ import annotations

import pytest

from train.cli import main
from train.config import ConfigError, build, load_preset, parse_sets, preset_names, section
from train.tasks import NETS, task_class


def test_both_presets_ship_and_resolve_for_every_network():
    assert {"demo-cpu", "paper"} <= set(preset_names())
    for name in ("demo-cpu", "paper"):
        data = load_preset(name)
        for net in NETS:
            config = build(task_class(net).Config, section(data, net, tuple(NETS)))
            assert config.steps > 0


def test_the_paper_preset_keeps_the_papers_settings():
    data = load_preset("paper")
    ynet = build(task_class("ynet").Config, section(data, "ynet", tuple(NETS)))
    detector = build(task_class("detector").Config, section(data, "detector", tuple(NETS)))
    assert (ynet.fc_width, ynet.lr, ynet.batch_size, ynet.optimizer) == (4096, 0.001, 64, "adam")
    assert (detector.backbone, detector.input) == ("resnet50_fpn", "rgb")


def test_set_values_are_read_as_yaml_and_typed():
    values = parse_sets(["lr=0.01", "steps=5", "data=[a.h5, b.h5]", "image_size=[240, 320]"])
    config = build(task_class("detector").Config, values)
    assert config.lr == 0.01 and config.steps == 5
    assert config.data == ["a.h5", "b.h5"] and config.image_size == [240, 320]


def test_an_int_is_a_float_but_a_float_is_not_an_int():
    cls = task_class("ynet").Config
    assert build(cls, {"lr": 1}).lr == 1.0
    with pytest.raises(ConfigError, match="steps: expected int"):
        build(cls, {"steps": 2.5})


def test_an_unknown_key_names_the_key_and_the_allowed_ones():
    with pytest.raises(ConfigError, match=r"unknown key 'lrr'; allowed: .*\blr\b"):
        build(task_class("ynet").Config, {"lrr": 0.1})


def test_a_value_outside_its_choices_is_refused():
    with pytest.raises(ConfigError, match="optimizer: 'rmsprop' is not one of adam, adamw, sgd"):
        build(task_class("qnet").Config, {"optimizer": "rmsprop"})


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["show-config", "ynet", "--set", "nope=1"], "unknown key 'nope'"),
        (["show-config", "ynet", "--set", "lr=abc"], "lr: expected float, not 'abc'"),
        (["show-config", "ynet", "--preset", "missing"], "unknown preset 'missing'"),
        (["show-config", "qnet", "--set", "crop_size=30"], "crop_size: 30 is not a multiple of 4"),
    ],
)
def test_cli_config_mistakes_exit_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_a_yaml_config_file_with_sections_or_flat_keys(tmp_path, capsys):
    flat = tmp_path / "flat.yaml"
    flat.write_text("lr: 0.005\nsteps: 7\n")
    sections = tmp_path / "sections.yaml"
    sections.write_text("ynet:\n  steps: 9\nqnet:\n  steps: 3\n")
    assert main(["show-config", "ynet", "--config", str(flat)]) == 0
    assert "steps: 7" in capsys.readouterr().out
    assert main(["show-config", "ynet", "--config", str(sections)]) == 0
    assert "steps: 9" in capsys.readouterr().out


def test_a_broken_yaml_file_names_its_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("lr: 0.1\nsteps: [1,\n")
    assert main(["show-config", "ynet", "--config", str(bad)]) == 2
    assert f"{bad}:" in capsys.readouterr().err


@pytest.mark.parametrize("net", ["detector", "ynet", "qnet", "ggcnn2", "grconvnet"])
def test_real_cpu_builds_the_networks_of_demo_cpu_so_its_fine_tuning_takes_their_weights(net):
    shapes = []
    for preset in ("demo-cpu", "real-cpu"):
        config = build(task_class(net).Config, section(load_preset(preset), net, tuple(NETS)))
        shapes.append({k: v.shape for k, v in task_class(net)(config).model().state_dict().items()})
    assert shapes[0] == shapes[1]


@pytest.mark.parametrize("keys", [{"backbone_width": 4}, {"backbone_width": 32, "backbone": "resnet50_fpn"}])
def test_a_backbone_width_that_cannot_apply_is_refused_with_the_config(keys):
    values = {**section(load_preset("demo-cpu"), "detector", tuple(NETS)), **keys}
    with pytest.raises(ConfigError, match="backbone_width"):
        build(task_class("detector").Config, values)


def test_a_runs_config_is_the_codes_defaults_then_the_preset_then_the_flags_then_set():
    from train.cli import build_parser, resolve
    from train.tasks import configured

    argv = ["qnet", "--preset", "demo-cpu", "--data", "a.h5", "--split", "s/fold0", "--device", "cpu",
            "--set", "lr=0.5", "split=t/fold1"]  # fmt: skip
    config, origin = resolve("qnet", build_parser().parse_args(argv))
    assert origin == "preset demo-cpu"
    assert (config.lr, config.split, config.device, config.data) == (0.5, "t/fold1", "cpu", ["a.h5"])
    assert config.crop_size == 128 and config.steps == 150  # the preset's, over the code's defaults
    defaults = configured("qnet", {})
    assert configured("qnet", {"qnet": {"steps": 7}, "ynet": {"steps": 9}}).steps == 7 != defaults.steps
    assert configured("qnet", {"steps": 7}, {"steps": 8}).steps == 8  # a flat file, then the values
