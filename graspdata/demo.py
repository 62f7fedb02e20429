"""`make demo`: capture PyBullet scenes, convert, expand with both rotation schemes, validate and preview.

Every step is a `graspdata` command, printed before it runs, so the demo doubles as a walk-through.
Outputs go to demo/ (a previous demo there is removed first; a folder holding anything else is refused):
the raw capture, the unified files and PNG previews.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path


def graspdata(*args: str) -> None:
    """Run one graspdata command in a fresh process, echoing it; a failure stops the demo."""
    print("$ graspdata " + " ".join(args), flush=True)
    result = subprocess.run([sys.executable, "-m", "graspdata", *args])
    if result.returncode != 0:
        raise SystemExit(f"demo: step failed (exit {result.returncode}): graspdata {' '.join(args)}")


OUTPUTS = {"capture", "previews", "sim.h5", "sim-scene-5deg.h5", "sim-ynet-1deg.h5"}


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
    parser = argparse.ArgumentParser(prog="python -m graspdata.demo", description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=Path("demo"), help="demo folder (default demo/)")
    parser.add_argument("--scenes", type=int, default=8, help="scenes to capture (mixed kinds)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    out: Path = args.output
    start = time.perf_counter()
    clear(out)
    previews = out / "previews"
    previews.mkdir(parents=True)
    capture, sim = out / "capture", out / "sim.h5"
    scene, ynet = out / "sim-scene-5deg.h5", out / "sim-ynet-1deg.h5"
    graspdata(
        "capture", "--kind", "mixed", "--scenes", str(args.scenes), "--seed", str(args.seed),
        "--objects", "train", "-o", str(capture),
    )  # fmt: skip
    graspdata("convert", "sim", str(capture), "-o", str(sim))
    graspdata("expand", str(sim), "--scheme", "scene-5deg", "--limit", "2", "-o", str(scene), "--quiet")
    graspdata(
        "expand", str(sim), "--scheme", "ynet-1deg", "--positive-only", "--lazy", "--limit", "1",
        "-o", str(ynet), "--quiet",
    )  # fmt: skip
    for path in (sim, scene, ynet):
        graspdata("validate", str(path), "--quiet")
    shots = [(sim, i, f"sim-{i}") for i in range(min(4, args.scenes))]
    shots += [(scene, 72 + 9, "scene-5deg-045"), (ynet, 0, "ynet-000"), (ynet, 45, "ynet-045")]
    for path, index, name in shots:
        graspdata("preview", str(path), "--index", str(index), "-o", str(previews / f"{name}.png"))
    print(f"\ndemo finished in {time.perf_counter() - start:.0f} s")
    print(f"  raw capture      {capture}/")
    print(f"  unified files    {sim}, {scene}, {ynet}")
    print(f"  previews (PNG)   {previews}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
