"""`make demo`: from nothing to a report. Capture simulated scenes (domain-randomised for training), convert
them and ../shared/realdata's Cornell and Jacquard samples, train the cascade's three networks and a peer on
simulation (demo-cpu preset), fine-tune each on simulation plus the real training folds (real-cpu preset),
score the rectangle metric on held-out scenes of test objects and on the real test fold (the cascade trained on
simulation only, the fine-tuned one, the peer and the depth heuristic side by side) and the detector's AP per
scene kind on test scenes, run simulated grasping trials of the four scene kinds with the baselines, time the
models, and write the report.

Every step is one graspkit command, printed before it runs, so the demo doubles as a walk-through; the training
runs go two at a time, one thread each on 2 cores (`--lanes`; evaluate.schedule), each into its log under
demo/logs. Outputs go to demo/ (a previous demo there is removed first; a folder holding anything else is
refused): captures, unified files, training runs, the bundles (demo/bundles/cascade, the one cascade for simulated trials and real images;
demo/bundles/ggcnn2, the GG-CNN2 peer; the simulation-only ones as demo/bundles/*-sim), evaluation runs and
demo/report/report.md. Without ../shared/realdata the demo stops after simulation training's bundles and
evaluates on simulation only.
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import signal
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

from evaluate.schedule import Job, JobFailed, Lanes, share
from evaluate.steps import Steps

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
OUTPUTS = {"capture", "data", "runs", "logs", "bundles", "eval", "report"}
REAL = ("real-cornell.h5", "real-jacquard.h5")  # ../shared/realdata converted
HELD = "image-2fold-seed0"  # held-out scenes: fold0 validates (checkpoint choice), fold1 tests
REAL_SPLIT = (
    "image-5fold-seed0"  # the real samples: fold1 tests, the other four fine-tune (nothing validates)
)
REAL_TEST = f"{REAL_SPLIT}/fold1"  # fold0 chose the recipe; all shaped rules: development figures
DEVELOPMENT = (
    "Development figures: these real samples shaped the support model, the segmentation, support_ring and the "
    "depth heuristic (docs/crossval.md); only folds of the full datasets give real-image results."
)
SIM_SEED = 1000  # test scenes' seeds from here: 0-5 tuned the protocol and the labels (docs/sim-eval.md)
# Scenes of test objects take seeds nothing decided on (docs/sim-eval.md, "Seeds and folds"): 1002 and 1004 were
# looked at in choosing freeze_bn, 1012 and 1014 in turning down a shorter plan, so they are 1022 and 1024 now
CAPTURE_SEEDS = {"train": 0, "masks": 1, "held-out": 1022, "detector-val": 1003, "detector-test": 1024}
RANDOMIZE = (
    "--randomize",
    "all",
    "--height-range",
    "0.3",
    "1.2",
)  # the training scenes' domain randomisation


TUNES = (("detector", "steps=100 warmup_steps=10 checkpoint_every=50"),  # a sixth of real-cpu's steps: the demo's time
         ("ynet", "steps=100 checkpoint_every=50"), ("qnet", "steps=150 checkpoint_every=75"),
         ("ggcnn2", "steps=200 checkpoint_every=100"))  # fmt: skip


@dataclass(frozen=True)
class Plan:
    """How much the demo captures, trains and evaluates (`--quick` shrinks it for the end-to-end test)."""

    labelled: int = 120  # labelled scenes of train objects (every network)
    masks_only: int = 160  # occluded and cluttered scenes of train objects, no grasp trials (detector data)
    held_out: int = 40  # labelled scenes of test objects: validation and test
    detector_val: int = 80  # mask-only scenes of test objects: the detector's validation (20 are too few)
    detector_test: int = 80  # mask-only scenes of test objects nothing chose on: the detector's AP by kind
    sim_scenes: int = 20  # simulated trials per scene kind
    expand_sources: int = 4  # source samples that Y-Net's 1-degree rotation expansion takes
    speed_images: int = 4  # images `grasp-eval speed` times
    overrides: tuple[tuple[str, str], ...] = ()  # (network, "key=value ...") set over the preset's
    tunes: tuple[tuple[str, str], ...] = TUNES  # the same over real-cpu's, for the fine-tuning
    peer: str = "ggcnn2"  # GR-ConvNet does not learn its angle in the demo's steps (docs/train.md)
    seed: int = 0
    lanes: int = 2  # training runs at once, the cores shared among them (evaluate.schedule)


TINY = "steps=4 val_every=2 val_limit=2"  # val_limit: fine-tuning validates on its training part, 32 images
SHORT = (("detector", f"{TINY} box_detections_per_img=4"),  # an untrained detector finds dozens
         ("ynet", TINY), ("qnet", TINY), ("ggcnn2", TINY))  # fmt: skip
QUICK = Plan(labelled=8, masks_only=4, held_out=6, detector_val=2, detector_test=4, sim_scenes=2, expand_sources=1,
             speed_images=1, overrides=SHORT, tunes=SHORT)  # fmt: skip


class Demo:
    """Runs the steps in order, each a fresh process (evaluate.steps), with a progress line per stage."""

    def __init__(self, out: Path, plan: Plan):
        self.out, self.plan = out, plan
        self.start = time.perf_counter()
        self.stage = 0
        self.steps = Steps()
        lanes, self.threads = share(plan.lanes)
        self.lanes = Lanes(self.steps, lanes, out / "logs", echo=lambda line: print(line, flush=True))

    def heading(self, text: str) -> None:
        self.stage += 1
        print(f"\n[{self.stage}/{STAGES}] {text}  ({time.perf_counter() - self.start:.0f} s)", flush=True)

    def run(self, module: str, *args: str) -> None:
        """One command in a fresh process, echoed; a failure stops the demo."""
        shown = self.steps.shown(module)
        print(f"$ {shown} {' '.join(args)}", flush=True)
        code = self.steps.run(module, list(args))
        if code != 0:
            raise SystemExit(f"demo: step failed (exit {code}): {shown} {' '.join(args)}")

    def side_by_side(self, jobs: list[Job]) -> None:
        """Jobs in lanes, each echoed with its log; a failure stops the demo."""
        try:
            self.lanes.run(jobs)
        except JobFailed as failed:
            command = f"{self.steps.shown(failed.job.module)} {' '.join(failed.job.args)}"
            raise SystemExit(
                f"demo: step failed (exit {failed.code}): {command}; its output: {failed.log}"
            ) from None

    def path(self, *parts: str) -> str:
        return str(self.out.joinpath(*parts))


STAGES = 8
# The training runs, longest first among those ready ("" is the fine-tuning on simulation plus the real training
# folds). In the fifth whole demo, on one thread of 2 cores beside another run, in seconds: the detector 610 and
# 113, the peer 325 and 261, Y-Net 178 and 84, Q-Net 123 and 128 (docs/train.md)
ORDER = (("detector", "-sim"), ("peer", "-sim"), ("peer", ""), ("ynet", "-sim"), ("qnet", "-sim"), ("qnet", ""),
         ("detector", ""), ("ynet", ""))  # fmt: skip


def planned_steps(plan: Plan) -> dict[str, tuple[int, int]]:
    """Each network's steps: (on simulation, demo-cpu's unless the plan's overrides set them; fine-tuning,
    real-cpu's unless its tunes do)."""
    from train.config import load_preset, parse_sets

    def steps(preset: str, sets: tuple[tuple[str, str], ...]) -> list[int]:
        sections, keys = load_preset(preset), dict(sets)
        return [int(parse_sets(keys.get(n, "").split()).get("steps", sections[n]["steps"])) for n in nets]

    nets = ("detector", "ynet", "qnet", plan.peer)
    pairs = zip(steps("demo-cpu", plan.overrides), steps("real-cpu", plan.tunes), strict=True)
    return dict(zip(nets, pairs, strict=True))


