"""The real-data tier: every genuine Cornell and Jacquard sample converts, validates, previews and splits."""

import json

import cv2
import pytest

from graspdata.cli import main
from graspdata.format import GraspFile
from graspdata.validate import validate_file

pytestmark = pytest.mark.realdata


@pytest.fixture(scope="module", params=["cornell", "jacquard"])
def converted(request, realdata, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param) / f"{request.param}.h5"
    assert main(["convert", request.param, str(realdata / request.param), "-o", str(out), "--quiet"]) == 0
    return out


def test_converts_and_validates(converted):
    assert validate_file(converted) == []


def test_info_reports_what_was_converted(converted, capsys):
    assert main(["info", str(converted), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["num_samples"] >= 18 and info["num_positive"] > 0 and info["warnings"] == 0
    assert info["bytes_per_sample"] < 4_000_000


def test_every_sample_previews(converted, tmp_path):
    with GraspFile(converted) as f:
        n, (h, w) = len(f), f.image_size
    for i in range(n):
        out = tmp_path / f"{i}.png"
        assert main(["preview", str(converted), "--index", str(i), "-o", str(out)]) == 0
        image = cv2.imread(str(out))
        assert image.shape[1] == 3 * w + 12 and image.shape[0] > h


def test_object_split_when_ids_are_known(converted):
    with GraspFile(converted) as f:
        known = all(f.h5["samples/object_id"].asstr()[:])
    kind = "object" if known else "image"
    assert main(["split", str(converted), "--kind", kind, "--folds", "2", "--seed", "0"]) == 0
    assert validate_file(converted) == []
