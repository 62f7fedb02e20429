"""Real Cornell images through both schemes (runs where ../shared/realdata exists; CI has it)."""

from __future__ import annotations

import numpy as np
import pytest

from graspdata.cli import main
from graspdata.expand.options import ExpandOptions
from graspdata.expand.run import expand
from graspdata.format import GraspFile
from graspdata.validate import validate_file

pytestmark = pytest.mark.realdata


@pytest.fixture(scope="module")
def cornell(realdata, tmp_path_factory):
    out = tmp_path_factory.mktemp("cornell") / "cornell.h5"
    argv = ["convert", "cornell", str(realdata / "cornell"), "-o", str(out), "--limit", "2", "--quiet"]
    assert main([*argv, "--workers", "1"]) == 0
    return out


def test_ynet_crops_of_real_images_turn_with_the_rotation(cornell, tmp_path):
    out = tmp_path / "ynet.h5"
    expand(cornell, out, ExpandOptions("ynet-1deg", step=90.0, positive_only=True, progress=False))
    assert validate_file(out) == []
    with GraspFile(out) as f:
        r0, r90 = f.sample(0), f.sample(1)
        assert r90.extra["rotation"] == 90 and r0.extra["source_grasp"] == r90.extra["source_grasp"]
        # a 90 deg turn counter-clockwise on screen is np.rot90 of the unrotated crop (up to rounding)
        diff = np.abs(np.rot90(r0.rgb).astype(int) - r90.rgb.astype(int))
        assert diff.mean() < 1.0
        assert (int(r90.grasps.angle_bin[0]) - int(r0.grasps.angle_bin[0])) % 180 == 90


def test_scene_expansion_of_real_images_is_valid_and_lazy_matches(cornell, tmp_path):
    full, lazy = tmp_path / "s.h5", tmp_path / "l.h5"
    options = dict(scheme="scene-5deg", step=60.0, center_crop=320, size=(224, 224), progress=False)
    expand(cornell, full, ExpandOptions(**options))
    expand(cornell, lazy, ExpandOptions(**options, lazy=True))
    assert validate_file(full) == [] and validate_file(lazy) == []
    with GraspFile(full) as a, GraspFile(lazy) as b:
        assert len(a) == 12
        for i in (0, 5, 11):
            x, y = a.sample(i), b.sample(i)
            for name in ("rgb", "depth", "depth_filled", "quality", "angle"):
                assert getattr(x, name).tobytes() == getattr(y, name).tobytes(), name
