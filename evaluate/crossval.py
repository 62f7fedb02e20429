"""k-fold cross-validation, the way Cornell and Jacquard results are reported: every fold trains every method
on the other folds and scores it on its own, and each method gets a mean +- std over the folds.

For fold i of the split `{kind}-{K}fold-seed{S}` (graspdata split), each trained network runs
`grasp-train NET --split NAME/fold{i} --set val_fold=false keep_best=false`: every other fold trains (with
`extra_data`, e.g. simulated scenes, beside them), nothing held out chooses a checkpoint, and the last
weights are bundled. Then every method predicts the test fold of every data file and the rectangle metric
scores it: the trained cascade and peers, bundles given for comparison (e.g. the simulation-only cascade that
initialised the fine-tuning), each cascade also with the oracle detector (the true masks), and the baselines
that need no training (the depth heuristic; the mask heuristic on the true masks where the file has them). Each step is skipped when its output is complete, so an
interrupted run resumes where it stopped. The folds' runs train fold by fold, `--lanes` of them at a time (each
into its log under OUT/logs), and each fold is bundled and scored as soon as its runs are trained.
docs/crossval.md describes the protocol.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from evaluate.ablate import VARIANTS
from evaluate.baselines import DepthHeuristic, MaskBaseline
from evaluate.cascade import CascadeOptions
from evaluate.models import Predictor, load_predictor
from evaluate.predict import folder_name, predict
from evaluate.rectmetric import score_files
from evaluate.schedule import Job, JobFailed, Lanes, cores, share
from evaluate.stats import wilson_interval
from evaluate.steps import Steps
from graspdata.atomic import write_text
from graspdata.errors import GraspDataError
from graspdata.format import GraspFile, mask_method
from train.bundle import CASCADE, GENERATIVE, Bundle
from train.config import load_preset
from train.initial import KEEPS_BN
from train.runs import RunDir
from train.tasks import configured, task_class

NETS = ("cascade", *GENERATIVE)
ORACLE = "(oracle detector)"  # each cascade's row with the true masks, and with its likeliest detection kept
LIKELIEST = "(likeliest detection kept)"
ANALYSES = ((ORACLE, VARIANTS["oracle detector"]), (LIKELIEST, VARIANTS["likeliest detection kept"]))
MASK_ROWS = {
    "heuristic": "mask heuristic (true masks)",
    "random": "random grasp (true masks)",
}  # baselines' rows

FOLD_SETS = ("val_fold=false", "keep_best=false", "early_stop=0")


@dataclass(frozen=True)
class Plan:
    """What one cross-validation trains and scores."""

    data: list[Path]
    kind: str
    folds: int
    seed: int
    nets: tuple[str, ...]
    preset: str
    sets: dict[str, list[str]] = field(default_factory=dict)  # network (or "" for all) -> key=value
    init: dict[str, str] = field(default_factory=dict)  # network or "cascade" -> bundle, run or weights
    extra: list[Path] = field(default_factory=list)
    compare: dict[str, Path] = field(default_factory=dict)  # row name -> bundle scored without training
    selection: tuple[int, ...] = ()  # folds a decision looked at (tuning): shown apart, out of the mean
    device: str = "auto"
    quiet: bool = False
    lanes: int = 1  # runs at once (evaluate.schedule); the record holds the threads it gives each

    @property
    def split(self) -> str:
        return f"{self.kind}-{self.folds}fold-seed{self.seed}"


def _sample_ids(paths: list[Path | str]) -> dict[str, Path]:
    """Sample id -> file, over the files (those still at hand)."""
    out: dict[str, Path] = {}
    for name in paths:
        if Path(name).is_file():
            with GraspFile(name) as f:
                out.update(dict.fromkeys(f.ids, Path(name)))
    return out


def _bundle_files(bundle: Path) -> list[str]:
    """Every file any network of a bundle trained on (its runs' data records)."""
    networks = Bundle(bundle).networks.values()
    return [n for e in networks for n in e.get("summary", {}).get("data", {}).get("files", [])]


def check_sources(plan: Plan) -> None:
    """Refuse extra data, and --init or --compare bundles, that hold or trained on samples of the data files (by
    sample id, so a re-conversion counts too): a test fold would be in training, or would have trained the
    weights scored on it."""
    own = _sample_ids(plan.data)
    for path in plan.extra:
        shared = own.keys() & _sample_ids([path]).keys()
        if shared:
            raise GraspDataError(
                f"--extra-data holds samples of {own[next(iter(shared))]} ({min(shared)})", path
            )
    for what, sources in (("--init", plan.init.values()), ("--compare", plan.compare.values())):
        for source in sources:
            path = Path(source)
            if not (path / "bundle.json").is_file():
                continue
            shared = own.keys() & _sample_ids(_bundle_files(path)).keys()
            if shared:
                raise GraspDataError(
                    f"{what}: this bundle trained on samples of {own[next(iter(shared))]} ({min(shared)}), which "
                    "are in the test folds",
                    path,
                )


def check_split(plan: Plan) -> None:
    """Refuse data files without the plan's split, naming the command that makes it."""
    for path in plan.data:
        with GraspFile(path) as f:
            parts = f.splits().get(plan.split, {})
        if sorted(parts) != sorted(f"fold{i}" for i in range(plan.folds)):
            raise GraspDataError(
                f"no split {plan.split} (make it: graspdata split {path} --kind {plan.kind} --folds "
                f"{plan.folds} --seed {plan.seed})",
                path,
            )


def _init_of(plan: Plan, net: str) -> str | None:
    return plan.init.get(net) or (plan.init.get("cascade") if net in CASCADE else None)


def frozen_bn(plan: Plan) -> list[str]:
    """The networks whose fold runs keep their init's BatchNorm statistics: those of KEEPS_BN that start from
    another run and train beside extra data (two domains, whose averaged statistics would fit neither)."""
    return [n for n in trained_networks(plan) if plan.extra and n in KEEPS_BN and _init_of(plan, n)]


def _sets_for(plan: Plan, net: str) -> list[str]:
    """The --set values of one network's fold run: the protocol's, init, extra data, then the user's."""
    values = list(FOLD_SETS)
    source = _init_of(plan, net)
    if source:
        values += [f"init={source}"] + (["freeze_bn=true"] if net in frozen_bn(plan) else [])
    if plan.extra:
        values.append(f"extra_data=[{','.join(str(p) for p in plan.extra)}]")
    return values + plan.sets.get("", []) + plan.sets.get(net, [])


def _run(steps: Steps, module: str, args: list[str], quiet: bool) -> None:
    """One graspkit command, forked (evaluate.steps), its output here unless `quiet`; a failure is one line."""
    shown = f"{steps.shown(module)} {' '.join(args)}"
    if not quiet:
        print(f"$ {shown}", flush=True)
    code = steps.run(module, args, Path(os.devnull) if quiet else None)
    if code != 0:
        raise GraspDataError(f"crossval: step failed (exit {code}): {shown}")


def _finished(run: Path) -> bool:
    summary = run / "summary.json"
    if not summary.is_file():
        return False
    try:
        record = json.loads(summary.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise GraspDataError(
            f"unreadable run summary ({error}); remove the run to train it again", summary
        ) from None
    return record.get("step") == record.get("steps") and not record.get("val_pending", False)


def fold_runs(plan: Plan, fold: int, root: Path, threads: int) -> list[tuple[str, list[str]]]:
    """(network, grasp-train arguments) of every run of `fold` still to train, in ORDER: a new run with `threads`
    torch threads, or one interrupted going on from its last checkpoint (with the threads it recorded); a run
    folder without a checkpoint is refused."""
    split = f"{plan.split}/fold{fold}"
    runs = []
    for net in sorted(trained_networks(plan), key=ORDER.index):
        run = root / "runs" / net
        if _finished(run):
            continue
        if (run / "checkpoints" / "last.pt").is_file():
            runs.append((net, [net, "--resume", str(run)]))
            continue
        if run.exists():
            raise GraspDataError("holds a run without a checkpoint; remove it to train this fold again", run)
        sets = [f"threads={threads}", *_sets_for(plan, net)]  # a user's threads= wins
        args = [
            net,
            "--preset",
            plan.preset,
            "--data",
            *map(str, plan.data),
            "--split",
            split,
            "--out",
            str(run),
        ]
        runs.append((net, [*args, "--device", plan.device, "--set", *sets]))
    return runs


# Within a fold, the runs start longest first, so that two lanes end together; with real-cpu on one core of two
# (the development samples' crossval, docs/crossval.md): GR-ConvNet's 300 steps about 14 minutes, GG-CNN2's 400
# about 2-12, Q-Net's 300 about 4-6, the detector's 600 about 4-6, Y-Net's 200 about 3-4
ORDER = (*GENERATIVE, "qnet", "detector", "ynet")


def training_jobs(plan: Plan, out: Path, threads: int) -> list[Job]:
    """Every fold's runs still to train, fold by fold (an interrupted crossval has its first folds complete)."""
    return [Job(f"fold{fold}-{net}", "train", tuple(args)) for fold in range(plan.folds)
            for net, args in fold_runs(plan, fold, out / f"fold{fold}", threads)]  # fmt: skip


def train_folds(
    plan: Plan, out: Path, steps: Steps, on_fold: Callable[[int], None] = lambda fold: None
) -> None:
    """Train every fold's networks: one at a time with its output here, or `plan.lanes` at a time (one core of
    two each does more work a minute than one run on both; evaluate.schedule), each into its log under OUT/logs.
    `on_fold(i)` is called as soon as fold i's runs have all finished (at once for a fold with none left to
    train), in this process with the lanes' share of the cores as torch threads, whatever runs beside it.
    After a failed run the runs beside it go on to their end; after a failed `on_fold` the training goes on
    (the fold is scored again on resuming), and the first failure is raised at the end."""
    lanes, threads = share(plan.lanes)
    jobs = training_jobs(plan, out, threads)
    left = {fold: {j.name for j in jobs if j.name.startswith(f"fold{fold}-")} for fold in range(plan.folds)}
    errors: list[GraspDataError] = []

    def hand_on(fold: int) -> None:
        try:
            with torch_threads(threads):
                on_fold(fold)
        except GraspDataError as error:
            if not plan.quiet:
                print(f"[crossval] fold {fold + 1} not scored ({error}); the training goes on", flush=True)
            errors.append(error)

    def finished(job: Job) -> None:
        fold = next(f for f, names in left.items() if job.name in names)
        left[fold].discard(job.name)
        if not left[fold]:
            hand_on(fold)

    for fold in [f for f, names in left.items() if not names]:
        hand_on(fold)
    _train(plan, out, steps, jobs, lanes, finished)
    if errors:
        raise errors[0]


def _train(plan: Plan, out: Path, steps: Steps, jobs: list[Job], lanes: int, finished: Callable[[Job], None]):
    """The runs one at a time with their output here, or in `lanes`; `finished` after each that ended well."""
    if lanes == 1 or not jobs:
        for job in jobs:
            _run(steps, job.module, list(job.args), plan.quiet)
            finished(job)
        return
    if not plan.quiet:
        print(
            f"\n[crossval] {len(jobs)} training runs over {plan.folds} folds, {lanes} at a time", flush=True
        )
    echo = (lambda line: None) if plan.quiet else (lambda line: print(line, flush=True))
    try:
        Lanes(steps, lanes, out / "logs", echo, drain=True, finished=finished).run(jobs)
    except JobFailed as failed:
        shown = f"grasp-train {' '.join(failed.job.args)}"
        raise GraspDataError(
            f"crossval: step failed (exit {failed.code}): {shown}; its output: {failed.log}"
        ) from None


@contextlib.contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """torch's thread count set to `threads` within the block."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def bundle_fold(plan: Plan, root: Path, steps: Steps) -> dict[str, Path]:
    """Every planned method of a trained fold as a bundle of its last weights; method -> bundle."""
    bundles = {}
    for method in plan.nets:
        networks = CASCADE if method == "cascade" else (method,)
        bundle = root / "bundles" / method
        if not (bundle / "bundle.json").is_file():
            flags = [f"--{n}" if method == "cascade" else "--generative" for n in networks]
            pairs = [
                x for flag, n in zip(flags, networks, strict=True) for x in (flag, str(root / "runs" / n))
            ]
            _run(steps, "train", ["bundle", *pairs, "--checkpoint", "last", "-o", str(bundle)], plan.quiet)
        bundles[method] = bundle
    return bundles


def _methods(plan: Plan, bundles: dict[str, Path]) -> list[tuple[str, Path | None, Any, dict | None]]:
    """(row name, bundle or None, predictor factory, cascade options or None) of every method scored on a fold;
    each cascade also with the oracle detector (the true masks: what the rest of the cascade does given perfect
    detections) and with its likeliest detection kept where none reaches the threshold (a grasp on every image,
    as the peers give)."""
    rows: list[tuple[str, Path | None, Any, dict | None]] = []
    for name, bundle in [*bundles.items(), *plan.compare.items()]:
        if Bundle(bundle).kind != "cascade":
            rows.append((name, bundle, lambda b=bundle: load_predictor(b, device=_device(plan)), None))
            continue
        for suffix, options in (("", CascadeOptions()), *ANALYSES):
            rows.append(
                (
                    f"{name} {suffix}".strip(),
                    bundle,
                    lambda b=bundle, o=options: load_predictor(b, o, _device(plan)),
                    json.loads(json.dumps(asdict(options))),  # as score.json gives it back
                )
            )
    rows.append(("depth heuristic", None, DepthHeuristic, None))
    rows += [(name, None, lambda b=b: MaskBaseline(b), None) for b, name in MASK_ROWS.items()]
    return rows


def _device(plan: Plan) -> str:
    if plan.device != "auto":
        return plan.device
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


def score_fold(plan: Plan, fold: int, root: Path, bundles: dict[str, Path]) -> list[dict[str, Any]]:
    """Every method's rectangle metric on the test fold of every data file."""
    split = f"{plan.split}/fold{fold}"
    rows = []
    for path in plan.data:
        with GraspFile(path) as f:
            masked = mask_method(f) != "none"
        for name, bundle, make, options in _methods(plan, bundles):
            if (name in MASK_ROWS.values() or name.endswith(ORACLE)) and not masked:
                continue
            folder = root / "eval" / path.stem / folder_name(name)
            score = folder / "score.json"
            result = json.loads(score.read_text(encoding="utf-8")) if score.is_file() else {}
            if not result or result.get("cascade_options") != options:  # scored with other options: again
                predictor: Predictor = make()
                with GraspFile(path) as f:
                    predict(predictor, bundle, f, folder / "predictions.h5", split, 5, not plan.quiet)
                result = {
                    **score_files(folder / "predictions.h5", path, split=split),
                    "cascade_options": options,
                }
                write_text(score, json.dumps(result, indent=2) + "\n")
            rows.append({"data": path.stem, "method": name, "fold": fold, "correct": result["correct"],
                         "scored": result["scored"], "accuracy": result["accuracy"]})  # fmt: skip
    return rows


def trained_networks(plan: Plan) -> list[str]:
    """The networks a fold trains: the cascade's three for "cascade", else the method itself."""
    return [n for method in plan.nets for n in (CASCADE if method == "cascade" else (method,))]


def run_warnings(plan: Plan, root: Path) -> dict[str, str]:
    """The warning each of a fold's training runs ended with (train.engine: a collapsed peer), by network."""
    said = {net: RunDir(root / "runs" / net).summary().get("warning") for net in trained_networks(plan)}
    return {net: text for net, text in said.items() if text}


def warned_runs(summary: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(fold, network, warning) of every fold run a crossval summary lists as ending with a warning."""
    return [
        (fold, net, text)
        for fold, nets in (summary.get("warnings") or {}).items()
        for net, text in nets.items()
    ]


def configs(plan: Plan) -> dict[str, dict[str, Any]]:
    """Each trained network's config as the preset and the code's defaults give it now, before a fold's own keys:
    a preset or a default changed between a crossval's start and its resume (`backbone_width`, say) would
    otherwise train the remaining folds another way."""
    sections = load_preset(plan.preset)
    return trained_keys({net: configured(net, sections).to_dict() for net in trained_networks(plan)})


def trained_keys(configs: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The configs without the keys only validation and inference read (EVAL_ONLY): crossval's runs choose no
    checkpoint, so those keys change none of their weights, and a resume scores with the present ones."""
    return {
        net: {k: v for k, v in config.items() if k not in task_class(net).Config.EVAL_ONLY}
        for net, config in configs.items()
    }


def plan_record(plan: Plan) -> dict[str, Any]:
    """Everything that decides a crossval's numbers, as JSON (plan.json)."""
    record = {"split": plan.split, "preset": plan.preset, "configs": configs(plan), "nets": list(plan.nets),
              "sets": plan.sets, "data": [str(p.resolve()) for p in plan.data],
              "extra_data": [str(p.resolve()) for p in plan.extra],
              "init": plan.init, "compare": {k: str(v.resolve()) for k, v in plan.compare.items()},
              "selection_folds": list(plan.selection), "threads": share(plan.lanes)[1]}  # fmt: skip
    frozen = frozen_bn(plan)
    if frozen:  # absent where nothing is frozen
        record["freeze_bn"] = frozen
    return record


def claim(plan: Plan, out: Path) -> None:
    """Write OUT/plan.json, or refuse to resume a directory made by another plan (other data, folds, preset,
    sets, init, compared bundles or selection folds would reuse runs and scores of the old one)."""
    path, record = out / "plan.json", plan_record(plan)
    if path.is_file():
        old = json.loads(path.read_text(encoding="utf-8"))
        if "configs" not in old:
            raise GraspDataError(
                "holds a crossval whose plan.json predates the record of its networks' configs, so its runs may "
                "follow another recipe; choose another -o",
                out,
            )
        old["configs"] = trained_keys(old["configs"])  # plans written before EVAL_ONLY was left out hold them
        changed = sorted(k for k in set(record) | set(old) if old.get(k) != record.get(k))
        if changed == ["threads"] and "threads" in old:
            raise GraspDataError(
                f"holds a crossval whose runs train with {old.get('threads')} torch threads each, not "
                f"{record['threads']} (--lanes {plan.lanes} on {cores()} cores); resume with the --lanes that "
                "gives its threads, or choose another -o",
                out,
            )
        if changed:
            raise GraspDataError(
                f"holds a crossval of another plan ({', '.join(changed)} differ); choose another -o", out
            )
        return
    if out.exists() and any(out.iterdir()):
        raise GraspDataError("already holds files that are not a crossval; choose another -o", out)
    out.mkdir(parents=True, exist_ok=True)
    write_text(path, json.dumps(record, indent=2) + "\n")


def check_names(plan: Plan) -> None:
    """Refuse compared bundles whose row (or folder) would be another row's."""
    taken = {
        *plan.nets,
        *(f"{n} {suffix}" for n in plan.nets for suffix in (ORACLE, LIKELIEST)),
        "depth heuristic",
        *MASK_ROWS.values(),
    }
    folders = {folder_name(n) for n in taken}
    for name in plan.compare:
        if name in taken or folder_name(name) in folders or name.endswith((ORACLE, LIKELIEST)):
            raise GraspDataError(f"--compare {name}=...: the name is another row's; choose another")
        folders.add(folder_name(name))


def crossval(plan: Plan, out: Path) -> dict[str, Any]:
    """Train and score every fold into `out`; write crossval.json, .csv and .md; return the summary."""
    check_split(plan)
    check_names(plan)
    check_sources(plan)
    claim(plan, out)
    steps = Steps()
    scored: dict[int, list[dict[str, Any]]] = {}
    warned: dict[str, dict[str, str]] = {}

    def score(fold: int) -> None:
        root = out / f"fold{fold}"
        if not plan.quiet:
            print(f"\n[crossval] scoring fold {fold + 1}/{plan.folds} of {plan.split}", flush=True)
        scored[fold] = score_fold(plan, fold, root, bundle_fold(plan, root, steps))
        warned[f"fold{fold}"] = run_warnings(plan, root)
        for net, text in warned[f"fold{fold}"].items():
            print(f"[crossval] fold{fold} {net}: warning: {text}", flush=True)
        if not plan.quiet:
            print(fold_lines(scored[fold]), flush=True)

    train_folds(plan, out, steps, score)  # each fold scored as soon as its runs are trained
    rows = [row for fold in sorted(scored) for row in scored[fold]]
    summary = {"split": plan.split, "preset": plan.preset, "nets": list(plan.nets), "sets": plan.sets,
               "data": [str(p) for p in plan.data], "extra_data": [str(p) for p in plan.extra],
               "init": plan.init, "compare": {k: str(v) for k, v in plan.compare.items()},
               "selection_folds": list(plan.selection), "folds": rows,
               "methods": aggregate(rows, plan.selection),
               "warnings": {fold: w for fold, w in sorted(warned.items()) if w}}  # fmt: skip
    write_text(out / "crossval.json", json.dumps(summary, indent=2) + "\n")
    write_text(out / "crossval.csv", _csv(rows))
    write_text(out / "crossval.md", markdown(summary) + "\n")
    return summary


def fold_lines(rows: list[dict[str, Any]]) -> str:
    """One fold's rows, one line each: data, method, hits of scored."""
    data, method = (max(len(r[k]) for r in rows) for k in ("data", "method"))
    return "\n".join(
        f"  {r['data']:<{data}}  {r['method']:<{method}}  {r['correct']}/{r['scored']}" for r in rows
    )


def aggregate(rows: list[dict[str, Any]], selection: tuple[int, ...] = ()) -> list[dict[str, Any]]:
    """Per (data, method): the accuracies of the folds no decision looked at, their mean and sample std, their
    pooled hits with a 95% CI; and apart, the accuracy of each selection fold (fold -> accuracy)."""
    keys = list(dict.fromkeys((r["data"], r["method"]) for r in rows))
    out = []
    for data, method in keys:
        mine = [r for r in rows if (r["data"], r["method"]) == (data, method) and r["fold"] not in selection]
        picked = {r["fold"]: r["accuracy"] for r in rows if (r["data"], r["method"]) == (data, method)
                  and r["fold"] in selection}  # fmt: skip
        accs = [r["accuracy"] for r in mine if r["scored"]]
        correct, scored = sum(r["correct"] for r in mine), sum(r["scored"] for r in mine)
        low, high = wilson_interval(correct, scored)
        out.append({"data": data, "method": method, "folds": accs, "mean": float(np.mean(accs)) if accs else math.nan,
                    "std": float(np.std(accs, ddof=1)) if len(accs) > 1 else math.nan,
                    "correct": correct, "scored": scored, "ci": [low, high], "selection": picked})  # fmt: skip
    return out


def _csv(rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(
        buffer, ["data", "method", "fold", "correct", "scored", "accuracy"], lineterminator="\n"
    )
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def _pct(value: float) -> str:
    return "-" if value != value else f"{100 * value:.1f}"


def markdown(summary: dict[str, Any]) -> str:
    """One table: per data file and method, mean +- std over the untouched folds, the pooled hits and their 95%
    CI; selection folds (those a decision looked at) in a column of their own."""
    chosen = summary.get("selection_folds") or []
    lines = [
        f"Cross-validation on {summary['split']} (preset {summary['preset']}); every method scored on each test "
        "fold by the same code (rectangle metric, exact IoU > 0.25, 30 degrees, top-1).",
    ]
    if chosen:
        lines.append(
            f"Fold(s) {', '.join(map(str, chosen))} chose settings (selection figures): shown apart and out of "
            "the mean, the pooled hits and the interval."
        )
    lines += [
        "",
        "| data | method | mean % | std | folds % | hits | pooled 95% CI | selection folds % |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m in summary["methods"]:
        folds = " / ".join(_pct(a) for a in m["folds"])
        ci = f"{_pct(m['ci'][0])}-{_pct(m['ci'][1])}"
        picked = " / ".join(f"fold{k}: {_pct(a)}" for k, a in (m.get("selection") or {}).items()) or "-"
        lines.append(
            f"| {m['data']} | {m['method']} | {_pct(m['mean'])} | {_pct(m['std'])} | {folds} "
            f"| {m['correct']}/{m['scored']} | {ci} | {picked} |"
        )
    warned = warned_runs(summary)
    if warned:
        lines += ["", "Training runs that ended with a warning (their rows measure what it says):"]
        lines += [f"- {fold} {net}: {text}" for fold, net, text in warned]
    return "\n".join(lines)
