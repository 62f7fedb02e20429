"""The raw capture format: one folder per scene, as `graspdata capture` (or a real camera rig) writes it.

    rgb.png      8-bit RGB
    depth.png    16-bit depth in millimetres, 0 = missing       (or depth.npy: float32 metres, NaN = missing)
    mask.png     16-bit object ids, 0 = background
    camera.json  width, height, K (pixel centres at integers), pose (camera-to-world, OpenCV axes, or null),
                 depth_file, depth_units ("mm" | "m"), depth_kind ("camera_z" | "range")
    grasps.json  {"objects": [{"id", "name"}], "grasps": [{"cx", "cy", "theta", "opening", "jaw", "score",
                 "object", ...}]}  rectangles in the dataset convention; "object" is a mask id (-1 unknown)
    scene.json   optional: how the scene was made (kind, seed, index, renderer, object poses ...)

The capture folder above the scene folders may hold capture.json: the settings of `graspdata capture` and the
renderer that drew every scene of it. docs/capture.md is the full description. Folders are written to a hidden temporary name and renamed.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from graspdata.atomic import temporary_path
from graspdata.errors import SampleError

RGB, DEPTH_PNG, DEPTH_NPY, MASK = "rgb.png", "depth.png", "depth.npy", "mask.png"
CAMERA, GRASPS, SCENE = "camera.json", "grasps.json", "scene.json"
CAPTURE = "capture.json"  # in the capture folder, next to the scene folders
DEPTH_FILES = {DEPTH_PNG: "mm", DEPTH_NPY: "m"}
GRASP_KEYS = ("cx", "cy", "theta", "opening", "jaw")


@dataclass
class RawScene:
    """One captured scene in memory. depth: float32 metres, NaN = missing; grasps: (M, 5) rectangles."""

    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    K: np.ndarray
    pose: np.ndarray | None
    objects: dict[int, str]
    params: np.ndarray
    score: np.ndarray
    positive: np.ndarray
    instance: np.ndarray
    depth_kind: str = "camera_z"
    grasp_extra: list[dict[str, Any]] = field(default_factory=list)
    scene: dict[str, Any] | None = None


def write(folder: str | Path, scene: RawScene, depth_format: str = "png") -> Path:
    """Write a scene folder atomically (hidden temporary folder, then rename). Replaces nothing existing."""
    folder = Path(folder)
    tmp = temporary_path(folder)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        _write_files(tmp, scene, depth_format)
        os.rename(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def _write_files(tmp: Path, scene: RawScene, depth_format: str) -> None:
    cv2.imwrite(str(tmp / RGB), cv2.cvtColor(scene.rgb, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(tmp / MASK), scene.mask.astype(np.uint16))
    if depth_format == "png":
        depth_file = DEPTH_PNG
        mm = np.where(np.isfinite(scene.depth), np.rint(scene.depth * 1000.0), 0)
        cv2.imwrite(str(tmp / DEPTH_PNG), np.clip(mm, 0, 65535).astype(np.uint16))
    elif depth_format == "npy":
        depth_file = DEPTH_NPY
        np.save(tmp / DEPTH_NPY, scene.depth.astype(np.float32))
    else:
        raise ValueError(f"depth_format must be png or npy, not {depth_format!r}")
    h, w = scene.depth.shape
    camera = {
        "width": w,
        "height": h,
        "K": np.asarray(scene.K, float).tolist(),
        "pose": None if scene.pose is None else np.asarray(scene.pose, float).tolist(),
        "depth_file": depth_file,
        "depth_units": DEPTH_FILES[depth_file],
        "depth_kind": scene.depth_kind,
    }
    _dump(tmp / CAMERA, camera)
    _dump(tmp / GRASPS, _grasps_json(scene))
    if scene.scene is not None:
        _dump(tmp / SCENE, scene.scene)


def _grasps_json(scene: RawScene) -> dict[str, Any]:
    extras = scene.grasp_extra or [{} for _ in range(len(scene.params))]
    grasps = []
    for p, s, pos, k, extra in zip(
        scene.params, scene.score, scene.positive, scene.instance, extras, strict=True
    ):
        entry = {key: round(float(x), 4) for key, x in zip(GRASP_KEYS, p, strict=True)}
        entry.update(score=float(s), positive=bool(pos), object=int(k), **extra)
        grasps.append(entry)
    objects = [{"id": int(k), "name": name} for k, name in sorted(scene.objects.items())]
    return {"objects": objects, "grasps": grasps}


def _dump(path: Path, value: dict[str, Any]) -> None:
    """JSON with one row per line for lists of records (grasps, objects), so line numbers point at a row."""
    parts = []
    for key, v in value.items():
        if isinstance(v, list) and v and all(isinstance(row, dict) for row in v):
            rows = ",\n".join("    " + json.dumps(row) for row in v)
            parts.append(f"  {json.dumps(key)}: [\n{rows}\n  ]")
        else:
            parts.append(f"  {json.dumps(key)}: {json.dumps(v)}")
    path.write_text("{\n" + ",\n".join(parts) + "\n}\n")


def read(folder: str | Path) -> tuple[RawScene, list[str]]:
    """Read a scene folder; a bad folder raises SampleError naming the file (and line), bad rectangles warn."""
    folder = Path(folder)
    camera = read_json(folder / CAMERA)
    size = _size(camera, folder / CAMERA)
    depth_kind = camera.get("depth_kind", "camera_z")
    if depth_kind not in ("camera_z", "range"):
        raise SampleError(f"depth_kind must be camera_z or range, not {depth_kind!r}", folder / CAMERA)
    rgb = _image(folder / RGB, size, 3)
    depth = _depth(folder, camera, size)
    mask = _image(folder / MASK, size, 1)
    K = _matrix(camera, "K", (3, 3), folder / CAMERA)
    pose = None if camera.get("pose") is None else _matrix(camera, "pose", (4, 4), folder / CAMERA)
    grasps_path = folder / GRASPS
    grasps = read_json(grasps_path)
    objects = _objects(grasps, grasps_path)
    params, score, positive, instance, warnings = _grasps(grasps, grasps_path, objects)
    scene = read_json(folder / SCENE) if (folder / SCENE).exists() else None
    raw = RawScene(
        rgb,
        depth,
        mask.astype(np.uint16),
        K,
        pose,
        objects,
        params,
        score,
        positive,
        instance,
        depth_kind,
        scene=scene,
    )
    return raw, warnings


def read_json(path: Path) -> Any:
    """A JSON object; SampleError naming the file (and line) when it is missing, unreadable or invalid."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SampleError("missing file", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SampleError(f"unreadable ({exc})", path) from None
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SampleError(f"invalid JSON: {exc.msg} (column {exc.colno})", path, exc.lineno) from None
    if not isinstance(value, dict):
        raise SampleError("expected a JSON object", path, 1)
    return value


