"""Robot datasets on disk: one ``.npz`` of float64 arrays with its JSON metadata inside.

A dataset of T samples of an n-joint robot holds time (T,) [s]; q, qd, qdd (T, n) [rad,
rad/s, rad/s²]; tau (T, n) [N·m], the joint torque the drives deliver to the links;
motor_current and commanded_current (T, n) [A]; position_error e_q = q_d − q and
velocity_error ė_q = q̇_d − q̇ (T, n) [rad, rad/s]; friction_torque (T, n) [N·m], the
simulated ground truth; and metadata (robot, seed, parameters) stored as a JSON string,
so the file is read without unpickling anything. Prismatic joints in m and N.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

FORMAT_VERSION = 1


@dataclass(frozen=True)
class Dataset:
    """Samples of one simulated (or recorded) run; see the module docstring for units."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    motor_current: np.ndarray
    commanded_current: np.ndarray
    position_error: np.ndarray
    velocity_error: np.ndarray
    friction_torque: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        time = np.asarray(self.time, dtype=np.float64)
        if time.ndim != 1:
            raise ValueError(f"Dataset.time: expected shape (T,), got {time.shape}")
        object.__setattr__(self, "time", time)
        width = np.shape(self.q)[-1] if np.ndim(self.q) == 2 else None
        for name in _signal_names():
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (time.size, width):
                raise ValueError(f"Dataset.{name}: expected shape ({time.size}, {width}) "
                                 f"like time and q, got {value.shape}")
            object.__setattr__(self, name, value)

    @property
    def num_samples(self) -> int:
        return self.time.size

    @property
    def num_joints(self) -> int:
        return self.q.shape[1]


def write_dataset(path: str | Path, dataset: Dataset) -> Path:
    """Writes `dataset` to `path` (``.npz`` appended when missing); returns the path."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    metadata = {"format_version": FORMAT_VERSION, **dataset.metadata}
    arrays = {name: getattr(dataset, name) for name in ("time", *_signal_names())}
    np.savez_compressed(path, metadata_json=np.array(json.dumps(metadata, default=_json)),
                        **arrays)
    return path


def read_dataset(path: str | Path) -> Dataset:
    """Reads a file written by `write_dataset` (no pickles are loaded)."""
    with np.load(Path(path), allow_pickle=False) as archive:
        metadata = json.loads(str(archive["metadata_json"]))
        version = metadata.pop("format_version", None)
        if version != FORMAT_VERSION:
            raise ValueError(f"{path}: expected dataset format version {FORMAT_VERSION}, "
                             f"got {version}")
        arrays = {name: archive[name] for name in ("time", *_signal_names())}
    return Dataset(**arrays, metadata=metadata)


def _signal_names() -> tuple[str, ...]:
    return tuple(f.name for f in fields(Dataset) if f.name not in ("time", "metadata"))


def _json(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"metadata: cannot write {type(value).__name__} to JSON")
