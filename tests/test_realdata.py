"""The real-data tier: every genuine Cornell and Jacquard sample converts, validates, previews and splits."""

import json
from pathlib import Path

import cv2
import pytest

from graspdata.cli import main
from graspdata.format import GraspFile
from graspdata.registry import load_registry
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


def test_dev_entries_are_the_development_subsets(realdata):
    """datasets.yaml's -dev entries read the development subsets: 20 Cornell and 18 Jacquard images."""
    registry = load_registry(Path(__file__).resolve().parents[1] / "datasets.yaml")
    assert registry["cornell-dev"].path == (realdata / "cornell").resolve()
    assert registry["jacquard-dev"].path == (realdata / "jacquard").resolve()
    assert len(list((realdata / "cornell").glob("[0-9][0-9]/pcd*r.png"))) == 20
    assert len(list((realdata / "jacquard").rglob("*_RGB.png"))) == 18
