"""A RobotSpec from a description file: `robot_from_file(path, base_link=None, ...)`.

Everything the shared builder needs is read from the file and its plant: the actuated
joints (every revolute or prismatic joint unless named), their types and position,
velocity and effort limits, a drive from the effort limits (`drive_for_efforts`),
friction from the effort and velocity limits (`effort_scaled_friction`), PD(I) gains
from the mass matrix and the gravity load, and an excitation of random sinusoids about
the middle of the limits, scaled so that it stays 5 % of each range inside its limits and
below its velocity limits. Keyword overrides replace any of these.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, fields, replace
from functools import partial
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, Joint, RigidBody

from robogp.diagrams.robot_diagram import RobotDiagramConfig, RobotSpec, add_model_file
from robogp.models.drives import drive_for_efforts
from robogp.models.friction import effort_scaled_friction
from robogp.models.trajectories import SumOfSinusoids, random_sinusoids, within_limits

JOINT_TYPES = {"revolute": "revolute", "prismatic": "prismatic"}     # Drake type name → ours
BANDWIDTH = 20.0                # ω of the default PD gains [rad/s]
LOAD_DEFLECTION = {"revolute": 0.02, "prismatic": 0.002}    # static error under gravity [rad, m]
GAIN_TIME_STEP = 1e-3           # the kd cap kd·h ≤ 0.25 of the smallest joint inertia is for this step [s]
DERIVED = ("effort_limits", "velocity_limits", "home")      # overrides of the derivation's inputs


@dataclass
class RobotFileConfig(RobotDiagramConfig):
    """RobotDiagramConfig of a robot from a file: sinusoids about the spec's home of
    standard deviation position_std [rad or m] a joint (at most a sixth of a finite range),
    scaled within the limits (`within_limits`, with the velocity limits)."""

    num_sinusoids: int = 20
    max_angular_velocity: float = 1.5
    position_std: float = 0.5


@dataclass(frozen=True)
class JointData:
    """What the file says of the actuated joints (n,): types "revolute" | "prismatic",
    position limits [rad or m], velocity limits [rad/s or m/s], effort limits [N·m or N]
    (inf where the file gives none)."""

    names: tuple[str, ...]
    types: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    @property
    def prismatic(self) -> np.ndarray:
        return np.array([t == "prismatic" for t in self.types])


def robot_from_file(path: str | Path, *, base_link: str | None = None, actuated_joints: Sequence[str] | None = None,
                    **overrides: Any) -> RobotSpec:
    """The RobotSpec of the fixed-base serial arm in the URDF or SDF `path` (module docstring).

    base_link: the body welded to the world (default: the file's own weld, or its first
    body); actuated_joints: joint names in actuation order (default: every revolute and
    prismatic joint in file order). overrides: any RobotSpec field (name, drive, friction,
    kp, ki, kd, make_trajectory, default_config, home) or effort_limits / velocity_limits
    (n,) for joints the file gives none. Raises ValueError for a missing file, a floating
    base, a closed chain, a joint neither revolute nor prismatic (nor fixed), a moving link
    without mass, or an unknown base link or joint.
    """
    path = Path(path)
    allowed = {f.name for f in fields(RobotSpec)} - {"add_model", "actuated_joints", "path", "base_link"}
    unknown = sorted(set(overrides) - allowed - set(DERIVED))
    if unknown:
        raise ValueError(f"overrides: expected some of {sorted(allowed | set(DERIVED))}, got {unknown}")
    plant = checked_plant(path, base_link)
    joints = _joint_data(plant, path, actuated_joints, overrides)
    home = np.asarray(overrides.get("home", _middle(joints)), dtype=np.float64)
    if home.shape != (len(joints.names),):
        raise ValueError(f"home: expected {len(joints.names)} joint positions, got {home.tolist()}")
    drive = overrides.get("drive")
    if drive is None:
        _require_finite(joints.effort, joints.names, "effort", "effort_limits")
        drive = drive_for_efforts(joints.effort, joints.prismatic)
    velocity = np.where(np.isfinite(joints.velocity), joints.velocity, RobotFileConfig.max_angular_velocity)
    effort = np.where(np.isfinite(joints.effort), joints.effort, drive.torque_limit)
    kp, ki, kd = default_gains(plant, joints, home, drive.reflected_inertia)
    spec = RobotSpec(
        name=path.stem, add_model=partial(_add_from_file, path, base_link), actuated_joints=joints.names,
        drive=drive, friction=partial(effort_scaled_friction, effort, velocity, joints.prismatic),
        kp=kp, ki=ki, kd=kd, make_trajectory=partial(_sinusoids_about_home, home, joints.velocity, joints.names),
        default_config=RobotFileConfig, path=path.resolve(), base_link=base_link, home=home,
        joint_types=joints.types)
    return replace(spec, **{k: v for k, v in overrides.items() if k not in ("effort_limits", "velocity_limits")})


def checked_plant(path: Path, base_link: str | None) -> MultibodyPlant:
    """The finalised plant of `path` with its base welded, after the checks of `robot_from_file`."""
    if not path.is_file():
        raise ValueError(f"path: expected a URDF or SDF file, got {str(path)!r}, which does not exist")
    plant = MultibodyPlant(0.0)
    try:
        (instance,) = Parser(plant).AddModels(str(path))
    except RuntimeError as error:
        raise ValueError(f"{path.name}: Drake could not parse it ({_first_line(error)})") from error
    root = ElementTree.parse(path).getroot()
    declared = [joint.get("name") for joint in root.iter("joint") if joint.get("type") == "floating"]
    if declared:
        raise ValueError(f"{path.name}: joint {declared[0]!r} is floating: a floating base; expected a "
                         "fixed base (a fixed joint to the world or none)")
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    names = [body.name() for body in bodies]
    if base_link is not None and base_link not in names:
        raise ValueError(f"base_link: expected one of the links of {path.name} {names}, got {base_link!r}")
    joints = [plant.get_joint(i) for i in plant.GetJointIndices(instance)]
    world = plant.world_body().index()
    for joint in joints:
        kind = joint.type_name()
        if joint.parent_body().index() == world and "floating" in kind:
            raise ValueError(f"{path.name}: joint {joint.name()!r} ({kind}) attaches the robot to the "
                             "world: a floating base; expected a fixed base (a fixed, revolute or "
                             "prismatic joint to the world, or none)")
        if kind not in JOINT_TYPES and kind != "weld":
            raise ValueError(f"{path.name}: joint {joint.name()!r} is {kind}; expected revolute, prismatic "
                             "(continuous is revolute) or fixed")
    _check_tree(path, joints, world)
    add_weld = base_link is not None or not any(j.parent_body().index() == world for j in joints)
    if add_weld:
        base = base_link or names[0]
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(base, instance))
    _check_masses(path, plant, joints, _file_masses(root))
    plant.Finalize()
    floating = [plant.get_body(i).name() for i in plant.GetFloatingBaseBodies()]
    if floating:
        raise ValueError(f"{path.name}: links {floating} are not connected to the base: a floating "
                         "base; expected one serial chain from the base link")
    return plant


def _check_tree(path: Path, joints: Sequence[Joint], world: BodyIndex) -> None:
    """A closed chain: a link that is the child of more than one joint."""
    parents: dict[str, list[str]] = {}
    for joint in joints:
        if joint.child_body().index() != world:
            parents.setdefault(joint.child_body().name(), []).append(joint.name())
    closing = {body: names for body, names in parents.items() if len(names) > 1}
    if closing:
        raise ValueError(f"{path.name}: a closed chain (link {next(iter(closing))!r} has parent joints "
                         f"{next(iter(closing.values()))}); expected a serial chain")


def _file_masses(root: ElementTree.Element) -> dict[str, float]:
    """Link masses [kg] as a URDF gives them (0 without an inertial; Drake turns a zero mass
    with a rotational inertia into 1 kg)."""
    if root.tag != "robot":
        return {}
    masses = {}
    for link in root.iter("link"):
        mass = link.find("inertial/mass")
        masses[link.get("name")] = 0.0 if mass is None else float(mass.get("value", 0.0))
    return masses


def _check_masses(path: Path, plant: MultibodyPlant, joints: Sequence[Joint], file_masses: dict[str, float]) -> None:
    """Every link a revolute or prismatic joint moves carries mass, itself or with the links welded to it."""
    children: dict[int, list] = {}
    for joint in joints:
        if joint.type_name() == "weld":
            children.setdefault(int(joint.parent_body().index()), []).append(joint.child_body())

    def mass(body: RigidBody) -> float:
        own = file_masses.get(body.name(), body.default_mass())
        return own + sum(mass(child) for child in children.get(int(body.index()), []))

    for joint in joints:
        if joint.type_name() in JOINT_TYPES and not mass(joint.child_body()) > 0:
            raise ValueError(f"{path.name}: link {joint.child_body().name()!r}, moved by joint "
                             f"{joint.name()!r}, has no mass; expected a mass > 0 kg")


def _joint_data(plant: MultibodyPlant, path: Path, actuated_joints: Sequence[str] | None,
                overrides: dict) -> JointData:
    if actuated_joints is None:
        joints = [plant.get_joint(i) for i in plant.GetJointIndices() if plant.get_joint(i).type_name() in JOINT_TYPES]
    else:
        names = [plant.get_joint(i).name() for i in plant.GetJointIndices()]
        missing = [name for name in actuated_joints if name not in names]
        if missing:
            raise ValueError(f"actuated_joints: {missing} are not joints of {path.name}; expected some of {names}")
        joints = [plant.GetJointByName(name) for name in actuated_joints]
    index = np.array([joint.position_start() for joint in joints], dtype=int)
    file_efforts = _file_efforts(path)
    actuator_efforts = {plant.get_joint_actuator(i).joint().name(): plant.get_joint_actuator(i).effort_limit()
                        for i in plant.GetJointActuatorIndices()}
    effort = np.array([actuator_efforts.get(j.name(), file_efforts.get(j.name(), np.inf)) for j in joints])
    data = JointData(tuple(j.name() for j in joints), tuple(JOINT_TYPES[j.type_name()] for j in joints),
                     plant.GetPositionLowerLimits()[index], plant.GetPositionUpperLimits()[index],
                     plant.GetVelocityUpperLimits()[index], np.where(effort > 0, effort, np.inf))
    for name, field_name in (("effort_limits", "effort"), ("velocity_limits", "velocity")):
        if name in overrides:
            value = np.asarray(overrides[name], dtype=np.float64)
            if value.shape != (len(joints),) or not (value > 0).all():
                raise ValueError(f"{name}: expected {len(joints)} values > 0, one per actuated joint, "
                                 f"got {overrides[name]!r}")
            data = replace(data, **{field_name: value})
    return data


def _file_efforts(path: Path) -> dict[str, float]:
    """Effort limits [N·m or N] by joint name, as the URDF (limit@effort) or SDF (axis/limit/effort) gives them."""
    root = ElementTree.parse(path).getroot()
    efforts = {}
    for joint in root.iter("joint"):
        urdf = joint.find("limit")
        sdf = joint.find("axis/limit/effort")
        text = urdf.get("effort") if urdf is not None else (sdf.text if sdf is not None else None)
        if text is not None and joint.get("name"):
            efforts[joint.get("name")] = float(text)
    return efforts


def _require_finite(values: np.ndarray, names: Sequence[str], what: str, override: str) -> None:
    missing = [name for name, value in zip(names, values) if not np.isfinite(value)]
    if missing:
        raise ValueError(f"joints {missing}: the file gives no {what} limit; expected it there or "
                         f"{override}=[...] (one a joint)")


def _middle(joints: JointData) -> np.ndarray:
    """The middle of each finite range, else 0 [rad or m]."""
    finite = np.isfinite(joints.lower) & np.isfinite(joints.upper)
    return np.where(finite, 0.5 * (np.where(finite, joints.lower, 0) + np.where(finite, joints.upper, 0)), 0.0)


def default_gains(plant: MultibodyPlant, joints: JointData, home: np.ndarray, reflected_inertia: np.ndarray,
                  samples: int = 32, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """kp, ki, kd (n,) from each joint's inertia I_j = M_jj + K_r² J_m [kg·m² or kg] and
    gravity load g_j [N·m or N], the largest over `samples` configurations about `home`
    within the limits (all other joints at 0): kp = max(ω² I_j, g_j / LOAD_DEFLECTION),
    kd = 2ω I_j capped at 0.25 min I_j / h, ki = kp × 1 /s; ω = BANDWIDTH."""
    rng = np.random.default_rng(seed)
    lower = np.maximum(joints.lower, home - np.pi)
    upper = np.minimum(joints.upper, home + np.pi)
    q_samples = np.vstack([home, rng.uniform(lower, upper, (samples, home.size))])
    context = plant.CreateDefaultContext()
    index = [plant.GetJointByName(name).velocity_start() for name in joints.names]
    position = [plant.GetJointByName(name).position_start() for name in joints.names]
    inertia, load = [], []
    for q in q_samples:
        full = np.zeros(plant.num_positions())
        full[position] = q
        plant.SetPositions(context, full)
        inertia.append(np.diag(plant.CalcMassMatrix(context))[index] + reflected_inertia)
        load.append(np.abs(plant.CalcGravityGeneralizedForces(context))[index])
    inertia, load = np.array(inertia), np.array(load)
    deflection = np.array([LOAD_DEFLECTION[t] for t in joints.types])
    kp = np.maximum(BANDWIDTH ** 2 * inertia.max(axis=0), load.max(axis=0) / deflection)
    kd = np.minimum(2.0 * BANDWIDTH * inertia.max(axis=0), 0.25 * inertia.min(axis=0) / GAIN_TIME_STEP)
    return kp, kp.copy(), kd


def _add_from_file(path: Path, base_link: str | None, plant: MultibodyPlant, config: RobotDiagramConfig) -> None:
    add_model_file(plant, path, base_link)


def _sinusoids_about_home(home: np.ndarray, velocity_limits: np.ndarray, names: tuple[str, ...],
                          config: RobotFileConfig, plant: MultibodyPlant) -> SumOfSinusoids:
    """config's random sinusoids about `home` (module docstring) for the joints `names`."""
    if config.trajectory != "sinusoids":
        raise ValueError(f"config.trajectory: expected 'sinusoids' for a robot from a file, "
                         f"got {config.trajectory!r}")
    index = np.array([plant.GetJointByName(name).position_start() for name in names], dtype=int)
    lower, upper = plant.GetPositionLowerLimits()[index], plant.GetPositionUpperLimits()[index]
    finite = np.isfinite(lower) & np.isfinite(upper)
    std = np.where(finite, np.minimum(config.position_std, (upper - lower) / 6.0), config.position_std)
    trajectory = random_sinusoids(home, std, config.num_sinusoids, config.max_angular_velocity, config.seed)
    return within_limits(trajectory, lower, upper, config.duration, config.log_period,
                         velocity_limits=velocity_limits)


def _first_line(error: Exception) -> str:
    return str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
