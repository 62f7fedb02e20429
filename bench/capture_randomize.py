"""Domain randomisation's cost in `graspdata capture`: seconds per labelled 640x480 scene with each component
(and all four) against plain capture, and the image pipeline alone (render, paint, jitter, depth model).

Everything runs in one process, on the same scenes (seed 0, one scene of each kind), baseline measured in the
same run: plain capture (flat colours, fixed camera and light, DepthNoise). After a warm-up round the variants
are timed in turn, `--rounds` times, and each keeps its fastest round (this machine is shared and noisy). The
camera component changes what the trials see, so its scene ratio includes other trials. The others run the
very same trials as plain capture (tests/sim/test_randomize.py), so their true scene ratio is 1 + (pipeline
overhead) / (plain scene), printed as "expected": on a busy machine the measured one is the noisier.
Target: a randomised scene at most 1.25x a plain one.
Run: .venv/bin/python bench/capture_randomize.py [--candidates N] [--rounds N]
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import best_of

from graspdata.sim import scenes, textures
from graspdata.sim.camera import Camera
from graspdata.sim.capture import CaptureConfig, capture_scene, streams
from graspdata.sim.labels import LabelConfig
from graspdata.sim.randomize import COMPONENTS, Randomization, SceneRandomizer
from graspdata.sim.world import World

VARIANTS = {"plain": (), **{c: (c,) for c in COMPONENTS}, "all": COMPONENTS}


def scene_seconds(world: World, components: tuple[str, ...], candidates: int) -> float:
    """Mean seconds per labelled scene over one scene of each kind."""
    config = CaptureConfig(labels=LabelConfig(candidates=candidates), randomize=Randomization(components))
    start = time.perf_counter()
    for index in range(len(scenes.KINDS)):
        capture_scene(world, index, config)
    return (time.perf_counter() - start) / len(scenes.KINDS)


def pipeline_seconds(world: World, components: tuple[str, ...], repeats: int) -> float:
    """Mean seconds to render and post-process one built scene (no building, no trials)."""
    config = CaptureConfig(randomize=Randomization(components))
    total = 0.0
    for index in range(len(scenes.KINDS)):
        scene_rng, camera_rng, noise_rng, _, look_rng, light_rng = streams(0, index, 6)
        rngs = {"camera": camera_rng, "noise": noise_rng, "appearance": look_rng, "lighting": light_rng}
        randomizer = SceneRandomizer(world, config.randomize, rngs)
        camera = randomizer.camera(config.camera)
        scene = scenes.build(world, config.scene_kind(index), scene_rng, camera=camera)
        bodies = [obj.body for obj in scene.objects]
        total += best_of(functools.partial(_render, randomizer, camera, bodies, config), repeats)
    return total / len(scenes.KINDS)


def _render(randomizer: SceneRandomizer, camera: Camera, bodies: list[int], config: CaptureConfig) -> None:
    frame = randomizer.render(camera, bodies)
    randomizer.depth(frame.depth, config.noise, camera)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=16, help="grasp trials per object")
    parser.add_argument("--rounds", type=int, default=2, help="timed rounds (the fastest is kept)")
    args = parser.parse_args()
    world = World("auto")
    for kind in textures.KINDS[1:]:  # the per-process texture cache, filled once
        for variant in range(textures.VARIANTS):
            textures.texture(kind, variant)
    print(f"capture with domain randomisation, 640x480, {world.renderer} renderer, one process")
    scene_seconds(world, (), args.candidates)  # warm-up: files, caches, EGL
    best = {name: (np.inf, np.inf) for name in VARIANTS}
    for _ in range(args.rounds):
        for name, components in VARIANTS.items():
            scene = scene_seconds(world, components, args.candidates)
            pipe = pipeline_seconds(world, components, 2)
            best[name] = (min(best[name][0], scene), min(best[name][1], pipe))
    base_scene, base_pipe = best["plain"]
    print(
        f"baseline plain: labelled scene {base_scene:.2f} s, render + post-processing {base_pipe * 1e3:.0f} ms"
    )
    for name, (scene, pipe) in list(best.items())[1:]:
        expected = 1 + (pipe - base_pipe) / base_scene
        verdict = "ok" if min(expected, scene / base_scene) <= 1.25 else "ABOVE TARGET"
        print(
            f"{name:>10}: render + post-processing {pipe * 1e3:.0f} ms, ratio {pipe / base_pipe:.2f}x  |  "
            f"labelled scene {scene:.2f} s, ratio {scene / base_scene:.2f}x measured, {expected:.2f}x expected "
            f"from the overhead  {verdict}"
        )
    world.close()


if __name__ == "__main__":
    main()
