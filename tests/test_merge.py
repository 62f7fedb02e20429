from graspdata.cli import main
from graspdata.format import GraspFile
from graspdata.validate import validate_file
from tests.factories import make_file


def test_merge_reads_lazy_inputs(tmp_path):
    base = make_file(tmp_path / "base.h5", n=2)
    lazy = tmp_path / "lazy.h5"
    expand = [
        "expand",
        str(base),
        "--scheme",
        "scene-5deg",
        "--step",
        "90",
        "--lazy",
        "-o",
        str(lazy),
        "--quiet",
    ]
    assert main(expand) == 0
    assert main(["merge", str(lazy), str(base), "-o", str(tmp_path / "m.h5"), "--quiet"]) == 0
    assert validate_file(tmp_path / "m.h5") == []
    with GraspFile(tmp_path / "m.h5") as f:
        assert len(f) == 2 * 4 + 2
