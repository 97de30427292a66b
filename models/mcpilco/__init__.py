"""MC-PILCO (thesis ch. 5): GP dynamics with speed integration, particle rollouts, the
RBF policy, and the loop of Algorithm 1. States are [q1, q2, q̇1, q̇2] [m, rad, m/s, rad/s]."""

from robogp.models.mcpilco.algorithm import (MCPilcoConfig, MCPilcoResult, Trial, checkpoint_path,
                                             exploration_forces, latest_checkpoint, learn_policy,
                                             load_checkpoint, run_mcpilco)
from robogp.models.mcpilco.cost import TrialMetrics, expected_cost, swing_up_cost, trial_metrics
from robogp.models.mcpilco.dynamics import SpeedIntegrationModel, model_inputs
from robogp.models.mcpilco.optimise import (OptimisationLog, RolloutSetup, estimate_cost,
                                            optimise_policy, time_optimisation_step)
from robogp.models.mcpilco.policy import (RBFPolicy, policy_features, pretrained_policy_path,
                                          read_policy_metadata)
from robogp.models.mcpilco.rollout import initial_particles, rollout

__all__ = ["MCPilcoConfig", "MCPilcoResult", "Trial", "checkpoint_path", "exploration_forces", "latest_checkpoint", "learn_policy",
           "load_checkpoint",
           "run_mcpilco", "TrialMetrics", "expected_cost", "swing_up_cost", "trial_metrics",
           "SpeedIntegrationModel", "model_inputs", "OptimisationLog", "RolloutSetup",
           "estimate_cost", "optimise_policy", "time_optimisation_step", "RBFPolicy",
           "policy_features", "pretrained_policy_path", "read_policy_metadata", "initial_particles", "rollout"]
