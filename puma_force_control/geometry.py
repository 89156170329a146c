"""The thesis' surfaces and task geometry (chapter 5), shared by the simulator and the tasks.

Surfaces are boxes: a face (point, outward unit normal pointing toward the robot) with a
rectangular extent in the face and a thickness behind it. The planar task uses the wall x = 0.6 m
(fig. 5.1). The discontinuous surface (fig. 5.2) adds a second wall at 90 deg, the plane
y = SEAM_Y facing -u2, that closes the first wall along the vertical seam x = 0.6, y = SEAM_Y
(an inside corner): a circle centred on the seam lies half on each wall. Behind the seam both
boxes extend by their thickness, so the solid corner has no gap a tip could slip through. The
slotted wall (``planar_slot``) is the planar one with a through-slot across the line's path.
"""
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

WALL_X = 0.6          # thesis: the planar surface is 0.6 m from O_0 along u1
SEAM_Y = 0.1          # where the second plane of the discontinuous surface meets the wall
DESIRED_FORCE = 15.0  # N, thesis chapter 5
# Contact (thesis section 4.2): the simulator's defaults, and what implicit force control assumes.
SENSOR_STIFFNESS = 5000.0        # k_S (N/m)
ENVIRONMENT_STIFFNESS = 1.0e6    # k_E (N/m)
CONTACT_STIFFNESS = 1.0 / (1.0 / SENSOR_STIFFNESS + 1.0 / ENVIRONMENT_STIFFNESS)  # k_SE, eq. 4.16


@dataclass(frozen=True)
class Surface:
    """A compliant box face. ``normal`` points out of the material, toward the robot."""

    name: str
    point: tuple          # a point on the face, world (m)
    normal: tuple         # outward unit normal, world
    tangent_u: tuple      # first in-face axis
    extent_u: tuple       # (min, max) of (x - point) . tangent_u on the face (m)
    extent_v: tuple       # (min, max) along tangent_v = normal x tangent_u (m)
    thickness: float = 0.2

    def arrays(self):
        """point, normal, tangent_u, tangent_v as numpy arrays (computed once)."""
        return self._arrays

    @cached_property
    def _arrays(self):
        n = np.asarray(self.normal, float)
        u = np.asarray(self.tangent_u, float)
        return np.asarray(self.point, float), n, u, np.cross(n, u)

    def penetration(self, x) -> float:
        """Interference depth of point x into the box (m), 0 outside it."""
        (px, py, pz), n, u, v = self._planes
        dx, dy, dz = x[0] - px, x[1] - py, x[2] - pz
        depth = -(dx * n[0] + dy * n[1] + dz * n[2])
        su = dx * u[0] + dy * u[1] + dz * u[2]
        sv = dx * v[0] + dy * v[1] + dz * v[2]
        inside = (0.0 < depth <= self.thickness and self.extent_u[0] <= su <= self.extent_u[1]
                  and self.extent_v[0] <= sv <= self.extent_v[1])
        return depth if inside else 0.0

    @property
    def unit_normal(self) -> tuple:
        """The outward normal as a tuple of floats."""
        return self._planes[1]

    @cached_property
    def _planes(self):
        """The same vectors as plain tuples: scalar math is cheaper than numpy on 3-vectors."""
        return tuple(tuple(float(c) for c in a) for a in self._arrays)


@dataclass(frozen=True)
class TaskPlacement:
    """Where the thesis' tasks go in a robot's workspace (world, m): the wall x = wall_x, the paths
    centred at (wall_x, centre_y, centre_z), the discontinuous surface's corner wall at
    y = seam_y, and the tool's roll about its axis (the task orientations are the thesis' turned
    by it: a robot whose wrist prefers another roll). A robot's model file gives it (its
    ``task`` section); the simulator's surfaces and the trajectory's paths both take it."""

    wall_x: float = WALL_X
    centre_y: float = 0.0
    centre_z: float = 0.0
    seam_y: float = SEAM_Y
    tool_roll_deg: float = 0.0


def planar_wall(place: TaskPlacement = TaskPlacement(), cut_at_seam=False) -> Surface:
    """The wall x = wall_x (normal -u1) about the paths' centre; cut at the seam for the
    discontinuous surface."""
    return Surface(
        name="wall", point=(place.wall_x, place.centre_y, place.centre_z), normal=(-1.0, 0.0, 0.0),
        tangent_u=(0.0, 1.0, 0.0),
        extent_u=(-0.4, 0.4 if not cut_at_seam else place.seam_y - place.centre_y + 0.2),
        extent_v=(-0.4, 0.4))


def corner_wall(place: TaskPlacement = TaskPlacement()) -> Surface:
    """The second plane of fig. 5.2: y = seam_y, normal -u2, for x <= wall_x."""
    return Surface(
        name="corner_wall", point=(place.wall_x, place.seam_y, place.centre_z),
        normal=(0.0, -1.0, 0.0), tangent_u=(1.0, 0.0, 0.0), extent_u=(-0.4, 0.2),
        extent_v=(-0.4, 0.4))


# The slotted wall (added here, for the thesis' chapter-6 point that a task may lose contact): a
# vertical through-slot across the line task's path, 3 cm wide from the centre on, which the line
# crosses in 0.2 s.
SLOT_Y = 0.0
SLOT_WIDTH = 0.03
SURFACES = ("none", "planar", "discontinuous", "planar_slot")


def slotted_wall(place: TaskPlacement = TaskPlacement(), slot_y=SLOT_Y,
                 width=SLOT_WIDTH) -> list:
    """The wall in two parts with a through-slot y - centre_y in (slot_y, slot_y + width)."""
    wall = planar_wall(place)
    return [replace(wall, name="wall_below_slot", extent_u=(-0.4, slot_y)),
            replace(wall, name="wall_above_slot", extent_u=(slot_y + width, 0.4))]


def surfaces_for(kind: str, place: TaskPlacement = TaskPlacement()) -> list:
    """Surfaces of the sim parameter ``surface``: none | planar | discontinuous | planar_slot."""
    if kind == "none":
        return []
    if kind == "planar":
        return [planar_wall(place)]
    if kind == "discontinuous":
        return [planar_wall(place, cut_at_seam=True), corner_wall(place)]
    if kind == "planar_slot":
        return slotted_wall(place)
    raise ValueError(f"unknown surface {kind!r}: expected one of {', '.join(SURFACES)}")
