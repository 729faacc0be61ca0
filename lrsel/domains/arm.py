"""The two-link friction/backlash arm (``models/arm.xml``; section 6-7-2, Table 6-3)."""

from __future__ import annotations

from functools import cached_property

import numpy as np

from lrsel.domains.base import TaskPhysics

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
