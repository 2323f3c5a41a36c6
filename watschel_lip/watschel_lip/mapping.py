"""From a 3D-LIP plan to a task-space keyframe sequence for Watschel.

Task space (watschel_ik): [hip_z, alpha, stepp_diff_1, stepp_diff_2] (m, rad, m, m); index 1 is
the right leg, 2 the left. docs/lip.md explains the mapping and its assumptions:

* heights scale by hip_z / z_c, lengths along x by k = hip_z / z_c too unless x_scale is given
  (Watschel's feet reach only about +-1.3 cm in front of or behind the hip at 8 cm height);
* Watschel's feet sit at the ends of its hip bar, l3 apart, so lateral lengths scale by
  k_y = l3 / mean|s_y| (a plan step width becomes l3);
* times scale by the ratio of the time constants, sqrt(hip_z g / (z_c g_robot)) (dynamic
  similarity) unless a time scale is given;
* alpha: the lean that puts the hip centre (the CoM, the hip carries most of the mass) at the
  plan's lateral offset d from the support foot's contact line, both feet on the ground plane:
  d = l3 / (2 cos alpha) - hip_z tan alpha (paper eqs. 4-6);
* stepp_diff_i = k (x of the CoM - x of foot i) (the IK's sign: hip-end x minus foot x, and the hip
  ends share the hip centre's x): the support foot at p*^(n), the swing foot moving linearly from
  p*^(n-1) to p*^(n+1) over the phase;
* hip_z is the given hip_z for every keyframe: z_c scaled (the LIP keeps its height constant;
  the real robot cannot, paper section II-C).

Every keyframe passes watschel_ik.kinematics.inverse, or MappingError says which one and why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from watschel_core.config import Geometry, load_geometry
from watschel_core.names import POSE_NAMES
from watschel_core.numbers import number
from watschel_core.sequence import KeyframeSequence, SequenceError, check_times
from watschel_ik.kinematics import UnreachableError, inverse

from .lip import G, LipPlan

TASK_NAMES = POSE_NAMES  # ("hip_z", "alpha", "stepp_diff_1", "stepp_diff_2")
SIDES = ("right", "left")


class MappingError(ValueError):
    """A plan that cannot become a Watschel keyframe sequence (the message says which keyframe)."""

    def __init__(self, message, keyframe=None):
        super().__init__(message)
        self.keyframe = keyframe


@dataclass(frozen=True)
class TaskKeyframes:
    """Task-space keyframes: times (K,) s, poses (K, 4) in TASK_NAMES order, joints (K, 4) rad
    from the IK (JOINT_NAMES order), the plan's support phase and support side per keyframe."""

    times: np.ndarray
    poses: np.ndarray
    joints: np.ndarray
    phase: np.ndarray
    support: tuple
    length_scale: float
    lateral_scale: float
    time_scale: float
    names: tuple = TASK_NAMES

    def __len__(self):
        return len(self.times)

    def joint_sequence(self):
        """The IK's joint-space watschel_keyframes KeyframeSequence of these keyframes."""
        return KeyframeSequence(self.times, self.joints)


def lean_for_offset(d, hip_z, l3):
    """alpha (rad) that puts the hip centre at lateral distance d (m) from the RIGHT foot's
    contact line, both feet on the ground: solves l3/(2 cos a) - hip_z tan a = d.

    From eqs. 5-6 (hip_z = l_1 cos a + l3/2 sin a) and the foot's lateral position
    l3/2 cos a - l_1 sin a: h sin a + d cos a = l3/2, i.e. a = asin(l3 / (2 R)) - atan2(d, h),
    R = sqrt(h^2 + d^2). For the left foot use -lean_for_offset(d, ...).
    """
    d = np.asarray(d, dtype=float)
    r = np.hypot(hip_z, d)
    return np.arcsin(np.clip(l3 / (2.0 * r), -1.0, 1.0)) - np.arctan2(d, hip_z)


def support_sides(plan: LipPlan):
    """'right'/'left' for each placement p^(0..N): p^(1) lies left of p^(0) when s_y^(1) > 0
    (eq. L3), so p^(0) is the right foot; sides then alternate. Uses the first nonzero s_y."""
    nonzero = np.flatnonzero(plan.steps[:, 1])
    if nonzero.size == 0:
        raise MappingError("every s_y is 0: a walk without lateral steps has no support foot "
                           "sides and cannot be mapped to Watschel's two feet")
    first = int(nonzero[0]) + 1  # step number n of the first lateral step
    # p^(n) - p^(n-1) = -(-1)^n s_y^(n) in y: positive means p^(n) is the left foot.
    left_of_prev = -((-1) ** first) * plan.steps[first - 1, 1] > 0
    side_first = 1 if left_of_prev else 0  # side of p^(first)
    return tuple(SIDES[(side_first + n - first) % 2] for n in range(plan.n_steps + 1))


