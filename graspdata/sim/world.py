"""A headless PyBullet client with a table, and the renderer it draws with."""

from __future__ import annotations

import atexit
import contextlib
import functools
import os
import pkgutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from graspdata.errors import GraspDataError

RENDERERS = ("auto", "egl", "tiny")
TIME_STEP = 1.0 / 240.0
SOLVER_ITERATIONS = 20  # PyBullet's 50 doubles the cost; trial outcomes agree 93-100% (bench/sim.py)
TABLE_SIZE = 1.5
TABLE_COLOUR = (0.62, 0.52, 0.42, 1.0)
FLOOR_DEPTH = 0.75  # m the floor lies below the table top (seen past the table's edge by high, wide cameras)
FLOOR_SIZE = 10.0
FLOOR_COLOUR = (0.38, 0.36, 0.33, 1.0)
APART = 10.0  # m between bodies (and from the table) while restore() empties the collision pipeline


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence what PyBullet's C code prints on stdout/stderr (build banner, EGL vendor lines)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        os.dup2(null.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


with quiet():
    import pybullet
    from pybullet_utils.bullet_client import BulletClient


_IDLE_EGL: list[BulletClient] = []  # closed EGL clients, kept for reuse (see World.close)
_EGL_CLIENTS: list[BulletClient] = []


@atexit.register
def _disconnect_all() -> None:
    """Disconnect EGL clients quietly at exit (the plugin prints a farewell line otherwise)."""
    with quiet():
        for bc in _EGL_CLIENTS:
            if bc.isConnected():
                bc.disconnect()


class World:
    """One DIRECT client. `renderer` is "egl" (hardware-path renderer plugin, software GL), "tiny" or "auto".

    The EGL plugin is loaded at connection time, before any body exists (it renders blank depth otherwise).
    Disconnecting one EGL client crashes the next render of any other in the process, so `close()` keeps an
    EGL client for the next World instead of disconnecting it. A new EGL client draws one shadowed image at
    once: its first shadowed render comes out unlike every later one of the same scene (measured).
    """

    def __init__(self, renderer: str = "auto"):
        self.bc: BulletClient | None = None  # before any raise: __del__ closes it
        if renderer not in RENDERERS:
            raise ValueError(f"renderer must be one of {RENDERERS}, not {renderer!r}")
        if renderer != "tiny" and _IDLE_EGL:
            self.bc, self.renderer = _IDLE_EGL.pop(), "egl"
        else:
            with quiet():
                self.bc = BulletClient(connection_mode=pybullet.DIRECT)
                self.renderer = self._load_renderer(renderer)
        self.table = -1
        self.flat_table = False  # reset() gives the table a flat-shaded visual (see _table_visual)
        self.reset()

    def _load_renderer(self, renderer: str) -> str:
        if renderer == "tiny":
            return "tiny"
        loader = pkgutil.get_loader("eglRenderer")
        plugin = -1 if loader is None else self.bc.loadPlugin(loader.get_filename(), "_eglRendererPlugin")
        if plugin >= 0:
            _EGL_CLIENTS.append(self.bc)
            self.bc.getCameraImage(8, 8, shadow=1, renderer=pybullet.ER_BULLET_HARDWARE_OPENGL)  # see above
            return "egl"
        if renderer == "egl":
            raise RuntimeError("the EGL renderer plugin could not be loaded")
        return "tiny"

    @property
    def pixel_shift(self) -> tuple[float, float]:
        """Principal-point correction: the tiny renderer samples pixel corners, not centres (measured)."""
        return (-0.5, 0.5) if self.renderer == "tiny" else (0.0, 0.0)

    @property
    def renderer_flag(self) -> int:
        return pybullet.ER_BULLET_HARDWARE_OPENGL if self.renderer == "egl" else pybullet.ER_TINY_RENDERER

    def reset(self) -> None:
        """An empty world: gravity, a fixed time step and a table whose top is the plane z = 0."""
        bc = self.bc
        bc.resetSimulation()
        bc.setGravity(0, 0, -9.81)
        bc.setPhysicsEngineParameter(
            fixedTimeStep=TIME_STEP, numSolverIterations=SOLVER_ITERATIONS, deterministicOverlappingPairs=1
        )
        half = [TABLE_SIZE / 2, TABLE_SIZE / 2, 0.01]
        shape = bc.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        visual = self._table_visual(half)
        self.table = bc.createMultiBody(0, shape, visual, basePosition=[0, 0, -0.01])
        bc.changeDynamics(self.table, -1, lateralFriction=0.8)

    def _table_visual(self, half: list[float]) -> int:
        """The table's look: PyBullet's box, or (flat_table) a box mesh with one normal per face.

        PyBullet's box has vertex normals pointing out of its corners, so its top is lit like a sphere: light
        from anywhere but straight above splits it into two differently shaded triangles. The flat box is lit
        as a plane and renders the same segmentation and the same depth (a few pixels may differ by one step
        of the depth buffer).
        """
        if not self.flat_table:
            return self.bc.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=TABLE_COLOUR)
        return self.bc.createVisualShape(
            pybullet.GEOM_MESH,
            fileName=str(flat_box_obj(tuple(2 * h for h in half))),
            rgbaColor=TABLE_COLOUR,
        )

    def add_floor(self) -> int:
        """A visual-only floor FLOOR_DEPTH below the table top (no collision shape); returns its body id."""
        bc = self.bc
        visual = bc.createVisualShape(
            pybullet.GEOM_MESH,
            fileName=str(flat_box_obj((FLOOR_SIZE, FLOOR_SIZE, 0.01))),
            rgbaColor=FLOOR_COLOUR,
        )
        return bc.createMultiBody(0, -1, visual, basePosition=[0, 0, -FLOOR_DEPTH - 0.005])

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.bc.stepSimulation()

    def restore(self, state: int) -> None:
        """Return to a `saveState()` snapshot, the collision pipeline's state included.

        PyBullet's `restoreState` puts back the bodies and the saved contact points but leaves the rest of
        the collision pipeline as it finds it (the overlapping pairs, their contact manifolds and algorithms
        from whatever ran since the save), and the next steps depend on it: a trial's outcome depended on the
        trials before it. Collision detection with every body far from every other first empties all of
        that, so every restore starts from the same state.
        """
        bc = self.bc
        for i, body in enumerate(self.bodies(), 1):
            if body != self.table:
                bc.resetBasePositionAndOrientation(body, [APART * i, APART, APART], [0, 0, 0, 1])
        bc.performCollisionDetection()
        bc.restoreState(state)

    def bodies(self) -> list[int]:
        return [self.bc.getBodyUniqueId(i) for i in range(self.bc.getNumBodies())]

    def pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """Position and quaternion (x, y, z, w) of a body's base."""
        pos, orn = self.bc.getBasePositionAndOrientation(body)
        return np.asarray(pos), np.asarray(orn)

    def close(self) -> None:
        """Release the client (an EGL one is emptied and kept for the next World of this process)."""
        if self.bc is None:
            return
        bc, self.bc = self.bc, None
        if not bc.isConnected():
            return
        if self.renderer == "egl":
            bc.resetSimulation()
            _IDLE_EGL.append(bc)
        else:
            with quiet():
                bc.disconnect()

    def __del__(self) -> None:
        if not sys.is_finalizing():
            self.close()


