"""A random policy flown through the Gymnasium environment (slungload's README, "Reinforcement
learning: the Gymnasium environment"): uniform residuals of up to 0.2 m/s^2 on the
scenario's PD controller, one episode of the shipped ``line`` scenario."""

import gymnasium as gym

import slungload.envs  # noqa: F401 -- registers "slungload/SlungLoad-v0"

env = gym.make("slungload/SlungLoad-v0", scenario="line", base="pd", residual_limit_mps2=0.2)
env.action_space.seed(0)
observation, info = env.reset(seed=0)
episode_return, done = 0.0, False
while not done:
    observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
    episode_return += reward
    done = terminated or truncated
metrics = info["metrics"]  # what `slungload run` writes to metrics.json
print(f"random residuals: return {episode_return:.4f}, {metrics['steps']} steps, "
      f"rms error after settle {metrics['rms_error_after_settle_m']:.4f} m, "
      f"rms swing {metrics['rms_swing_deg']:.2f} deg")
