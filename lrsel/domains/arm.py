"""The two-link friction/backlash arm (``models/arm.xml``; section 6-7-2, Table 6-3)."""

from __future__ import annotations

from functools import cached_property

import mujoco as mjcf
import numpy as np

from lrsel.domains.base import Domain, ReferenceRecipe
from lrsel.domains.physics import TaskPhysics
from lrsel.variants import Effect, flag, radians, scale, scale_length, scale_mass

LINK_JOINTS = ("psi1", "psi2")
MOTOR_JOINTS = ("motor1", "motor2")


class ArmPhysics(TaskPhysics):
    """Physics of the arm. Task state s = [ψ1, ψ̇1, ψ2, ψ̇2] (rad, rad/s): the link angles
    (ψ2 relative to link 1) and their rates, as the encoders on the links would read them
    (``task_state()``, ``set_task_state(s)``; ``get_state()`` and ``set_state(x)`` are
    dm_control's full physics state, rotors included, see ``TaskPhysics``).

    The servo rotors (``motor1``, ``motor2``) sit behind the backlash gaps;
    ``set_task_state`` places each rotor at the centre of its gap moving with its link. The
    ``ideal`` variant has no rotors.
    """

    state_names = ("psi1", "dpsi1", "psi2", "dpsi2")

    @cached_property
    def _link_addr(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.model.ptr
        qpos = np.array([m.joint(j).qposadr[0] for j in LINK_JOINTS])
        qvel = np.array([m.joint(j).dofadr[0] for j in LINK_JOINTS])
        return qpos, qvel

    @cached_property
    def _motor_addr(self) -> tuple[np.ndarray, np.ndarray] | None:
        m = self.model.ptr
        names = {m.joint(i).name for i in range(m.njnt)}
        if not set(MOTOR_JOINTS) <= names:
            return None
        qpos = np.array([m.joint(j).qposadr[0] for j in MOTOR_JOINTS])
        qvel = np.array([m.joint(j).dofadr[0] for j in MOTOR_JOINTS])
        return qpos, qvel

    def joint_angles(self) -> np.ndarray:
        """[ψ1, ψ2] in rad."""
        return self.data.qpos[self._link_addr[0]].copy()

    def joint_velocities(self) -> np.ndarray:
        """[ψ̇1, ψ̇2] in rad/s."""
        return self.data.qvel[self._link_addr[1]].copy()

    def motor_angles(self) -> np.ndarray:
        """Servo output shaft angles in rad (equal to the link angles without backlash)."""
        if self._motor_addr is None:
            return self.joint_angles()
        return self.data.qpos[self._motor_addr[0]].copy()

    def backlash_gaps(self) -> np.ndarray:
        """Link angle minus motor angle per joint, in rad (within ±δ)."""
        return self.joint_angles() - self.motor_angles()

    def tip_position(self) -> np.ndarray:
        """Cartesian position of the end of link 2 in m."""
        return self.named.data.site_xpos["tip"].copy()

    def task_state(self) -> np.ndarray:
        qpos_addr, qvel_addr = self._link_addr
        s = np.empty(4)
        s[0::2] = self.data.qpos[qpos_addr]
        s[1::2] = self.data.qvel[qvel_addr]
        return s

    def _write_task_state(self, s: np.ndarray) -> None:
        angles, rates = s[0::2], s[1::2]
        qpos_addr, qvel_addr = self._link_addr
        self.data.qpos[qpos_addr] = angles
        self.data.qvel[qvel_addr] = rates
        if self._motor_addr is not None:
            self.data.qpos[self._motor_addr[0]] = angles
            self.data.qvel[self._motor_addr[1]] = rates


# -- model effects of the arm ---------------------------------------------------------------
def _edit_backlash(spec: mjcf.MjSpec, delta: float, domain: Domain) -> None:
    """Backlash half-width δ in rad (the gap tendons' range is [−δ, δ])."""
    for i in (1, 2):
        spec.tendon(f"gap{i}").range = [-delta, delta]


def _edit_ideal(spec: mjcf.MjSpec, on: bool, domain: Domain) -> None:
    """Keep only the rigid two-link core: no rotors, backlash, friction, damping, armature."""
    if not on:
        return
    for i in (1, 2):
        spec.actuator(f"tau{i}").target = f"psi{i}"
        spec.delete(spec.tendon(f"gap{i}"))
        spec.delete(spec.body(f"rotor{i}"))
    for joint in spec.joints:
        joint.frictionloss = 0.0
        joint.damping = [0.0, 0.0, 0.0]
        joint.armature = 0.0
    # Without friction constraints RK4 is cheap and 4th-order accurate, which lets the core
    # be compared with the textbook manipulator equations to 1e-4 rad.
    spec.option.integrator = mjcf.mjtIntegrator.mjINT_RK4


# -- optimal-control reference seeds --------------------------------------------------------
def _reference_seeds(problem, stride: int = 3, t_max: int = 40, keep: int = 2):
    """Open-loop seeds for the regulator: full torque towards the centre on joint i for t_i
    steps, then zero; (t1, t2) searched on a grid by batched rollouts; the ``keep`` best."""
    s0 = problem.task_states(problem.x0)[0::2]
    towards = -np.sign(s0) * problem.u_high
    times = np.arange(stride, t_max + 1, stride)
    pairs = [(a, b) for a in times for b in times]
    k = np.arange(problem.horizon)[:, None]
    seqs = np.array([np.where(k < np.array(p), towards, 0.0) for p in pairs])
    X = problem.dynamics.rollout_batch(np.repeat(problem.x0[None], len(pairs), axis=0), seqs)
    R = problem.batch_returns(X, seqs)
    best = np.argsort(-R)[:keep]
    return {f"towards_t{pairs[i][0]}_{pairs[i][1]}": (float(R[i]), seqs[i]) for i in best}, {}


DOMAIN = Domain(
    name="arm",
    physics=ArmPhysics,
    state_dim=4,
    action_dim=2,
    drive_joints=MOTOR_JOINTS,
    required={
        "joint": LINK_JOINTS + MOTOR_JOINTS,
        "actuator": ("tau1", "tau2"),
        "tendon": ("gap1", "gap2"),
        "body": ("link1", "link2", "rotor1", "rotor2"),
        "site": ("tip",),
    },
    effects=(
        Effect(
            "ideal",
            "rigid-body core only (no friction, backlash, armature), RK4",
            flag,
            _edit_ideal,
        ),
        Effect("backlash", "gearbox backlash half-width delta, rad", radians, _edit_backlash),
        Effect("mass1", "link 1 mass scale", scale, scale_mass("link1")),
        Effect("mass2", "link 2 mass scale", scale, scale_mass("link2")),
        Effect(
            "length1",
            "link 1 length scale (moves the elbow)",
            scale,
            scale_length("link1", ("rotor2", "link2")),
        ),
        Effect("length2", "link 2 length scale", scale, scale_length("link2", (), ("tip",))),
    ),  # fmt: skip
    reference=ReferenceRecipe(
        seeds=_reference_seeds, ilqr={"max_iter": 40, "tol": 1e-6, "eps": (1e-4, 1e-3)}
    ),
)