def capture(d: Demo) -> None:
    d.heading("capture simulated scenes (PyBullet; grasp labels from simulated trials)")
    for args in capture_commands(d).values():
        d.run("graspdata", *args)


def capture_commands(d: Demo, randomize: tuple[str, ...] = RANDOMIZE) -> dict[str, tuple[str, ...]]:
    """Each capture's `graspdata` arguments by name, the training scenes randomised by `randomize`
    (bench/randomize_ablation.py swaps it)."""
    p = d.plan
    jobs = (("train", p.labelled, "train", "mixed", randomize),
            ("masks", p.masks_only, "train", "occluded,cluttered", (*randomize, "--candidates", "0")),
            ("held-out", p.held_out, "test", "mixed", ("--jitter",)),
            ("detector-val", p.detector_val, "test", "mixed", ("--jitter", "--candidates", "0")),
            ("detector-test", p.detector_test, "test", "mixed", ("--jitter", "--candidates", "0")))  # fmt: skip
    commands = {}
    for name, scenes, objects, kinds, extra in jobs:
        seed = str(p.seed + CAPTURE_SEEDS[name])
        commands[name] = ("capture", "--kind", kinds, "--scenes", str(scenes), "--seed", seed, "--objects", objects,
                          "-o", d.path("capture", name), "--quiet", *extra)  # fmt: skip
    return commands


