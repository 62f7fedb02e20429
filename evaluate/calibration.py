"""Hand-eye calibration in simulation (the paper's section IV-B): the camera-to-base transform from a marker.

Eye-to-hand: the camera is fixed and an ArUco marker rides on the gripper (graspdata.sim.marker). From N
gripper poses (the robot's gripper-to-base transforms, exact) the camera sees the marker; cv2.aruco detects
its corners (optionally perturbed by Gaussian pixel noise), cv2.solvePnP (SOLVEPNP_IPPE_SQUARE, the known K)
gives its pose in the camera, and cv2.calibrateHandEye, given the base-to-gripper inverses as OpenCV documents
for eye-to-hand, solves AX = XB for the camera-to-base transform X, with each solver OpenCV offers. The
simulated world is the robot base frame, so each solution is compared with the camera's true pose.

Without the truth (a real robot), a solution is judged by its spread: the marker-to-gripper transforms it
implies, one per view, should agree; `auto` picks the solver with the smallest translation spread.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np

from graspdata.atomic import write_text
from graspdata.errors import GraspDataError
from graspdata.sim import marker
from graspdata.sim.camera import Camera, CameraConfig
from graspdata.sim.world import World

SOLVERS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
FORMAT = "graspkit-calibration"
VERSION = 1
DISTANCE = (0.25, 0.45)  # m: the marker's camera_z range
TILT_DEG = (20.0, 45.0)  # the marker's normal against the line of sight to the camera: near-frontal views
# leave a square's tilt ambiguous (0.5 px of corner noise turns a frontal 75 mm marker by ~5 degrees)
MARGIN_PX = 10  # the whole plate stays this far inside the image
MAX_DRAWS = 1000  # pose draws per wanted view before giving up


@dataclass(frozen=True)
class Settings:
    poses: int = 20
    noise: float = 0.0  # px: std of the Gaussian noise added to each detected corner coordinate
    seed: int = 0
    solver: str = "auto"  # one of SOLVERS, or auto (the smallest spread)
    camera: CameraConfig = field(default_factory=CameraConfig)
    jitter: bool = False  # a camera pose drawn from the seed instead of the nominal one
    renderer: str = "auto"


@dataclass(frozen=True)
class View:
    """One calibration view: where the robot put the gripper and where the camera saw the marker."""

    gripper: np.ndarray  # 4x4 gripper-to-base (world)
    marker: np.ndarray  # 4x4 marker-to-camera, from solvePnP
    corners: np.ndarray  # (4, 2) detected corners in pixels, noise included


def sample_pose(camera: Camera, rng: np.random.Generator) -> np.ndarray:
    """A gripper pose whose marker faces the camera (tilted by TILT_DEG) with the whole plate in view."""
    for _ in range(MAX_DRAWS):
        u = rng.uniform(MARGIN_PX, camera.width - MARGIN_PX)
        v = rng.uniform(MARGIN_PX, camera.height - MARGIN_PX)
        centre = camera.backproject(u, v, rng.uniform(*DISTANCE))
        normal = _tilted(camera.pose[:3, 3] - centre, rng)
        pose = np.eye(4)
        pose[:3, :3] = _frame_about(normal, rng.uniform(0, 2 * np.pi))
        pose[:3, 3] = centre
        gripper = pose @ np.linalg.inv(marker.MOUNT)
        if _in_view(camera, marker.corners_in_world(gripper)):
            return gripper
    raise GraspDataError(f"no marker pose inside the camera's view in {MAX_DRAWS} draws")


def _tilted(direction: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A unit vector TILT_DEG away from `direction`, about a random axis."""
    d = direction / np.linalg.norm(direction)
    axis = np.cross(d, rng.normal(size=3))
    axis /= np.linalg.norm(axis)
    angle = np.deg2rad(rng.uniform(*TILT_DEG))
    return cv2.Rodrigues(axis * angle)[0] @ d


