"""`EpisodeBatch`: the episodes of the Gymnasium environments, in slots stepped together.

`slungload.envs.SlungLoadEnv` flies one slot, `slungload.envs.SlungLoadVectorEnv` many; both
step through the same code, so a sub-environment of the vector environment flies the
numbers a single environment flies with the same seed, to the bit. A step maps each
slot's action as `slungload.controllers.PolicyController` does (clipped to its box,
scaled to m/s^2, added to the base's command, the sum bounded), flies it, and returns
the observation (the controller's `slungload.controllers.observation.PolicyObservation`; the
default one for all slots at once by `observation_vector`; as float32) and the
reward (`slungload.controllers.lspi.tracking_reward` summed over the axes).

Two ways to fly (docs/conventions.md, "Policies and the Gymnasium environment"):

- the compiled closed loop (`slungload.compiled_loop.LoopBatch`), when it applies to the
  scenario's parts (`slungload.compiled_loop.applies`: the pass-through estimator, the
  stock sensors and wind); with no base or a ``pd`` base, the commands of all slots are
  computed with one set of NumPy operations (`slungload.controllers.PDController.command`),
  with any other base by each slot's controller in turn;
- otherwise each slot's per-step `slungload.closed_loop.ClosedLoop`, as `slungload run`
  flies such scenarios (a Kalman filter, the UKF or EKF, a user's own parts).

Both fly the episode `slungload run --seed s` flies for the same action (a zero residual
on the scenario's own ``pd`` gives its metrics, tests/test_envs.py).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np

from slungload import compiled_loop
from slungload.closed_loop import ClosedLoop, episode_seeds, loop_metrics
from slungload.constraints import Checked, nonnegative
from slungload.controllers.lspi import LSPITrackerOptions, tracking_reward
from slungload.controllers.observation import ObservationOptions, check_identification, observation_vector
from slungload.controllers.pd import PDController
from slungload.controllers.policy import PolicyController, PolicyOptions
from slungload.estimate import Estimate
from slungload.plant.dynamics import STATE_SIZE
from slungload.plant.simulator import Plant
from slungload.reference import ReferenceSample
from slungload.studies.scenario import Scenario
from slungload.trace import TRACE_COLUMNS

__all__ = ["EpisodeBatch", "RewardOptions", "StepResult"]


@dataclass(frozen=True)
class RewardOptions(Checked):
    """Weights of the reward, the LSPI tracker's per axis summed over x, y and z
    (`slungload.controllers.lspi.tracking_reward`, defaults those of `LSPITrackerOptions`)::

        r = -sum_i (c_e e_i^2 + c_a swing_i^2 + c_u u_i^2)

    with ``e = p_ref - p_L`` and the swing from the estimate after the action was held, and
    ``u`` the action in m/s^2 (the residual with a base, else the command).
    ``error_weight`` c_e (1/m^2), ``swing_weight`` c_a (1/rad^2), ``action_weight`` c_u
    (s^4/m^2). ``divergence_penalty`` is subtracted on the step the plant diverges:
    every reward is at most zero, so without it ending the episode early would pay; 100
    is above what a whole episode of tracking 10 cm off costs (c_e 0.01 per step, 2,000
    steps in 40 s at 50 Hz: 20).
    """

    error_weight: Annotated[float, nonnegative()] = LSPITrackerOptions.error_weight
    swing_weight: Annotated[float, nonnegative()] = LSPITrackerOptions.swing_weight
    action_weight: Annotated[float, nonnegative()] = LSPITrackerOptions.action_weight
    divergence_penalty: Annotated[float, nonnegative()] = 100.0


@dataclass(frozen=True)
class StepResult:
    """What `EpisodeBatch.step` returns for the slots stepped, in their order.

    Attributes
    ----------
    observation : numpy.ndarray
        (m, `EpisodeBatch.observation_size`) float32 (the last one again for a slot that diverged).
    reward : numpy.ndarray
        (m,) float64.
    reward_axes : numpy.ndarray
        (m, 3) the reward's x, y and z terms (before the divergence penalty).
    terminated, truncated : numpy.ndarray
        (m,) bool: the plant diverged; the episode's duration is flown.
    """

    observation: np.ndarray
    reward: np.ndarray
    reward_axes: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


class EpisodeBatch:
    """Episodes of a scenario in `n` slots (module docstring).

    Parameters
    ----------
    scenario : Scenario
        What every slot flies; its ``[randomize]`` table is drawn per episode.
    options : PolicyOptions
        The action's mapping (base, bounds, normalisation).
    reward : RewardOptions
        The reward's weights.
    n : int
        Slots, >= 1.
    compiled : bool
        False: fly each slot's per-step `ClosedLoop` even where the compiled loop applies
        (the same numbers to rounding, tests/test_compiled_loop.py; for comparison).
    """

    def __init__(self, scenario: Scenario, options: PolicyOptions, reward: RewardOptions, n: int = 1, *,
                 compiled: bool = True) -> None:
        if n < 1:
            raise ValueError(f"an EpisodeBatch needs n >= 1 slots, got {n}")
        self.scenario, self.options, self.reward_options, self.n = scenario, options, reward, n
        self.reference = scenario.reference()
        self.dt_s = scenario.control_dt_s
        self.max_steps = round(scenario.duration_s / self.dt_s)
        # The reference on the control grid, sampled once as the per-step loop samples it
        # (at k dt), so a lookup gives the same numbers a call of `sample` gives.
        samples = [self.reference.sample(k * self.dt_s) for k in range(self.max_steps + 1)]
        self.reference_pos_m = np.array([s.pos for s in samples], dtype=float).reshape(-1, 3)
        self.reference_vel_mps = np.array([s.vel for s in samples], dtype=float).reshape(-1, 3)
        self.reference_acc_mps2 = np.array([s.acc for s in samples], dtype=float).reshape(-1, 3)
        self._samples = [ReferenceSample(p, v, a) for p, v, a in
                         zip(self.reference_pos_m, self.reference_vel_mps, self.reference_acc_mps2, strict=True)]
        self._actions = np.zeros((n, 3))
        self.controllers = [PolicyController(scenario.model, self.dt_s, options, policy=self._action_of(i))
                            for i in range(n)]
        """Each slot's controller (its base flies there; the agent's action is its policy)."""
        self.estimators = [scenario.build_estimator() for _ in range(n)]
        """Each slot's estimator."""
        check_identification(options.observation, tuple(self.estimators[0].identifies), "env",
                             scenario.estimator_kind)
        # The default observation has no state and is elementwise in the estimate: one call
        # observes every slot; another (a preview, the integral, the identified model) is each
        # slot's controller's, advanced by its `act`.
        self._default_observation = options.observation == ObservationOptions()
        self._action_limit = self.controllers[0].action_limit
        self._action_scale = options.action_bound_mps2 if options.normalize_action else 1.0
        self._command_limit = options.command_limit_mps2
        base = self.controllers[0].base
        # PD is stateless and elementwise: one base computes every slot's command at once.
        self._pd_base = base if type(base) is PDController else None
        self._vectorized = (base is None or self._pd_base is not None) and self._default_observation
        nominal = scenario.build_plant()
        self.compiled = bool(compiled) and self.max_steps > 0 and compiled_loop.applies(nominal, self.estimators[0], ())
        """The slots fly the compiled closed loop (else each its per-step `ClosedLoop`)."""
        self._batch = (compiled_loop.LoopBatch(n, nominal.stepper.n_inner, nominal.stepper.state_size > STATE_SIZE,
                                               self.max_steps, self.dt_s, self.reference_pos_m)
                       if self.compiled else None)
        self._loops: list[ClosedLoop | None] = [None] * n
        self._estimates: list[Estimate | None] = [None] * n
        # Each slot's current estimate on the compiled path, (16,) rows laid out as
        # `LoopBatch.estimates`; `step_one` reads them through views made once, and keeps
        # the `Estimate` of its step (step, Estimate) for the next.
        self._estimate_rows = np.zeros((n, 16))
        self._row_views = [(r[0:3], r[3:6], r[6:9], r[9:12], r[12:14], r[14:16]) for r in self._estimate_rows]
        self._row_views_whole = list(self._estimate_rows)
        self._carry_estimates = ([self._batch.estimate_view(i) for i in range(n)] if self._batch is not None
                                 else [])
        self._next: list[tuple[int, Estimate] | None] = [None] * n
        self.steps = np.zeros(n, dtype=np.int64)
        """Control steps each slot has flown in its episode."""
        self.started = np.zeros(n, dtype=bool)
        """Each slot has an episode (`reset` was called)."""
        self.over = np.zeros(n, dtype=bool)
        """Each slot's episode has ended (diverged or flown to its duration)."""
        self.seeds = np.zeros(n, dtype=np.int64)
        """Each slot's episode seed."""
        self.observation_size = len(self.controllers[0].observation.bounds)
        """Entries of an observation."""
        self._observations = np.zeros((n, self.observation_size), dtype=np.float32)
        self._index = np.arange(n)
        self._nan_cov = np.full((n, 2, 2), np.nan)
        self._no_cov = self._nan_cov[0]

    def _action_of(self, slot: int) -> Any:
        def action(observation: np.ndarray) -> np.ndarray:
            return self._actions[slot]
        return action

    # -- episodes -----------------------------------------------------------------
    def reset(self, slot: int, np_random: np.random.Generator, seed: int | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode in `slot`.

        Parameters
        ----------
        slot : int
            The slot.
        np_random : numpy.random.Generator
            The environment's generator: the ``[randomize]`` draws, and the episode seed when
            `seed` is None.
        seed : int, optional
            The episode seed (as ``slungload run --seed``).

        Returns
        -------
        tuple
            The first observation (`observation_size`,) float32 and ``info`` (``seed``, ``plant``: the values drawn).
        """
        s = self.scenario
        episode_seed = int(seed) if seed is not None else int(np_random.integers(2**31))
        params = s.draw_plant(np_random)
        plant = s.replace(plant=params).build_plant()
        streams = episode_seeds(episode_seed)
        if self._batch is not None:
            self._batch.start(slot, plant, self.estimators[slot], self.controllers[slot], *streams)
            self._estimate_rows[slot] = self._carry_estimates[slot]
            estimate = self._view_estimate(slot, 0)
        else:
            loop = ClosedLoop(plant, self.estimators[slot], self.controllers[slot], self.reference,
                              duration_s=s.duration_s, seed=episode_seed, settle_s=s.settle_s)
            loop.reset()
            self._loops[slot] = loop
            estimate = self._estimates[slot] = loop.estimate()
        self.steps[slot] = 0
        self.started[slot], self.over[slot] = True, False
        self.seeds[slot] = episode_seed
        observation = self._observe(slot, estimate, 0)
        self._observations[slot] = observation
        drawn = {key: getattr(params, key) for key in sorted(s.randomize)}
        return observation.copy(), {"seed": episode_seed, "plant": drawn}

    def _view_estimate(self, slot: int, k: int) -> Estimate:
        """`slot`'s current `Estimate` at step `k`, its fields views of its estimate row
        (valid until the row changes; kept for the next `step_one`)."""
        estimate = Estimate(k * self.dt_s, *self._row_views[slot], self._no_cov)
        self._next[slot] = (k, estimate)
        return estimate

    def _estimate(self, rows: np.ndarray, k: Any) -> Estimate:
        """The `Estimate` of estimate rows (`LoopBatch.estimates`: (16,), or a batch (m, 16)) at step(s) `k`."""
        if rows.ndim == 1:
            return Estimate(k * self.dt_s, rows[0:3], rows[3:6], rows[6:9], rows[9:12], rows[12:14], rows[14:16],
                            self._no_cov)
        return Estimate(k * self.dt_s, rows[:, 0:3], rows[:, 3:6], rows[:, 6:9], rows[:, 9:12], rows[:, 12:14],
                        rows[:, 14:16], self._nan_cov[:len(rows)])

    def _observe(self, slots: Any, estimate: Estimate, k: Any) -> np.ndarray:
        """The observation of a slot's estimate at step `k` (or of a batch of slots at steps
        `k`) as float32: the default one in one call (`observation_vector`), another through
        each slot's controller's `PolicyObservation`, as the environment reads it."""
        if self._default_observation:
            return observation_vector(estimate, self._sample(k)).astype(np.float32)
        if isinstance(slots, int):
            vector = self.controllers[slots].observation.vector(k * self.dt_s, estimate, self.reference)
            return vector.astype(np.float32)
        times = np.asarray(estimate.t_s).tolist()
        rows = [self.controllers[i].observation.vector(times[j], _row_of(estimate, j), self.reference)
                for j, i in enumerate(slots)]
        return np.array(rows, dtype=np.float32).reshape(len(slots), self.observation_size)

    def _sample(self, k: Any) -> ReferenceSample:
        """The reference at step `k` (an int: made once per step; an array: a batch)."""
        if isinstance(k, int):
            return self._samples[k]
        return ReferenceSample(self.reference_pos_m[k], self.reference_vel_mps[k], self.reference_acc_mps2[k])

    def _reward_axes(self, estimate: Estimate, k: Any, action_mps2: np.ndarray) -> np.ndarray:
        w = self.reward_options
        ref = self._samples[k].pos if isinstance(k, int) else self.reference_pos_m[k]
        return tracking_reward(ref - estimate.load_position_m, estimate.swing_rad, action_mps2,
                               error_weight=w.error_weight, swing_weight=w.swing_weight,
                               action_weight=w.action_weight)

    def _commands(self, slots: list[int], estimate: Estimate, k: Any, actions: np.ndarray,
                  action_mps2: np.ndarray) -> np.ndarray:
        """Each slot's command (one slot: 1-d arrays), as its `PolicyController` computes it."""
        if self._vectorized:
            base = self._pd_base
            if base is None:
                return np.minimum(np.maximum(action_mps2, -self._command_limit), self._command_limit)
            command = base.command(self._sample(k), estimate)  # a new array: summed and bounded in place
            command += action_mps2
            return np.minimum(np.maximum(command, -self._command_limit, out=command), self._command_limit, out=command)
        self._actions[slots] = actions
        if actions.ndim == 1:  # a controller may keep what it is given: copies, not the row's views
            own = Estimate(float(estimate.t_s), estimate.quad_position_m.copy(), estimate.quad_velocity_mps.copy(),
                           estimate.load_position_m.copy(), estimate.load_velocity_mps.copy(),
                           estimate.swing_rad.copy(), estimate.swing_rate_radps.copy(), estimate.swing_cov.copy())
            return self.controllers[slots[0]].act(own.t_s, own, self.reference)
        commands = np.zeros((len(slots), 3))
        for j, i in enumerate(slots):
            single = _row_of(estimate, j)
            commands[j] = self.controllers[i].act(single.t_s, single, self.reference)
        return commands

    def _action_mps2(self, actions: np.ndarray) -> np.ndarray:
        # PolicyController's clip and scale; np.minimum/np.maximum are np.clip's arithmetic
        # without its dispatch (as in `Controller.bounded`).
        limit = self._action_limit
        return np.minimum(np.maximum(actions, -limit), limit) * self._action_scale

    def _checked(self, actions: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        a = np.asarray(actions, dtype=float)
        if a.shape != shape:
            raise ValueError(f"the actions must have shape {shape}, got {a.shape}")
        if not all(map(math.isfinite, a.ravel().tolist())):
            raise ValueError(f"the action is not finite: {a.tolist()}")
        return a

    # -- stepping -----------------------------------------------------------------
    def step(self, slots: np.ndarray | slice, actions: np.ndarray) -> StepResult:
        """Hold each slot's action for one control step.

        Parameters
        ----------
        slots : numpy.ndarray or slice
            The slots to step (distinct, each with an episode not over).
        actions : numpy.ndarray
            (m, 3) their actions, in the action space (clipped to it).

        Returns
        -------
        StepResult
            Per slot stepped.
        """
        index = self._index[slots]
        a = self._checked(actions, (len(index), 3))
        if not self.started[index].all() or self.over[index].any():
            raise RuntimeError("step called on a slot whose episode is not running; reset it first")
        action_mps2 = self._action_mps2(a)
        k = self.steps[index]
        if self._batch is not None:
            estimate = self._estimate(self._estimate_rows[index], k)
            started = time.perf_counter_ns()
            commands = self._commands(index.tolist(), estimate, k, a, action_mps2)
            command_ns = time.perf_counter_ns() - started
            terminated = self._batch.step(index, commands, command_ns)
            rows = self._batch.estimates(index)
            rows[terminated] = self._estimate_rows[index[terminated]]
            self._estimate_rows[index] = rows
            k = k + 1
            after = self._estimate(rows, k)
            observation = self._observe(index.tolist(), after, k)
            axes = self._reward_axes(after, k, action_mps2)
        else:
            terminated = np.zeros(len(index), dtype=bool)
            observation = np.zeros((len(index), self.observation_size), dtype=np.float32)
            axes = np.zeros((len(index), 3))
            for j, i in enumerate(index.tolist()):
                terminated[j], observation[j], axes[j] = self._step_loop(i, a[j], action_mps2[j])
            k = k + 1
        observation[terminated] = self._observations[index[terminated]]
        self._observations[index] = observation
        self.steps[index] = k
        truncated = ~terminated & (k >= self.max_steps)
        self.over[index] = terminated | truncated
        # Summed as `step_one` sums them, so a slot's reward is a single environment's to the bit.
        penalty = np.where(terminated, self.reward_options.divergence_penalty, 0.0)
        reward = axes[:, 0] + axes[:, 1] + axes[:, 2] - penalty
        return StepResult(observation, reward, axes, terminated, truncated)

    def step_one(self, slot: int, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, np.ndarray]:
        """`step` for one slot, with less NumPy per step (a batch of one; the same numbers).

        Parameters
        ----------
        slot : int
            A slot with an episode not over.
        action : numpy.ndarray
            (3,) in the action space (clipped to it).

        Returns
        -------
        tuple
            ``(observation, reward, terminated, truncated, reward_axes)`` as `StepResult`'s rows.
        """
        a = np.asarray(action)
        if a.shape != (3,):
            raise ValueError(f"the action must have shape (3,), got {a.shape}")
        values = a.tolist()
        if not all(map(math.isfinite, values)):
            raise ValueError(f"the action is not finite: {values}")
        if not self.started[slot] or self.over[slot]:
            raise RuntimeError("step called on a slot whose episode is not running; reset it first")
        # `_action_mps2` on Python floats (min and max of finite floats are np.minimum's and
        # np.maximum's, the product the same IEEE product): a third of the NumPy calls.
        limit, scale = self._action_limit, self._action_scale
        action_mps2 = np.array([min(max(v, -limit), limit) * scale for v in values])
        k = int(self.steps[slot])
        if self._batch is not None:
            kept = self._next[slot]
            estimate = kept[1] if kept is not None and kept[0] == k else self._view_estimate(slot, k)
            started = time.perf_counter_ns()
            command = self._commands([slot], estimate, k, a, action_mps2)
            terminated = self._batch.step_one(slot, command, time.perf_counter_ns() - started)
            if not terminated:
                # The row changes under the step's estimate, which nothing holds any more.
                np.copyto(self._row_views_whole[slot], self._carry_estimates[slot])
                estimate = self._view_estimate(slot, k + 1)
            observation = self._observations[slot] if terminated else self._observe(slot, estimate, k + 1)
            axes = self._reward_axes(estimate, k + 1, action_mps2)
        else:
            terminated, observation, axes = self._step_loop(slot, a, action_mps2)
            if terminated:
                observation = self._observations[slot]
        self._observations[slot] = observation
        self.steps[slot] = k + 1
        truncated = not terminated and k + 1 >= self.max_steps
        self.over[slot] = terminated or truncated
        x, y, z = axes.tolist()
        reward = x + y + z - (self.reward_options.divergence_penalty if terminated else 0.0)
        return (observation.copy() if terminated else observation), reward, terminated, truncated, axes

    def _step_loop(self, slot: int, action: np.ndarray, action_mps2: np.ndarray) -> tuple[bool, np.ndarray, np.ndarray]:
        """One step of `slot`'s per-step `ClosedLoop`: (terminated, observation, reward axes)."""
        loop, estimate = self._loops[slot], self._estimates[slot]
        assert loop is not None and estimate is not None
        self._actions[slot] = action
        loop.advance(estimate)
        k = loop.steps
        terminated = bool(loop.plant.diverged)
        observation = np.zeros(self.observation_size, dtype=np.float32)
        if not terminated:
            estimate = self._estimates[slot] = loop.estimate()
            observation = self._observe(slot, estimate, k)
        return terminated, observation, self._reward_axes(estimate, k, action_mps2)

    # -- what a slot has flown ----------------------------------------------------
    def row(self, slot: int) -> dict[str, float]:
        """The trace row of the last step `slot` flew (`slungload.closed_loop.TRACE_COLUMNS`).

        Parameters
        ----------
        slot : int
            A slot that has flown a step.

        Returns
        -------
        dict
            Column name to value (SI, rad): the state at the step's start, the command held over it.
        """
        if self._batch is not None:
            return dict(zip(TRACE_COLUMNS, self._batch.last_row(slot), strict=True))
        loop = self._loops[slot]
        assert loop is not None
        return loop.last_row()

    def estimate(self, slot: int) -> Estimate:
        """The estimate `slot`'s latest observation was made from (float64; after a divergence,
        the last one before it).

        Parameters
        ----------
        slot : int
            A slot with an episode.

        Returns
        -------
        Estimate
            The estimator's output (the compiled path's swing covariance is NaN).
        """
        if self._batch is not None:
            return self._estimate(self._estimate_rows[slot].copy(), int(self.steps[slot]))
        estimate = self._estimates[slot]
        assert estimate is not None
        return estimate

    def trace(self, slot: int) -> dict[str, np.ndarray]:
        """The trace of the steps `slot` has flown in its episode.

        Parameters
        ----------
        slot : int
            A slot with an episode.

        Returns
        -------
        dict
            Each trace column as an array of one entry per step.
        """
        if self._batch is not None:
            return self._batch_trace(slot)[0]
        loop = self._loops[slot]
        assert loop is not None
        return loop.result().trace

    def _batch_trace(self, slot: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """The compiled loop's trace of `slot` by column, and each step's command time (ns)."""
        assert self._batch is not None
        data, step_ns = self._batch.trace(slot)
        return {name: data[:, i].copy() for i, name in enumerate(TRACE_COLUMNS)}, step_ns

    def metrics(self, slot: int) -> dict[str, Any]:
        """The ``metrics.json`` of `slot`'s episode so far (`slungload.closed_loop.loop_metrics`).

        Parameters
        ----------
        slot : int
            A slot that has flown a step.

        Returns
        -------
        dict
            What ``slungload run`` writes for the episode.
        """
        if self._batch is not None:
            trace, step_ns = self._batch_trace(slot)
            return loop_metrics(trace, step_ns / 1e3, self._batch.plant(slot), self.estimators[slot],
                                self.controllers[slot], settle_s=self.scenario.settle_s, seed=int(self.seeds[slot]))
        loop = self._loops[slot]
        assert loop is not None
        return loop.result().metrics

    def plant(self, slot: int) -> Plant:
        """`slot`'s plant, up to date (the compiled loop brings it, and the slot's estimator, up
        to date first: `slungload.compiled_loop.LoopBatch.plant`).

        Parameters
        ----------
        slot : int
            A slot with an episode.

        Returns
        -------
        Plant
            The true vehicle and load of the slot's episode.
        """
        if self._batch is not None:
            return self._batch.plant(slot)
        loop = self._loops[slot]
        assert loop is not None
        return loop.plant

    def true_positions(self, slot: int) -> tuple[np.ndarray, np.ndarray]:
        """The vehicle's and the load's true positions (m) in `slot` now.

        Parameters
        ----------
        slot : int
            A slot with an episode.

        Returns
        -------
        tuple of numpy.ndarray
            Vehicle position (3,) m and load position (3,) m.
        """
        if self._batch is not None:
            truth = self._batch.true_readings(slot)
            return truth[0:3], truth[6:9]
        plant = self.plant(slot)
        return plant.quad_position_m, plant.load_position_m


def _row_of(estimate: Estimate, j: int) -> Estimate:
    """Row `j` of a batched `Estimate` (fields (m, ...)), as an `Estimate` of its own."""
    return Estimate(float(np.asarray(estimate.t_s)[j]), estimate.quad_position_m[j], estimate.quad_velocity_mps[j],
                    estimate.load_position_m[j], estimate.load_velocity_mps[j], estimate.swing_rad[j],
                    estimate.swing_rate_radps[j], estimate.swing_cov[j])
