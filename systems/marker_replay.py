"""MarkerReplay: recorded marker poses and joint signals played into a diagram, as a camera gave them."""

from __future__ import annotations

from typing import Iterable

import numpy as np
from numpy.typing import ArrayLike
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from robogp.models.kinematics.markers import MarkerObservations


class MarkerReplay(LeafSystem):
    """Recorded (marker poses, q) samples as a marker camera and a joint sensor would give them.

    .. pydrake_system::

        name: MarkerReplay
        output_ports:
        - marker_observations
        - joint_position

    time (T,) [s], strictly increasing; q (T, J) [rad or m]; marker_poses (T, M, 4, 4): X_CM
    of each marker in the camera frame [m], NaN where unseen; ids: the M tag ids.
    marker_observations: MarkerObservations of the latest sample at least half a period
    before t (a camera block's output at t holds what it saw one period earlier), stamped
    with that sample's time (reprojection errors NaN: not recorded); time −1 and no tags
    before the first. joint_position (J): q of
    the sample nearest t (the first before the recording, the last after it). Fed to a
    StructureIdentifier sampling every period, it pairs sample k's poses with sample k's q;
    simulate to `end_time` to deliver every sample.
    """

    def __init__(self, time: ArrayLike, q: ArrayLike, marker_poses: ArrayLike, ids: Iterable[int]):
        super().__init__()
        time = np.asarray(time, dtype=np.float64)
        q = np.asarray(q, dtype=np.float64)
        poses = np.asarray(marker_poses, dtype=np.float64)
        ids = tuple(int(i) for i in ids)
        if time.ndim != 1 or time.size < 2 or np.any(np.diff(time) <= 0):
            raise ValueError(f"time: expected strictly increasing sample times (T,), T ≥ 2, "
                             f"got shape {time.shape}")
        if q.ndim != 2 or q.shape[0] != time.size:
            raise ValueError(f"q: expected shape ({time.size}, J), got {q.shape}")
        if poses.shape != (time.size, len(ids), 4, 4):
            raise ValueError(f"marker_poses: expected shape ({time.size}, {len(ids)}, 4, 4) for "
                             f"{len(ids)} ids, got {poses.shape}")
        self._time, self._q, self._poses, self._ids = time, q, poses, ids
        self._half = 0.5 * float(np.median(np.diff(time)))
        self.DeclareAbstractOutputPort("marker_observations",
                                       lambda: AbstractValue.Make(MarkerObservations(-1.0)),
                                       self._calc_observations,
                                       prerequisites_of_calc={self.time_ticket()})
        self.DeclareVectorOutputPort("joint_position", q.shape[1], self._calc_q,
                                     prerequisites_of_calc={self.time_ticket()})

    @property
    def end_time(self) -> float:
        """[s] a time by which a block sampling every period has taken every sample: time[-1]
        plus 1.5 periods (Drake runs the updates at t only when simulating past t)."""
        return float(self._time[-1] + 3.0 * self._half)

    def _calc_observations(self, context: Context, output: AbstractValue) -> None:
        k = int(np.searchsorted(self._time, context.get_time() - self._half, side="right")) - 1
        if k < 0:
            output.set_value(MarkerObservations(-1.0))
            return
        seen = np.isfinite(self._poses[k, :, 0, 0])
        poses = {tag: self._poses[k, m].copy() for m, tag in enumerate(self._ids) if seen[m]}
        output.set_value(MarkerObservations.of(self._time[k], poses, {tag: np.nan for tag in poses}))

    def _calc_q(self, context: Context, output: BasicVector) -> None:
        k = int(np.searchsorted(self._time, context.get_time() + self._half, side="right")) - 1
        output.SetFromVector(self._q[max(k, 0)])
