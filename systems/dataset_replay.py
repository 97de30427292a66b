"""DatasetReplay: a recorded robot dataset played into a diagram, sample by sample."""

from __future__ import annotations

from typing import Callable

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from robogp.models.datasets import Dataset

SIGNALS = ("q", "qd", "qdd", "tau", "motor_current", "commanded_current", "position_error",
           "velocity_error")


class DatasetReplay(LeafSystem):
    """The signals of a `Dataset` as outputs, each sample held until the next one.

    .. pydrake_system::

        name: DatasetReplay
        output_ports:
        - q
        - qd
        - qdd
        - tau
        - motor_current
        - commanded_current
        - position_error
        - velocity_error
        - state
        - valid

    Each signal port (n) carries the dataset's column at the latest sample time ≤ t, in the
    units of `robogp.models.datasets`; state (2n) is [q; q̇]. valid (1) is 1 while
    dataset.time[0] ≤ t ≤ dataset.time[-1] + one sample period and the held sample is
    finite, else 0 (before the recording starts the ports hold the first sample, after it
    ends the last). Blocks fed by a replay run exactly as they ran in simulation.
    """

    def __init__(self, dataset: Dataset):
        super().__init__()
        if not isinstance(dataset, Dataset):
            raise ValueError(f"dataset: expected a robogp.models.datasets.Dataset, "
                             f"got {type(dataset).__name__}")
        if dataset.num_samples == 0:
            raise ValueError("dataset: expected at least one sample, got none")
        if np.any(np.diff(dataset.time) <= 0):
            raise ValueError("dataset.time: expected strictly increasing sample times")
        self._dataset = dataset
        self._finite = np.all([np.isfinite(getattr(dataset, name)).all(axis=1) for name in SIGNALS], axis=0)
        self._end = dataset.time[-1] + (np.median(np.diff(dataset.time)) if dataset.num_samples > 1 else 0.0)
        n = dataset.num_joints
        for name in SIGNALS:
            self.DeclareVectorOutputPort(name, n, self._calc_signal(name),
                                         prerequisites_of_calc={self.time_ticket()})
        self.DeclareVectorOutputPort("state", 2 * n, self._calc_state,
                                     prerequisites_of_calc={self.time_ticket()})
        self.DeclareVectorOutputPort("valid", 1, self._calc_valid,
                                     prerequisites_of_calc={self.time_ticket()})

    @property
    def dataset(self) -> Dataset:
        return self._dataset

    @property
    def end_time(self) -> float:
        """[s] the time after which the replay is no longer valid."""
        return float(self._end)

    def sample_index(self, t: float) -> int:
        """Index of the sample held at time t [s] (the first one before the recording)."""
        return max(int(np.searchsorted(self._dataset.time, t, side="right")) - 1, 0)

    def _calc_signal(self, name: str) -> Callable[[Context, BasicVector], None]:
        column = getattr(self._dataset, name)

        def calc(context: Context, output: BasicVector) -> None:
            output.SetFromVector(column[self.sample_index(context.get_time())])
        return calc

    def _calc_state(self, context: Context, output: BasicVector) -> None:
        i = self.sample_index(context.get_time())
        output.SetFromVector(np.concatenate([self._dataset.q[i], self._dataset.qd[i]]))

    def _calc_valid(self, context: Context, output: BasicVector) -> None:
        t = context.get_time()
        finite = self._finite[self.sample_index(t)]
        inside = self._dataset.time[0] <= t <= self._end
        output.SetAtIndex(0, float(finite and inside))
