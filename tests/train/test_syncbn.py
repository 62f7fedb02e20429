"""sync_bn on the CPU: in a process group, CpuSyncBatchNorm is BatchNorm over the global batch (here of one
process: BatchNorm exactly), with BatchNorm's state dict; the 2-process run is in test_distributed.py."""

from __future__ import annotations

import copy

import pytest
import torch
import torch.distributed as dist
from torch import nn

from train.models.syncbn import CpuSyncBatchNorm, convert_sync_batchnorm


@pytest.fixture
def group(tmp_path):
    dist.init_process_group("gloo", init_method=f"file://{tmp_path / 'pg'}", rank=0, world_size=1)
    yield
    dist.destroy_process_group()


def test_in_a_group_it_trains_as_batchnorm_does(group):
    torch.manual_seed(0)
    plain = nn.Sequential(
        nn.Conv2d(2, 4, 3), nn.BatchNorm2d(4), nn.Flatten(), nn.Linear(144, 8), nn.BatchNorm1d(8)
    )
    synced = convert_sync_batchnorm(copy.deepcopy(plain), torch.device("cpu"))
    assert isinstance(synced[1], CpuSyncBatchNorm) and isinstance(synced[4], CpuSyncBatchNorm)
    assert synced.state_dict().keys() == plain.state_dict().keys()
    x, w = torch.randn(6, 2, 8, 8) * 3 + 1, torch.randn(6, 8)
    # a loss BatchNorm does not cancel: a sum of squares after it is nearly constant, its gradients rounding noise
    for net in (plain, synced):
        (net(x) * w).sum().backward()
    for (name, a), b in zip(plain.state_dict().items(), synced.state_dict().values(), strict=True):
        assert torch.allclose(a.float(), b.float(), atol=1e-5), name
    for a, b in zip(plain.parameters(), synced.parameters(), strict=True):
        assert torch.allclose(a.grad, b.grad, rtol=1e-4, atol=1e-5)
    plain.eval(), synced.eval()
    assert torch.allclose(plain(x), synced(x), atol=1e-5)
