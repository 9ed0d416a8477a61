"""
The Gymnasium environment: an online LSPI agent
===============================================

An online LSPI agent (Palunko et al., ICRA 2013) learning through the Gymnasium
environment.

The three per-axis agents of the ``lspi`` controller on its default options: each sees the
load's tracking error and swing of its axis (z: no swing), computed from the environment's
observation, learns from the environment's per-axis rewards (``info["reward_axes"]``, the
tracker's reward) and acts with a correction of up to 0.05 m/s^2 on the PD base. Seeded
with the stream the tracker draws from, it flies the episode that
``slungload run line --controller lspi`` flies.
"""

import gymnasium as gym
import numpy as np

import slungload.envs  # noqa: F401 -- registers "slungload/SlungLoad-v0"
from slungload.closed_loop import episode_seeds
from slungload.controllers.lspi import ChebyshevBasis, LSPIAgent, LSPITrackerOptions

SEED = 0
config = LSPITrackerOptions()  # the lspi controller's defaults: basis, scales, reward weights, learning
env = gym.make("slungload/SlungLoad-v0", scenario="line", base="pd", normalize_action=False,
               residual_limit_mps2=config.max_correction_mps2, error_weight=config.error_weight,
               swing_weight=config.swing_weight, action_weight=config.action_weight)

scale = np.array([[config.error_scale_m, config.swing_scale_rad]] * 3)
bound = np.full(3, config.max_correction_mps2)
basis = ChebyshevBasis(-scale, scale, -bound, bound, (config.state_order, config.state_order), config.action_order,
                       active=np.array([[True, True], [True, True], [True, False]]))
agent = LSPIAgent(basis, config.agent_options(env.unwrapped.scenario.control_dt_s))


def features() -> np.ndarray:
    """Each axis agent's inputs (3, 2): the load's error ``p_ref - p_L`` (m) and swing (rad),
    from the float64 estimate the observation was made from (the observation is float32:
    its rounding would move the agent off the tracker's numbers)."""
    estimate = env.unwrapped.estimate
    error = env.unwrapped.reference.sample(estimate.t_s).pos - estimate.load_position_m
    swing = np.append(estimate.swing_rad, 0.0)
    return np.stack([error, swing], axis=1)


observation, info = env.reset(seed=SEED)
agent.reset(episode_seeds(SEED)[1])
action = agent.step(features(), None)  # no reward before the first action
while True:
    observation, reward, terminated, truncated, info = env.step(action)
    if terminated or truncated:
        break
    action = agent.step(features(), info["reward_axes"])
metrics = info["metrics"]
print(f"LSPI through the environment: rms error after settle {metrics['rms_error_after_settle_m']:.6f} m, "
      f"rms swing {metrics['rms_swing_deg']:.4f} deg, {agent.stats()['lspi_solves']} solves")
