"""PCD parsing speed: graspdata.convert.pcd (vectorised) against a line-by-line Python parser, same run.

The baseline is GG-CNN's DepthImage.from_pcd loop (split each line, float() the fields, fill the pixel).
Both build the same range image from a synthetic 307,200-point Cornell-style cloud. Target: >= 5x.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from graspdata.convert.pcd import range_image, read_pcd

SIZE = (480, 640)
REPEATS = 5


def write_cloud(path: Path) -> None:
    """Every pixel of a 480x640 image, Cornell's header and row layout (x y z rgb index, mm)."""
    rng = np.random.default_rng(0)
    n = SIZE[0] * SIZE[1]
    xyz = rng.uniform(-900, 900, (n, 3)) + np.array([1200.0, 0.0, 0.0])
    rgb = rng.integers(0, 1 << 24, n).astype(np.float64)
    header = (
        "# .PCD v.7 - Point Cloud Data file format\nVERSION .7\nFIELDS x y z rgb index\n"
        f"SIZE 4 4 4 4 4\nTYPE F F F F U\nCOUNT 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\n"
        f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n"
    )
    with open(path, "w") as f:
        f.write(header)
        np.savetxt(f, np.column_stack([xyz, rgb, np.arange(n)]), fmt="%.4f %.4f %.4f %.6g %d")


def line_by_line(path: Path) -> np.ndarray:
    """The baseline: GG-CNN's DepthImage.from_pcd loop, tightened (one float() per field, no readlines)."""
    image = np.full(SIZE, np.nan)
    with open(path) as f:
        for line in f:
            words = line.split()
            if len(words) != 5:
                continue
            try:
                x, y, z = float(words[0]), float(words[1]), float(words[2])
            except ValueError:
                continue
            r, c = divmod(int(words[4]), SIZE[1])
            image[r, c] = np.sqrt(x * x + y * y + z * z) / 1000.0
    return image.astype(np.float32)


def vectorised(path: Path) -> np.ndarray:
    return range_image(read_pcd(path), SIZE)


def best_times(fns: dict, path: Path) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Best wall time of each function, the runs interleaved so that load from other work hits both alike."""
    best = dict.fromkeys(fns, np.inf)
    results = {}
    for _ in range(REPEATS):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            results[name] = fn(path)
            best[name] = min(best[name], time.perf_counter() - t0)
    return best, results


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "pcd0100.txt"
        write_cloud(path)
        mb = path.stat().st_size / 1e6
        best, out = best_times({"fast": vectorised, "slow": line_by_line}, path)
    t_fast, t_slow = best["fast"], best["slow"]
    assert np.allclose(out["fast"], out["slow"], rtol=1e-6, equal_nan=True), "the two parsers disagree"
    print(f"PCD parsing, 307,200 points ({mb:.1f} MB), best of {REPEATS}:")
    print(f"  line-by-line Python (GG-CNN style): {t_slow * 1000:8.1f} ms")
    print(f"  graspdata.convert.pcd (vectorised): {t_fast * 1000:8.1f} ms")
    print(f"  speed-up: {t_slow / t_fast:.1f}x (target >= 5x)")


if __name__ == "__main__":
    main()
