"""The generic online LSPI agent: LSTD-Q statistics, the guarded solve, LQR convergence,
bounds, freezing and files."""

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slungload.controllers.lspi import ChebyshevBasis, LSPIAgent, LSPIConfig, guarded_solve

DT = 0.1
A = np.array([[1.0, DT], [0.0, 1.0]])
B = np.array([0.5 * DT * DT, DT])
Q = np.diag([1.0, 0.1])
R = 1.0
GAMMA = 0.95


def _double_integrator_agent(config):
    basis = ChebyshevBasis([[-3.0, -3.0]], [[3.0, 3.0]], [-5.0], [5.0], state_order=2, action_order=2)
    return LSPIAgent(basis, config)


def _one_step_episode(agent, rng):
    """Independent transitions: a random start, one (exploratory) action, the next state."""
    agent.reset(rng)
    x = rng.uniform(-1.0, 1.0, 2)
    u = agent.step(x[None], None)[0]
    reward = -(x @ Q @ x + R * u * u)
    agent.step((A @ x + B * u)[None], np.array([reward]))
    return x, u, reward


def test_lstdq_statistics_on_a_fixed_batch_equal_the_direct_least_squares_fixed_point():
    rng = np.random.default_rng(0)
    config = LSPIConfig(gamma=0.9, beta_gamma=1e-9, solve_every=10_000)
    agent = _double_integrator_agent(config)
    agent.solves = 1  # a fixed, non-trivial policy to evaluate
    agent.theta = rng.normal(size=agent.theta.shape)
    phis, nexts, rewards = [], [], []
    for _ in range(300):
        x, u = rng.uniform(-1, 1, 2), rng.uniform(-5, 5)
        x_next = A @ x + B * u
        phi = agent.basis.features(x[None], np.array([u]))
        phi_next = agent.basis.features(x_next[None], agent.greedy(x_next[None]))
        r = np.array([-(x @ Q @ x + R * u * u)])
        agent.update(phi, phi_next, r)
        phis.append(phi[0]), nexts.append(phi_next[0]), rewards.append(r[0])
    agent.solve()
    Phi, Phi_next, r = np.array(phis), np.array(nexts), np.array(rewards)
    # LSTD-Q's theta is the least-squares fit of Phi theta to its own Bellman targets.
    targets = r + 0.9 * Phi_next @ agent.theta[0]
    fitted = np.linalg.lstsq(Phi, targets, rcond=None)[0]
    np.testing.assert_allclose(Phi @ agent.theta[0], Phi @ fitted, rtol=1e-6, atol=1e-6)
    direct = np.linalg.solve(1e-9 * np.eye(Phi.shape[1]) + Phi.T @ (Phi - 0.9 * Phi_next), Phi.T @ r)
    np.testing.assert_allclose(agent.theta[0], direct, rtol=1e-6, atol=1e-6)


def test_learned_greedy_policy_converges_to_the_discounted_dlqr_gain_within_5_percent():
    # Discounted LQR equals dlqr on (sqrt(gamma) A, sqrt(gamma) B). Old-policy samples fade
    # (forgetting 0.99) and each policy is evaluated on 50 transitions before improvement.
    gain, _, _ = control.dlqr(np.sqrt(GAMMA) * A, np.sqrt(GAMMA) * B[:, None], Q, np.array([[R]]))
    agent = _double_integrator_agent(LSPIConfig(gamma=GAMMA, eps0=1.0, eps_decay=0.0, beta_gamma=1e-6,
                                                solve_every=50, forgetting=0.99))
    rng = np.random.default_rng(0)
    while agent.transitions < 2500:
        _one_step_episode(agent, rng)
    states = rng.uniform(-0.5, 0.5, (60, 2))
    actions = np.array([agent.greedy(s[None])[0] for s in states])
    learned = -np.linalg.lstsq(states, actions, rcond=None)[0]
    np.testing.assert_allclose(learned, gain[0], rtol=0.05)
    assert agent.stats()["lspi_kept_theta"] == 0


def test_guarded_solve_falls_back_to_tikhonov_on_a_singular_matrix_and_stays_finite():
    singular = np.ones((4, 4))
    theta, regularised = guarded_solve(singular, np.arange(4.0), rcond_min=1e-12, tikhonov=1e-6)
    assert regularised and np.all(np.isfinite(theta))
    good, regularised = guarded_solve(np.eye(4) * 2.0, np.arange(4.0), 1e-12, 1e-6)
    assert not regularised and np.allclose(good, np.arange(4.0) / 2.0)


