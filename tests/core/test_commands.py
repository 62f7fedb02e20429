import ast
import json
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from graspdata.cli import main
from tests.factories import make_file
from tests.processes import ends, wait_for_pids


def test_info_json(tmp_path, capsys):
    path = make_file(tmp_path / "a.h5", n=3)
    assert main(["info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    for key in ("format_version", "num_samples", "num_grasps", "num_positive", "image_size", "depth_kind"):
        assert key in info
    assert (info["num_samples"], info["num_grasps"], info["num_positive"]) == (3, 15, 9)
    assert info["image_size"] == [96, 128] and info["quality_mode"] == "full" and info["warnings"] == 0
    assert info["sources"] == [{"kind": "test", "root": "mem"}] and info["splits"] == {}
    assert 0 < info["bytes_per_sample"] < 96 * 128 * 16


def test_info_text(tmp_path, capsys):
    path = make_file(tmp_path / "a.h5", n=2)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "samples 2" in out and "kB per sample" in out


def test_preview_png(tmp_path, capsys):
    path = make_file(tmp_path / "a.h5", n=2)
    out = tmp_path / "p.png"
    assert main(["preview", str(path), "--id", "test/0001", "-o", str(out)]) == 0
    image = cv2.imread(str(out))
    assert image.shape[1] > 3 * 128 and image.shape[0] > 96
    left = image[-96:, :128]
    assert (np.all(left == (0, 200, 0), axis=-1)).any()  # positive rectangles in green
    assert (np.all(left == (0, 0, 230), axis=-1)).any()  # negatives in red


def test_user_errors_are_one_line(tmp_path, capsys):
    junk = tmp_path / "junk.h5"
    junk.write_text("nope")
    assert main(["info", str(junk)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(junk) in err and "Traceback" not in err
    path = make_file(tmp_path / "a.h5", n=1)
    assert main(["preview", str(path), "--id", "missing", "-o", str(tmp_path / "x.png")]) == 2
    assert "no sample with id 'missing'" in capsys.readouterr().err


def imported_modules(path: Path) -> set[str]:
    """The modules a source file imports (function-level and TYPE_CHECKING imports included)."""
    tree = ast.parse(path.read_text())
    found = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
    return found | {a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names}


def test_merge_and_expand_take_the_shared_output_helpers_from_below_the_converters():
    root = Path(__file__).resolve().parents[2]
    for name in ("graspdata/merge.py", "graspdata/expand/run.py"):
        imported = imported_modules(root / name)
        assert "graspdata.output" in imported, name
        assert not any(m.startswith("graspdata.convert") for m in imported), name


def test_sigterm_ends_a_commands_worker_pool_too(tmp_path):
    pid = tmp_path / "worker"
    script = (
        f"import sys; from tests.evaluate.stepcli import command; sys.exit(command(['pool', {str(pid)!r}]))"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True)
    (worker,) = wait_for_pids(pid, proc=proc)
    proc.send_signal(signal.SIGTERM)
    try:
        assert proc.wait(timeout=30) == 143
        assert ends(worker)  # the pool's worker sleeps 60 s unless ended
        assert "terminated" in proc.stderr.read()  # only now: a live worker would hold the pipe open
    finally:
        proc.kill()


@pytest.mark.parametrize("late", ["SIGUSR1", "SIGINT"], ids=["a parent's relay", "a Ctrl-C"])
def test_nothing_cuts_the_sigterm_cleanup_short(tmp_path, late):
    """A parent's relay of Ctrl-C or a Ctrl-C that comes while SIGTERM removes the unfinished outputs."""
    done = tmp_path / "cleaned"
    script = (
        "import os, signal, sys, time\n"
        "import graspdata.commandline as c\n"
        "from tests.evaluate.stepcli import command\n"
        "def slow_cleanup():\n"
        f"    os.kill(os.getpid(), signal.{late})\n"
        "    time.sleep(0.3)\n"
        f"    open({str(done)!r}, 'w').write('done')\n"
        "c.remove_temporaries = slow_cleanup\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        f"sys.exit(command(['until-int', {str(tmp_path / 'pid')!r}, {str(tmp_path / 'mark')!r}]))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True)
    wait_for_pids(tmp_path / "pid", proc=proc)
    proc.send_signal(signal.SIGTERM)
    try:
        assert proc.wait(timeout=30) == 143
        assert done.read_text() == "done" and "terminated" in proc.stderr.read()
    finally:
        proc.kill()


def test_the_command_lines_leave_torchmetrics_to_the_ap_computation():
    """torchmetrics takes as long to import as torchvision; only the detector's AP needs it."""
    probe = (
        "import sys\n"
        "from evaluate.cli import build_parser as e\n"
        "from train.cli import build_parser as t\n"
        "import train.tasks.detector\n"
        "e(); t()\n"
        "assert not [m for m in sys.modules if m.startswith('torchmetrics')], 'torchmetrics imported'\n"
        "train.tasks.detector.ap_metric()\n"
        "assert 'torchmetrics' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", probe], check=True, timeout=120)
