"""An ArUco marker plate on the simulated gripper, seen by the fixed camera: the hand-eye calibration rig.

The plate is a thin square whose front face carries the marker (cv2.aruco.generateImageMarker) inside a white
quiet zone one module wide. It is mounted on the back of the palm, facing away from the fingers, and moves
with the gripper. The plate is an OBJ mesh with explicit texture coordinates: PyBullet's box shapes map
textures differently in the EGL and the tiny renderer. Mesh and texture are written to a temporary folder
while they load.

Marker frame (OpenCV's, as cv2.solvePnP's SOLVEPNP_IPPE_SQUARE expects): origin at the centre of the black
square on the front face, x to the right and y up as the marker image is drawn, z out of the face.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from graspdata.sim.gripper import PARK, STROKE, URDF, quaternion
from graspdata.sim.world import World, pybullet

DICTIONARY = cv2.aruco.DICT_4X4_50
MARKER_ID = 0
MODULE = 0.0125  # m: one cell of the marker's 6 x 6 grid (4 x 4 bits in a black border)
SIDE = 6 * MODULE  # m: the black square, the marker's side length
PLATE = SIDE + 2 * MODULE  # m: the plate, with a white margin one module wide
THICKNESS = 0.002  # m
TEXTURE_MODULE_PX = 32
PALM_BACK = 0.09  # m behind the fingertips (graspdata/sim/assets/gripper_2f85.urdf)


def _mount() -> np.ndarray:
    """Marker-to-gripper pose: on the back of the palm, z pointing back (against the approach)."""
    pose = np.diag([1.0, -1.0, -1.0, 1.0])  # 180 degrees about the gripper's closing axis
    pose[2, 3] = -(PALM_BACK + THICKNESS)
    return pose


MOUNT = _mount()

# The plate: front face at z = 0 with the texture over it, back face at z = -1 (scaled to THICKNESS),
# sides in the texture's white margin. Unit square; meshScale sizes it.
PLATE_OBJ = """\
mtllib plate.mtl
usemtl marker
v -0.5 -0.5 0
v 0.5 -0.5 0
v 0.5 0.5 0
v -0.5 0.5 0
v -0.5 -0.5 -1
v 0.5 -0.5 -1
v 0.5 0.5 -1
v -0.5 0.5 -1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.02 0.02
vn 0 0 1
vn 0 0 -1
vn 0 -1 0
vn 1 0 0
vn 0 1 0
vn -1 0 0
f 1/1/1 2/2/1 3/3/1
f 1/1/1 3/3/1 4/4/1
f 5/5/2 7/5/2 6/5/2
f 5/5/2 8/5/2 7/5/2
f 1/5/3 5/5/3 6/5/3
f 1/5/3 6/5/3 2/5/3
f 2/5/4 6/5/4 7/5/4
f 2/5/4 7/5/4 3/5/4
f 3/5/5 7/5/5 8/5/5
f 3/5/5 8/5/5 4/5/5
f 4/5/6 8/5/6 5/5/6
f 4/5/6 5/5/6 1/5/6
"""

# The texture comes with the mesh, as a URDF's do: after a reused EGL client's resetSimulation, an id from
# loadTexture can name a texture of an earlier scene (a capture's duck was drawn on the plate, measured)
PLATE_MTL = "newmtl marker\nKd 1 1 1\nmap_Kd marker.png\n"


def dictionary() -> cv2.aruco.Dictionary:
    return cv2.aruco.getPredefinedDictionary(DICTIONARY)


def texture() -> np.ndarray:
    """The plate's face as an 8-bit grey image: the marker with a white margin one module wide."""
    marker = cv2.aruco.generateImageMarker(dictionary(), MARKER_ID, 6 * TEXTURE_MODULE_PX)
    pad = TEXTURE_MODULE_PX
    return cv2.copyMakeBorder(marker, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)


def object_points() -> np.ndarray:
    """The black square's corners in the marker frame, in the order the detector reports them."""
    h = SIDE / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


class MarkerRig:
    """The gripper (drawn only: no physics, fingers open) carrying the marker plate, in a world."""

    def __init__(self, world: World):
        self.world = world
        bc = world.bc
        self.gripper = bc.loadURDF(str(URDF), PARK.tolist(), useFixedBase=True)
        for joint in (0, 1):
            bc.resetJointState(self.gripper, joint, STROKE / 2)
        with tempfile.TemporaryDirectory(prefix="graspkit-marker-") as tmp:
            mesh = Path(tmp) / "plate.obj"
            mesh.write_text(PLATE_OBJ)
            (Path(tmp) / "plate.mtl").write_text(PLATE_MTL)
            cv2.imwrite(str(Path(tmp) / "marker.png"), texture())
            shape = bc.createVisualShape(
                pybullet.GEOM_MESH, fileName=str(mesh), meshScale=[PLATE, PLATE, THICKNESS]
            )
            self.plate = bc.createMultiBody(0, -1, shape, basePosition=PARK.tolist())

    def place(self, gripper_pose: np.ndarray) -> None:
        """Move the gripper to a world pose (4x4 gripper-to-world) and the plate with it."""
        for body, pose in ((self.gripper, gripper_pose), (self.plate, gripper_pose @ MOUNT)):
            self.world.bc.resetBasePositionAndOrientation(
                body, pose[:3, 3].tolist(), quaternion(pose[:3, :3])
            )


def marker_pose(gripper_pose: np.ndarray) -> np.ndarray:
    """Marker-to-world pose of the marker on a gripper at `gripper_pose` (the simulator's truth)."""
    return gripper_pose @ MOUNT


def corners_in_world(gripper_pose: np.ndarray) -> np.ndarray:
    """(4, 3) world coordinates of the plate's corners (for keeping the whole plate in view)."""
    h = PLATE / 2
    plate = np.array([[-h, h, 0.0, 1.0], [h, h, 0.0, 1.0], [h, -h, 0.0, 1.0], [-h, -h, 0.0, 1.0]])
    return (plate @ marker_pose(gripper_pose).T)[:, :3]
