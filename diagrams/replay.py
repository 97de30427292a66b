"""Recorded data through a block: a `DatasetReplay` wired to any LeafSystem's inputs.

```
DatasetReplay(dataset) ─ q, qd, qdd, state, motor_current, … ─ block ─ every output ─ loggers
```

`replay_dataset` is the analysis path of the design: the block that ran in simulation
(CollisionMonitor, GPInverseDynamicsFeedforward, MCPilcoPolicy, …) runs again, unchanged,
on the signals of a recorded ``.npz`` dataset, and its outputs come back as arrays, one
row a sample. The ``*_INPUTS`` mappings name the usual wiring.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem, PortDataType

from robogp.models.datasets import Dataset
from robogp.systems.dataset_replay import DatasetReplay

# block input port → DatasetReplay output port
COLLISION_MONITOR_INPUTS = {"joint_position": "q", "joint_velocity": "qd",
                            "joint_acceleration": "qdd", "position_error": "position_error",
                            "velocity_error": "velocity_error",
                            "commanded_current": "commanded_current",
                            "motor_current": "motor_current"}
FEEDFORWARD_INPUTS = {"desired_state": "state", "desired_acceleration": "qdd"}
POLICY_INPUTS = {"state": "state"}


def replay_dataset(dataset: Dataset, block: LeafSystem, connections: dict[str, str]
                   ) -> tuple[dict[str, np.ndarray], float]:
    """Runs `block` on the recorded signals of `dataset`.

    connections: block input port name → DatasetReplay output port name (``q``, ``qd``,
    ``qdd``, ``tau``, ``motor_current``, ``commanded_current``, ``position_error``,
    ``velocity_error``, ``state``, ``valid``); inputs not named stay unconnected.
    The block's periodic updates should fall at the sample times (its period the
    dataset's, as in the simulation that recorded it). Returns every vector output of
    the block after its update at each sample time, name → (T, size), in the block's
    units, and the wall time of the simulation [s]. Bad port names raise ValueError.
    """
    if not isinstance(dataset, Dataset):
        raise ValueError(f"dataset: expected a robogp.models.datasets.Dataset, "
                         f"got {type(dataset).__name__}")
    if dataset.num_samples < 2:
        raise ValueError(f"dataset: expected at least 2 samples, got {dataset.num_samples}")
    builder = DiagramBuilder()
    replay = builder.AddSystem(DatasetReplay(dataset))
    builder.AddSystem(block)
    for input_name, output_name in connections.items():
        _check_port(block.HasInputPort(input_name), block, input_name, "input",
                    [block.get_input_port(k).get_name() for k in range(block.num_input_ports())])
        _check_port(replay.HasOutputPort(output_name), replay, output_name, "output",
                    [replay.get_output_port(k).get_name() for k in range(replay.num_output_ports())])
        builder.Connect(replay.GetOutputPort(output_name), block.GetInputPort(input_name))
    period = float(np.median(np.diff(dataset.time)))
    outputs = [block.get_output_port(k) for k in range(block.num_output_ports())
               if block.get_output_port(k).get_data_type() == PortDataType.kVectorValued]
    simulator = Simulator(builder.Build())
    simulator.get_mutable_context().SetTime(float(dataset.time[0]))
    simulator.Initialize()
    block_context = block.GetMyContextFromRoot(simulator.get_context())
    rows = {port.get_name(): [] for port in outputs}
    start = time.perf_counter()
    for t in dataset.time:            # half a period after the update at t, whatever the round-off
        simulator.AdvanceTo(float(t) + 0.5 * period)
        for port in outputs:
            rows[port.get_name()].append(np.array(port.Eval(block_context)))
    wall = time.perf_counter() - start
    result = {name: np.array(values) for name, values in rows.items()}
    return result, wall


def _check_port(present: bool, system: LeafSystem, name: str, kind: str, names: list[str]) -> None:
    if not present:
        raise ValueError(f"connections: {system.get_name() or type(system).__name__} has no {kind} port "
                         f"{name!r}; expected one of {names}")
