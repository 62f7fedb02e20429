"""Does a whole capture repeat byte for byte? The demo's labelled training scenes and its mask-only scenes
(`evaluate.demo`'s arguments, domain randomisation included), captured once per `--workers` count, each in a
fresh process, and every file compared by its SHA-1 (images, depth, masks, grasp labels, capture.json).

A file that comes out differently names itself; the exit code is 1 if any does, 2 if a capture fails. Each
capture is a new interpreter (`python -m graspdata capture`), where the demo forks its steps from a server
(evaluate.steps): the same code, another process start. The broken mesh of docs/capture.md ("A broken mesh, and
what it did to reproducibility") made one of 160 scenes differ in about one process in six; the default three
captures a set would pass such a rarity about 58% of the time, so a pass is evidence, not proof, and more
entries in `--workers` make it stronger.

    python bench/capture_repeat.py [--labelled 120] [--masks-only 160] [--workers 2,2,1]
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from evaluate.demo import CAPTURE_SEEDS, RANDOMIZE, Plan


def capture(out: Path, kind: str, scenes: int, seed: int, workers: int, extra: tuple[str, ...]) -> float:
    """One `graspdata capture` in a new interpreter; its wall seconds."""
    args = ["capture", "--kind", kind, "--scenes", str(scenes), "--seed", str(seed), "--objects", "train",
            "-o", str(out), "--quiet", "--workers", str(workers), *RANDOMIZE, *extra]  # fmt: skip
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "graspdata", *args], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def digests(folder: Path) -> dict[str, str]:
    """Relative path -> SHA-1 of every file under `folder`."""
    return {
        str(p.relative_to(folder)): hashlib.sha1(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def differing(a: dict[str, str], b: dict[str, str]) -> list[str]:
    """Files present in one only, or with other contents."""
    return sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))


def repeats(tmp: Path, name: str, kind: str, scenes: int, extra: tuple[str, ...], workers: list[int]) -> bool:
    """One set captured once per worker count, each compared with the first; True if all are identical."""
    reference: dict[str, str] | None = None
    same = True
    for i, n in enumerate(workers):
        seconds = capture(tmp / f"{name}-{i}", kind, scenes, CAPTURE_SEEDS[name], n, extra)
        files = digests(tmp / f"{name}-{i}")
        head = f"{name} ({scenes} scenes), {n} workers: {len(files)} files in {seconds:.0f} s"
        if reference is None:
            reference = files
            print(f"{head}, the reference", flush=True)
            continue
        diff = differing(reference, files)
        same &= not diff
        shown = ", ".join(diff[:5]) + (" ..." if len(diff) > 5 else "")
        print(
            f"{head}, {f'{len(diff)} differ: {shown}' if diff else 'identical to the reference'}", flush=True
        )
    return same


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--labelled", type=int, default=Plan.labelled, help="labelled scenes (grasp trials)")
    parser.add_argument(
        "--masks-only", type=int, default=Plan.masks_only, help="occluded and cluttered scenes"
    )
    parser.add_argument("--workers", default="2,2,1", help="comma list: one capture of each set per entry")
    args = parser.parse_args()
    workers = [int(w) for w in args.workers.split(",")]
    masks = ("--candidates", "0")
    try:
        with tempfile.TemporaryDirectory() as tmp:
            same = [
                repeats(Path(tmp), "train", "mixed", args.labelled, (), workers),
                repeats(Path(tmp), "masks", "occluded,cluttered", args.masks_only, masks, workers),
            ]
    except subprocess.CalledProcessError as failed:
        print(
            f"capture failed (exit {failed.returncode}): {' '.join(map(str, failed.cmd[2:]))}",
            file=sys.stderr,
        )
        return 2
    return 0 if all(same) else 1


if __name__ == "__main__":
    raise SystemExit(main())
