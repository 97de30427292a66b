"""Peers' code on robogp's cart-pole: the original PILCO (a NumPy port of the MATLAB PILCO,
chaihahaha/pilco_python) and the authors' MC-PILCO (merlresearch/MC-PILCO), read from a
folder given at run time and never copied into robogp.

`PeerFolder(DIR)` finds ``DIR/pilco_python`` and ``DIR/MC-PILCO`` (checkouts of the two
public repositories). State orders: robogp's [x, θ, ẋ, θ̇], pilco_python's [x, ẋ, θ̇, θ],
MC-PILCO's [x, ẋ, θ, θ̇]; all three have θ = 0 hanging and the same signs, in m, rad, s, N.

Run-time adaptations, applied here and nowhere in the peers' files:
- MC-PILCO's cart-pole ODE (``simulation_class/ode_systems.py``) hard-codes g = 9.81; the
  protocol's is 9.82 (PILCO's), so the adapter runs a copy of the function's code with that
  one constant replaced.
- Under NumPy 2, MC-PILCO's ``Model.rollout`` hands the ODE a (1,) input, and the ODE's
  list of mixed scalars and (1,) arrays no longer converts to an array; the adapter flattens
  the ODE's output.
- Under NumPy 2, pilco_python's ``base/calcCost.py`` calls ``float`` on the cost function's
  one-element arrays, which NumPy 2 refuses; the adapter hands ``calcCost`` the same cost
  function with those outputs reshaped to 0-d.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import time
import types
from contextlib import contextmanager, redirect_stdout
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from robogp.diagrams.mcpilco_cartpole import cartpole_task
from robogp.diagrams.mcpilco_task import simulate_task
from robogp.models.robots import CARTPOLE_GRAVITY

PILCO_ORDER = [0, 2, 3, 1]        # pilco_python's state from robogp's: [x, ẋ, θ̇, θ]
AUTHORS_ORDER = [0, 2, 1, 3]      # MC-PILCO's state from robogp's: [x, ẋ, θ, θ̇]
AUTHORS_GRAVITY = 9.81            # [m/s²], the constant in MC-PILCO's cart-pole ODE


class PeerFolder:
    """A folder holding checkouts of the peers: ``pilco_python/`` and ``MC-PILCO/``."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder).expanduser().resolve()
        for name in ("pilco_python", "MC-PILCO"):
            if not (self.folder / name).is_dir():
                raise ValueError(f"--peers: expected a folder with checkouts pilco_python/ and MC-PILCO/, "
                                 f"{self.folder / name} is missing")

    @property
    def pilco(self) -> Path:
        return self.folder / "pilco_python"

    @property
    def authors(self) -> Path:
        return self.folder / "MC-PILCO"

    @contextmanager
    def importable(self, root: Path) -> Iterator[None]:
        """`root` on sys.path for the peer's absolute imports, removed after."""
        sys.path.insert(0, str(root))
        try:
            yield
        finally:
            sys.path.remove(str(root))

    def pilco_module(self, name: str) -> types.ModuleType:
        """``pilco_python.<name>``, imported from the checkout."""
        with self.importable(self.folder):
            return importlib.import_module(f"pilco_python.{name}")

    def authors_module(self, relative: str, name: str) -> types.ModuleType:
        """The MC-PILCO file `relative` (e.g. ``simulation_class/model.py``) as module `name`."""
        with self.importable(self.authors):
            spec = importlib.util.spec_from_file_location(name, self.authors / relative)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        return module


def drake_cartpole_states(x0: np.ndarray, forces: np.ndarray, accuracy: float = 1e-12) -> np.ndarray:
    """robogp's Drake cart-pole from `x0` [x, θ, ẋ, θ̇] under `forces` (T,) [N] held each
    period of the cart-pole task: the true states (T+1, 4)."""
    task = replace(cartpole_task(), accuracy=accuracy)
    forces = np.asarray(forces, dtype=np.float64).reshape(-1, 1)
    return simulate_task(task, np.asarray(x0, dtype=np.float64), np.zeros((len(forces) + 1, 4)),
                         forces=forces).true_states


