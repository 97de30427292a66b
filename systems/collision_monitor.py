"""CollisionMonitor: collision detection from motor currents and a learned current model."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from robogp.models.collision import CurrentMonitor, HeldMonitor

SIGNAL_PORTS = ("joint_position", "joint_velocity", "joint_acceleration", "position_error",
                "velocity_error", "commanded_current")


class CollisionMonitor(LeafSystem):
    """Monitoring signal s = i − î of a learned current model against σ_CD (thesis §4.3).

    .. pydrake_system::

        name: CollisionMonitor
        input_ports:
        - joint_position
        - joint_velocity
        - joint_acceleration
        - position_error
        - velocity_error
        - commanded_current
        - motor_current
        - measurement_time
        output_ports:
        - estimated_current
        - monitoring_signal
        - threshold
        - collision
        - contact_joints
        - valid
        - current_collision
        - observer_residual

    Inputs (n each): q [rad], q̇ [rad/s], q̈ [rad/s²], e_q = q_d − q [rad], ė_q [rad/s],
    i_c the commanded current [A], i the measured motor current [A]; measurement_time
    (1) [s], when the sample was taken (optional: unconnected, no age check).
    Outputs: estimated_current î (n) [A]; monitoring_signal s (n) [A]; threshold σ_CD (n)
    [A], fixed or from the posterior variance (`Thresholds`); collision (1): 1 when
    |s_j| ≥ σ_CD,j for some j; contact_joints (n): 1 on each such joint; valid (1).
    With a `HeldMonitor` (the current monitor fused with the momentum observer), collision
    and contact_joints are its held flag, up from a contact's onset to its release, on a
    still joint too; current_collision (1) is the current monitor's flag alone (equal to
    collision without an observer); observer_residual (n) [A] is r / K_eq (NaN without an
    observer). The observer is a filter whose state is the block's: it starts at the
    first valid measurement and again after an invalid one.
    Invalid measurement — an input unconnected or not finite, or older than `max_age`
    [s] — sets valid to 0 and, fail-safe, collision to 1 (never a silent "no
    collision"), with î and s NaN and no contact joint named.
    Discrete: updates every `period` seconds (8 ms in §4.6); all outputs are state,
    0 until the first update (valid 0).
    """

    def __init__(self, monitor: CurrentMonitor | HeldMonitor, period: float, max_age: float | None = None):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period: expected > 0 s, got {period}")
        if isinstance(monitor, HeldMonitor) and not np.isclose(monitor.observer.period, period):
            raise ValueError(f"monitor.observer.period: expected the block's period {period} s, "
                             f"got {monitor.observer.period} s")
        self._max_age = 2.0 * period if max_age is None else float(max_age)
        if not self._max_age > 0:
            raise ValueError(f"max_age: expected > 0 s, got {max_age}")
        n = monitor.num_joints
        self._monitor = monitor
        self._signals = [self.DeclareVectorInputPort(name, n) for name in SIGNAL_PORTS]
        self._current = self.DeclareVectorInputPort("motor_current", n)
        self._time = self.DeclareVectorInputPort("measurement_time", 1)
        self._states = {name: self.DeclareDiscreteState(size) for name, size in (
            ("estimated_current", n), ("monitoring_signal", n), ("threshold", n),
            ("collision", 1), ("contact_joints", n), ("valid", 1), ("current_collision", 1),
            ("observer_residual", n))}
        for name, state in self._states.items():
            self.DeclareStateOutputPort(name, state)
        self._observer = self.DeclareDiscreteState(np.full(4 * n, np.nan))    # NaN: not started
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _measurement(self, context: Context) -> tuple[np.ndarray, np.ndarray] | None:
        """(x = [q, q̇, q̈, e_q, ė_q, i_c] (6n,), current (n,)) of this update, or None when
        the measurement is invalid."""
        ports = [*self._signals, self._current]
        if not all(port.HasValue(context) for port in ports):
            return None
        values = [port.Eval(context) for port in ports]
        if not all(np.isfinite(v).all() for v in values):
            return None
        if self._time.HasValue(context):
            taken = self._time.Eval(context)[0]
            if not (np.isfinite(taken) and context.get_time() - taken <= self._max_age):
                return None
        return np.concatenate(values[:-1]), values[-1]

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        def write(name: str, value: ArrayLike) -> None:
            discrete_state.get_mutable_vector(self._states[name]).SetFromVector(np.atleast_1d(value))

        measurement = self._measurement(context)
        n = self._monitor.num_joints
        if measurement is None:
            for name, value in (("estimated_current", np.full(n, np.nan)), ("collision", 1.0),
                                ("monitoring_signal", np.full(n, np.nan)),
                                ("contact_joints", np.zeros(n)), ("valid", 0.0), ("current_collision", 1.0),
                                ("observer_residual", np.full(n, np.nan))):
                write(name, value)
            discrete_state.get_mutable_vector(self._observer).SetFromVector(np.full(4 * n, np.nan))
            return                                                # the threshold holds
        residual = np.full(n, np.nan)
        if isinstance(self._monitor, HeldMonitor):                # the math is in the model
            state = context.get_discrete_state(self._observer).CopyToVector()
            held, state = self._monitor(state if np.isfinite(state[0]) else None, *measurement)
            discrete_state.get_mutable_vector(self._observer).SetFromVector(state)
            out, contacts, residual = held.current, held.contacts, held.observer_residual
        else:
            out = self._monitor(*measurement)
            contacts = out.contacts
        for name, value in (("estimated_current", out.estimate), ("monitoring_signal", out.signal),
                            ("threshold", out.threshold), ("collision", float(contacts.any())),
                            ("contact_joints", contacts.astype(float)), ("valid", 1.0),
                            ("current_collision", float(out.collision)), ("observer_residual", residual)):
            write(name, value)
