"""The model-assisted labelling loop, measured in one scripted Chromium session (docs/annotate.md).

    python bench/label_loop.py --data data/jacquard-dev.h5 --model BUNDLE [--finetune-steps 30] [--out DIR]

Every sample of a copy of DATA, its labels removed, is brought to reviewed with one correct positive (the
rectangle metric against DATA's labels) twice in the same browser: from scratch (a drag from finger to finger
at a ground-truth rectangle, its jaw typed when the drawn one is not correct, then R), and with the model's
proposals (G on the first correct proposal, after H to reach it; drawn as from scratch when none is correct;
then R). Every key, click, drag and typed field counts as one action. The model computes its proposals in the
background before the timed session starts (the time it takes is printed apart). With --finetune-steps the
loop goes on: the three networks fine-tuned from the bundle (demo-cpu preset, `init`, that many steps each) on
two thirds of the assisted labels, and the bundle and the fine-tuned cascade scored by grasp-eval on the other
third, against DATA's own labels.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from annotate.app import Annotator  # noqa: E402
from annotate.model import SampleState, Snapshot  # noqa: E402
from annotate.proposer import ProposalService  # noqa: E402
from annotate.session import Session  # noqa: E402
from annotate.store import Store  # noqa: E402
from evaluate.rectmetric import Truth, correct, read_truth  # noqa: E402
from graspdata.format import GraspFile  # noqa: E402
from tests.annotate.conftest import CHROMIUM_ARGS  # noqa: E402
from tests.annotate.test_browser import drag, open_view  # noqa: E402

SPLIT = "finetune"  # two thirds train (val carved from it), one third test, image-wise, seed 0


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


def session(browser, path: Path, truth: Truth, service: ProposalService | None) -> tuple[Counter, float, int]:
    """(actions, seconds, samples helped by a proposal) to bring every sample to reviewed."""
    app = Annotator(Session(path), port=0, autosave=None, proposer=service)
    try:
        page, view = open_view(app, browser)
        page.locator(".mantine-Notification-closeButton").first.click()  # the software-WebGL notice
        page.mouse.click(5, 5)
        count, helped = Counter(), 0
        model = app.session.model
        start = time.perf_counter()
        for i in range(len(model)):
            assert app.wait_for(lambda i=i: view.index == i, 15)
            if service is not None and accept_proposal(page, app, service, truth, i, count):
                helped += 1
            else:
                draw_by_hand(page, view, app, truth, i, count)
            page.keyboard.press("r")
            count()
            assert app.wait_for(lambda i=i: model.state(i).reviewed, 15)
        page.keyboard.press("Control+Enter")
        count()
        assert app.session.wait_saved(1, 60)
        seconds = time.perf_counter() - start
        page.close()
    finally:
        app.close(save=False)
    return count, seconds, helped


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


def accuracy(model: Path, data: Path, out: Path) -> str:
    """grasp-eval predict and score (top-1) on the test part of SPLIT."""
    grasp_eval = [sys.executable, "-m", "evaluate"]
    pred = out / f"{model.name}.h5"
    run([*grasp_eval, "predict", "--model", str(model), "--data", str(data), "--split", f"{SPLIT}/test",
         "--quiet", "-o", str(pred)])  # fmt: skip
    score = subprocess.run([*grasp_eval, "score", str(pred), "--data", str(data)], check=True,
                           capture_output=True, text=True).stdout  # fmt: skip
    return next(line for line in score.splitlines() if line.strip().startswith("all"))


def finetune(labelled: Path, truth_file: Path, bundle: Path, steps: int, out: Path) -> None:
    """The cascade fine-tuned from the bundle on SPLIT's train part of the assisted labels; both scored on its test."""
    split = [sys.executable, "-m", "graspdata", "split", "--kind", "image", "--fractions", "0.67,0.33",
             "--name", SPLIT]  # fmt: skip
    for path in (labelled, truth_file):
        run([*split[:4], str(path), *split[4:]])
    short = [f"steps={steps}", f"val_every={steps}", f"checkpoint_every={steps}", "val_limit=200", "workers=0",
             "threads=1", f"init={bundle}"]  # fmt: skip
    runs = {}
    for net in ("detector", "ynet", "qnet"):
        runs[net] = out / "runs" / net
        run([sys.executable, "-m", "train", net, "--preset", "demo-cpu", "--data", str(labelled), "--split",
             SPLIT, "--out", str(runs[net]), "--set", *short])  # fmt: skip
    tuned = run([sys.executable, "-m", "train", "bundle", *(f"--{n}={r}" for n, r in runs.items()),
                 "-o", str(out / "finetuned")])  # fmt: skip
    print(f"\nrectangle accuracy (top-1) on {SPLIT}/test of {truth_file.name}, against its own labels:")
    print(f"  {'bundle ' + bundle.name:<28} {accuracy(bundle, truth_file, out)}")
    print(f"  {'fine-tuned':<28} {accuracy(tuned, truth_file, out)}")


def main(args: argparse.Namespace) -> None:
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    with GraspFile(args.data) as f:
        truth, n = read_truth(f), len(f)
    scratch = unlabelled_copy(args.data, out / "scratch.h5")
    assisted = unlabelled_copy(args.data, out / "assisted.h5")
    start = time.perf_counter()
    with GraspFile(assisted) as f:
        ids = f.ids
    service = ProposalService(args.model, assisted, ids, args.top)
    for i in range(n):
        service.want(i)
    while service.pending() or any(service.get(i) is None for i in range(n)):
        time.sleep(0.2)
    print(f"proposals of {n} samples computed in the background in {time.perf_counter() - start:.1f} s")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=shutil.which("chromium"), args=CHROMIUM_ARGS)
        a_scratch, s_scratch, _ = session(browser, scratch, truth, None)
        a_model, s_model, helped = session(browser, assisted, truth, service)
        browser.close()
    for path in (scratch, assisted):
        check(path, truth)
    print(f"{n} samples of {args.data.name}, model {args.model} ({service.model[:12]})")
    for name, (c, seconds) in {
        "from scratch": (a_scratch, s_scratch),
        "with proposals": (a_model, s_model),
    }.items():
        print(
            f"{name + ':':<16} {c.actions:4d} actions ({c.drags} drags, {c.others} keys and clicks)  {seconds:6.1f} s"
        )
    print(f"{helped} of {n} samples took a proposal")
    print(f"ratio (with / from scratch): actions {a_model.actions / a_scratch.actions:.2f}, "
          f"drags {a_model.drags / a_scratch.drags:.2f}, seconds {s_model / s_scratch:.2f}")  # fmt: skip
    print(subprocess.run([sys.executable, "-m", "graspdata", "info", str(assisted)], capture_output=True,
                         text=True).stdout.splitlines()[-1])  # fmt: skip
    if args.finetune_steps:
        finetune(assisted, shutil.copy(args.data, out / "truth.h5"), args.model, args.finetune_steps, out)


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT / "data" / "jacquard-dev.h5", help="labelled file")
    parser.add_argument("--model", type=Path, required=True, help="bundle proposing grasps")
    parser.add_argument("--top", type=int, default=5, help="proposals per sample")
    parser.add_argument(
        "--finetune-steps", type=int, default=0, help="fine-tune each network this many steps (0: no)"
    )
    parser.add_argument("--out", type=Path, default=Path("/tmp/label-loop"), help="working folder")
    return parser.parse_args(argv)


if __name__ == "__main__":
    main(parse())
