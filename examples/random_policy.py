"""
The Gymnasium environment: a random policy
==========================================

Any scenario is a Gymnasium environment (``pip install -e ".[gym]"``): each step one
control step of the loop ``slungload run`` flies, the observation the estimator's output
beside the reference, the action here a bounded residual on the scenario's PD controller,
the reward the LSPI tracker's (docs/conventions.md, "Policies and the Gymnasium
environment"). A random policy of uniform residuals up to 0.2 m/s^2 flies one episode of
the shipped ``line`` scenario.
"""

# %%
# One episode
# -----------
# ``reset(seed=s)`` reproduces an episode bit for bit (noise and gusts as in
# ``slungload run line --seed s``); ``truncated`` ends it at the scenario's
# ``duration_s``, ``terminated`` when it diverges.

import gymnasium as gym

import slungload.envs  # noqa: F401 -- registers "slungload/SlungLoad-v0"
from slungload.studies.figure_rules import new_figure

env = gym.make("slungload/SlungLoad-v0", scenario="line", base="pd", residual_limit_mps2=0.2,
               render_mode="rgb_array")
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

# %%
# A frame
# -------
# With ``render_mode="rgb_array"``, ``render`` returns the current frame as an RGB array
# (``"human"`` shows it in a window): here the last one of the episode.

frame = env.render()
print(f"frame: {frame.shape} {frame.dtype}")
fig = new_figure(frame.shape[1] / 100.0, frame.shape[0] / 100.0)
fig.set_layout_engine("none")  # the image fills the figure: nothing to lay out
ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
ax.imshow(frame)
ax.set_axis_off()
env.close()