def pilco_plant_states(peers: PeerFolder, x0: np.ndarray, forces: np.ndarray, period: float) -> np.ndarray:
    """pilco_python's own cart-pole (``dynamics_cp`` through its ``simulate``, zero-order hold)
    from `x0` under `forces`: the states (T+1, 4) in robogp's order."""
    dynamics = peers.pilco_module("scenarios.cartPole.dynamics_cp").dynamics_cp
    simulate = peers.pilco_module("base.simulate").simulate
    plant = {"dt": period, "dynamics": dynamics, "ctrl": "zoh"}
    state = np.asarray(x0, dtype=np.float64)[PILCO_ORDER]
    states = [state]
    for force in np.asarray(forces, dtype=np.float64).ravel():
        state = simulate(state, np.array([force]), plant)
        states.append(state)
    return np.array(states)[:, np.argsort(PILCO_ORDER)]


def authors_cartpole_ode(peers: PeerFolder) -> Callable:
    """MC-PILCO's cart-pole ODE ``f(y, t, u)`` with the protocol's gravity and a flat output."""
    ode = peers.authors_module("simulation_class/ode_systems.py", "mcpilco_peer_ode_systems").cartpole
    constants = ode.__code__.co_consts
    if constants.count(AUTHORS_GRAVITY) != 1:
        raise ValueError(f"--peers: expected MC-PILCO's cart-pole ODE to hold g = {AUTHORS_GRAVITY} once, "
                         f"found {constants.count(AUTHORS_GRAVITY)} times in {peers.authors}")
    code = ode.__code__.replace(co_consts=tuple(CARTPOLE_GRAVITY if c == AUTHORS_GRAVITY else c
                                                for c in constants))
    with_gravity = types.FunctionType(code, ode.__globals__, ode.__name__)
    return lambda y, t, u: np.hstack(with_gravity(y, t, u)).astype(np.float64)


def authors_plant_states(peers: PeerFolder, x0: np.ndarray, forces: np.ndarray, period: float,
                         tolerance: float | None = None) -> np.ndarray:
    """MC-PILCO's own cart-pole (its ODE through its ``Model.rollout``, odeint between samples)
    from `x0` under `forces`, without noise: the states (T+1, 4) in robogp's order.
    `tolerance`: odeint's rtol and atol (None: odeint's defaults, as MC-PILCO runs it)."""
    model = peers.authors_module("simulation_class/model.py", "mcpilco_peer_model")
    if tolerance is not None:
        odeint = model.odeint
        model.odeint = lambda *args, **kwargs: odeint(*args, rtol=tolerance, atol=tolerance, **kwargs)
    forces = np.asarray(forces, dtype=np.float64).ravel()
    steps = len(forces)

    def held(_state: np.ndarray, t: float) -> np.ndarray:
        k = min(int(round(t / period)), steps - 1)
        return forces[k:k + 1]

    _, _, states = model.Model(authors_cartpole_ode(peers)).rollout(
        np.asarray(x0, dtype=np.float64)[AUTHORS_ORDER], held, steps * period, period, 0.0)
    return states[:, np.argsort(AUTHORS_ORDER)]


def plant_check(peers: PeerFolder, seed: int = 0, steps: int = 30) -> dict:
    """Each peer's own plant against robogp's Drake cart-pole on one fixed force sequence
    (uniform in ±10 N, `steps` periods of 0.1 s, from a state drawn with `seed`): the largest
    absolute state difference [m, rad, m/s, rad/s]. MC-PILCO's is given with odeint's default
    tolerances (as it runs) and with 1e-12 (its equations alone)."""
    rng = np.random.default_rng(seed)
    x0 = rng.normal(0.0, 0.3, 4)
    forces = rng.uniform(-10.0, 10.0, steps)
    period = cartpole_task().period
    ours = drake_cartpole_states(x0, forces)
    return {
        "x0": x0.tolist(), "forces": forces.tolist(), "period": period,
        "pilco_max_abs_diff": float(np.abs(pilco_plant_states(peers, x0, forces, period) - ours).max()),
        "authors_max_abs_diff": float(np.abs(authors_plant_states(peers, x0, forces, period, 1e-12) - ours).max()),
        "authors_default_tolerance_max_abs_diff": float(
            np.abs(authors_plant_states(peers, x0, forces, period) - ours).max()),
    }


def drake_step(state: np.ndarray, force: np.ndarray, order: list[int]) -> np.ndarray:
    """One period of robogp's Drake cart-pole (the task's integrator) from a peer's `state`
    (its `order` of robogp's) under `force` (1,) [N] held: the next state in that order."""
    ours = np.empty(4)
    ours[order] = np.asarray(state, dtype=np.float64)[:4]
    task = cartpole_task()
    following = simulate_task(task, ours, np.zeros((2, 4)),
                              forces=np.asarray(force, dtype=np.float64).reshape(1, 1)).true_states[1]
    return following[order]


