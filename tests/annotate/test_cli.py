"""`grasp-annotate`: one-line errors for bad input, a real server started and stopped."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import urllib.request

import h5py
import pytest

from annotate.cli import main
from graspdata.validate import validate_file


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1
    return err


def test_not_an_hdf5_file(tmp_path, capsys):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"\x00" * 100)
    assert main([str(bad), "--port", str(free_port())]) == 2
    assert error_line(capsys) == f"grasp-annotate: error: {bad}: not an HDF5 file (or it is truncated)\n"


def test_a_directory(tmp_path, capsys):
    assert main([str(tmp_path), "--port", str(free_port())]) == 2
    assert (
        error_line(capsys)
        == f"grasp-annotate: error: {tmp_path}: is a directory; give a unified grasp file (.h5)\n"
    )


def test_missing_file(tmp_path, capsys):
    assert main([str(tmp_path / "nope.h5"), "--port", str(free_port())]) == 2
    assert "no such file" in error_line(capsys)


def test_newer_format_version(grasp_file, capsys):
    with h5py.File(grasp_file, "r+") as f:
        f.attrs["format_version"] = 7
    assert main([str(grasp_file), "--port", str(free_port())]) == 2
    assert "format version 7 is not supported" in error_line(capsys)


def test_busy_port(grasp_file, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main([str(grasp_file), "--port", str(port)]) == 2
    assert (
        error_line(capsys)
        == f"grasp-annotate: error: port {port} on 127.0.0.1 is in use; choose another with --port\n"
    )


def start(args: list[str]) -> tuple[subprocess.Popen, list[str]]:
    """Run `python -m annotate ARGS` until it says where it serves; returns the process and its first lines."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "annotate", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        cwd=os.getcwd(),
    )  # fmt: skip
    lines = [proc.stdout.readline()]
    assert " at http://127.0.0.1:" in lines[0], proc.communicate(timeout=30)
    return proc, lines


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_serves_until_interrupted_and_leaves_a_valid_file(grasp_file, sig):
    port = free_port()
    proc, lines = start([str(grasp_file), "--port", str(port), "--autosave", "5"])
    assert lines[0].startswith(f"grasp-annotate: {grasp_file} (5 samples) at http://127.0.0.1:{port}")
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30) as page:  # the port it was given
        assert page.status == 200 and b"<html" in page.read().lower()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    assert validate_file(grasp_file) == []


def test_port_0_serves_on_a_free_port_and_says_which(grasp_file):
    proc, lines = start([str(grasp_file), "--port", "0"])
    port = int(lines[0].split("http://127.0.0.1:")[1].split()[0])
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30) as page:
        assert port > 0 and page.status == 200
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == 0


def test_read_only_file_is_served_read_only(grasp_file):
    grasp_file.chmod(0o444)
    proc, _ = start([str(grasp_file), "--port", str(free_port())])
    notice = proc.stdout.readline()
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert notice == "grasp-annotate: read-only: the file is not writable; edits cannot be saved\n"
    assert proc.returncode == 0


def test_a_file_without_samples(make_file, tmp_path, capsys):
    path = make_file(tmp_path / "empty.h5", counts=())
    assert main([str(path), "--port", str(free_port())]) == 2
    assert "holds no samples" in error_line(capsys)
