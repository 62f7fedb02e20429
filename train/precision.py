"""The precision of the training steps on the CPU: `cpu_amp: auto` takes bfloat16 autocast only where the CPU runs
bfloat16 natively, and float32 elsewhere (an AVX2 CPU emulates bfloat16 and runs it slower than float32).

Native means: AMX or AVX512-BF16 in the hardware (cpuinfo, `torch.cpu.get_capabilities()`), ATen's kernels at
AVX512 (`torch.backends.cpu.get_cpu_capability()`, which ATEN_CPU_CAPABILITY caps) and oneDNN not capped below
AVX512_CORE_BF16 (ONEDNN_MAX_CPU_ISA). `ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2` makes an AMX machine
an AVX2-only one. Only x86 CPUs count: elsewhere `auto` is float32.
"""

from __future__ import annotations

import os

import torch

WITHOUT_BF16 = (
    "SSE41",
    "AVX",
    "AVX2",
    "AVX2_VNNI",
    "AVX2_VNNI_2",
    "AVX512_CORE",
    "AVX512_CORE_VNNI",
)  # oneDNN ISAs


def onednn_max_isa() -> str:
    """The ISA oneDNN is capped at (ONEDNN_MAX_CPU_ISA, or its old name DNNL_MAX_CPU_ISA); '' when not capped."""
    return (os.environ.get("ONEDNN_MAX_CPU_ISA") or os.environ.get("DNNL_MAX_CPU_ISA") or "").upper()


def native_bfloat16() -> bool:
    """Whether this CPU runs bfloat16 natively (the module's docstring says what that takes)."""
    caps = torch.cpu.get_capabilities()
    hardware = bool(caps.get("amx_bf16") or caps.get("avx512_bf16"))
    aten = torch.backends.cpu.get_cpu_capability() == "AVX512"
    return hardware and aten and onednn_max_isa() not in WITHOUT_BF16


def cpu_record() -> dict[str, object]:
    """What env.json records of the CPU's precision: ATen's capability, oneDNN's cap, native bfloat16."""
    return {
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "onednn_max_cpu_isa": onednn_max_isa(),
        "cpu_native_bfloat16": native_bfloat16(),
    }