def convert(d: Demo) -> None:
    d.heading("convert to the unified format, split the held-out scenes, expand, validate")
    d.side_by_side(conversion_jobs(d))


def conversion_jobs(d: Demo) -> list[Job]:
    """The conversions and the steps on their files, in lanes: one conversion, split or validation alone leaves a
    core idle (the stage used 0.54-0.78 of the two cores when run one step at a time). The Y-Net expansion and its
    validation, the longest chain, come first."""

    def sim(name: str) -> Job:  # central-third labels
        args = ("convert", "sim", d.path("capture", name), "-o", d.path("data", f"{name}.h5"), "--quality-mode",
                "center-third", "--quiet")  # fmt: skip
        return Job(f"convert-{name}", "graspdata", args)

    def validate(name: str, after: str) -> Job:
        return Job(
            f"validate-{name}", "graspdata", ("validate", d.path("data", f"{name}.h5"), "--quiet"), (after,)
        )

    expand = ("expand", d.path("data", "train.h5"), "--scheme", "ynet-1deg", "--positive-only", "--lazy", "--limit",
              str(d.plan.expand_sources), "-o", d.path("data", "train-ynet-1deg.h5"), "--quiet")  # fmt: skip
    split = ("split", d.path("data", "held-out.h5"), "--kind", "image", "--folds", "2", "--seed", "0")
    jobs = [sim("train"), Job("expand", "graspdata", expand, ("convert-train",)), validate("train-ynet-1deg", "expand"),
            *(sim(name) for name in ("masks", "held-out", "detector-val", "detector-test")),
            Job("split-held-out", "graspdata", split, ("convert-held-out",)), validate("train", "convert-train"),
            validate("held-out", "split-held-out")]  # fmt: skip
    return jobs + (real_conversion_jobs(d) if REALDATA.is_dir() else [])


def real_conversion_jobs(d: Demo) -> list[Job]:
    """../shared/realdata's Cornell and Jacquard samples converted, each split into five image-wise folds."""
    plate = str(REALDATA / "cornell" / "backgrounds" / "pcdb0002r.png")
    ids = str(Path(__file__).resolve().parents[1] / "datasets" / "cornell-dev-z.txt")
    cornell = ("convert", "cornell", str(REALDATA / "cornell"), "-o", d.path("data", REAL[0]), "--background", plate,
               "--z-txt", ids, "--quality-mode", "center-third", "--quiet")  # fmt: skip
    jacquard = ("convert", "jacquard", str(REALDATA / "jacquard"), "-o", d.path("data", REAL[1]), "--size", "480",
                "480", "--quality-mode", "center-third", "--quiet")  # fmt: skip
    jobs = []
    for name, args in zip(REAL, (cornell, jacquard), strict=True):
        stem = name.removesuffix(".h5")
        jobs.append(Job(f"convert-{stem}", "graspdata", args))
        split = ("split", d.path("data", name), "--kind", "image", "--folds", "5", "--seed", "0")
        jobs.append(Job(f"split-{stem}", "graspdata", split, after=(f"convert-{stem}",)))
    return jobs


def real_files(d: Demo) -> list[str]:
    """The converted real samples (none without ../shared/realdata)."""
    return [d.path("data", f) for f in REAL if (d.out / "data" / f).exists()]


def train(d: Demo) -> None:
    """Every network on simulation (demo-cpu), then each from its simulation run on simulation plus the real
    training folds (real-cpu; real fold1 tests), in lanes; the fine-tuned networks of train.initial.KEEPS_BN keep
    their simulation runs' BatchNorm statistics (the detector; GG-CNN2, the peer, has no BatchNorm)."""
    real = real_files(d)
    tuned = " and fine-tune each on simulation + the real training folds (real-cpu; real fold1 held out)"
    d.heading(f"train the detector, Y-Net, Q-Net and the peer on simulation (demo-cpu, validated on held-out "
              f"scenes){tuned if real else ''}, {d.lanes.lanes} at a time")  # fmt: skip
    d.side_by_side(training_jobs(d, real))
    bundle(d, "-sim")
    if real:
        bundle(d, "")
    else:
        for name in ("cascade", d.plan.peer):
            shutil.copytree(d.out / "bundles" / f"{name}-sim", d.out / "bundles" / name)


