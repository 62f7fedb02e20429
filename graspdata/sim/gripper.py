"""A free-floating Robotiq-2F-85-sized parallel-jaw gripper driven by constraints, and the grasp trial.

A trial restores the saved scene, sweeps the open hand from a pre-grasp 5 cm back along the approach to the
grasp pose (any contact: "collision"), closes the fingers ("nothing_grasped" unless both touch the same
object), lifts 0.2 m and shakes ("slipped" unless the object is still between both fingers and lifted).
Every trial starts from the same saved state with empty contact caches (`World.restore`), so outcomes do not
depend on the order of trials.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files

import numpy as np

from graspdata.sim.world import TIME_STEP, World, pybullet

URDF = files("graspdata.sim") / "assets" / "gripper_2f85.urdf"
STROKE = 0.085
FINGER_WIDTH = 0.022
PARK = np.array([10.0, 10.0, 1.0])


@dataclass(frozen=True)
class TrialConfig:
    pregrasp: float = 0.05  # m back along the approach where the sweep starts
    sweep_samples: int = 6
    force: float = 20.0  # N per finger
    finger_speed: float = 0.2  # m/s per finger
    settle_steps: int = 12  # after the fingers have had time to close
    lift: float = 0.2  # m, straight up
    lift_steps: int = 60
    shake_amplitude: float = 0.01  # m, horizontal
    shake_steps: int = 40
    check_every: int = 10  # lift and shake stop early once the object has left the fingers
    min_rise: float = 0.15  # m the object must have risen with the hand

    def close_steps(self, half_opening: float) -> int:
        """Simulation steps to close fingers that start `half_opening` from the centre, and settle."""
        return int(np.ceil(half_opening / self.finger_speed / TIME_STEP)) + self.settle_steps

    def full_steps(self) -> int:
        """Simulation steps of a trial that closes from the full stroke and lifts to the end."""
        return self.close_steps(STROKE / 2) + self.lift_steps + self.shake_steps


@dataclass(frozen=True)
class Outcome:
    """Result of one trial: success, the reason ("success" or a failure) and the grasped body (-1 none)."""

    success: bool
    reason: str
    body: int = -1


def quaternion(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) quaternion of a rotation matrix."""
    m = np.asarray(rotation, dtype=np.float64)
    w = np.sqrt(max(0.0, 1 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1 + m[0, 0] - m[1, 1] - m[2, 2])) / 2, m[2, 1] - m[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1 - m[0, 0] + m[1, 1] - m[2, 2])) / 2, m[0, 2] - m[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1 - m[0, 0] - m[1, 1] + m[2, 2])) / 2, m[1, 0] - m[0, 1])
    return float(x), float(y), float(z), float(w)


class Gripper:
    """The gripper in a world. Call `snapshot()` once the scene is built; then `trial()` as often as needed."""

    def __init__(self, world: World, config: TrialConfig | None = None):
        self.world = world
        self.config = config or TrialConfig()
        bc = world.bc
        self.body = bc.loadURDF(str(URDF), PARK.tolist(), useFixedBase=False)
        self.fingers = (0, 1)
        self.constraint = bc.createConstraint(
            self.body, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], PARK.tolist()
        )
        self.state = -1

    def snapshot(self) -> None:
        """Remember the world as it is now; every trial starts from here."""
        bc = self.world.bc
        if self.state >= 0:
            bc.removeState(self.state)
        self._place(PARK, np.eye(3), 0.0)
        self._hold(PARK, np.eye(3))
        self.state = bc.saveState()

    def trial(self, pose: np.ndarray, opening: float) -> Outcome:
        """Execute a grasp at world pose `pose` (gripper frame, see module doc) with metric `opening`."""
        if self.state < 0:
            self.snapshot()
        cfg = self.config
        self.world.restore(self.state)
        rot, pos = pose[:3, :3], pose[:3, 3]
        half = float(np.clip(opening / 2, 0.0, STROKE / 2))
        for back in np.linspace(cfg.pregrasp, 0.0, cfg.sweep_samples):
            self._place(pos - back * rot[:, 2], rot, half)
            if self._touching():
                return Outcome(False, "collision")
        self._hold(pos, rot)
        self._drive(0.0)
        self.world.step(cfg.close_steps(half))
        body = self._grasped()
        if body < 0:
            return Outcome(False, "nothing_grasped")
        start = self.world.pose(body)[0][2]
        held = self._lift(pos, rot, body) and self.world.pose(body)[0][2] - start >= cfg.min_rise
        return Outcome(True, "success", body) if held else Outcome(False, "slipped", body)

    def _place(self, pos: np.ndarray, rot: np.ndarray, half: float) -> None:
        bc = self.world.bc
        bc.resetBasePositionAndOrientation(self.body, pos.tolist(), quaternion(rot))
        bc.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0])
        for j in self.fingers:
            bc.resetJointState(self.body, j, half, 0.0)
        self._drive(half)

    def _drive(self, target: float) -> None:
        for j in self.fingers:
            self.world.bc.setJointMotorControl2(
                self.body,
                j,
                pybullet.POSITION_CONTROL,
                targetPosition=target,
                force=self.config.force,
                maxVelocity=self.config.finger_speed,
            )

    def _hold(self, pos: np.ndarray, rot: np.ndarray) -> None:
        self.world.bc.changeConstraint(
            self.constraint, pos.tolist(), jointChildFrameOrientation=quaternion(rot), maxForce=500
        )

    def _touching(self) -> bool:
        bc = self.world.bc
        for other in self.world.bodies():
            if other != self.body and bc.getClosestPoints(self.body, other, 0.0):
                return True
        return False

    def _grasped(self) -> int:
        """The object both fingers touch (-1 none); the table does not count."""
        bc = self.world.bc
        touched = [
            {c[2] for c in bc.getContactPoints(bodyA=self.body, linkIndexA=j)} - {self.world.table}
            for j in self.fingers
        ]
        both = sorted(touched[0] & touched[1])
        return both[0] if both else -1

    def _lift(self, pos: np.ndarray, rot: np.ndarray, body: int) -> bool:
        """Lift straight up, then shake sideways; False as soon as `body` is no longer between the fingers."""
        cfg = self.config
        up = np.array([0.0, 0.0, 1.0])
        side = np.array([rot[0, 1], rot[1, 1], 0.0])
        side /= np.linalg.norm(side) or 1.0
        path = [
            pos + cfg.lift * (1 - np.cos(np.pi * k / cfg.lift_steps)) / 2 * up
            for k in range(1, cfg.lift_steps + 1)
        ]
        top = pos + cfg.lift * up
        path += [
            top + cfg.shake_amplitude * np.sin(4 * np.pi * k / cfg.shake_steps) * side
            for k in range(1, cfg.shake_steps + 1)
        ]
        for k, target in enumerate(path, 1):
            self._hold(target, rot)
            self.world.step()
            if k % cfg.check_every == 0 and self._grasped() != body:
                return False
        return self._grasped() == body