def scene_renderer(folder: Path) -> str | None:
    """The renderer a scene folder's scene.json names (None: not recorded, or no readable scene.json)."""
    try:
        value = read_json(folder / SCENE).get("renderer")
    except SampleError:
        return None  # reading the scene reports the problem
    return value if isinstance(value, str) else None


def _line_of(path: Path, key: str) -> int | None:
    """Line on which `"key"` appears in a JSON file."""
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if f'"{key}"' in line:
            return n
    return None


def _size(camera: dict, path: Path) -> tuple[int, int]:
    try:
        h, w = int(camera["height"]), int(camera["width"])
    except (KeyError, TypeError, ValueError):
        raise SampleError("needs integer 'width' and 'height'", path) from None
    if h <= 0 or w <= 0:
        raise SampleError(f"image size {w}x{h} is not positive", path, _line_of(path, "width"))
    return h, w


def _matrix(camera: dict, key: str, shape: tuple[int, int], path: Path) -> np.ndarray:
    try:
        value = np.asarray(camera[key], dtype=np.float64)
    except KeyError:
        raise SampleError(f"missing {key!r}", path) from None
    except (TypeError, ValueError):
        value = np.zeros(0)
    if value.shape != shape or not np.isfinite(value).all():
        raise SampleError(f"{key!r} must be a finite {shape[0]}x{shape[1]} matrix", path, _line_of(path, key))
    return value


def _image(path: Path, size: tuple[int, int], channels: int) -> np.ndarray:
    if not path.exists():
        raise SampleError("missing file", path)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise SampleError("not a readable image", path)
    if channels == 3:
        if image.ndim != 3 or image.shape[2] < 3 or image.dtype != np.uint8:
            raise SampleError(f"expected an 8-bit RGB image, got shape {image.shape} {image.dtype}", path)
        image = cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2RGB)
    elif image.ndim != 2:
        raise SampleError(f"expected a single-channel image, got shape {image.shape}", path)
    if image.shape[:2] != size:
        raise SampleError(
            f"image is {image.shape[1]}x{image.shape[0]}, camera.json says {size[1]}x{size[0]}", path
        )
    return image


