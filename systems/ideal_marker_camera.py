"""IdealMarkerCamera: marker poses read from the plant, plus noise, for fast Monte Carlo runs."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame
from pydrake.systems.framework import Context, LeafSystem, State
from scipy.spatial.transform import Rotation

from robogp.models.kinematics.markers import MarkerObservations


class IdealMarkerCamera(LeafSystem):
    """The MarkerCamera's output computed from the plant's body poses instead of an image.

    .. pydrake_system::

        name: IdealMarkerCamera
        input_ports:
        - body_poses
        output_ports:
        - marker_observations

    body_poses: the plant's body_poses output (one RigidTransform X_WB a body);
    marker_observations: MarkerObservations with every marker's X_CM (4, 4) [m] plus
    zero-mean Gaussian noise: position_std [m] per axis, rotation_std [rad] per axis of a
    random rotation vector; reprojection errors are 0. markers: tag id → plant Frame;
    X_WC (4, 4): camera pose [m]. Noise at sample n comes from generator [seed, n], so a
    rerun is identical. Discrete: every `period` seconds.
    """

    def __init__(self, plant: MultibodyPlant, markers: dict[int, Frame], X_WC: ArrayLike, period: float,
                 position_std: float = 0.0, rotation_std: float = 0.0, seed: int = 0):
        super().__init__()
        if not period > 0 or position_std < 0 or rotation_std < 0:
            raise ValueError(f"period, position_std, rotation_std: expected > 0, ≥ 0, ≥ 0, got "
                             f"{period!r}, {position_std!r}, {rotation_std!r}")
        context = plant.CreateDefaultContext()
        self._markers = {int(tag): (int(frame.body().index()),
                                    frame.CalcPose(context, frame.body().body_frame()).GetAsMatrix4())
                         for tag, frame in markers.items()}
        self._X_CW = np.linalg.inv(np.asarray(X_WC, dtype=np.float64))
        self._period, self._noise, self._seed = period, (position_std, rotation_std), int(seed)
        self._body_poses = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self._observations = self.DeclareAbstractState(AbstractValue.Make(MarkerObservations(-1.0)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("marker_observations", self._observations)

    def _update(self, context: Context, state: State) -> None:
        X_WB = self._body_poses.Eval(context)
        rng = np.random.default_rng([self._seed, round(context.get_time() / self._period)])
        poses = {tag: self._noisy(self._X_CW @ X_WB[body].GetAsMatrix4() @ X_BM, rng)
                 for tag, (body, X_BM) in self._markers.items()}
        observations = MarkerObservations.of(context.get_time(), poses, {tag: 0.0 for tag in poses})
        state.get_mutable_abstract_state(self._observations).set_value(observations)

    def _noisy(self, X: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        position_std, rotation_std = self._noise
        X = X.copy()
        X[:3, 3] += rng.normal(0.0, position_std, 3)
        X[:3, :3] = Rotation.from_rotvec(rng.normal(0.0, rotation_std, 3)).as_matrix() @ X[:3, :3]
        return X