_FACES = (  # (normal, corner indices counter-clockwise seen from outside) of a box's faces
    ((0, 0, 1), (4, 5, 6, 7)),
    ((0, 0, -1), (0, 3, 2, 1)),
    ((1, 0, 0), (1, 2, 6, 5)),
    ((-1, 0, 0), (0, 4, 7, 3)),
    ((0, 1, 0), (3, 7, 6, 2)),
    ((0, -1, 0), (0, 1, 5, 4)),
)


@functools.cache
def flat_box_obj(size: tuple[float, float, float]) -> Path:
    """A box of `size` (m) centred on its origin as a Wavefront OBJ with one normal per face, written once to
    the temporary folder (one file per size: PyBullet reuses a mesh file's first scale for every later one)."""
    sx, sy, sz = (s / 2 for s in size)
    corners = [(x, y, z) for z in (-sz, sz) for y in (-sy, sy) for x in (-sx, sx)]
    corners = [corners[i] for i in (0, 1, 3, 2, 4, 5, 7, 6)]  # counter-clockwise rings at z = -0.5, +0.5
    lines = [f"v {x} {y} {z}" for x, y, z in corners]
    lines += [f"vn {x} {y} {z}" for (x, y, z), _ in _FACES]
    for n, (_, (a, b, c, d)) in enumerate(_FACES, 1):
        lines += [f"f {a + 1}//{n} {b + 1}//{n} {c + 1}//{n}", f"f {a + 1}//{n} {c + 1}//{n} {d + 1}//{n}"]
    text = "\n".join(lines) + "\n"
    name = "x".join(f"{s:g}" for s in size)
    path = Path(tempfile.gettempdir()) / f"graspkit-flat-box-{name}-{os.getuid()}.obj"
    if not path.is_file() or path.read_text() != text:
        tmp = path.with_name(f".{path.name}.{os.getpid()}")
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def resolve_renderer(requested: str) -> str:
    """The renderer this machine draws with for `requested` ("auto" resolved), as runs record it."""
    try:
        world = World(requested)
    except RuntimeError as exc:
        raise GraspDataError(f"--renderer {requested}: {exc}") from None
    try:
        return world.renderer
    finally:
        world.close()