def training_jobs(d: Demo, real: list[str]) -> list[Job]:
    """The runs in ORDER, each fine-tuning after its simulation run (none without real files)."""
    jobs = []
    for net, suffix in ORDER:
        net = d.plan.peer if net == "peer" else net
        if suffix == "-sim":
            jobs.append(Job(net + suffix, "train", simulation_run(d, net)))
        elif real:
            jobs.append(Job(net, "train", finetuning_run(d, net, real), after=(f"{net}-sim",)))
    return jobs


def simulation_data(d: Demo, net: str) -> list[str]:
    return [d.path("data", "train.h5")] + ([d.path("data", "masks.h5")] if net == "detector" else [])


def simulation_run(d: Demo, net: str) -> tuple[str, ...]:
    """`net` on simulation (demo-cpu), validated on held-out scenes (the detector on its own 80)."""
    held = [f"val_data=[{d.path('data', 'held-out.h5')}]", f"val_split={HELD}/fold0"]
    val = [f"val_data=[{d.path('data', 'detector-val.h5')}]"] if net == "detector" else held
    extra = dict(d.plan.overrides).get(net, "").split()
    return (net, "--preset", "demo-cpu", "--data", *simulation_data(d, net),
            "--out", d.path("runs", f"{net}-sim"), "--set", *val, f"threads={d.threads}", *extra)  # fmt: skip


def finetuning_run(d: Demo, net: str, real: list[str]) -> tuple[str, ...]:
    """`net` from its simulation run on simulation plus the real training folds (real-cpu; nothing validates)."""
    from train.initial import KEEPS_BN

    keys = [f"init={d.path('runs', net + '-sim')}", f"extra_data=[{','.join(simulation_data(d, net))}]",
            "extra_share=0.5", "val_fold=false", "keep_best=false", f"threads={d.threads}"]  # fmt: skip
    if net in KEEPS_BN:
        keys.append("freeze_bn=true")
    return (net, "--preset", "real-cpu", "--data", *real, "--split", REAL_TEST, "--out", d.path("runs", net),
            "--set", *keys, *dict(d.plan.tunes).get(net, "").split())  # fmt: skip


def bundle(d: Demo, suffix: str) -> None:
    """The cascade and the peer runs with `suffix` as bundles of the same name."""
    d.run("train", "bundle", *(x for n in ("detector", "ynet", "qnet") for x in (f"--{n}", d.path("runs", n + suffix))),
          "-o", d.path("bundles", "cascade" + suffix))  # fmt: skip
    peer = d.plan.peer + suffix
    d.run("train", "bundle", "--generative", d.path("runs", peer), "-o", d.path("bundles", peer))


def evaluate(d: Demo) -> None:
    cascade, peer = d.path("bundles", "cascade"), d.path("bundles", d.plan.peer)
    d.heading("rectangle metric: ablations, peer and baselines on held-out fold1; the simulation-trained Y-Net, "
              "Q-Net and peer by their own validation metric there (the detector validated on its own scenes: its "
              "test figure is its AP by scene kind)")  # fmt: skip
    d.run("evaluate", "ablate", "--model", cascade, "--peer", peer, "--data", d.path("data", "held-out.h5"),
          "--split", f"{HELD}/fold1", "-o", d.path("eval", "ablate"), "--quiet")  # fmt: skip
    # fold0 chose these networks' checkpoints: fold1 gives each its test figure
    for bundle, nets in (("cascade", "ynet,qnet"), (d.plan.peer, d.plan.peer)):
        d.run("train", "score", "--model", d.path("bundles", f"{bundle}-sim"), "--net", nets, "--data",
              d.path("data", "held-out.h5"), "--split", f"{HELD}/fold1", "-o", d.path("eval", f"score-{bundle}-sim.json"))  # fmt: skip
    real = real_files(d)
    for suffix in ("-sim", "") if real else ("",):  # scenes nothing chose on, 20 of each kind
        d.run("evaluate", "detector-ap", "--model", d.path("bundles", "cascade" + suffix), "--data",
              d.path("data", "detector-test.h5"), "-o", d.path("eval", f"detector-ap{suffix}.json"))  # fmt: skip
    if real:
        d.heading(
            "rectangle metric on the real test fold: the cascade trained on simulation only, fine-tuned, the peer"
        )
        sims = [f"--compare=cascade trained on simulation only={d.path('bundles', 'cascade-sim')}",
                f"--compare={d.plan.peer} trained on simulation only={d.path('bundles', d.plan.peer + '-sim')}"]  # fmt: skip
        variants = ("cascade", "oracle detector", "likeliest detection kept")
        d.run("evaluate", "ablate", "--model", cascade, "--peer", peer, "--data", *real, "--split", REAL_TEST,
              "--variants", *variants, *sims, "--note", DEVELOPMENT, "-o", d.path("eval", "ablate-real"), "--quiet")  # fmt: skip
    d.heading(
        "simulated grasping trials of test objects, placed by the calibrated camera (the cascade by the true one too)"
    )
    seed = str(SIM_SEED + d.plan.seed)
    d.run("evaluate", "calibrate", "--noise", "0.5", "--seed", seed, "-o", d.path("eval", "calibration.json"))
    d.run("evaluate", "sim", "--model", cascade, "--peer", peer, "--kind", "all", "--scenes", str(d.plan.sim_scenes),
          "--seed", seed, "--calibration", d.path("eval", "calibration.json"), "--true-camera", "cascade", "-o",
          d.path("eval", "sim"))  # fmt: skip
    d.heading("speed per stage, against the peer and the sampling baseline")
    d.run(
        "evaluate",
        "speed",
        "--model",
        cascade,
        "--peer",
        peer,
        "--images",
        str(d.plan.speed_images),
        "--warmup",
        str(d.plan.speed_images),  # one untimed call per image: a first call on new shapes is slower
        "--repeats",
        "3",
        "-o",
        d.path("eval", "speed.json"),
    )


