"""GPKinematicController: joint references towards a target pose by the gradient iteration (2.24)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from robogp.models.kinematics.control import ControllerConfig, best_start, kinematic_step, pose_error, pose_vector_of


class GPKinematicController(LeafSystem):
    """q_des(t + δ) = q_des(t) − ν ∇e_p(t) on a learned forward-kinematics model (thesis §2.5.4).

    .. pydrake_system::

        name: GPKinematicController
        input_ports:
        - target_pose
        - forward_kinematics
        - joint_position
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
    """

    def __init__(self, num_joints: int, period: float, config: ControllerConfig | None = None):
        super().__init__()
        config = ControllerConfig() if config is None else config
        if not period > 0 or not config.step > 0:
            raise ValueError(f"period, config.step: expected positive values, got {period!r}, {config.step!r}")
        self._config = config
        self._target = self.DeclareAbstractInputPort("target_pose", AbstractValue.Make(RigidTransform()))
        self._model = self.DeclareAbstractInputPort("forward_kinematics", AbstractValue.Make(object()))
        self._q = self.DeclareVectorInputPort("joint_position", num_joints)
        self._q_des = self.DeclareDiscreteState(num_joints)
        self._error = self.DeclareDiscreteState([np.nan])
        self._step = self.DeclareDiscreteState([np.nan])       # ν now; NaN until a model arrives
        self._last_target = self.DeclareDiscreteState(np.full(6, np.nan))   # [x, y, z, γ, β, α] [m, rad]
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("q_des", self._q_des)
        self.DeclareStateOutputPort("error", self._error)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        model = self._model.Eval(context)
        q_des = discrete_state.get_mutable_vector(self._q_des)
        step = context.get_discrete_state(self._step).GetAtIndex(0)
        if not hasattr(model, "pose_vector"):
            q_des.SetFromVector(self._q.Eval(context))
            return
        q = context.get_discrete_state(self._q_des).CopyToVector()
        target = pose_vector_of(self._target.Eval(context).GetAsMatrix4())
        if np.isnan(step) or not np.array_equal(target, context.get_discrete_state(self._last_target).CopyToVector()):
            q, step = self._q.Eval(context).copy(), self._config.step   # a new model or target: start afresh
            if self._config.starts:
                q = best_start(model, q, self._target.Eval(context).GetAsMatrix4(), self._config.starts)
        error = pose_error(model, q, target)[0]
        if error >= self._config.tolerance and step >= self._config.min_step:
            q, error, step = kinematic_step(model, q, target, step, self._config.damping)
        q_des.SetFromVector(q)
        discrete_state.get_mutable_vector(self._error).SetAtIndex(0, error)
        discrete_state.get_mutable_vector(self._step).SetAtIndex(0, step)
        discrete_state.get_mutable_vector(self._last_target).SetFromVector(target)