@dataclass(frozen=True)
class PeerTrial:
    """One trial of a peer on robogp's plant: the true states (T+1, 4) in robogp's order and
    the wall and CPU time [s] of the learning that preceded it (0 for the random trial)."""

    states: np.ndarray
    learn_wall_s: float
    learn_cpu_s: float


def pilco_trials(peers: PeerFolder, seed: int, policy_trials: int, horizon: int) -> list[PeerTrial]:
    """The original PILCO on robogp's Drake cart-pole: one trial of random forces, then
    `policy_trials` trials, each after training the GP model on all data so far and
    optimising the policy over `horizon` periods (PILCO's own settings otherwise:
    ``settings_cp``, 150 line searches, RBF controller with gSat, saturating cost on the
    tip distance). x0 ~ N(0, 0.1² I) and measurement noise σ 0.01, as in robogp's task;
    pilco_python's numpy stream, seeded with `seed` after its settings reseed it."""
    settings = peers.pilco_module("scenarios.cartPole.settings_cp").define_settings()
    rollout_module = peers.pilco_module("base.rollout")
    rollout_module.simulate = lambda state, force, _plant: drake_step(state, force, PILCO_ORDER)
    plant, policy, cost, dynmodel = settings["plant"], settings["policy"], settings["cost"], settings["dynmodel"]
    plant.update(ctrl="zoh", prop=peers.pilco_module("base.propagated").propagated)
    dynmodel.update(fcn=peers.pilco_module("gp.gp1d").gp1d, train=peers.pilco_module("gp.train").train)
    con_cat, congp = peers.pilco_module("control.conCat").conCat, peers.pilco_module("control.congp").congp
    saturate = peers.pilco_module("util.gSat").gSat
    gaussian = peers.pilco_module("util.gaussian").gaussian
    train_dyn_model = peers.pilco_module("base.trainDynModel").train_dyn_model
    learn_policy = peers.pilco_module("base.learnPolicy").learn_policy
    calc_cost = with_scalar_costs(peers.pilco_module("base.calcCost").calcCost)
    np.random.seed(seed)
    mu0, S0 = settings["mu0"], settings["S0"]
    quiet = open(os.devnull, "w")      # the peer prints every line search
    with quiet, redirect_stdout(quiet):
        x, y, _, latent = rollout_module.rollout(gaussian(mu0, S0), {"maxU": policy["maxU"]}, horizon, plant, cost)
        trials = [PeerTrial(_true_states(latent, PILCO_ORDER), 0.0, 0.0)]
        policy["fcn"] = lambda pol, m, s, compute_derivatives=False: con_cat(
            congp, saturate, pol, m, s, compute_derivatives=compute_derivatives)
        for _ in range(policy_trials):
            wall, cpu = time.perf_counter(), time.process_time()
            dynmodel = train_dyn_model(x, y, dynmodel, policy, plant, settings["trainOpt"])
            policy = learn_policy(settings["mu0Sim"], settings["S0Sim"], dynmodel, policy, plant, cost,
                                  horizon, {"verbosity": 0}, calc_cost_func=calc_cost)[0]
            wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            xx, yy, _, latent = rollout_module.rollout(gaussian(mu0, S0), policy, horizon, plant, cost)
            x, y = np.vstack([x, xx]), np.vstack([y, yy])
            trials.append(PeerTrial(_true_states(latent, PILCO_ORDER), wall, cpu))
    return trials


def with_scalar_costs(calc_cost: Callable) -> Callable:
    """pilco_python's ``calcCost(cost, M, S)`` with its cost function's one-element array
    outputs reshaped to 0-d (NumPy 2 no longer takes ``float`` of a (1, 1) array)."""

    def scalar_outputs(function: Callable) -> Callable:
        def wrapped(*args: object) -> tuple:
            return tuple(np.reshape(v, ()) if isinstance(v, np.ndarray) and v.size == 1 else v
                         for v in function(*args))
        return wrapped

    return lambda cost, M, S: calc_cost({**cost, "fcn": scalar_outputs(cost["fcn"])}, M, S)


def _true_states(latent: np.ndarray, order: list[int]) -> np.ndarray:
    """A peer's latent (true) states (T+1, ≥ 4), its `order`, as robogp's (T+1, 4)."""
    return np.asarray(latent, dtype=np.float64)[:, :4][:, np.argsort(order)]