def to_task_keyframes(plan: LipPlan, geometry: Geometry | None = None, hip_z=0.08,
                      keyframes_per_phase=2, time_scale=0.0, x_scale=0.0, method="grid",
                      servos=None) -> TaskKeyframes:
    """Map a plan to Watschel task-space keyframes (see the module docstring).

    Keyframes at t = (n + j/m) T_sup for every support phase n = 0..N and j = 0..m-1
    (m = keyframes_per_phase; m = 2 gives the switch and mid-stance), plus the end of the plan.
    x_scale: robot m per plan unit along x (0 = the geometric scale hip_z / z_c).
    Raises MappingError naming the keyframe when the IK cannot reach it, when the sequence would
    hold more than the geometry's sequence.max_keyframes, or when a time step would be longer than its
    sequence.max_dt (docs/sequence.md); hip_z must lie in (0, stretched leg + l3/2].
    """
    geom = geometry or load_geometry()
    reach = max(geom.l11 + geom.l12, geom.l21 + geom.l22) + geom.l3 / 2  # stretched leg + half the hip bar
    hip_z = number(hip_z, "hip_z", low=0, low_open=True, high=reach, unit="m", error=MappingError)
    keyframes_per_phase = number(keyframes_per_phase, "keyframes_per_phase", low=1, integer=True, error=MappingError)
    time_scale = number(time_scale, "time_scale", low=0, error=MappingError)
    x_scale = number(x_scale, "x_scale", low=0, error=MappingError)
    m = keyframes_per_phase
    n_phases = plan.n_steps + 1
    count = n_phases * m + 1
    if count > geom.max_keyframes:
        raise MappingError(
            f"the plan's {plan.n_steps} steps give {count} keyframes ({m} per support phase + 1), "
            f"more than sequence.max_keyframes = {geom.max_keyframes} ({geom.source or 'geometry'})")
    sides = support_sides(plan)
    k_len = float(x_scale) or hip_z / plan.z_c
    widths = np.abs(plan.steps[:, 1])
    k_lat = geom.l3 / widths[widths > 0].mean()
    tau = float(time_scale) or math.sqrt(hip_z * plan.g / (plan.z_c * G))

    t_plan = np.append(np.arange(n_phases * m) * (plan.t_sup / m), plan.duration)
    try:
        check_times(t_plan * tau, geom.max_dt)
    except SequenceError as e:
        raise MappingError(f"time scale {tau:.4g}: {e}") from None
    pos, _, k = plan.state(t_plan)
    u = (t_plan - plan.switch_times[k]) / plan.t_sup  # fraction of the phase, 0..1
    p = plan.modified
    poses = np.empty((count, 4))
    for i in range(count):
        n = int(k[i])
        # Swing foot: from p*^(n-1) to p*^(n+1); phase 0 starts at p*^(1), phase N stays at p*^(N-1).
        start = p[n - 1, 0] if n >= 1 else p[1, 0]
        end = p[n + 1, 0] if n < plan.n_steps else start
        swing_x = start + u[i] * (end - start)
        right = sides[n] == "right"
        d = k_lat * (pos[i, 1] - p[n, 1]) * (1.0 if right else -1.0)
        alpha = lean_for_offset(d, hip_z, geom.l3) * (1.0 if right else -1.0)
        sd_support = k_len * (pos[i, 0] - p[n, 0])  # hip-end x minus foot x (watschel_ik.kinematics)
        sd_swing = k_len * (pos[i, 0] - swing_x)
        poses[i] = (hip_z, alpha, sd_support, sd_swing) if right else (hip_z, alpha, sd_swing, sd_support)

    joints = np.empty_like(poses)
    for i in range(count):
        what = "switch" if u[i] == 0.0 or i == count - 1 else f"{u[i]:.2f} of the phase"
        try:
            joints[i] = inverse(poses[i], geom, method=method, servos=servos)
        except UnreachableError as e:
            raise MappingError(
                f"keyframe {i} (t = {t_plan[i] * tau:.4f} s, support phase {int(k[i])} on the "
                f"{sides[int(k[i])]} foot, {what}) is unreachable: "
                + ", ".join(f"{name} = {v:.5f}" for name, v in zip(TASK_NAMES, poses[i]))
                + f": {e}", keyframe=i) from None
    return TaskKeyframes(times=t_plan * tau, poses=poses, joints=joints, phase=k.copy(),
                         support=tuple(sides[int(n)] for n in k), length_scale=k_len,
                         lateral_scale=k_lat, time_scale=tau)
