"""Q-Net's opening label in the unit its config names: a share of the crop's side, or of the object's short side."""

from __future__ import annotations

import numpy as np
import pytest

from graspdata.format import GraspFile
from train.config import ConfigError
from train.data.qnet import OBJECT_UNIT, QNetCrops, object_crop_side, opening_unit
from train.data.reader import Reader
from train.tasks.qnet import QNetConfig

WIDTH = 14.0  # px: the bars' grasp width (tests/train/conftest.py)


@pytest.mark.parametrize("ref", ["crop", "object"])
def test_the_opening_label_times_its_unit_is_the_grasp_width(bars_file, ref):
    config = QNetConfig(opening_ref=ref)
    with GraspFile(bars_file) as f:
        reader = Reader([f])
        for sample in range(3):
            item = QNetCrops(reader, np.array([[0, sample, 1]]), config, augment=False)[(0, 0)]
            rect = reader.object_rect(0, sample, 1)
            label = item["opening"][0].numpy()
            covered = label[label > 0]
            unit = opening_unit(rect, ref, config.crop_margin, config.crop_min)
            assert np.median(covered) * unit == pytest.approx(WIDTH, rel=0.02), (ref, sample)
            assert covered.max() < 1, (ref, sample)  # within the channel's sigmoid


def test_the_object_unit_is_the_short_side_and_the_crop_unit_the_crop():
    rect = np.array([50.0, 40.0, 0.3, 12.0, 60.0])
    assert opening_unit(rect, "object", 1.5, 48.0) == OBJECT_UNIT * 12.0
    assert opening_unit(rect, "crop", 1.5, 48.0) == object_crop_side(rect, 1.5, 48.0) == 90.0


def test_an_unknown_reference_is_refused():
    with pytest.raises(ConfigError, match="opening_ref"):
        QNetConfig(opening_ref="metres").check()
