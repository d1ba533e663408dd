"""The Bullet rig's control: the commanded motion and the motor calls that realize it.

:class:`Setpoints` (pure Python) is the commanded motion of the lift and the palms as a
function of simulated time; :class:`RigMotors` sends it to the joint motors every step.
"""

from __future__ import annotations

from softgrasp.envs.physics.base import lift_profile, lift_velocity_at_phase
from softgrasp.envs.physics.bullet.quiet import BulletClient
from softgrasp.envs.physics.bullet.quiet import pybullet as p
from softgrasp.envs.physics.bullet.settings import BulletSettings
from softgrasp.envs.physics.bullet.world import JOINTS, LIFT, PALMS


class Setpoints:
    """The commanded motion. Palms: held at ``palm_hold_x`` (mode "hold"), moving linearly
    from ``gap_from_x`` to it ("gap"), or pushing with a force ramped in ("force"). Lift:
    along :func:`lift_profile` from ``lift_from_m`` to ``lift_to_m``. Joint positions, m."""

    def __init__(self) -> None:
        self.mode = "hold"
        self.palm_hold_x = (0.0, 0.0)
        self.force_cmd_n = 0.0
        self.force_t0_s = 0.0
        self.force_ramp_s = 0.0
        self.gap_from_x = (0.0, 0.0)
        self.gap_t0_s = 0.0
        self.gap_duration_s = 0.0
        self.lift_from_m = 0.0
        self.lift_to_m = 0.0
        self.lift_t0_s = 0.0
        self.lift_duration_s = 1.0

    def hold(self, palm_x: tuple[float, float]) -> None:
        """Hold the palms at ``palm_x`` from now on."""
        self.palm_hold_x = palm_x
        self.mode = "hold"

    def push(self, force_n: float, t0_s: float, ramp_s: float) -> None:
        """Force mode: each palm pushes inward, the force ramped in from 0 over ``ramp_s``."""
        self.mode = "force"
        self.force_cmd_n = force_n
        self.force_t0_s = t0_s
        self.force_ramp_s = float(ramp_s)

    def move(self, from_x: tuple[float, float], to_x: tuple[float, float], rate_m_s: float,
             t0_s: float) -> None:
        """Move the palms linearly from ``from_x`` to ``to_x``, then hold them there."""
        self.gap_from_x = from_x
        t0, t1 = self.palm_hold_x = to_x
        x0, x1 = from_x
        # Each palm moves linearly to its target; the gap closes at rate_m_s (or, if the
        # palms sit off-centre, the slower palm sets the pace so neither moves faster).
        travel = max(abs((t1 - t0) - (x1 - x0)), 2.0 * abs(t0 - x0), 2.0 * abs(t1 - x1))
        self.gap_t0_s = t0_s
        self.gap_duration_s = travel / float(rate_m_s)
        self.mode = "gap"

    def lift(self, height_m: float, duration_s: float, t0_s: float) -> None:
        """Raise the lift from its present target to ``height_m`` along lift_profile."""
        self.lift_from_m = self.lift_target(t0_s)[0]
        self.lift_to_m = height_m
        self.lift_t0_s = t0_s
        self.lift_duration_s = float(duration_s)

    def lift_target(self, t: float) -> tuple[float, float]:
        """Lift target position (m) and velocity (m/s, fed forward) at time ``t``."""
        tau = t - self.lift_t0_s
        T = self.lift_duration_s
        if tau >= T:
            return self.lift_to_m, 0.0
        if tau <= 0.0:
            return self.lift_from_m, 0.0
        dist = self.lift_to_m - self.lift_from_m
        v = lift_velocity_at_phase(tau / T, dist, T)
        return self.lift_from_m + float(lift_profile(tau, dist, T)), v

    def palm_targets(self, t: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Palm target positions (m) and velocities (m/s) outside force mode."""
        if self.mode != "gap" or t - self.gap_t0_s >= self.gap_duration_s:
            return self.palm_hold_x, (0.0, 0.0)
        T = self.gap_duration_s
        frac = (t - self.gap_t0_s) / T
        (a0, a1), (b0, b1) = self.gap_from_x, self.palm_hold_x
        x = (a0 + frac * (b0 - a0), a1 + frac * (b1 - a1))
        return x, ((b0 - a0) / T, (b1 - a1) / T)

    def force_at(self, t: float) -> float:
        """The force each palm pushes with at time ``t`` in force mode, N."""
        ramp = self.force_ramp_s
        frac = 1.0 if ramp <= 0.0 else min((t - self.force_t0_s) / ramp, 1.0)
        return frac * self.force_cmd_n


class RigMotors:
    """The rig's joint motors: the lift under stiff position control, the palms under
    position control (modes "hold" and "gap") or torque control (mode "force")."""

    def __init__(self, client: BulletClient, rig: int, settings: BulletSettings) -> None:
        self._rig, self._s = rig, settings
        # Looked up once: BulletClient builds a new partial per access.
        self._joint_states = client.getJointStates
        self._joint_state = client.getJointState
        self._reset_joint = client.resetJointState
        self._motor = client.setJointMotorControl2
        self._motor_array = client.setJointMotorControlArray

    def place_palms(self, palm_x: tuple[float, float]) -> None:
        """Put the palm joints at ``palm_x`` at once, at rest."""
        for j, xj in zip(PALMS, palm_x, strict=True):
            self._reset_joint(self._rig, j, xj, 0.0)

    def release_palms(self) -> None:
        """Hand the palms over from position to torque control."""
        # Under position control a touching palm leaves each step with the outward
        # velocity of Bullet's penetration correction, which the motor cancels on the next
        # step (docs/measurements.md, 'Bullet palm compliance'). Handing over to force
        # mode, nothing would cancel it and the palm would fly off the object: start at rest.
        for j in PALMS:
            self._reset_joint(self._rig, j, self._joint_state(self._rig, j)[0], 0.0)
        # The default velocity motor would fight the torque: disable it once.
        self._motor_array(self._rig, PALMS, p.VELOCITY_CONTROL, forces=(0.0, 0.0))

    def drive(self, cmd: Setpoints, t: float) -> None:
        """Command every joint towards the setpoints at time ``t`` (the end of the step)."""
        s, rig = self._s, self._rig
        z, vz = cmd.lift_target(t)
        self._motor(rig, LIFT, p.POSITION_CONTROL, targetPosition=z, targetVelocity=vz,
                    force=s.lift_force_n, positionGain=s.lift_position_gain,
                    velocityGain=s.lift_velocity_gain)
        if cmd.mode == "force":
            _, st0, st1 = self._joint_states(rig, JOINTS)
            f = cmd.force_at(t)
            c_damp = s.palm_damping_n_s_per_m
            # Torque commands add up until the next step: send exactly one per step.
            self._motor_array(rig, PALMS, p.TORQUE_CONTROL,
                              forces=(f - c_damp * st0[1], -f - c_damp * st1[1]))
        else:
            x, v = cmd.palm_targets(t)
            self._motor_array(
                rig, PALMS, p.POSITION_CONTROL, targetPositions=x, targetVelocities=v,
                forces=(s.palm_position_force_n, s.palm_position_force_n),
                positionGains=(s.palm_position_gain, s.palm_position_gain),
                velocityGains=(s.palm_velocity_gain, s.palm_velocity_gain),
            )
