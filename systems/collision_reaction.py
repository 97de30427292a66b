"""CollisionReaction: on a collision, the arm's task torque is replaced by a reflex."""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from robogp.models.collision.reaction import GravityCompensation, Reflex

TASK, REFLEX = 0.0, 1.0


class CollisionReaction(LeafSystem):
    """Switches the joint torque from the task's to a reflex on a collision, and back on a
    command.

    .. pydrake_system::

        name: CollisionReaction
        input_ports:
        - task_torque
        - joint_position
        - joint_velocity
        - collision
        - resume
        output_ports:
        - torque
        - reacting
        - hold_position

    task_torque (n) [N·m], the task controller's; joint_position q (n) [rad];
    joint_velocity q̇ (n) [rad/s]; collision (1): a collision flag, ≥ 0.5 for a collision
    (a CollisionMonitor's, whose invalid measurement reads as one); resume (1): the command
    that hands the task back, ≥ 0.5 to resume (optional: unconnected, never).
    torque (n) [N·m]: the task's torque, or while reacting the `Reflex`'s (stop and hold
    about hold_position with compliant gains, or gravity compensation with joint damping;
    `robogp.models.collision.reaction`), from the present q, q̇; reacting (1): 1 while the
    reflex acts; hold_position (n) [rad]: q when the reflex began.
    Discrete: every `period` seconds a collision (collision ≥ 0.5) starts the reflex and
    stores q; the task comes back at the first update with resume ≥ 0.5 and no collision
    reported — never by a timer. A non-finite collision or resume input counts as a
    collision and as no command.
    """

    def __init__(self, reflex: Reflex, gravity: GravityCompensation, period: float):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period: expected > 0 s, got {period}")
        if gravity.num_joints != reflex.num_joints:
            raise ValueError(f"gravity: expected {reflex.num_joints} joints like the reflex, "
                             f"got {gravity.num_joints}")
        n = reflex.num_joints
        self._reflex, self._gravity = reflex, gravity
        self._task = self.DeclareVectorInputPort("task_torque", n)
        self._q = self.DeclareVectorInputPort("joint_position", n)
        self._qd = self.DeclareVectorInputPort("joint_velocity", n)
        self._collision = self.DeclareVectorInputPort("collision", 1)
        self._resume = self.DeclareVectorInputPort("resume", 1)
        self._mode = self.DeclareDiscreteState([TASK])
        self._hold = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("torque", n, self._calc_torque, {
            self.xd_ticket(), *(self.input_port_ticket(port.get_index()) for port in (self._task, self._q, self._qd))})
        self.DeclareStateOutputPort("reacting", self._mode)
        self.DeclareStateOutputPort("hold_position", self._hold)

    def _calc_torque(self, context: Context, output: BasicVector) -> None:
        if context.get_discrete_state(self._mode).GetAtIndex(0) == TASK:
            output.SetFromVector(self._task.Eval(context))
            return
        q, qd = self._q.Eval(context), self._qd.Eval(context)
        hold = context.get_discrete_state(self._hold).get_value()
        output.SetFromVector(self._reflex.torque(self._gravity(q), q, qd, hold))   # the math is in the model

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        collision = self._collision.Eval(context)[0]
        collision = not collision < 0.5                                # NaN reads as a collision
        resume = self._resume.HasValue(context) and self._resume.Eval(context)[0] >= 0.5
        reacting = context.get_discrete_state(self._mode).GetAtIndex(0) == REFLEX
        if not reacting and collision:
            discrete_state.get_mutable_vector(self._mode).SetAtIndex(0, REFLEX)
            discrete_state.get_mutable_vector(self._hold).SetFromVector(self._q.Eval(context))
        elif reacting and resume and not collision:
            discrete_state.get_mutable_vector(self._mode).SetAtIndex(0, TASK)
