"""GPKinematicController: joint references towards a target pose by the gradient iteration (2.24)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from robogp.models.kinematics.control import (
    ControllerConfig,
    best_start,
    kinematic_step,
    measured_offset,
    pose_error,
    pose_vector_of,
)
from robogp.models.kinematics.forward import GPForwardKinematics


class GPKinematicController(LeafSystem):
    """q_des(t + δ) = q_des(t) − ν ∇e_p(t) on a learned forward-kinematics model (thesis §2.5.4).

    .. pydrake_system::

        name: GPKinematicController
        input_ports:
        - target_pose
        - forward_kinematics
        - joint_position
        - marker_observations
        output_ports:
        - q_des
        - error

    target_pose: a RigidTransform X_CM* of the modelled marker in the camera frame [m];
    forward_kinematics: a GPForwardKinematics or None; joint_position (J) [rad or m];
    q_des (J) [rad or m]: follows joint_position until a model is present, then one step
    of (2.24) (or, with config.damping, a damped least-squares step) an update (ν halved
    when a step would raise e_p; none below the tolerance or once ν < min_step); a new
    target restarts it from joint_position with ν = config.step (with config.starts, from
    whichever of joint_position and the model's training samples nearest the target has
    the lowest e_p, `best_start`);
    error (1): e_p [m, rad], NaN without a model. Discrete: every `period` seconds.

    Camera feedback (marker_ids given: the ids of the markers in the order of the model's
    structure; without them marker_observations may stay unconnected): marker_observations
    are the camera's MarkerObservations; whenever the arm rests (no joint moved more than
    config.rest_tolerance since the last update) and the camera saw the modelled marker
    since then, the offset b = p_meas − p̂(q), q at the frame's time (interpolated between
    the two updates), replaces the last one and the iteration heads for p* − b with
    ν = config.step (e_p is then against p* − b); a new target starts with b = 0.
    """

    def __init__(self, num_joints: int, period: float, config: ControllerConfig | None = None,
                 marker_ids: Sequence[int] | None = None):
        super().__init__()
        config = ControllerConfig() if config is None else config
        if not period > 0 or not config.step > 0:
            raise ValueError(f"period, config.step: expected positive values, got {period!r}, {config.step!r}")
        self._config = config
        self._target = self.DeclareAbstractInputPort("target_pose", AbstractValue.Make(RigidTransform()))
        self._model = self.DeclareAbstractInputPort("forward_kinematics", AbstractValue.Make(object()))
        self._q = self.DeclareVectorInputPort("joint_position", num_joints)
        self._ids = None if marker_ids is None else tuple(int(i) for i in marker_ids)
        self._observations = self.DeclareAbstractInputPort("marker_observations", AbstractValue.Make(object()))
        self._q_des = self.DeclareDiscreteState(num_joints)
        self._error = self.DeclareDiscreteState([np.nan])
        self._step = self.DeclareDiscreteState([np.nan])       # ν now; NaN until a model arrives
        self._last_target = self.DeclareDiscreteState(np.full(6, np.nan))   # [x, y, z, γ, β, α] [m, rad]
        self._offset = self.DeclareDiscreteState(np.zeros(6))              # b [m, rad]
        self._last_q = self.DeclareDiscreteState(np.full(num_joints, np.nan))  # q at the last update
        self._last_time = self.DeclareDiscreteState([-np.inf])              # of the last update [s]
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("q_des", self._q_des)
        self.DeclareStateOutputPort("error", self._error)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        model = self._model.Eval(context)
        q_des = discrete_state.get_mutable_vector(self._q_des)
        step = context.get_discrete_state(self._step).GetAtIndex(0)
        q_now = self._q.Eval(context).copy()
        discrete_state.get_mutable_vector(self._last_q).SetFromVector(q_now)
        discrete_state.get_mutable_vector(self._last_time).SetAtIndex(0, context.get_time())
        if not hasattr(model, "pose_vector"):
            q_des.SetFromVector(q_now)
            return
        q = context.get_discrete_state(self._q_des).CopyToVector()
        offset = context.get_discrete_state(self._offset).CopyToVector()
        X_target = self._target.Eval(context).GetAsMatrix4()
        target = pose_vector_of(X_target)
        if np.isnan(step) or not np.array_equal(target, context.get_discrete_state(self._last_target).CopyToVector()):
            q, step, offset = q_now, self._config.step, np.zeros(6)   # a new model or target: start afresh
            if self._config.starts:
                q = best_start(model, q, X_target, self._config.starts)
        else:
            measured = self._measured_offset(context, model, q_now)
            if measured is not None:
                offset, step = measured, self._config.step
        error = pose_error(model, q, target - offset)[0]
        if error >= self._config.tolerance and step >= self._config.min_step:
            q, error, step = kinematic_step(model, q, target - offset, step, self._config.damping)
        q_des.SetFromVector(q)
        discrete_state.get_mutable_vector(self._error).SetAtIndex(0, error)
        discrete_state.get_mutable_vector(self._step).SetAtIndex(0, step)
        discrete_state.get_mutable_vector(self._last_target).SetFromVector(target)
        discrete_state.get_mutable_vector(self._offset).SetFromVector(offset)

    def _measured_offset(self, context: Context, model: GPForwardKinematics, q_now: np.ndarray) -> np.ndarray | None:
        """b at the camera's frame when the arm rests and the camera saw the modelled
        marker since the last update, q at the frame's time interpolated between the last
        update's and q_now; else None."""
        if self._ids is None:
            return None
        q_last = context.get_discrete_state(self._last_q).CopyToVector()
        time_last = context.get_discrete_state(self._last_time).GetAtIndex(0)
        observations = self._observations.Eval(context)
        marker = self._ids[model.structure.marker_sequence[-1]]
        if (not np.isfinite(q_last).all() or np.abs(q_now - q_last).max() > self._config.rest_tolerance
                or not hasattr(observations, "poses") or marker not in observations.poses
                or observations.time < time_last):
            return None
        share = min((observations.time - time_last) / max(context.get_time() - time_last, 1e-12), 1.0)
        return measured_offset(model, q_last + share * (q_now - q_last), observations.poses[marker])
