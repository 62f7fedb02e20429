"""datasets.yaml: the shipped registry, schema errors naming file and key, convert --dataset, datasets."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile

from graspdata.cli import main
from graspdata.commands.convert import converter_modules, entry_arguments
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from graspdata.registry import Dataset, load_registry
from graspdata.splits import SplitSpec
from graspdata.validate import validate_file

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def no_dataset_variables(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("GRASPKIT_CORNELL", "GRASPKIT_JACQUARD"):
        monkeypatch.delenv(name, raising=False)


def test_shipped_registry(no_dataset_variables) -> None:
    """`cornell` and `jacquard` are the full datasets, where a user keeps them; the -dev entries the subset."""
    registry = load_registry(REPO / "datasets.yaml")
    assert list(registry) == ["cornell", "jacquard", "cornell-dev", "jacquard-dev", "sim-demo"]
    for name in ("cornell", "jacquard"):
        full, dev = registry[name], registry[f"{name}-dev"]
        assert full.path == (REPO / "data/raw" / name).resolve()
        assert full.path_variables == (f"GRASPKIT_{name.upper()}",)
        assert (
            dev.path == (REPO.parent / "shared/realdata" / name).resolve() and dev.kind == full.kind == name
        )
        assert (full.output, dev.output) == (REPO / f"data/{name}.h5", REPO / f"data/{name}-dev.h5")
    sim = registry["sim-demo"]
    assert (sim.kind, sim.path, sim.output) == ("sim", REPO / "demo/capture/train", REPO / "data/sim-demo.h5")
    assert SplitSpec("object", 0, folds=4) in registry["jacquard-dev"].splits
    assert SplitSpec("object", 0, folds=5) in registry["jacquard"].splits


def test_shipped_full_entries_follow_their_variables(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("GRASPKIT_CORNELL", str(tmp_path / "Cornell"))
    monkeypatch.setenv("GRASPKIT_JACQUARD", "")  # empty: the default, as in the shell's ${VAR:-default}
    registry = load_registry(REPO / "datasets.yaml")
    assert registry["cornell"].path == tmp_path / "Cornell"
    assert registry["jacquard"].path == (REPO / "data/raw/jacquard").resolve()


def test_absent_full_dataset_says_where_and_how(no_dataset_variables, monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.setenv("GRASPKIT_CORNELL", str(tmp_path / "nowhere"))
    assert (
        main(["convert", "--dataset", "cornell", "--registry", str(REPO / "datasets.yaml"), "--quiet"]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"datasets.cornell.path: no source folder {tmp_path / 'nowhere'}" in err
    assert "set GRASPKIT_CORNELL=DIR or give --root DIR" in err
    assert main(["datasets", "--registry", str(REPO / "datasets.yaml")]) == 0
    assert "source missing (set GRASPKIT_CORNELL or convert with --root DIR)" in capsys.readouterr().out


def test_shipped_options_parse_with_their_converters() -> None:
    modules = converter_modules()
    for entry in load_registry(REPO / "datasets.yaml").values():
        if entry.kind in modules:
            args = entry_arguments(modules[entry.kind], entry, [])
            assert Path(args.src) == entry.path and Path(args.output) == entry.output


def write_registry(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "reg.yaml"
    path.write_text(body)
    return path


GOOD_ENTRY = "  d:\n    kind: jacquard\n    path: src\n    output: out/d.h5\n"
BAD = {
    "empty": ("", "the registry is empty"),
    "syntax": ("version: 1\ndatasets: {a: [\n", "invalid YAML"),
    "no version": ("datasets: {}\n", "version: must be 1"),
    "version 2": ("version: 2\ndatasets: {}\n", "version: must be 1, not 2"),
    "top-level key": ("version: 1\nsets: {}\n", "unknown key 'sets'"),
    "datasets list": ("version: 1\ndatasets: [a]\n", "datasets: must be a mapping"),
    "entry key": (
        "version: 1\ndatasets:\n" + GOOD_ENTRY + "    colour: red\n",
        "datasets.d: unknown key 'colour'",
    ),
    "no kind": ("version: 1\ndatasets:\n  d: {path: a, output: b}\n", "datasets.d.kind: required"),
    "path number": (
        "version: 1\ndatasets:\n  d: {kind: x, path: 3, output: b}\n",
        "datasets.d.path: required",
    ),
    "bad name": (
        "version: 1\ndatasets:\n  d/e: {kind: x, path: a, output: b}\n",
        "datasets.d/e: a dataset name",
    ),
    "reserved option": (
        "version: 1\ndatasets:\n" + GOOD_ENTRY + "    options: {output: x}\n",
        "datasets.d.options.output: not a converter option",
    ),
    "option mapping": (
        "version: 1\ndatasets:\n" + GOOD_ENTRY + "    options: {depth: {a: 1}}\n",
        "datasets.d.options.depth: must be a string",
    ),
    "splits mapping": (
        "version: 1\ndatasets:\n" + GOOD_ENTRY + "    splits: {a: 1}\n",
        "datasets.d.splits: must be a list",
    ),
    "no seed": (
        "version: 1\ndatasets:\n" + GOOD_ENTRY + "    splits: [{kind: image, folds: 5}]\n",
        "datasets.d.splits[0].seed: required",
    ),
    "one fold": (
        "version: 1\ndatasets:\n" + GOOD_ENTRY + "    splits: [{kind: image, folds: 1, seed: 0}]\n",
        "datasets.d.splits[0]: folds must be an integer >= 2",
    ),
    "bad fractions": (
        "version: 1\ndatasets:\n" + GOOD_ENTRY + "    splits: [{kind: image, fractions: 0.8, seed: 0}]\n",
        "datasets.d.splits[0]: fractions must be numbers",
    ),
    "split key": (
        "version: 1\ndatasets:\n" + GOOD_ENTRY + "    splits: [{kind: image, folds: 2, seed: 0, k: 1}]\n",
        "datasets.d.splits[0]: unknown key 'k'",
    ),
    "same split twice": (
        "version: 1\ndatasets:\n" + GOOD_ENTRY + "    splits: [{kind: image, folds: 2, seed: 0}, "
        "{kind: image, folds: 3, seed: 1, name: image-2fold-seed0}]\n",
        "datasets.d.splits[1]: split name 'image-2fold-seed0' used twice",
    ),
    "dataset twice": ("version: 1\ndatasets:\n" + GOOD_ENTRY + GOOD_ENTRY, "key 'd' given twice"),
}


@pytest.mark.parametrize("case", BAD)
def test_schema_errors_name_file_and_key(tmp_path: Path, case: str) -> None:
    body, message = BAD[case]
    path = write_registry(tmp_path, body)
    with pytest.raises(GraspDataError) as info:
        load_registry(path)
    text = str(info.value)
    assert text.startswith(f"{path}:") and message in text and "\n" not in text


def test_syntax_error_names_the_line(tmp_path: Path) -> None:
    path = write_registry(tmp_path, "version: 1\ndatasets:\n  d: {kind: x\n  e: 1\n")
    with pytest.raises(GraspDataError) as info:
        load_registry(path)
    assert info.value.line is not None and info.value.line >= 3


def test_missing_registry(tmp_path: Path, capsys) -> None:
    assert main(["datasets", "--registry", str(tmp_path / "none.yaml")]) == 2
    assert "no such registry file" in capsys.readouterr().err


def test_options_become_flags(tmp_path: Path) -> None:
    entry = Dataset(
        "d",
        "cornell",
        tmp_path,
        tmp_path / "o.h5",
        {"depth": "range", "size": [48, 64], "strict": True, "quiet": False, "z_txt": "z.txt"},
        (),
        tmp_path / "reg.yaml",
    )
    assert entry.flags() == ["--depth=range", "--size", "48", "64", "--strict", "--z-txt=z.txt"]
    args = entry_arguments(converter_modules()["cornell"], entry, ["--limit", "3"])
    assert args.z_txt == tmp_path / "z.txt"  # relative paths in options are relative to the yaml file
    assert args.size == [48, 64] and args.strict and args.limit == 3


def write_jacquard(src: Path, object_id: str, view: int) -> None:
    """One small synthetic Jacquard sample (a valid set of its five files)."""
    src.mkdir(parents=True, exist_ok=True)
    stem = str(src / f"{view}_{object_id}")
    cv2.imwrite(stem + "_RGB.png", np.full((24, 32, 3), 60 + view, np.uint8))
    mask = np.zeros((24, 32), np.uint8)
    mask[5:15, 5:20] = 255
    cv2.imwrite(stem + "_mask.png", mask)
    for kind in ("perfect", "stereo"):
        tifffile.imwrite(f"{stem}_{kind}_depth.tiff", np.full((24, 32), 0.5, np.float32))
    Path(stem + "_grasps.txt").write_text("12;10;20;10;4\r\n")


def jacquard_registry(tmp_path: Path, splits: str, options: str = "{depth: stereo}") -> Path:
    for obj in ("objA", "objB", "objC"):
        for view in (0, 1):
            write_jacquard(tmp_path / "jq" / obj, obj, view)
    body = (
        "version: 1\ndatasets:\n  jq:\n    kind: jacquard\n    path: jq\n    output: out/jq.h5\n"
        f"    options: {options}\n    splits: {splits}\n"
    )
    return write_registry(tmp_path, body)


def convert_dataset(registry: Path, *flags: str) -> int:
    return main(
        ["convert", "--dataset", "jq", "--registry", str(registry), "--quiet", "--workers", "1", *flags]
    )


def test_convert_dataset_writes_splits(tmp_path: Path, capsys) -> None:
    splits = "[{kind: object, folds: 3, seed: 0}, {kind: image, fractions: [0.5, 0.5], seed: 2, name: half}]"
    registry = jacquard_registry(tmp_path, splits)
    assert convert_dataset(registry) == 0
    out = tmp_path / "out/jq.h5"
    assert "split object-3fold-seed0" in capsys.readouterr().out
    with GraspFile(out) as f:
        assert len(f) == 6
        assert f.attrs["sources"][0]["options"] == {"depth": "stereo"}
        splits = f.splits()
        assert set(splits) == {"object-3fold-seed0", "half"}
        assert dict(f.h5["splits/half"].attrs)["seed"] == 2
    assert sorted(np.concatenate(list(splits["half"].values())).tolist()) == list(range(6))
    assert validate_file(out) == []
    assert [p.name for p in out.parent.iterdir()] == ["jq.h5"]  # no staging or temporary file left


def test_convert_dataset_overrides(tmp_path: Path) -> None:
    registry = jacquard_registry(tmp_path, "[]")
    assert convert_dataset(registry, "--limit", "2") == 0
    with GraspFile(tmp_path / "out/jq.h5") as f:
        assert len(f) == 2


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ("{depth: fancy}", "datasets.jq.options: argument --depth: invalid choice: 'fancy'"),
        ("{colour: red}", "datasets.jq.options: unrecognized arguments: --colour=red"),
        ("{workers: many}", "datasets.jq.options: argument --workers: invalid int value"),
    ],
)
def test_bad_options_fail_before_converting(tmp_path: Path, capsys, options: str, message: str) -> None:
    registry = jacquard_registry(tmp_path, "[]", options)
    assert convert_dataset(registry) == 2
    err = capsys.readouterr().err.strip()
    assert f"{registry}: {message}" in err and "\n" not in err
    assert not (tmp_path / "out").exists()


def test_split_failure_keeps_the_conversion(tmp_path: Path, capsys) -> None:
    registry = jacquard_registry(tmp_path, "[{kind: object, folds: 4, seed: 0}]")
    assert convert_dataset(registry) == 2
    out = tmp_path / "out/jq.h5"
    err = capsys.readouterr().err
    assert str(out) in err and "4 folds need at least 4 objects; the file has 3" in err
    with GraspFile(out) as f:
        assert len(f) == 6 and f.splits() == {}
    assert [p.name for p in out.parent.iterdir()] == ["jq.h5"]


def test_environment_variables_in_paths(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    body = "version: 1\ndatasets:\n  d:\n    kind: jacquard\n    path: %s\n    output: ${OUT_DIR:-out}/d.h5\n"
    monkeypatch.delenv("OUT_DIR", raising=False)
    monkeypatch.delenv("JQ_ROOT", raising=False)
    entry = load_registry(write_registry(tmp_path, body % "${JQ_ROOT:-raw/jq}"))["d"]
    assert (entry.path, entry.output, entry.path_variables) == (
        tmp_path / "raw/jq",
        tmp_path / "out/d.h5",
        ("JQ_ROOT",),
    )
    monkeypatch.setenv("JQ_ROOT", "/data/Jacquard")
    monkeypatch.setenv("OUT_DIR", "results")  # relative values are relative to the yaml file, as every path
    entry = load_registry(write_registry(tmp_path, body % "${JQ_ROOT}"))["d"]
    assert (entry.path, entry.output) == (Path("/data/Jacquard"), tmp_path / "results/d.h5")
    monkeypatch.delenv("JQ_ROOT")
    for path, message in [
        (
            "${JQ_ROOT}",
            "datasets.d.path: environment variable JQ_ROOT is not set (or write ${JQ_ROOT:-DEFAULT})",
        ),
        ("${JQ_ROOT:-a", "datasets.d.path: malformed ${...} in '${JQ_ROOT:-a'"),
    ]:
        with pytest.raises(GraspDataError, match=re.escape(message)):
            load_registry(write_registry(tmp_path, body % path))


def test_root_overrides_the_entry_path(tmp_path: Path, capsys) -> None:
    registry = jacquard_registry(tmp_path, "[]")
    registry.write_text(registry.read_text().replace("path: jq", "path: elsewhere"))
    assert convert_dataset(registry) == 2
    assert "datasets.jq.path: no source folder" in capsys.readouterr().err
    assert convert_dataset(registry, "--root", str(tmp_path / "jq")) == 0
    with GraspFile(tmp_path / "out/jq.h5") as f:
        assert len(f) == 6 and f.attrs["sources"][0]["root"] == str(tmp_path / "jq")
    assert convert_dataset(registry, "--root", str(tmp_path / "none")) == 2
    assert f"datasets.jq: --root {tmp_path / 'none'}: no such folder" in capsys.readouterr().err


def test_convert_dataset_refusals(tmp_path: Path, capsys) -> None:
    registry = jacquard_registry(tmp_path, "[]")
    assert main(["convert", "--dataset", "nope", "--registry", str(registry)]) == 2
    assert "datasets.nope: no such dataset (known: jq)" in capsys.readouterr().err
    assert main(["convert", "--dataset", "jq", "jacquard", "src", "-o", "x.h5"]) == 2
    assert "not both" in capsys.readouterr().err
    assert main(["convert", "--limit", "2", "jacquard", "src", "-o", "x.h5"]) == 2
    assert "put the flags after KIND" in capsys.readouterr().err
    assert main(["convert", "--root", "src", "jacquard", "src", "-o", "x.h5"]) == 2
    assert "--root before KIND apply to --dataset" in capsys.readouterr().err
    unknown = write_registry(tmp_path, "version: 1\ndatasets:\n  jq: {kind: laser, path: a, output: b.h5}\n")
    assert main(["convert", "--dataset", "jq", "--registry", str(unknown)]) == 2
    assert "datasets.jq.kind: no converter 'laser'" in capsys.readouterr().err


def test_datasets_command(tmp_path: Path, capsys) -> None:
    registry = jacquard_registry(tmp_path, "[{kind: image, folds: 2, seed: 0}]")
    assert main(["datasets", "--registry", str(registry)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("jq") and "not converted" in out and "image-2fold-seed0" in out
    assert main(["datasets", "--registry", str(registry), "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["name"] == "jq" and row["path_exists"] and row["converter"] and not row["converted"]
