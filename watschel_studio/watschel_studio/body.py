"""The robot as the studio draws it: forward kinematics of urdf/watschel.urdf (yourdfpy, mimic joints
included), the hip placed as the kinematic model stands, the whole-body CoM, gCoM and the support
lines of the feet. No GUI; `app.py` puts a BodyFrame into the viser scene.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
import yourdfpy

from watschel_core.config import ConfigError, Geometry, load_geometry
from watschel_core.names import JOINT_NAMES
from watschel_ik.kinematics import forward
from watschel_sim.description import description_dir

from .editing import StudioError


def default_urdf() -> Path:
    """$WATSCHEL_URDF, else watschel.urdf in the robot description folder (watschel_sim.description)."""
    env = os.environ.get("WATSCHEL_URDF")
    if env:
        return Path(env)
    try:
        return description_dir() / "watschel.urdf"
    except ConfigError as e:
        raise StudioError(f"cannot find urdf/watschel.urdf (set WATSCHEL_URDF): {e}") from None


def rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def quat_to_matrix(wxyz) -> np.ndarray:
    w, x, y, z = np.asarray(wxyz, float) / np.linalg.norm(wxyz)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """wxyz of a rotation matrix (Shepperd's method)."""
    m = np.asarray(r, float)
    t = np.trace(m)
    if t > 0:
        s = 2 * math.sqrt(1 + t)
        q = [s / 4, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * math.sqrt(1 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = s / 4
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    return q if q[0] >= 0 else -q


@dataclass
class BodyFrame:
    """Where everything is for one robot state, world frame (x forward, y left, z up), metres."""

    base_rotation: np.ndarray   # (3, 3) hip frame
    base_position: np.ndarray   # (3,) hip centre
    com: np.ndarray             # (3,) whole-body centre of mass
    support: list               # per foot touching the floor: (2, 3) ends of its contact line
    feet_low: np.ndarray        # (2,) lowest sole point z of the right, left foot
    feet: np.ndarray            # (2, 3) right, left ankle (end of the lower link, foot link origin)

    @property
    def gcom(self) -> np.ndarray:
        """Ground projection of the CoM (x, y)."""
        return self.com[:2].copy()

    @property
    def base_wxyz(self) -> np.ndarray:
        return matrix_to_quat(self.base_rotation)


class RobotBody:
    """Forward kinematics of urdf/watschel.urdf (yourdfpy, mimic joints included) for drawing.

    `stand(joints, alpha)` places the hip as the kinematic model does: hip bar rolled by alpha about
    x (paper eq. 4), the middle between the two ankles above the origin, lowest sole point on the
    floor (z = 0).
    """

    CONTACT_TOL = 0.0005  # m: sole points this close to the floor form the contact line

    def __init__(self, urdf_path: str | os.PathLike | None = None):
        self.path = Path(urdf_path) if urdf_path is not None else default_urdf()
        try:
            self.urdf = yourdfpy.URDF.load(self.path, build_scene_graph=True, load_meshes=True,
                                           filename_handler=partial(yourdfpy.filename_handler_magic,
                                                                    dir=self.path.parent))
        except Exception as e:  # yourdfpy raises many kinds for a broken file
            raise StudioError(f"cannot load URDF {self.path}: {e}") from None
        names = list(self.urdf.actuated_joint_names)
        missing = [n for n in JOINT_NAMES if n not in names]
        if missing:
            raise StudioError(f"{self.path}: actuated joint(s) {missing} missing; have {names}")
        self._order = [names.index(n) for n in JOINT_NAMES]
        self._ncfg = len(names)
        self.links = [(lk.name, float(lk.inertial.mass), np.asarray(lk.inertial.origin, float)[:3, 3])
                      for lk in self.urdf.robot.links if lk.inertial is not None and lk.inertial.mass]
        self.mass = sum(m for _, m, _ in self.links)
        self.foot_links = ("right_foot", "left_foot")
        parents = self.urdf.scene.graph.transforms.parents
        self._sole = {}
        for foot in self.foot_links:
            pts = []
            for geom, parent in parents.items():
                if parent == foot and geom in self.urdf.scene.geometry:
                    t = self.urdf.get_transform(geom, foot)
                    v = np.asarray(self.urdf.scene.geometry[geom].vertices, float)
                    pts.append(v @ t[:3, :3].T + t[:3, 3])
            if not pts:
                raise StudioError(f"{self.path}: link '{foot}' has no visual mesh to find its sole")
            self._sole[foot] = np.concatenate(pts)

    def cfg(self, joints) -> np.ndarray:
        c = np.zeros(self._ncfg)
        c[self._order] = np.asarray(joints, float).reshape(4)
        return c

    def frame(self, joints, rotation, position) -> BodyFrame:
        """Everything in world coordinates for joint angles and a hip placement."""
        self.urdf.update_cfg(self.cfg(joints))
        rotation, position = np.asarray(rotation, float), np.asarray(position, float)
        com = np.zeros(3)
        for link, m, c in self.links:
            t = self.urdf.get_transform(link)
            com += m * (rotation @ (t[:3, :3] @ c + t[:3, 3]) + position)
        com /= self.mass
        support, low, ankles = [], [], []
        for foot in self.foot_links:
            t = self.urdf.get_transform(foot)
            ankles.append(rotation @ t[:3, 3] + position)
            w = (self._sole[foot] @ t[:3, :3].T + t[:3, 3]) @ rotation.T + position
            zmin = float(w[:, 2].min())
            low.append(zmin)
            if zmin < self.CONTACT_TOL:
                line = w[w[:, 2] < zmin + self.CONTACT_TOL]
                y = float(line[:, 1].mean())  # the line along x through the touching sole points
                support.append(np.array([[line[:, 0].min(), y, 0.0], [line[:, 0].max(), y, 0.0]]))
        return BodyFrame(rotation, position, com, support, np.array(low), np.array(ankles))

    def stand(self, joints, alpha: float | None = None, geometry: Geometry | None = None) -> BodyFrame:
        """The kinematic model's placement: hip rolled by alpha (from FK if None), soles on the floor."""
        if alpha is None:
            alpha = float(forward(joints, geometry or load_geometry())[1])  # eq. (4)
        r = rot_x(alpha)
        f = self.frame(joints, r, np.zeros(3))
        mid = f.feet.mean(axis=0)
        return self.frame(joints, r, np.array([-mid[0], -mid[1], -float(f.feet_low.min())]))
