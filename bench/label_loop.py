"""The model-assisted labelling loop, measured in one scripted Chromium session (docs/annotate.md).

    python bench/label_loop.py --data data/jacquard-dev.h5 --model BUNDLE [--finetune-steps 30]
        [--preset demo-cpu|real-cpu] [--order scratch-first|assisted-first] [--holdout object-4fold-seed0/fold0]
        [--out DIR]

Every sample of a copy of DATA, its labels removed, is brought to reviewed with one correct positive (the
rectangle metric against DATA's labels) twice in the same browser, in the order --order says: from scratch (a
drag from finger to finger at a ground-truth rectangle, its jaw typed when the drawn one is not correct, then R),
and with the model's proposals (G on the first correct proposal, after H to reach it; drawn as from scratch
when none is correct; then R). Every key, click, drag and typed field counts as one action. Both sessions are
timed from the annotator's start; the assisted one starts the proposer then, on a cold cache (no
FILE.h5.proposals.jsonl), so its seconds include the model's loading and every wait for a proposal (printed
apart too). With --finetune-steps the loop goes on: the samples of the --holdout part (an object-wise fold:
objects the fine-tuning never sees) are unmarked, `graspdata split --reviewed` makes the rest the training
part, the three networks are fine-tuned from the bundle (--preset, `init`, that many steps each), and
the bundle, the fine-tuned cascade and the bundle with one fine-tuned network each are scored by grasp-eval
on the held-out objects against DATA's own labels.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from annotate.app import Annotator  # noqa: E402
from annotate.model import SampleState, Snapshot  # noqa: E402
from annotate.proposer import ProposalService, cache_path  # noqa: E402
from annotate.session import Session  # noqa: E402
from annotate.store import Store  # noqa: E402
from evaluate.predictions import read_predictions  # noqa: E402
from evaluate.rectmetric import Truth, correct, read_truth  # noqa: E402
from graspdata.format import GraspFile  # noqa: E402
from tests.annotate.conftest import CHROMIUM_ARGS  # noqa: E402
from tests.annotate.test_browser import drag, open_view  # noqa: E402

HOLDOUT = "object-4fold-seed0/fold0"  # objects the fine-tuning never sees


def unlabelled_copy(src: Path, dst: Path) -> Path:
    """DATA without any rectangle or review mark (what a user starts from)."""
    shutil.copy(src, dst)
    store = Store(dst)
    store.save(Snapshot(0, {i: SampleState() for i in range(len(store))}, ()))
    store.close()
    return dst


class Counter:
    """Actions of one scripted session: drags (finger to finger) and the rest (keys, clicks, typed fields)."""

    def __init__(self) -> None:
        self.drags = self.others = 0

    def __call__(self, n: int = 1, drag: bool = False) -> None:
        if drag:
            self.drags += n
        else:
            self.others += n

    @property
    def actions(self) -> int:
        return self.drags + self.others


def is_correct(truth: Truth, i: int, params) -> bool:
    return bool(correct(np.array([i]), np.asarray(params, np.float64).reshape(1, 5), truth)[0])


def draw_by_hand(page, view, app, truth: Truth, i: int, count: Counter) -> None:
    """Drag from finger to finger of the sample's first positive; type its jaw when the drawn one misses."""
    model = app.session.model
    cx, cy, theta, opening, jaw = (float(v) for v in truth.params[truth.start[i]])
    along = np.array([math.cos(theta), -math.sin(theta)]) * opening / 2
    n = len(model.state(i).grasps)
    drag(page, view, tuple(np.array([cx, cy]) - along), tuple(np.array([cx, cy]) + along))
    count(drag=True)
    assert app.wait_for(lambda: len(model.state(i).grasps) == n + 1, 15), f"sample {i}: the drag drew nothing"
    if not is_correct(truth, i, model.state(i).grasps[-1].params):
        page.get_by_role("textbox", name="jaw (px)").fill(f"{jaw:.1f}")
        count(2)  # into the field, type
        assert app.wait_for(lambda: abs(model.state(i).grasps[-1].jaw - round(jaw, 1)) < 0.06, 15)
        page.mouse.click(5, 5)  # focus off the field, for the hotkeys
        count()


def accept_proposal(page, app, service: ProposalService, truth: Truth, i: int, count: Counter) -> bool:
    """H to the first correct proposal, then G; False when none is correct."""
    found = service.get(i)
    ranks = [p.rank for p in found.grasps if is_correct(truth, i, p.params)] if found else []
    if not ranks:
        return False
    model = app.session.model
    view = next(iter(app.views.values()))
    assert app.wait_for(lambda: view.proposals.current is not None, 15), f"sample {i}: no proposal shown"
    for _ in range(ranks[0] - 1):
        before = view.proposals.current
        page.keyboard.press("h")
        count()
        assert app.wait_for(lambda b=before: view.proposals.current != b, 15)
    n = len(model.state(i).grasps)
    page.keyboard.press("g")
    count()
    assert app.wait_for(lambda: len(model.state(i).grasps) == n + 1, 15), f"sample {i}: G made no label"
    return True


