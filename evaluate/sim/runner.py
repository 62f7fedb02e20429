"""Scenes run in worker processes into a run directory that can be inspected and resumed.

RUN_DIR/run.json holds the settings (a run directory made with other settings is refused); trials.jsonl
one JSON line per trial, each scene's lines followed by its scene line (so a scene without it, cut off by an
interruption, is dropped and run again on resume). Scenes are written in job order, whatever the number of
workers, so the same command gives the same file.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import signal
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from evaluate.calibration import load_calibration
from evaluate.cascade import PROPOSALS
from evaluate.sim.methods import Method, load_methods
from evaluate.sim.scene import SceneConfig, SceneKey
from evaluate.sim.trials import Placements, run_scene
from graspdata.atomic import claim_record, write_text
from graspdata.errors import GraspDataError
from graspdata.sim.world import World

FORMAT, VERSION = "graspkit-sim-eval", 5  # 2: occluded scenes are target retrievals from a click; 3: with a
# calibration, its placement is each method's primary one (the true camera's beside it for true_camera); 4: an
# occluded or cluttered scene is built once and reloaded for each method's round (Stage.restart); 5: a peer whose
# quality clears its threshold nowhere grasps at its best peaks below it, each attempt recording below_threshold
RUN, TRIALS = "run.json", "trials.jsonl"


@dataclass(frozen=True)
class Settings:
    """Everything that decides a run's scenes and outcomes (what run.json records)."""

    seed: int = 0
    methods: tuple[str, ...] = ("random", "heuristic", "heuristic-checked", "oracle")
    model: str | None = None
    peers: tuple[str, ...] = ()
    calibration: str | None = None
    true_camera: tuple[str, ...] | None = (
        None  # with a calibration, also placed by the true camera (None: all)
    )
    device: str = "cpu"
    score_threshold: float = 0.5  # the cascade's detections below are dropped
    # the cascade detector's region proposals (0: the bundle's) and its second look's (evaluate.cascade.CascadeOptions)
    proposals: int = 0
    second_look: int = PROPOSALS
    renderer: str = "auto"
    scene: SceneConfig = field(default_factory=SceneConfig)

    def record(self) -> dict:
        """run.json's content: the settings, the bundles' and calibration's fingerprints."""
        bundles = [p for p in (self.model, *self.peers) if p]
        fingerprints = {p: _digest(Path(p) / "bundle.json") for p in bundles}
        if self.calibration:
            fingerprints[self.calibration] = _digest(Path(self.calibration))
        return json.loads(
            json.dumps({"format": FORMAT, "version": VERSION, **asdict(self), "files": fingerprints})
        )