def report(d: Demo) -> None:
    d.heading("write the report")
    nets = ("detector", "ynet", "qnet", d.plan.peer)
    runs = [d.path("runs", n + s) for s in ("-sim", "") for n in nets if (d.out / "runs" / (n + s)).is_dir()]
    runs += [
        d.path("eval", n)
        for n in (
            "ablate",
            "ablate-real",
            "detector-ap-sim.json",
            "detector-ap.json",
            "sim",
            "speed.json",
            "score-cascade-sim.json",
            f"score-{d.plan.peer}-sim.json",
        )
        if (d.out / "eval" / n).exists()
    ]
    d.run("evaluate", "report", *runs, "-o", d.path("report"))
    from evaluate.report import headline

    print("\n" + headline([Path(r) for r in runs]))
    print(f"\ndemo finished in {time.perf_counter() - d.start:.0f} s")
    print(f"  report        {d.path('report', 'report.md')}")
    print(f"  bundles       {d.path('bundles', 'cascade')}, {d.path('bundles', d.plan.peer)} (and *-sim)")


class Terminated(BaseException):
    """SIGTERM reached the demo (`kill`, a job scheduler's stop): its steps are ended at once. A BaseException,
    as KeyboardInterrupt is, so that no `except Exception` swallows it."""


def _terminated(signum: int, frame: object) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second SIGTERM must not cut the stopping short
    raise Terminated


@contextlib.contextmanager
def sigterm_stops() -> Iterator[None]:
    """Within the block SIGTERM raises Terminated, so the running steps are ended (Steps.run, Lanes.run); the
    previous handler afterwards."""
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)


def clear(out: Path) -> None:
    """Remove a previous demo's outputs; refuse a folder holding anything else (it is not the demo's)."""
    if out.is_dir():
        foreign = sorted(p.name for p in out.iterdir() if p.name not in OUTPUTS)
        if foreign:
            raise SystemExit(f"demo: {out} holds other files ({', '.join(foreign[:3])}); choose another -o")
        shutil.rmtree(out)
    elif out.exists():
        raise SystemExit(f"demo: {out} is not a folder; choose another -o")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m evaluate.demo", description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=Path("demo"), help="demo folder (default demo/)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="a shrunken demo (minutes: the end-to-end test)")
    parser.add_argument("--lanes", type=int, default=Plan.lanes,
                        help=f"training runs at once, sharing the cores (default {Plan.lanes}; 1: one after another)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.lanes < 1:
        parser.error(f"--lanes: at least 1, not {args.lanes}")
    plan = replace(QUICK if args.quick else Plan(), seed=args.seed, lanes=args.lanes)
    clear(args.output)
    demo = Demo(args.output, plan)
    try:
        with sigterm_stops():  # before it (clear), SIGTERM ends the demo outright
            for step in (capture, convert, train, evaluate, report):
                step(demo)
    except KeyboardInterrupt:
        print("demo: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("demo: terminated; any running step was ended", file=sys.stderr)
        return 143
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