def _depth(folder: Path, camera: dict, size: tuple[int, int]) -> np.ndarray:
    name = camera.get("depth_file", DEPTH_PNG)
    units = camera.get("depth_units", DEPTH_FILES.get(name, "mm"))
    if units not in ("mm", "m"):
        raise SampleError(
            f"depth_units must be 'mm' or 'm', not {units!r}",
            folder / CAMERA,
            _line_of(folder / CAMERA, "depth_units"),
        )
    path = folder / name
    if path.suffix == ".npy":
        try:
            depth = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise SampleError("missing file", path) from None
        except (OSError, ValueError) as exc:
            raise SampleError(f"not a readable .npy array ({exc})", path) from None
        if depth.shape != size or depth.dtype.kind not in "fiu":
            raise SampleError(
                f"expected a numeric {size[0]}x{size[1]} array, got {depth.shape} {depth.dtype}", path
            )
        depth = depth.astype(np.float32)
        missing = ~np.isfinite(depth) | (depth <= 0)
    else:
        depth = _image(path, size, 1)
        if depth.dtype != np.uint16:
            raise SampleError(f"expected a 16-bit depth PNG, got {depth.dtype}", path)
        missing = depth == 0
        depth = depth.astype(np.float32)
    scale = 0.001 if units == "mm" else 1.0
    return np.where(missing, np.nan, depth * scale).astype(np.float32)


def _objects(grasps: dict, path: Path) -> dict[int, str]:
    rows = grasps.get("objects", [])
    out = {}
    for i, row in enumerate(rows if isinstance(rows, list) else [None]):
        try:
            out[int(row["id"])] = str(row["name"])
        except (KeyError, TypeError, ValueError):
            raise SampleError(
                f"objects[{i}] needs an integer 'id' and a 'name'", path, _row_line(path, "objects", i)
            ) from None
    return out


def _grasps(grasps: dict, path: Path, objects: dict[int, str]):
    rows = grasps.get("grasps")
    if not isinstance(rows, list):
        raise SampleError("needs a 'grasps' list", path, _line_of(path, "grasps"))
    params, score, positive, instance, warnings = [], [], [], [], []
    for i, row in enumerate(rows):
        try:
            p, s, pos, k = _grasp(row, objects)
        except ValueError as exc:
            line = _row_line(path, "grasps", i)
            warnings.append(f"{path}:{line}: grasps[{i}] skipped: {exc}")
            continue
        params.append(p)
        score.append(s)
        positive.append(pos)
        instance.append(k)
    return (
        np.asarray(params, np.float64).reshape(-1, 5),
        np.asarray(score, np.float32),
        np.asarray(positive, bool),
        np.asarray(instance, np.int32),
        warnings,
    )


def _grasp(row: Any, objects: dict[int, str]) -> tuple[list[float], float, bool, int]:
    if not isinstance(row, dict):
        raise ValueError("not an object")
    missing = [k for k in (*GRASP_KEYS, "score") if k not in row]
    if missing:
        raise ValueError(f"missing {', '.join(missing)}")
    try:
        p = [float(row[k]) for k in GRASP_KEYS]
        s = float(row["score"])
        k = int(row.get("object", -1))
    except (TypeError, ValueError):
        raise ValueError("non-numeric value") from None
    if not np.isfinite([*p, s]).all():
        raise ValueError("non-finite value")
    if p[3] <= 0 or p[4] <= 0:
        raise ValueError("opening and jaw must be positive")
    if k != -1 and k not in objects:
        raise ValueError(f"object {k} is not listed in 'objects'")
    return p, s, bool(row.get("positive", s >= 0.5)), k


def _row_line(path: Path, key: str, index: int) -> int | None:
    """Line where element `index` of the top-level list `key` starts."""
    text = path.read_text()
    start = text.find(f'"{key}"')
    pos = text.find("[", start) + 1 if start >= 0 else 0
    if pos <= 0:
        return None
    decoder = json.JSONDecoder()
    for i in range(index + 1):
        while pos < len(text) and text[pos] in " \t\r\n,":
            pos += 1
        if i == index:
            return text.count("\n", 0, pos) + 1
        try:
            _, pos = decoder.raw_decode(text, pos)
        except json.JSONDecodeError:
            return None
    return None
