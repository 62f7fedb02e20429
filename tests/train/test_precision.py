"""cpu_amp auto: bfloat16 autocast only where the CPU runs bfloat16 natively, recorded in env.json."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import torch

from train import precision
from train.cli import main
from train.config import ConfigError, build
from train.tasks import task_class

AMX = {"amx_bf16": True, "avx512_bf16": True}
SMALL = ["fc_width=32", "crop_size=32", "batch_size=8", "steps=4", "log_every=2", "val_every=4", "workers=0"]


@pytest.mark.parametrize(
    ("caps", "aten", "onednn", "native"),
    [
        (AMX, "AVX512", "", True),
        ({"amx_bf16": False, "avx512_bf16": True}, "AVX512", "AVX512_CORE_BF16", True),
        ({"amx_bf16": False, "avx512_bf16": False}, "AVX512", "", False),  # AVX512 without BF16
        (AMX, "AVX2", "", False),  # ATEN_CPU_CAPABILITY=avx2
        (AMX, "AVX512", "AVX2", False),  # ONEDNN_MAX_CPU_ISA=AVX2
        (AMX, "AVX512", "avx512_core", False),
    ],
)
def test_native_bfloat16_needs_the_hardware_aten_and_onednn(monkeypatch, caps, aten, onednn, native):
    monkeypatch.setattr(torch.cpu, "get_capabilities", lambda: caps)
    monkeypatch.setattr(torch.backends.cpu, "get_cpu_capability", lambda: aten)
    monkeypatch.setenv("ONEDNN_MAX_CPU_ISA", onednn)
    assert precision.native_bfloat16() is native


def test_an_avx2_only_machine_as_the_environment_makes_it():
    env = {**os.environ, "ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2"}
    code = "from train.precision import cpu_record; print(cpu_record())"
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout
    assert "'cpu_capability': 'AVX2'" in out and "'cpu_native_bfloat16': False" in out


def test_cpu_amp_takes_auto_true_and_false_only():
    cls = task_class("ynet").Config
    assert build(cls, {}).cpu_amp == "auto"
    assert build(cls, {"cpu_amp": True}).cpu_amp is True and build(cls, {"cpu_amp": False}).cpu_amp is False
    with pytest.raises(ConfigError, match="cpu_amp: 'fast' is not one of auto, true, false"):
        build(cls, {"cpu_amp": "fast"})


def _run(tmp_path, data, name, *sets):
    out = tmp_path / name
    assert main(["ynet", "--data", str(data), "--out", str(out), "--set", *SMALL, *sets]) == 0
    return (out / "metrics.csv").read_bytes(), json.loads((out / "env.json").read_text())


@pytest.mark.parametrize(
    ("native", "same_as", "used"), [(True, "true", "bfloat16"), (False, "false", "float32")]
)
def test_auto_trains_as_the_cpu_allows_and_env_records_it(
    tmp_path, tiny_file, monkeypatch, native, same_as, used
):
    monkeypatch.setattr(precision, "native_bfloat16", lambda: native)
    auto, env = _run(tmp_path, tiny_file, "auto")
    given, _ = _run(tmp_path, tiny_file, "given", f"cpu_amp={same_as}")
    assert auto == given
    assert env["precision"] == used and env["cpu_native_bfloat16"] is native
    assert env["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
