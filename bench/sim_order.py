"""Are grasp trials independent of their order? Labels of capture scenes run forward and in reverse.

For each scene the capture's candidates are executed in their order and again in the reverse order on the
same snapshot; a label that differs depends on the trials before it. Baseline in the same run: PyBullet's
plain `restoreState` (what `Gripper.trial` used before `World.restore`), which keeps the contact caches.
`--list` prints the candidates whose outcome changed (how tests/sim/test_gripper.py found its borderline
grasp).
Run: .venv/bin/python bench/sim_order.py [--scenes 20] [--kind mixed] [--list]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from graspdata.sim import scenes
from graspdata.sim.camera import Camera, CameraConfig
from graspdata.sim.capture import CaptureConfig, streams
from graspdata.sim.gripper import Gripper
from graspdata.sim.labels import LabelConfig, candidates
from graspdata.sim.world import World

CONFIG = CaptureConfig(camera=CameraConfig(width=320, height=240), labels=LabelConfig(candidates=8))


def scene_jobs(world: World, index: int, config: CaptureConfig) -> list[tuple[np.ndarray, float]]:
    """Build scene `index` as the capture does and return its (pose, opening) candidates."""
    scene_rng, camera_rng, _, label_rng = streams(config.seed, index)
    camera = Camera.from_config(config.camera, camera_rng)
    scene = scenes.build(world, config.scene_kind(index), scene_rng, config.split, camera)
    frame = camera.render(world)
    jobs = []
    for obj in scene.objects:
        mask = frame.seg == obj.body
        if mask.sum() >= config.labels.min_pixels:
            jobs += candidates(mask, frame.depth, camera, label_rng, config.labels)
    return jobs


def flips(gripper: Gripper, jobs: list) -> list[int]:
    """Indices of candidates whose outcome differs between the forward and the reversed order."""
    forward = [gripper.trial(pose, opening) for pose, opening in jobs]
    backward = [gripper.trial(pose, opening) for pose, opening in reversed(jobs)][::-1]
    return [i for i, (a, b) in enumerate(zip(forward, backward, strict=True)) if a != b]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--kind", default="mixed", choices=(*scenes.KINDS, "mixed"))
    parser.add_argument("--list", action="store_true", help="print the candidates that changed")
    args = parser.parse_args()
    config = CaptureConfig(**{**CONFIG.__dict__, "kind": args.kind})
    world = World("auto")
    for name, plain in (("plain restoreState (baseline)", True), ("World.restore", False)):
        if plain:
            world.restore = world.bc.restoreState  # shadows the method: the contact caches survive
        changed = total = 0
        start = time.perf_counter()
        for index in range(args.scenes):
            jobs = scene_jobs(world, index, config)
            gripper = Gripper(world, config.trial)
            gripper.snapshot()
            found = flips(gripper, jobs)
            changed, total = changed + len(found), total + len(jobs)
            if args.list and found:
                print(f"  scene {index} ({config.scene_kind(index)}): candidates {found} of {len(jobs)}")
        if plain:
            del world.restore
        seconds = time.perf_counter() - start
        print(
            f"{name}: {changed}/{total} labels change when the order is reversed "
            f"({100 * changed / max(total, 1):.2f}%), {args.scenes} scenes, {seconds:.0f} s"
        )


if __name__ == "__main__":
    main()