@dataclass(frozen=True)
class AuthorsSettings:
    """What the authors' MC-PILCO runs with on robogp's protocol; everything else is their
    ``test_mcpilco_cartpole.py``: period [s], policy trials (after the random one), trial
    length [s], x0 variance and measurement noise σ (robogp's task), particles, and Adam
    steps of the first policy trial and of the others."""

    period: float = 0.1
    policy_trials: int = 4
    trial_s: float = 3.0
    x0_variance: float = 0.01
    noise_std: float = 0.01
    particles: int = 400
    first_steps: int = 2000
    later_steps: int = 4000


class DrakeCartpoleSystem:
    """MC-PILCO's ``Model.rollout`` interface on robogp's Drake cart-pole: the noise is drawn
    from numpy's global stream, as MC-PILCO draws it; every call's wall and CPU time when it
    began and ended is kept [s]."""

    def __init__(self) -> None:
        self.calls: list[tuple[float, float, float, float]] = []

    def rollout(self, s0: np.ndarray, policy: Callable, T: float, dt: float,
                noise: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        wall, cpu = time.perf_counter(), time.process_time()
        steps = int(round(T / dt))
        states = np.zeros((steps + 1, 4))
        noisy = np.zeros((steps + 1, 4))
        inputs = np.zeros((steps + 1, 1))
        states[0] = s0
        noisy[0] = s0 + np.random.randn(4) * noise
        for k in range(steps):
            inputs[k] = np.asarray(policy(noisy[k], k * dt), dtype=np.float64).ravel()[:1]
            states[k + 1] = drake_step(states[k], inputs[k], AUTHORS_ORDER)
            noisy[k + 1] = states[k + 1] + np.random.randn(4) * noise
        inputs[-1] = np.asarray(policy(noisy[-1], T), dtype=np.float64).ravel()[:1]
        self.calls.append((wall, cpu, time.perf_counter(), time.process_time()))
        return noisy, inputs, states


def authors_trials(peers: PeerFolder, seed: int, settings: AuthorsSettings, log_dir: Path) -> list[PeerTrial]:
    """The authors' MC-PILCO (``test_mcpilco_cartpole.py``'s model, policy, cost and
    optimiser) on robogp's Drake cart-pole under `settings`; torch and numpy seeded with
    `seed` as that script seeds them; its logs in `log_dir`."""
    import torch

    torch.set_num_threads(1)
    with peers.importable(peers.authors):
        likelihood = importlib.import_module("gpr_lib.Likelihood.Gaussian_likelihood")
        importlib.import_module("gpr_lib.Utils.Parameters_covariance_functions")   # its GPs read it
        learning = importlib.import_module("model_learning.Model_learning")
        costs = importlib.import_module("policy_learning.Cost_function")
        mcpilco = importlib.import_module("policy_learning.MC_PILCO")
        policies = importlib.import_module("policy_learning.Policy")
        torch.manual_seed(seed)
        np.random.seed(seed)
        log_dir.mkdir(parents=True, exist_ok=True)
        learner = mcpilco.MC_PILCO(**_authors_init(settings, learning, policies, costs, str(log_dir)))
        system = DrakeCartpoleSystem()
        learner.system = system
        quiet = open(os.devnull, "w")      # the peer prints every optimisation step
        with quiet, redirect_stdout(quiet):
            learner.reinforce(**_authors_reinforce(settings, likelihood))
    trials = []
    for k, states in enumerate(learner.noiseless_states_history):
        wall = cpu = 0.0
        if k:                               # the learning between the previous rollout's end and this one's start
            wall = system.calls[k][0] - system.calls[k - 1][2]
            cpu = system.calls[k][1] - system.calls[k - 1][3]
        trials.append(PeerTrial(_true_states(states, AUTHORS_ORDER), wall, cpu))
    return trials


def _authors_init(settings: AuthorsSettings, learning: types.ModuleType, policies: types.ModuleType,
                  costs: types.ModuleType, log_path: str) -> dict:
    """MC_PILCO's constructor arguments as ``test_mcpilco_cartpole.py`` sets them, with the
    protocol's period and noise."""
    import torch

    dtype, device, u_max, gp_inputs, basis = torch.float64, torch.device("cpu"), 10.0, 6, 200
    rbf = {"active_dims": np.arange(gp_inputs), "lengthscales_init": np.ones(gp_inputs),
           "flg_train_lengthscales": True, "lambda_init": np.ones(1), "flg_train_lambda": False,
           "sigma_n_init": np.ones(1), "flg_train_sigma_n": True, "sigma_n_num": None, "dtype": dtype,
           "device": device}
    mpk = {"active_dims": np.arange(gp_inputs), "poly_deg": 2,
           "Sigma_pos_par_init_list": [np.ones(gp_inputs + 1), np.ones(2 * gp_inputs)],
           "flg_train_Sigma_pos_par_list": [True, True], "dtype": dtype, "device": device}
    model = {"num_gp": 2, "angle_indeces": [2], "not_angle_indeces": [0, 1, 3], "T_sampling": settings.period,
             "vel_indeces": [1, 3], "not_vel_indeces": [0, 2], "device": device, "dtype": dtype,
             "approximation_mode": "SOD",
             "approximation_dict": {"SOD_threshold_mode": "relative", "SOD_threshold": 0.5,
                                    "flg_SOD_permutation": False},
             "init_dict_list": [[rbf, mpk]] * 2}
    angles = np.pi * 2 * (np.random.rand(basis, 1) - 0.5)
    others = np.pi * 2 * (np.random.rand(basis, 3) - 0.5)
    policy = {"state_dim": 4, "input_dim": 1, "angle_indices": np.array([2]), "non_angle_indices": np.array([0, 1, 3]),
              "u_max": u_max, "num_basis": basis,
              "centers_init": np.concatenate([others, np.cos(angles), np.sin(angles)], 1),
              "lengthscales_init": np.ones(5), "weight_init": u_max * (np.random.rand(1, basis) - 0.5),
              "flg_squash": True, "flg_drop": True, "dtype": dtype, "device": device}
    cost = {"pos_index": 0, "angle_index": 2, "target_state": torch.tensor([np.pi, 0.0], dtype=dtype),
            "lengthscales": torch.tensor([3.0, 1.0], dtype=dtype)}
    return {"T_sampling": settings.period, "state_dim": 4, "input_dim": 1, "f_sim": None,
            "std_meas_noise": settings.noise_std * np.ones(4), "f_model_learning":
            learning.Speed_Model_learning_RBF_MPK_angle_state, "model_learning_par": model,
            "f_rand_exploration_policy": policies.Random_exploration,
            "rand_exploration_policy_par": {"state_dim": 4, "input_dim": 1, "u_max": u_max, "dtype": dtype,
                                            "device": device},
            "f_control_policy": policies.Sum_of_gaussians_with_angles, "control_policy_par": policy,
            "f_cost_function": costs.Cart_pole_cost, "cost_function_par": cost, "log_path": log_path,
            "dtype": dtype, "device": device}


def _authors_reinforce(settings: AuthorsSettings, likelihood: types.ModuleType) -> dict:
    """``MC_PILCO.reinforce``'s arguments as ``test_mcpilco_cartpole.py`` sets them, with the
    protocol's trials, lengths and initial distribution."""
    trials = settings.policy_trials
    model_options = {"f_optimizer": "lambda p : torch.optim.Adam(p, lr = 0.01)",
                     "criterion": likelihood.Marginal_log_likelihood, "N_epoch": 1501, "N_epoch_print": 500}
    policy_options = {"num_particles": settings.particles,
                      "opt_steps_list": [settings.first_steps] + [settings.later_steps] * (trials - 1),
                      "lr_list": [0.01] * trials, "f_optimizer": "lambda p, lr : torch.optim.Adam(p, lr)",
                      "num_step_print": 100, "p_dropout_list": [0.25] * trials, "p_drop_reduction": 0.25 / 2,
                      "alpha_diff_cost": 0.99, "min_diff_cost": 0.08, "num_min_diff_cost": 200, "min_step": 200,
                      "lr_min": 0.0025,
                      "policy_reinit_dict": {"lenghtscales_par": np.ones(5),
                                             "centers_par": np.array([np.pi, np.pi, np.pi, 1.0, 1.0]),
                                             "weight_par": 10.0}}
    return {"initial_state": np.zeros(4), "initial_state_var": settings.x0_variance * np.ones(4),
            "T_exploration": settings.trial_s, "T_control": settings.trial_s, "num_trials": trials,
            "model_optimization_opt_list": [model_options] * 2, "policy_optimization_dict": policy_options}