def _digest(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise GraspDataError(f"cannot read ({exc.strerror or exc})", path) from None


def calibration_error(path: str | Path) -> np.ndarray:
    """The calibration's error as a camera-frame transform: inv(true camera pose) @ calibrated pose.

    The simulated calibration (grasp-eval calibrate) records the pose of the camera it calibrated ("truth");
    each scene's jittered camera gets the same error, as a fixed rig with that calibration would.
    """
    estimate = load_calibration(path)
    try:
        truth = np.asarray(json.loads(Path(path).read_text(encoding="utf-8")).get("truth"), np.float64)
    except (TypeError, ValueError):
        truth = np.zeros(0)
    if truth.shape != (4, 4) or not np.isfinite(truth).all():
        raise GraspDataError('has no "truth" 4x4 camera pose (a simulated calibration records it)', path)
    return np.linalg.inv(truth) @ estimate


def claim(run_dir: Path, record: dict) -> None:
    """Write RUN_DIR/run.json, or check that the one there describes the same run."""
    path = run_dir / RUN

    def same(old: dict) -> None:
        if old != record:
            raise GraspDataError("holds a simulation run with other settings; use another -o", path)

    claim_record(path, record, same, "run directory")


def scene_id(record: dict) -> tuple[str, int]:
    s = record.get("scene") or record
    return s["kind"], s["index"]


def load_records(run_dir: Path) -> tuple[list[dict], list[dict]]:
    """(trial records, scene records) of the complete scenes in trials.jsonl; an unfinished tail is cut off."""
    path = run_dir / TRIALS
    if not path.exists():
        return [], []
    trials, scenes, pending, lines, kept = [], [], [], path.read_text(encoding="utf-8").splitlines(), 0
    for n, line in enumerate(lines, 1):
        try:
            record = json.loads(line)
        except ValueError:
            if n < len(lines):
                raise GraspDataError("is not a JSON line (the run's records are damaged)", path, n) from None
            break  # the last line, cut short by an interruption
        if "scene" in record:
            trials.extend(pending)
            scenes.append(record)
            pending, kept = [], n
        else:
            pending.append(record)
    if kept < len(lines):
        write_text(path, "".join(line + "\n" for line in lines[:kept]))
    return trials, scenes


@dataclass(frozen=True)
class Job:
    settings: Settings
    error: list | None  # the calibration's camera-frame error (4x4), None without --calibration


_WORLD: World | None = None
_METHODS: list[Method] = []
_PLACES = Placements()
_SETTINGS: Settings | None = None


def _init(job: Job) -> None:
    """A worker: one thread for torch, one PyBullet world, the bundles loaded once."""
    global _WORLD, _METHODS, _PLACES, _SETTINGS
    torch.set_num_threads(1)
    s = job.settings
    _SETTINGS = s
    _WORLD = World(s.renderer)
    model = Path(s.model) if s.model else None
    _METHODS = load_methods(
        list(s.methods),
        model,
        [Path(p) for p in s.peers],
        s.device,
        s.score_threshold,
        s.proposals,
        s.second_look,
    )
    error = None if job.error is None else np.asarray(job.error, np.float64)
    _PLACES = Placements(error, s.true_camera)


def _init_worker(job: Job) -> None:
    """A pool worker leaves Ctrl-C to the main process (which stops the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _init(job)


def _work(key: tuple[str, int]) -> list[dict]:
    """One scene's trial records followed by its scene record."""
    kind, index = key
    trials, scene = run_scene(
        _WORLD, SceneKey(kind, index, _SETTINGS.seed), _SETTINGS.scene, _METHODS, _PLACES
    )
    return [*trials, scene]


def _release() -> None:
    global _WORLD
    if _WORLD is not None:
        _WORLD.close()
    _WORLD = None


def _results(todo: list[tuple[str, int]], job: Job, workers: int) -> Iterator[list[dict]]:
    if workers <= 1:
        _init(job)
        try:
            yield from map(_work, todo)
        finally:
            _release()
        return
    ctx = multiprocessing.get_context("forkserver")
    with ctx.Pool(workers, initializer=_init_worker, initargs=(job,)) as pool:
        yield from pool.imap(_work, todo)


def run(
    run_dir: Path, job: Job, wanted: list[tuple[str, int]], workers: int, progress: bool = True
) -> tuple[list[dict], list[dict]]:
    """Run the wanted scenes not yet in RUN_DIR; (trial records, scene records) of all wanted scenes."""
    trials, scenes = load_records(run_dir)
    done = {scene_id(s) for s in scenes}
    todo = [key for key in wanted if key not in done]
    workers = max(1, min(workers, len(todo) or 1))
    with open(run_dir / TRIALS, "a", encoding="utf-8") as out:
        bar = tqdm(total=len(todo), desc="sim", unit="scene", disable=not progress)
        for block in _results(todo, job, workers):
            out.write("".join(json.dumps(r) + "\n" for r in block))
            out.flush()
            os.fsync(out.fileno())
            trials.extend(block[:-1])
            scenes.append(block[-1])
            bar.update()
        bar.close()
    keep = set(wanted)
    return [t for t in trials if scene_id(t) in keep], [s for s in scenes if scene_id(s) in keep]
