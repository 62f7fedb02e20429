"""`grasp-eval sim [--model BUNDLE] --kind K --scenes N --seed S -o RUN_DIR [--peer BUNDLE ...] [--methods ...]
[--workers W] [--calibration CALIB.json] [--json]`: predicted grasps executed in PyBullet (docs/sim-eval.md)."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from evaluate.cliargs import add_proposal_options
from evaluate.models import warn_training
from evaluate.sim import paired
from evaluate.sim.methods import BASELINES, METHODS, MODEL_METHODS, check_bundle, peer_names
from evaluate.sim.report import markdown, scene_notes, seed_note, summarise, table_csv
from evaluate.sim.runner import Job, Settings, calibration_error, claim, run
from evaluate.sim.scene import SceneConfig
from evaluate.sim.trials import Placements
from graspdata.atomic import write_text
from graspdata.errors import GraspDataError
from graspdata.sim.scenes import KINDS
from graspdata.sim.world import RENDERERS, resolve_renderer
from train.bundle import Bundle


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="execute predicted grasps in PyBullet scenes (Table III, clutter removal)")
    p.add_argument(
        "--model", type=Path, help=f"cascade bundle (needed by the {', '.join(MODEL_METHODS)} methods)"
    )
    p.add_argument("--peer", type=Path, action="append", default=[], metavar="BUNDLE", help="a peer's bundle")
    p.add_argument("--kind", default="all", help=f"{', '.join(KINDS)} or all (default)")
    p.add_argument("--scenes", type=int, required=True, help="scenes per kind (clutter: rounds)")
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="scene i of kind K draws from (seed, K, i); 0, 5 and 7 tuned the protocol, so their figures are "
        "selection figures (default 0)",
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="run directory (re-run it to resume)")
    p.add_argument(
        "--methods",
        help=f"comma-separated, of {', '.join(METHODS)} (default: all that apply); peers always run",
    )
    p.add_argument("--objects-per-round", type=int, default=5, help="objects of a clutter round (default 5)")
    p.add_argument(
        "--calibration", type=Path, help="CALIB.json: place grasps by the calibrated camera, as a robot would"
    )
    p.add_argument(
        "--true-camera",
        metavar="METHODS",
        help="with --calibration: the methods (comma-separated, peers by name) whose grasps are also placed by "
        "the true camera, beside (default all; none)",
    )
    p.add_argument("--score-threshold", type=float, default=0.5, help="the cascade drops detections below")
    add_proposal_options(p)
    p.add_argument("--workers", type=int, help="scene processes (default: all cores)")
    p.add_argument("--device", default="cpu", help="torch device of the networks (default cpu)")
    p.add_argument("--renderer", choices=RENDERERS, default="auto", help="EGL plugin or tiny renderer")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run_command)


def _kinds(text: str) -> list[str]:
    if text == "all":
        return list(KINDS)
    if text not in KINDS:
        raise GraspDataError(f"unknown scene kind {text!r} (one of {', '.join(KINDS)}, all)")
    return [text]


def _methods(text: str | None, model: Path | None) -> tuple[str, ...]:
    if text is None:
        return tuple(m for m in METHODS if model is not None or m in BASELINES)
    names = [m.strip() for m in text.split(",") if m.strip()]
    unknown = [m for m in names if m not in METHODS]
    if unknown or not names:
        raise GraspDataError(f"unknown method {', '.join(unknown) or '(none)'} (of {', '.join(METHODS)})")
    if model is None and any(m in MODEL_METHODS for m in names):
        raise GraspDataError(f"the {', '.join(MODEL_METHODS)} methods need --model BUNDLE")
    return tuple(m for m in METHODS if m in names)


def _true_camera(text: str | None, names: list[str], calibrated: bool) -> tuple[str, ...] | None:
    """The methods also placed by the true camera (None: all), in the run's order, from --true-camera's text."""
    if text is None:
        return None
    if not calibrated:
        raise GraspDataError(
            "--true-camera needs --calibration (without one every grasp uses the true camera)"
        )
    if text == "all":
        return None
    chosen = set() if text == "none" else {m.strip() for m in text.split(",") if m.strip()}
    if not chosen and text != "none":
        raise GraspDataError("--true-camera names no method (give methods, all or none)")
    unknown = sorted(chosen - set(names))
    if unknown:
        raise GraspDataError(
            f"--true-camera: {', '.join(unknown)} is not a method of this run (of {', '.join(names)})"
        )
    return tuple(m for m in names if m in chosen)  # the run's order: one run however the list is written


def _check(args: argparse.Namespace) -> None:
    for flag, value in (("--scenes", args.scenes), ("--objects-per-round", args.objects_per_round)):
        if value < 1:
            raise GraspDataError(f"{flag} must be at least 1")
    if args.workers is not None and args.workers < 1:
        raise GraspDataError("--workers must be at least 1")


def run_command(args: argparse.Namespace) -> int:
    _check(args)
    kinds, methods = _kinds(args.kind), _methods(args.methods, args.model)
    if args.model is not None:
        warn_training(check_bundle(args.model, "cascade", "--model"))
    peers = peer_names(args.peer)
    for path in args.peer:
        warn_training(Bundle(path))  # here, once: each worker loads the bundles again
    names = [m for m in methods if m in MODEL_METHODS] + peers + [m for m in methods if m in BASELINES]
    true_camera = _true_camera(args.true_camera, names, args.calibration is not None)
    error = calibration_error(args.calibration) if args.calibration else None
    settings = Settings(
        seed=args.seed,
        methods=methods,
        model=None if args.model is None or not set(methods) & set(MODEL_METHODS) else str(args.model),
        peers=tuple(str(p) for p in args.peer),
        calibration=None if args.calibration is None else str(args.calibration),
        true_camera=true_camera,
        device=args.device,
        score_threshold=args.score_threshold,
        proposals=args.proposals,
        second_look=args.second_look,
        renderer=resolve_renderer(args.renderer),
        scene=SceneConfig(objects_per_round=args.objects_per_round),
    )
    record = settings.record()
    claim(args.output, record)
    wanted = [(kind, i) for kind in kinds for i in range(args.scenes)]
    job = Job(settings, None if error is None else error.tolist())
    trials, scenes = run(args.output, job, wanted, args.workers or os.cpu_count() or 1, not args.quiet)
    cameras = Placements(error, true_camera).names()
    summary = summarise(trials, scenes, kinds, names, cameras)
    pairs = paired.compare(trials, kinds, names, cameras[0])
    notes = scene_notes(scenes, kinds)
    title = f"Simulated grasping trials: seed {args.seed}{seed_note(args.seed)}, {args.scenes} scenes per kind, test objects"
    title += ", grasps placed by the calibrated camera" if error is not None else ""
    write_text(
        args.output / "summary.json",
        json.dumps({"results": summary, "paired": pairs, "scenes": notes, "run": record}, indent=1) + "\n",
    )
    section = paired.markdown(pairs)
    table = markdown(summary, notes, title) + ("\n" + "\n".join(section) + "\n" if section else "")
    write_text(args.output / "table.md", table)
    write_text(args.output / "table.csv", table_csv(summary))
    print(json.dumps(summary, indent=2) if args.json else table, end="" if not args.json else "\n")
    return 0
