import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from graspdata.convert.engine import ConvertOptions, Target, _ahead, resample, run
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile
from graspdata.validate import validate_file
from tests.factories import load_fake, make_sample

TARGET = Target(depth_kind="camera_z", sources=[{"kind": "fake", "root": "src"}])


def options(**kw):
    return ConvertOptions(progress=False, **{"workers": 1, **kw})


def test_parallel_output_equals_serial_and_keeps_order(tmp_path):
    tasks = [(i, "ok") for i in range(6)]
    a = run(tasks, load_fake, tmp_path / "a.h5", TARGET, options(workers=1))
    b = run(tasks, load_fake, tmp_path / "b.h5", TARGET, options(workers=2))
    assert a.samples == b.samples == 6
    with GraspFile(a.path) as fa, GraspFile(b.path) as fb:
        assert fa.ids == fb.ids == [f"test/{i:04d}" for i in range(6)]
        for i in range(6):
            assert np.array_equal(fa.read(i)["rgb"], fb.read(i)["rgb"])
            assert np.array_equal(fa.grasps(i).params, fb.grasps(i).params)
    assert validate_file(b.path) == []


def test_one_worker_reads_the_next_samples_in_a_thread_and_keeps_their_order(tmp_path):
    seen = []

    def load(task):
        seen.append((task[0], threading.current_thread().name))
        return load_fake(task)

    tasks = [(0, "ok"), (1, "bad"), (2, "ok"), (3, "warn"), (4, "ok")]
    report = run(tasks, load, tmp_path / "o.h5", TARGET, options())
    assert [i for i, _ in seen] == [0, 1, 2, 3, 4]
    assert all(name.startswith("convert-load") for _, name in seen)
    assert report.samples == 4 and report.skipped == 1
    with GraspFile(report.path) as f:
        assert f.ids == ["test/0000", "test/0002", "test/0003", "test/0004"]
    assert validate_file(report.path) == []


def test_reading_ahead_is_bounded():
    started = []
    for k, value in enumerate(_ahead(lambda task: started.append(task) or task, range(10), depth=2)):
        assert value == k and len(started) <= k + 3  # never more than two samples held beyond this one


def test_bad_samples_are_skipped_and_logged(tmp_path):
    tasks = [(0, "ok"), (1, "bad"), (2, "warn"), (3, "big"), (4, "ok")]
    report = run(tasks, load_fake, tmp_path / "o.h5", TARGET, options())
    assert report.samples == 3 and report.skipped == 2
    with GraspFile(report.path) as f:
        log = f.log()
        assert f.ids == ["test/0000", "test/0002", "test/0004"]
    assert any("src/1.png: truncated PNG" in line for line in log)
    assert any("cpos.txt:5" in line for line in log)
    assert any("image is (192, 256), expected (96, 128)" in line for line in log)


def test_strict_makes_warnings_fatal_and_leaves_nothing(tmp_path):
    out = tmp_path / "o.h5"
    with pytest.raises(GraspDataError, match="NaN corner dropped"):
        run([(0, "ok"), (1, "warn")], load_fake, out, TARGET, options(strict=True))
    assert list(tmp_path.iterdir()) == []


def test_interrupt_leaves_no_output(tmp_path):
    out = tmp_path / "o.h5"
    with pytest.raises(KeyboardInterrupt):
        run([(0, "ok"), (1, "ok"), (2, "interrupt")], load_fake, out, TARGET, options())
    assert list(tmp_path.iterdir()) == []


def test_limit_and_size(tmp_path):
    report = run(
        [(i, "ok") for i in range(5)], load_fake, tmp_path / "o.h5", TARGET, options(limit=2, size=(48, 64))
    )
    with GraspFile(report.path) as f:
        assert len(f) == 2 and f.image_size == (48, 64)
    assert validate_file(report.path) == []


def test_no_usable_samples_is_fatal(tmp_path):
    with pytest.raises(
        GraspDataError, match=r"no usable samples found \(first problem: src/0.png: truncated"
    ):
        run([(0, "bad")], load_fake, tmp_path / "o.h5", TARGET, options())


def test_resample_scales_corners_about_pixel_centres():
    s = make_sample(0, (96, 128))
    s.camera_K = np.array([[100, 0, 63.5], [0, 100, 47.5], [0, 0, 1]], np.float32)
    before = s.grasps.params.copy()
    r = resample(s, (48, 64))
    assert r.rgb.shape == (48, 64, 3) and r.depth.shape == (48, 64)
    assert np.allclose(r.grasps.params[:, 0], (before[:, 0] + 0.5) / 2 - 0.5, atol=1e-4)
    assert np.allclose(r.grasps.params[:, 3], before[:, 3] / 2, atol=1e-3)
    assert np.allclose(r.grasps.params[:, 2], before[:, 2], atol=1e-5)
    assert np.allclose(r.camera_K[:2, 2], [31.5, 23.5]) and np.isclose(r.camera_K[0, 0], 50)


def test_resample_keeps_depth_and_mask_on_the_rgb_pixel_centres():
    """Down-sampling by 3: depth and mask take the middle source pixel, where rgb (INTER_AREA) is centred."""
    s = make_sample(0, (96, 129))
    s.depth = np.tile(np.arange(129, dtype=np.float32), (96, 1))
    s.instance_mask = np.tile(np.arange(129, dtype=np.uint16), (96, 1))
    r = resample(s, (32, 43))
    assert r.depth[0, :3].tolist() == [1, 4, 7] and r.instance_mask[5, :3].tolist() == [1, 4, 7]


_SLOW_CONVERT = """
import sys, time
from graspdata.convert.engine import ConvertOptions, Target, run
from tests.factories import load_fake

def load_slow(task):
    time.sleep(0.3)
    return load_fake(task)

if __name__ == "__main__":
    target = Target(depth_kind="camera_z", sources=[{"kind": "fake", "root": "src"}])
    run([(i, "ok") for i in range(40)], load_slow, sys.argv[1], target, ConvertOptions(workers=2, progress=False))
"""


def test_ctrl_c_with_workers_exits_and_leaves_no_output(tmp_path):
    """Ctrl-C reaches the whole process group: the pool's workers must not hang the parent on exit."""
    script, out = tmp_path / "slow_convert.py", tmp_path / "out" / "o.h5"
    script.write_text(_SLOW_CONVERT)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.getcwd()])}
    proc = subprocess.Popen(
        [sys.executable, str(script), str(out)],
        env=env,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    while not (out.parent.exists() and any(out.parent.iterdir())) and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(1.0)  # the pool's workers are busy now
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("the conversion hung after Ctrl-C")
    assert b"KeyboardInterrupt" in err
    assert b"ForkServerPoolWorker" not in err  # no worker tracebacks
    assert list(out.parent.iterdir()) == []
