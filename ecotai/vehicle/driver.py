"""PI speed-tracking driver: target speed -> acceleration command.

``a_cmd = a_ff + kp e + ki integral(e)``, with the tracking error
``e = (previous target) - speed`` (the speed the vehicle should have now) and
the feed-forward ``a_ff = (target - previous target) / dt``, the target's own
rate of change. With ideal tracking the error stays zero and the command is
exactly the target's acceleration. The integrator stops while the command
saturates (anti-windup).

Hold brake: asked to stand (target 0) while standing, the driver holds the
brake and drops a positive integral. Without it the integral left over from a
stop (the car came to rest while the target ramp was still above 0) keeps
commanding a small acceleration at standstill, and the car rolls as many
metres as the integral holds [m/s * s = m] — a slow creep towards the stop
line that, at an all-way stop, also resets SUMO's waiting time of the ego.

Open driveline: while the car sails (engine off, driveline open) no pedal holds
it, so the integral — the pedal offset the driver has learnt — is forgotten
(``release``). The plant inverts the road load exactly, so the integral only
ever holds what transients left. Without the reset, the catch-up after each
sail's re-engagement delay (the car coasts on while the target rises) wound it
up and the next sail froze it (the target follows the coast-down, the error is
~0), so over a trip of glides it ratcheted up, and its bias (ki x the integral)
on every later catch-up overshot the eco controller's comfort acceleration
(docs/vehicle.md, "The driver's integral across a sail").
"""

from __future__ import annotations

from ecotai.vehicle.params import DriverParams

#: At or below this speed with a target of 0 the driver holds the brake (the plant's own
#: standstill test is 1e-6 m/s; a little above it so that round-off cannot start a roll) [m/s].
HOLD_SPEED_MPS = 1e-3


class PiDriver:
    """Stateful PI driver with feed-forward and anti-windup."""

    def __init__(self, params: DriverParams):
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Forget the integral and the previous target."""
        self.integral_mps = 0.0
        self.prev_target_mps: float | None = None

    def command(self, target_speed_mps: float, speed_mps: float, dt_s: float) -> float:
        """Acceleration command for the next ``dt_s`` [m/s^2] (unbounded above, brakes below)."""
        p = self.params
        if target_speed_mps <= 0.0 and speed_mps <= HOLD_SPEED_MPS:
            # hold brake: stand, and forget any integral that would pull the car off
            self.integral_mps = min(self.integral_mps, 0.0)
            self.prev_target_mps = target_speed_mps
            self._pending = 0.0
            return -p.max_brake_decel_mps2
        prev = target_speed_mps if self.prev_target_mps is None else self.prev_target_mps
        ff = (target_speed_mps - prev) / dt_s if p.feedforward else 0.0
        err = (prev if p.feedforward else target_speed_mps) - speed_mps
        a = ff + p.kp_per_s * err + p.ki_per_s2 * (self.integral_mps + err * dt_s)
        self.prev_target_mps = target_speed_mps
        self._pending = err * dt_s
        return max(a, -p.max_brake_decel_mps2)

    def release(self) -> None:
        """The driveline is open (a sail): forget the integral and the pending error."""
        self.integral_mps = 0.0
        self._pending = 0.0

    def feedback(self, saturated: bool) -> None:
        """Integrate the last error unless the powertrain could not follow the command."""
        if not saturated:
            self.integral_mps += getattr(self, "_pending", 0.0)
        self._pending = 0.0
