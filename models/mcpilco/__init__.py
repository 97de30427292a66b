"""MC-PILCO (thesis ch. 5) for a system of n positions and m inputs: GP dynamics with speed
integration, particle rollouts, the RBF policy, the saturating cost, and the loop of
Algorithm 1. States are [q_1..q_n, q̇_1..q̇_n] (`StateSpace`)."""

from robogp.models.mcpilco.algorithm import (
                                             LearnerSchedule,
                                             MCPilcoConfig,
                                             MCPilcoResult,
                                             Trial,
                                             checkpoint_path,
                                             exploration_forces,
                                             latest_checkpoint,
                                             learn_policy,
                                             load_checkpoint,
                                             run_mcpilco,
)
from robogp.models.mcpilco.cost import (
                                             SaturatingCost,
                                             StateCost,
                                             SuccessCriterion,
                                             TrialMetrics,
                                             expected_cost,
                                             trial_metrics,
)
from robogp.models.mcpilco.dynamics import SpeedIntegrationModel
from robogp.models.mcpilco.optimise import (
                                             OptimisationLog,
                                             RolloutSetup,
                                             estimate_cost,
                                             optimise_policy,
                                             time_optimisation_step,
)
from robogp.models.mcpilco.policy import RBFPolicy, pretrained_policy_path, read_policy_metadata
from robogp.models.mcpilco.rollout import initial_particles, rollout
from robogp.models.mcpilco.space import StateSpace

__all__ = ["LearnerSchedule", "MCPilcoConfig", "MCPilcoResult", "Trial", "checkpoint_path", "exploration_forces",
           "latest_checkpoint", "learn_policy", "load_checkpoint", "run_mcpilco", "SaturatingCost",
           "StateCost", "SuccessCriterion", "TrialMetrics", "expected_cost", "trial_metrics",
           "SpeedIntegrationModel", "OptimisationLog", "RolloutSetup", "estimate_cost",
           "optimise_policy", "time_optimisation_step", "RBFPolicy", "pretrained_policy_path",
           "read_policy_metadata", "initial_particles", "rollout", "StateSpace"]