@dataclass
class Result:
    """One session: its actions, seconds from the annotator's start, samples helped, seconds spent waiting."""

    count: Counter
    seconds: float
    helped: int = 0
    waited: float = 0.0


def session(
    browser, path: Path, truth: Truth, model: Path | None, top: int
) -> tuple[Result, ProposalService | None]:
    """Bring every sample to reviewed, timed from the annotator's start (with `model`: the proposer's too)."""
    start = time.perf_counter()
    service = (
        ProposalService(model, path, Store(path).ids, top) if model else None
    )  # cold cache: computes all
    app = Annotator(Session(path), port=0, autosave=None, proposer=service)
    result = Result(Counter(), 0.0)
    try:
        page, view = open_view(app, browser)
        page.locator(".mantine-Notification-closeButton").first.click()  # the software-WebGL notice
        page.mouse.click(5, 5)
        labels = app.session.model
        for i in range(len(labels)):
            assert app.wait_for(lambda i=i: view.index == i, 15)
            if service is not None:
                waiting = time.perf_counter()
                assert app.wait_for(lambda i=i: service.get(i) is not None, 600), f"sample {i}: no proposals"
                result.waited += time.perf_counter() - waiting
            if service is not None and accept_proposal(page, app, service, truth, i, result.count):
                result.helped += 1
            else:
                draw_by_hand(page, view, app, truth, i, result.count)
            page.keyboard.press("r")
            result.count()
            assert app.wait_for(lambda i=i: labels.state(i).reviewed, 15)
        page.keyboard.press("Control+Enter")
        result.count()
        assert app.session.wait_saved(1, 60)
        result.seconds = time.perf_counter() - start
        page.close()
    finally:
        app.close(save=False)
    return result, service


def check(path: Path, truth: Truth) -> None:
    """Every sample reviewed, with at least one correct positive."""
    with GraspFile(path) as f:
        reviewed = f.h5["annotations/reviewed"][:]
        for i in range(len(f)):
            g = f.grasps(i)
            ok = g.params[g.positive]
            assert reviewed[i] and correct(np.full(len(ok), i), ok, truth).any(), f"{path}: sample {i}"