def _frame_about(z: np.ndarray, spin: float) -> np.ndarray:
    """A rotation whose z axis is `z`, turned by `spin` about it."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(z, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(z, e1)
    x = np.cos(spin) * e1 + np.sin(spin) * e2
    return np.stack([x, np.cross(z, x), z], axis=1)


def _in_view(camera: Camera, points: np.ndarray) -> bool:
    u, v, z = camera.project(points).T
    inside = (u >= MARGIN_PX) & (u <= camera.width - 1 - MARGIN_PX)
    inside &= (v >= MARGIN_PX) & (v <= camera.height - 1 - MARGIN_PX)
    return bool(inside.all() and (z > camera.near).all())


def detect(
    rgb: np.ndarray, K: np.ndarray, noise: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray] | None:
    """(marker-to-camera 4x4, corners px) of the marker in an RGB image; None when it is not found."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(marker.dictionary(), params)
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    found = (
        [] if ids is None else [c for c, i in zip(corners, ids.ravel(), strict=True) if i == marker.MARKER_ID]
    )
    if len(found) != 1:
        return None
    pixels = found[0].reshape(4, 2).astype(np.float64)
    if noise > 0:
        pixels = pixels + rng.normal(0.0, noise, pixels.shape)
    ok, rvec, tvec = cv2.solvePnP(marker.object_points(), pixels, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok:
        return None
    return _homogeneous(cv2.Rodrigues(rvec)[0], tvec), pixels


def _homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = np.ravel(translation)
    return pose


def collect(
    world: World, camera: Camera, settings: Settings, poses: np.random.Generator, noise: np.random.Generator
) -> list[View]:
    """Move the gripper to `settings.poses` random poses and detect the marker in each rendered image.

    Poses and pixel noise draw from separate generators: the same seed gives the same poses at any noise.
    """
    rig = marker.MarkerRig(world)
    views = []
    for _ in range(settings.poses * 10):
        gripper = sample_pose(camera, poses)
        rig.place(gripper)
        seen = detect(camera.render(world).rgb, camera.K, settings.noise, noise)
        if seen is not None:
            views.append(View(gripper, *seen))
        if len(views) == settings.poses:
            return views
    raise GraspDataError(f"the marker was found in only {len(views)} of {settings.poses * 10} views")


def solve(views: list[View], solver: str) -> np.ndarray:
    """Camera-to-base (4x4) from the views by AX = XB (eye-to-hand: base-to-gripper in, camera-to-base out)."""
    base_to_gripper = [np.linalg.inv(v.gripper) for v in views]
    rotation, translation = cv2.calibrateHandEye(
        [b[:3, :3] for b in base_to_gripper],
        [b[:3, 3] for b in base_to_gripper],
        [v.marker[:3, :3] for v in views],
        [v.marker[:3, 3] for v in views],
        method=SOLVERS[solver],
    )
    return _homogeneous(rotation, translation)


def pose_error(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """(translation error in mm, rotation error in degrees) of one rigid transform against another."""
    mm = float(np.linalg.norm(estimate[:3, 3] - truth[:3, 3]) * 1000)
    return mm, _angle_deg(estimate[:3, :3].T @ truth[:3, :3])


def _angle_deg(rotation: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1.0, 1.0))))


def spread(views: list[View], camera_to_base: np.ndarray) -> tuple[float, float]:
    """RMS disagreement (mm, degrees) of the marker-to-gripper transforms the views imply under a solution,
    about their mean (the rotations' chordal mean)."""
    mounts = [np.linalg.inv(v.gripper) @ camera_to_base @ v.marker for v in views]
    positions = np.array([m[:3, 3] for m in mounts])
    mm = float(np.sqrt(((positions - positions.mean(0)) ** 2).sum(1).mean()) * 1000)
    u, _, vt = np.linalg.svd(sum(m[:3, :3] for m in mounts))
    mean = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    deg = float(np.sqrt(np.mean([_angle_deg(mean.T @ m[:3, :3]) ** 2 for m in mounts])))
    return mm, deg


