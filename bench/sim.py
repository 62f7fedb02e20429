"""PyBullet capture speed: grasp trials/s, rendered frames/s at 640x480, seconds per labelled scene, and what
occluded scenes hide and cost to build.

Everything runs in one process (per-core figures). Baselines measured in the same run: for trials, bare
physics (the same number of simulation steps as a full trial, in the same scene, without the gripper); for
frames, PyBullet's tiny software renderer; for occluded scenes, building `multiple` scenes of the same seeds.
Targets: >= 10 trials/s per core, >= 10 frames/s.
Run: .venv/bin/python bench/sim.py [--candidates N] [--occluded N]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import best_of

from graspdata.sim import scenes
from graspdata.sim.camera import Camera, CameraConfig
from graspdata.sim.capture import CaptureConfig, capture_scene
from graspdata.sim.gripper import Gripper
from graspdata.sim.labels import LabelConfig, candidates
from graspdata.sim.world import World

VGA = CameraConfig()  # 640x480


def trial_rates(world: World, kind: str, n: int) -> tuple[float, float, Counter]:
    """(trials/s, bare-physics trials/s, outcomes) on one scene of `kind`."""
    scene = scenes.build(world, kind, np.random.default_rng(0))
    camera = Camera.from_config(VGA)
    frame = camera.render(world)
    rng = np.random.default_rng(1)
    jobs = []
    for obj in scene.objects:
        mask = frame.seg == obj.body
        if mask.sum() >= 12:
            jobs += candidates(
                mask, frame.depth, camera, rng, LabelConfig(candidates=max(1, n // len(scene.objects)))
            )
    gripper = Gripper(world)
    gripper.snapshot()
    start = time.perf_counter()
    outcomes = Counter(gripper.trial(pose, opening).reason for pose, opening in jobs)
    rate = len(jobs) / (time.perf_counter() - start)
    world.bc.restoreState(gripper.state)  # the gripper parked out of the way
    steps = gripper.config.full_steps()
    floor = best_of(lambda: world.step(steps * 10), repeats=2) / 10
    return rate, 1.0 / floor, outcomes


def frame_rate(renderer: str, frames: int = 10) -> float:
    world = World(renderer)
    scenes.build(world, "cluttered", np.random.default_rng(0))
    camera = Camera.from_config(VGA)
    camera.render(world)  # warm-up (EGL context, textures)
    seconds = best_of(lambda: [camera.render(world) for _ in range(frames)], repeats=2) / frames
    world.close()
    return 1.0 / seconds


def occlusion(world: World, n: int) -> None:
    """Visible fraction of the target of n occluded scenes (640x480 nominal camera) and their build cost."""
    camera = Camera.from_config(VGA)
    start = time.perf_counter()
    for seed in range(n):
        scenes.build(world, "multiple", np.random.default_rng(seed))
    baseline = (time.perf_counter() - start) / n
    visible, seconds = [], 0.0
    for seed in range(n):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # counted below: those out of range
            scene = scenes.build(world, "occluded", np.random.default_rng(seed))
        seconds += (time.perf_counter() - start) / n
        target, *others = (o.body for o in scene.objects)
        visible.append(scenes.visible_fraction(world, camera, target, others))
    low, high = 1 - scenes.COVERED[1], 1 - scenes.COVERED[0]
    inside = sum(low <= v <= high for v in visible)
    q10, q50, q90 = np.quantile(visible, [0.1, 0.5, 0.9])
    print(
        f"occluded scenes ({n} seeds): target visible median {q50:.2f} (10-90%: {q10:.2f}-{q90:.2f}), "
        f"{inside}/{n} with {scenes.COVERED[0]:.0%}-{scenes.COVERED[1]:.0%} hidden  |  build {seconds:.2f} s/scene, "
        f"baseline a multiple scene {baseline:.2f} s  |  ratio {seconds / baseline:.1f}x"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=16, help="grasp candidates per object")
    parser.add_argument("--occluded", type=int, default=30, help="occluded scenes to measure (0: none)")
    args = parser.parse_args()
    print(f"PyBullet capture benchmark, one process, {os.cpu_count()} cores on the machine")
    fps = {r: frame_rate(r) for r in ("egl", "tiny")}
    ok = fps["egl"] >= 10
    print(
        f"frames 640x480: EGL plugin {fps['egl']:.1f}/s  |  baseline tiny renderer {fps['tiny']:.1f}/s  |  "
        f"ratio {fps['egl'] / fps['tiny']:.2f}x  (target >= 10/s: {'met' if ok else 'NOT met'})"
    )
    world = World("auto")
    for kind in ("single", "cluttered"):
        rate, floor, outcomes = trial_rates(world, kind, 60)
        print(
            f"trials ({kind}): {rate:.1f}/s  |  baseline bare physics of a trial's steps {floor:.1f}/s  |  "
            f"ratio {rate / floor:.2f}x  (target >= 10/s: {'met' if rate >= 10 else 'NOT met'})  "
            f"{dict(outcomes)}"
        )
    if args.occluded:
        occlusion(world, args.occluded)
    config = CaptureConfig(labels=LabelConfig(candidates=args.candidates))
    for index, kind in enumerate(scenes.KINDS):
        start = time.perf_counter()
        captured = capture_scene(world, index, config)
        seconds = time.perf_counter() - start
        wins = sum(g.success for g in captured.grasps)
        print(
            f"labelled scene ({kind}, 640x480, {len(captured.raw.objects)} objects, {len(captured.grasps)} trials, "
            f"{wins} successes): {seconds:.2f} s"
        )


if __name__ == "__main__":
    main()