def run(argv: list[str]) -> Path:
    print("$", " ".join(argv), flush=True)
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
    return Path(argv[argv.index("-o") + 1]) if "-o" in argv else Path()


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95% Wilson interval of a proportion k / n."""
    if n == 0:
        return 0.0, 1.0
    p, d = k / n, 1 + z * z / n
    centre, half = (p + z * z / (2 * n)) / d, z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, centre - half), min(1.0, centre + half)


def accuracy(model: Path, data: Path, out: Path, part: str) -> str:
    """Top-1 rectangle accuracy of grasp-eval predict on `part` (k/n, percent, 95% interval)."""
    pred = out / f"{model.name}.h5"
    run([sys.executable, "-m", "evaluate", "predict", "--model", str(model), "--data", str(data), "--split", part,
         "--quiet", "-o", str(pred)])  # fmt: skip
    found = read_predictions(pred)
    ids, rows = found.sample_id, [found.grasps(k)[0][:1] for k in range(len(found))]
    with GraspFile(data) as f:
        truth, index = read_truth(f), [f.index_of(sid) for sid in ids]
    hits = sum(bool(len(r)) and is_correct(truth, i, r[0]) for i, r in zip(index, rows, strict=True))
    low, high = wilson(hits, len(ids))
    return f"{hits}/{len(ids)} ({100 * hits / max(len(ids), 1):.1f}%, 95% interval {100 * low:.0f}-{100 * high:.0f}%)"


def swapped(base: Path, donor: Path, nets: tuple[str, ...], out: Path) -> Path:
    """Bundle `base` with the networks `nets` (weights and index entries) of bundle `donor`."""
    shutil.copytree(base, out, dirs_exist_ok=True)
    index = json.loads((out / "bundle.json").read_text())
    given = json.loads((donor / "bundle.json").read_text())["networks"]
    for net in nets:
        index["networks"][net] = given[net]
        shutil.copy(donor / given[net]["weights"], out / given[net]["weights"])
    (out / "bundle.json").write_text(json.dumps(index, indent=1))
    return out


def finetune(
    labelled: Path,
    truth_file: Path,
    bundle: Path,
    steps: int,
    holdout: str,
    out: Path,
    preset: str = "demo-cpu",
    sets: tuple[str, ...] = (),
) -> None:
    """Fine-tune from the bundle on the reviewed samples outside `holdout`; score on the held-out objects."""
    split, part = holdout.split("/")
    with GraspFile(labelled) as f:
        held = f.splits()[split][part]
    with h5py.File(labelled, "r+") as h5:  # as if only the other objects' samples were reviewed
        reviewed = h5["annotations/reviewed"][:]
        reviewed[held] = False
        h5["annotations/reviewed"][:] = reviewed
    run([sys.executable, "-m", "graspdata", "split", str(labelled), "--reviewed"])
    short = [f"steps={steps}", f"val_every={steps}", f"checkpoint_every={steps}", "val_limit=200", "workers=0",
             "threads=1", f"init={bundle}", *sets]  # fmt: skip
    runs = {}
    for net in ("detector", "ynet", "qnet"):
        runs[net] = out / "runs" / net
        run([sys.executable, "-m", "train", net, "--preset", preset, "--data", str(labelled), "--split",
             "reviewed", "--out", str(runs[net]), "--set", *short])  # fmt: skip
    tuned = run([sys.executable, "-m", "train", "bundle", *(f"--{n}={r}" for n, r in runs.items()),
                 "-o", str(out / "finetuned")])  # fmt: skip
    variants = {f"bundle {bundle.name}": bundle, "fine-tuned (all three)": tuned}
    for net in ("detector", "ynet", "qnet"):  # which fine-tuned network changes the result
        variants[f"bundle, fine-tuned {net} only"] = swapped(
            bundle, tuned, (net,), out / f"bundle-tuned-{net}"
        )
    print(f"\nrectangle accuracy (top-1) on {holdout} of {truth_file.name} ({len(held)} samples of objects "
          f"not trained on), against its own labels:")  # fmt: skip
    for name, path in variants.items():
        print(f"  {name:<36} {accuracy(path, truth_file, out, holdout)}")


def main(args: argparse.Namespace) -> None:
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    with GraspFile(args.data) as f:
        truth, n = read_truth(f), len(f)
    scratch = unlabelled_copy(args.data, out / "scratch.h5")
    assisted = unlabelled_copy(args.data, out / "assisted.h5")
    cache_path(assisted).unlink(missing_ok=True)  # a cold cache: the session pays for every proposal
    plan = {"from scratch": (scratch, None), "with proposals": (assisted, args.model)}
    order = list(plan) if args.order == "scratch-first" else list(plan)[::-1]
    results: dict[str, Result] = {}
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=shutil.which("chromium"), args=CHROMIUM_ARGS)
        model_id = ""
        for name in order:
            path, model = plan[name]
            results[name], service = session(browser, path, truth, model, args.top)
            model_id = service.model if service is not None else model_id
        browser.close()
    for path in (scratch, assisted):
        check(path, truth)
    a, m = results["from scratch"], results["with proposals"]
    print(f"{n} samples of {args.data.name}, model {args.model} ({model_id[:12]}); order: {', '.join(order)}")
    for name, r in results.items():
        print(f"{name + ':':<16} {r.count.actions:4d} actions ({r.count.drags} drags, {r.count.others} keys and "
              f"clicks)  {r.seconds:6.1f} s from the annotator's start")  # fmt: skip
    print(
        f"with proposals: {m.waited:.1f} s of it waiting for proposals (cold cache, proposer started with it)"
    )
    print(f"{m.helped} of {n} samples took a proposal")
    print(f"ratio (with / from scratch): actions {m.count.actions / a.count.actions:.2f}, "
          f"drags {m.count.drags / a.count.drags:.2f}, seconds {m.seconds / a.seconds:.2f}")  # fmt: skip
    print(subprocess.run([sys.executable, "-m", "graspdata", "info", str(assisted)], capture_output=True,
                         text=True).stdout.splitlines()[-1])  # fmt: skip
    if args.finetune_steps:
        truth_file = shutil.copy(args.data, out / "truth.h5")
        finetune(assisted, Path(truth_file), args.model, args.finetune_steps, args.holdout, out, args.preset,
                 tuple(args.set))  # fmt: skip


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT / "data" / "jacquard-dev.h5", help="labelled file")
    parser.add_argument("--model", type=Path, required=True, help="bundle proposing grasps")
    parser.add_argument("--top", type=int, default=5, help="proposals per sample")
    parser.add_argument(
        "--finetune-steps", type=int, default=0, help="fine-tune each network this many steps (0: no)"
    )
    parser.add_argument("--preset", default="demo-cpu", help="the fine-tuning's preset (default demo-cpu)")
    parser.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE",
                        help="keys for every fine-tuning run, e.g. extra_data=[sim.h5] extra_share=0.5")  # fmt: skip
    parser.add_argument("--order", choices=("scratch-first", "assisted-first"), default="scratch-first",
                        help="which session runs first (the second finds Chromium warm)")  # fmt: skip
    parser.add_argument(
        "--holdout", default=HOLDOUT, help=f"split/part of unseen objects (default {HOLDOUT})"
    )
    parser.add_argument("--out", type=Path, default=Path("/tmp/label-loop"), help="working folder")
    return parser.parse_args(argv)


if __name__ == "__main__":
    main(parse())