def test_agent_keeps_its_previous_theta_when_a_solve_is_not_finite():
    agent = _double_integrator_agent(LSPIConfig())
    agent.theta[:] = 1.0
    agent.G[:] = np.nan
    agent.solve()
    assert np.all(agent.theta == 1.0) and agent.stats()["lspi_kept_theta"] == 1


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.floats(-100, 100), st.floats(0.01, 10), st.integers(1, 5))
def test_actions_always_lie_within_the_action_bounds(seed, lo, width, order):
    rng = np.random.default_rng(seed)
    basis = ChebyshevBasis([[-1.0, -2.0]] * 3, [[1.0, 2.0]] * 3, [lo] * 3, [lo + width] * 3, 2, order)
    agent = LSPIAgent(basis, LSPIConfig(eps0=0.5, solve_every=3))
    agent.reset(rng)
    agent.theta = rng.normal(scale=10.0, size=agent.theta.shape)
    reward = None
    for _ in range(12):
        u = agent.step(rng.normal(scale=3.0, size=(3, 2)), reward)
        assert np.all(u >= lo) and np.all(u <= lo + width)
        reward = -rng.random(3) * 5.0


def test_frozen_agent_changes_nothing_and_never_explores():
    agent = _double_integrator_agent(LSPIConfig(eps0=1.0))
    rng = np.random.default_rng(1)
    for _ in range(30):
        _one_step_episode(agent, rng)
    agent.learning = False
    theta, G, n = agent.theta.copy(), agent.G.copy(), agent.transitions
    x = np.array([[0.3, -0.2]])
    first = agent.step(x, np.array([-1.0]))
    for _ in range(5):
        assert agent.step(x, np.array([-1.0])) == first
    assert np.array_equal(theta, agent.theta) and np.array_equal(G, agent.G) and agent.transitions == n


def test_saved_and_loaded_agent_replays_identical_actions(tmp_path):
    agent = _double_integrator_agent(LSPIConfig(eps0=1.0, solve_every=5))
    rng = np.random.default_rng(2)
    for _ in range(60):
        _one_step_episode(agent, rng)
    path = agent.save(tmp_path / "agent.npz")
    replay = LSPIAgent.from_file(path)
    agent.learning = False
    states = np.random.default_rng(3).uniform(-2, 2, (50, 2))
    assert all(agent.step(s[None], None)[0] == replay.step(s[None], None)[0] for s in states)
    assert replay.config == agent.config


def test_loading_a_file_with_another_basis_is_refused(tmp_path):
    path = _double_integrator_agent(LSPIConfig()).save(tmp_path / "agent.npz")
    other = LSPIAgent(ChebyshevBasis([[-3.0, -3.0]], [[3.0, 3.0]], [-5.0], [5.0], 3, 2))
    with pytest.raises(ValueError, match="does not match"):
        other.load(path)
    (tmp_path / "junk.npz").write_bytes(b"not an agent")
    with pytest.raises(ValueError, match="not a saved LSPI agent"):
        other.load(tmp_path / "junk.npz")


def test_sx_kernel_and_numpy_paths_take_the_same_actions_and_learn_the_same_theta():
    # Three stacked agents, the third with an inactive variable (as the tracker's z agent).
    basis = ChebyshevBasis(-np.ones((3, 2)), np.ones((3, 2)), -np.ones(3), np.ones(3), 2, 2,
                           active=[[True, True], [True, True], [True, False]])
    agents = [LSPIAgent(basis, LSPIConfig(eps0=0.5, eps_decay=0.01, fast_path=fast)) for fast in (True, False)]
    assert agents[0]._kernel is not None and agents[1]._kernel is None
    states = np.random.default_rng(4).normal(scale=0.5, size=(200, 3, 2))
    for agent in agents:
        agent.reset(np.random.default_rng(9))
    reward = None
    for x in states:
        u_fast, u_numpy = (agent.step(x, reward) for agent in agents)
        np.testing.assert_allclose(u_fast, u_numpy, rtol=1e-9, atol=1e-12)
        reward = -(x[:, 0] ** 2 + 0.1 * u_fast ** 2)
    np.testing.assert_allclose(agents[0].theta, agents[1].theta, rtol=1e-6, atol=1e-9)
    assert agents[0].solves == agents[1].solves > 20
