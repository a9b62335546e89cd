"""``--physics kinematic``: the UR10e follows its ruckig trajectories exactly, without dynamics.

Joint states are set each control tick from the trajectory (positions and velocities, so the
tool's measured velocity is the planned one); a grasped block is carried at its grasp offset
from the tool; a released block comes straight down onto whatever is below it. Decisions,
events and metrics are computed as in physics mode; only the arm's tracking lag and contact
dynamics are gone.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .arm import PybulletArm


class KinematicArm(PybulletArm):
    """A ``PybulletArm`` whose joints are set, not driven (see the module doc).

    Only the arm sets its joints, so the TCP's link state is read once per command, however
    often perception, the safety monitor and the operator ask for it.
    """

    _carry: tuple[int, tuple[float, ...], tuple[float, ...]] | None = None
    _commanded = 0  # joint commands so far: the key of _tcp_cache
    _tcp_cache: tuple[int, Any] | None = None

    def tcp_state(self) -> Any:
        if self._tcp_cache is None or self._tcp_cache[0] != self._commanded:
            self._tcp_cache = (self._commanded, super().tcp_state())
        return self._tcp_cache[1]

    def _command(self, q: NDArray[np.float64], dq: NDArray[np.float64]) -> None:
        self._commanded += 1
        w = self.world
        w.p.resetJointStatesMultiDof(
            w.robot,
            self.joints,
            targetValues=[[float(v)] for v in q],
            targetVelocities=[[float(v)] for v in dq],
            physicsClientId=w.client,
        )

    def _fingers(self, opening: float) -> None:
        self._commanded += 1
        w = self.world
        for j in self.fingers:
            w.p.resetJointState(w.robot, j, opening, physicsClientId=w.client)

    def _attach(self, name: str) -> None:
        body = self.world.blocks[name].body
        self._carry = (body, *self.grasp_offset(body))
        self.holding = name

    def release(self) -> None:
        carry = self._carry
        super().release()
        self._carry = None
        if carry is None:
            return
        w = self.world
        body = carry[0]
        x, y, z = w.position(body)
        _, orn = w.p.getBasePositionAndOrientation(body, physicsClientId=w.client)
        yaw = w.p.getEulerFromQuaternion(orn)[2]
        rest = w.support_height(body, x, y, z) + w.layout.block_size / 2
        w.place_body(body, (x, y, min(z, rest)), w.p.getQuaternionFromEuler((0.0, 0.0, yaw)))

    def setup(self) -> None:
        self._carry = None
        super().setup()

    def control(self) -> None:
        super().control()
        if self._carry is None:
            return
        w = self.world
        body, rel_pos, rel_orn = self._carry
        state = self.tcp_state()
        pos, orn = w.p.multiplyTransforms(state[4], state[5], rel_pos, rel_orn)
        w.place_body(body, pos, orn)