def calibrate(settings: Settings) -> dict:
    """Run the whole procedure; the CALIB.json content (every solver's result and error, the views)."""
    camera_rng, pose_rng, noise_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(settings.seed).spawn(3)
    )
    camera = Camera.from_config(settings.camera, camera_rng if settings.jitter else None)
    world = World(settings.renderer)
    try:
        views = collect(world, camera, settings, pose_rng, noise_rng)
        renderer = world.renderer
    finally:
        world.close()
    solutions = {}
    for name in SOLVERS:
        estimate = solve(views, name)
        (mm, deg), (spread_mm, spread_deg) = pose_error(estimate, camera.pose), spread(views, estimate)
        solutions[name] = {
            "camera_to_world": estimate.tolist(),
            "error_mm": mm,
            "error_deg": deg,
            "spread_mm": spread_mm,
            "spread_deg": spread_deg,
        }
    chosen = settings.solver
    if chosen == "auto":
        chosen = min(solutions, key=lambda name: solutions[name]["spread_mm"])
    return {
        "format": FORMAT,
        "version": VERSION,
        "camera_to_world": solutions[chosen]["camera_to_world"],
        "solver": chosen,
        "solvers": solutions,
        "truth": camera.pose.tolist(),
        "settings": {**asdict(settings), "renderer": renderer, "marker": _marker_settings()},
        "views": [
            {
                "gripper_to_world": v.gripper.tolist(),
                "marker_to_camera": v.marker.tolist(),
                "corners_px": v.corners.tolist(),
            }
            for v in views
        ],
    }


def _marker_settings() -> dict:
    return {
        "dictionary": "DICT_4X4_50",
        "id": marker.MARKER_ID,
        "side_m": marker.SIDE,
        "marker_to_gripper": marker.MOUNT.tolist(),
    }


def table(result: dict) -> str:
    """The solvers' errors against the truth, as terminal lines."""
    lines = [f"{'solver':<11} {'error mm':>9} {'error deg':>10} {'spread mm':>10} {'spread deg':>11}"]
    for name, row in result["solvers"].items():
        mark = "  <- chosen" if name == result["solver"] else ""
        lines.append(
            f"{name:<11} {row['error_mm']:9.2f} {row['error_deg']:10.3f} {row['spread_mm']:10.2f} "
            f"{row['spread_deg']:11.3f}{mark}"
        )
    return "\n".join(lines)


def write_calibration(path: Path, result: dict) -> None:
    """Write CALIB.json atomically (a temporary name, renamed when complete)."""
    try:
        write_text(Path(path), json.dumps(result, indent=1) + "\n")
    except OSError as exc:
        raise GraspDataError(f"cannot write the calibration ({exc.strerror or exc})", path) from None


def load_calibration(path: str | Path) -> np.ndarray:
    """The camera-to-world 4x4 matrix of a CALIB.json; a one-line GraspDataError for a bad file."""
    try:
        record = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise GraspDataError("no such calibration file", path) from None
    except OSError as exc:
        raise GraspDataError(f"cannot read the calibration ({exc.strerror or exc})", path) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        line = getattr(exc, "lineno", None)
        raise GraspDataError("is not valid JSON", path, line) from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise GraspDataError(f'is not a calibration file (no "format": "{FORMAT}")', path)
    if record.get("version") != VERSION:
        raise GraspDataError(f"calibration version {record.get('version')!r} is not supported", path)
    return _rigid(record.get("camera_to_world"), path)


def _rigid(value, path) -> np.ndarray:
    """A 4x4 rigid transform from JSON, or a one-line error."""
    try:
        matrix = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        matrix = np.zeros(0)
    if matrix.shape != (4, 4) or not np.isfinite(matrix).all():
        raise GraspDataError('"camera_to_world" must be a 4x4 matrix of finite numbers', path)
    rotation = matrix[:3, :3]
    rigid = np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) and np.linalg.det(rotation) > 0
    if not rigid or not np.allclose(matrix[3], [0, 0, 0, 1]):
        raise GraspDataError('"camera_to_world" is not a rigid transform (rotation and translation)', path)
    return matrix
