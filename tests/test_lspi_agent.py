"""The generic online LSPI agent: LSTD-Q statistics, the guarded solve, LQR convergence,
bounds, freezing and files."""

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slungload.controllers.lspi import (
    ChebyshevBasis,
    LSPIAgent,
    LSPIAgentOptions,
    QuadraticBasis,
    discount_from_horizon,
    guarded_solve,
)
from slungload.controllers.lspi.greedy import exact_maximum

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
    config = LSPIAgentOptions(gamma=0.9, beta_gamma=1e-9, solve_every=10_000)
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
    agent = _double_integrator_agent(LSPIAgentOptions(gamma=GAMMA, eps0=1.0, eps_decay=0.0, beta_gamma=1e-6,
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
    agent = _double_integrator_agent(LSPIAgentOptions())
    agent.theta[:] = 1.0
    agent.G[:] = np.nan
    agent.solve()
    assert np.all(agent.theta == 1.0) and agent.stats()["lspi_kept_theta"] == 1


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.floats(-100, 100), st.floats(0.01, 10), st.integers(1, 5))
def test_actions_always_lie_within_the_action_bounds(seed, lo, width, order):
    rng = np.random.default_rng(seed)
    basis = ChebyshevBasis([[-1.0, -2.0]] * 3, [[1.0, 2.0]] * 3, [lo] * 3, [lo + width] * 3, 2, order)
    agent = LSPIAgent(basis, LSPIAgentOptions(eps0=0.5, solve_every=3))
    agent.reset(rng)
    agent.theta = rng.normal(scale=10.0, size=agent.theta.shape)
    reward = None
    for _ in range(12):
        u = agent.step(rng.normal(scale=3.0, size=(3, 2)), reward)
        assert np.all(u >= lo) and np.all(u <= lo + width)
        reward = -rng.random(3) * 5.0


def test_frozen_agent_changes_nothing_and_never_explores():
    agent = _double_integrator_agent(LSPIAgentOptions(eps0=1.0))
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
    agent = _double_integrator_agent(LSPIAgentOptions(eps0=1.0, solve_every=5))
    rng = np.random.default_rng(2)
    for _ in range(60):
        _one_step_episode(agent, rng)
    path = agent.save(tmp_path / "agent.npz")
    replay = LSPIAgent.from_file(path)
    agent.learning = False
    states = np.random.default_rng(3).uniform(-2, 2, (50, 2))
    assert all(agent.step(s[None], None)[0] == replay.step(s[None], None)[0] for s in states)
    assert replay.options == agent.options


def test_loading_a_file_with_another_basis_is_refused(tmp_path):
    path = _double_integrator_agent(LSPIAgentOptions()).save(tmp_path / "agent.npz")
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
    agents = [LSPIAgent(basis, LSPIAgentOptions(eps0=0.5, eps_decay=0.01, fast_path=fast)) for fast in (True, False)]
    assert agents[0].kernel is not None and agents[1].kernel is None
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


def _fitted_gain(agent, rng):
    states = rng.uniform(-0.5, 0.5, (60, 2))
    actions = np.array([agent.greedy(s[None])[0] for s in states])
    return -np.linalg.lstsq(states, actions, rcond=None)[0]


def test_learned_greedy_policy_converges_to_the_dlqr_gain_with_time_based_options_and_a_sample_window():
    # The same check with the paper's K_theta = 7 and no forgetting: the discount given as a
    # horizon in seconds (converted with DT), and LSTD-Q over the last 200 transitions
    # re-evaluated with the current policy at every improvement.
    gain, _, _ = control.dlqr(np.sqrt(GAMMA) * A, np.sqrt(GAMMA) * B[:, None], Q, np.array([[R]]))
    horizon_s = -DT / np.log(GAMMA)
    config = LSPIAgentOptions(gamma=discount_from_horizon(horizon_s, DT), eps0=1.0, eps_decay=0.0, beta_gamma=1e-6,
                        window=200)
    assert config.solve_every == 7 and config.forgetting == 1.0
    agent = _double_integrator_agent(config)
    rng = np.random.default_rng(0)
    while agent.transitions < 2500:
        _one_step_episode(agent, rng)
    np.testing.assert_allclose(_fitted_gain(agent, rng), gain[0], rtol=0.05)


def test_quadratic_q_basis_converges_to_the_dlqr_gain_when_the_action_bound_is_inactive():
    # Bradtke, Ydstie and Barto (ACC 1994): Q of a linear policy is quadratic in (x, u),
    # exactly representable; with actions up to 20 the greedy policy is never clipped.
    gain, _, _ = control.dlqr(np.sqrt(GAMMA) * A, np.sqrt(GAMMA) * B[:, None], Q, np.array([[R]]))
    basis = QuadraticBasis([[-3.0, -3.0]], [[3.0, 3.0]], [-20.0], [20.0])
    assert basis.n == 10
    agent = LSPIAgent(basis, LSPIAgentOptions(gamma=GAMMA, eps0=1.0, eps_decay=0.0, beta_gamma=1e-6, window=300))
    rng = np.random.default_rng(0)
    while agent.transitions < 600:
        _one_step_episode(agent, rng)
    np.testing.assert_allclose(_fitted_gain(agent, rng), gain[0], rtol=1e-3)


def test_window_statistics_are_lstdq_of_the_last_w_transitions_with_the_current_policy_at_the_next_states():
    rng = np.random.default_rng(5)
    window = 40
    agent = _double_integrator_agent(LSPIAgentOptions(gamma=0.9, beta_gamma=1e-9, solve_every=10_000, window=window,
                                                eps0=1.0, eps_decay=0.0))
    agent.solves = 1  # a fixed, non-trivial policy to evaluate
    agent.theta = rng.normal(size=agent.theta.shape)
    phis, next_states, rewards = [], [], []
    for _ in range(100):
        x = rng.uniform(-1, 1, 2)
        agent.reset(rng)
        u = agent.step(x[None], None)
        x_next = A @ x + B * u[0]
        r = -(x @ Q @ x + R * u[0] ** 2)
        agent.step(x_next[None], np.array([r]))
        phis.append(agent.basis.features(x[None], u)[0]), next_states.append(x_next), rewards.append(r)
    policy = agent.theta.copy()
    agent.solve()
    Phi, r = np.array(phis[-window:]), np.array(rewards[-window:])
    Phi_next = []
    for s in next_states[-window:]:
        u_bar = exact_maximum(agent.basis.coefficients(policy, agent.basis.state_features(s[None])))
        Phi_next.append(agent.basis.features(s[None], agent.basis.unscale_action(u_bar))[0])
    Phi_next = np.array(Phi_next)
    direct = np.linalg.solve(1e-9 * np.eye(Phi.shape[1]) + Phi.T @ (Phi - 0.9 * Phi_next), Phi.T @ r)
    np.testing.assert_allclose(agent.theta[0], direct, rtol=1e-6, atol=1e-6)


def test_next_update_after_load_equals_from_file_on_a_file_with_another_gamma(tmp_path):
    saved = _double_integrator_agent(LSPIAgentOptions(gamma=0.5, eps0=1.0, solve_every=5))
    rng = np.random.default_rng(6)
    for _ in range(40):
        _one_step_episode(saved, rng)
    path = saved.save(tmp_path / "gamma_0.5.npz")
    loaded = _double_integrator_agent(LSPIAgentOptions(gamma=0.9, eps0=1.0, solve_every=5))
    loaded.load(path)
    fresh = LSPIAgent.from_file(path, learning=True)
    for agent in (loaded, fresh):
        agent_rng = np.random.default_rng(7)
        for _ in range(10):
            _one_step_episode(agent, agent_rng)
    assert loaded.options.gamma == 0.5 and loaded.solves > saved.solves
    np.testing.assert_array_equal(loaded.theta, fresh.theta)
    np.testing.assert_array_equal(loaded.G, fresh.G)


def test_saved_and_loaded_window_agent_continues_identically(tmp_path):
    agent = _double_integrator_agent(LSPIAgentOptions(eps0=1.0, eps_decay=0.0, window=30, solve_every=5))
    rng = np.random.default_rng(8)
    for _ in range(50):
        _one_step_episode(agent, rng)
    fresh = LSPIAgent.from_file(agent.save(tmp_path / "window.npz"), learning=True)
    for a in (agent, fresh):
        a_rng = np.random.default_rng(9)
        for _ in range(20):
            _one_step_episode(a, a_rng)
    np.testing.assert_array_equal(agent.theta, fresh.theta)


def test_ou_exploration_is_temporally_correlated_bounded_and_keeps_its_floor():
    basis = ChebyshevBasis([[-1.0, -1.0]], [[1.0, 1.0]], [-1.0], [1.0], 2, 2)
    agent = LSPIAgent(basis, LSPIAgentOptions(exploration="ou", ou_correlation=0.9, ou_std=0.3, eps0=1.0, eps_decay=0.1,
                                        eps_min=0.5, solve_every=10**9))
    agent.reset(np.random.default_rng(10))
    x = np.zeros((1, 2))
    taken = np.array([agent.step(x, np.array([0.0]))[0] for _ in range(4000)])  # greedy is 0 (h_0)
    assert np.all(np.abs(taken) <= 1.0)
    late = taken[200:]  # eps has decayed to its floor 0.5: the perturbation is 0.5 n_k
    assert agent.epsilon == 0.5
    assert np.corrcoef(late[:-1], late[1:])[0, 1] == pytest.approx(0.9, abs=0.03)
    assert np.std(late) == pytest.approx(0.5 * 0.3, rel=0.15)


def test_no_agent_explores_where_it_may_not():
    basis = ChebyshevBasis([[-1.0, -1.0]] * 3, [[1.0, 1.0]] * 3, [-1.0] * 3, [1.0] * 3, 2, 2)
    for exploration in ("uniform", "ou"):
        for fast in (True, False):
            agent = LSPIAgent(basis, LSPIAgentOptions(eps0=1.0, eps_decay=0.0, exploration=exploration, fast_path=fast,
                                                solve_every=10**9))
            agent.reset(np.random.default_rng(11))
            us = np.array([agent.step(np.zeros((3, 2)), np.zeros(3), np.array([True, False, True]))
                           for _ in range(50)])
            assert np.all(us[:, 1] == 0.0) and np.all(us[:, 0] != 0.0)


def test_pooled_agents_share_one_theta_solved_from_their_summed_statistics():
    basis = ChebyshevBasis(-np.ones((3, 2)), np.ones((3, 2)), -np.ones(3), np.ones(3), 2, 2)
    agent = LSPIAgent(basis, LSPIAgentOptions(eps0=1.0, eps_decay=0.0, solve_every=10**9, pool=(0, 1)))
    agent.reset(np.random.default_rng(12))
    states = np.random.default_rng(13).normal(scale=0.5, size=(80, 3, 2))
    reward = None
    for x in states:
        u = agent.step(x, reward)
        reward = -(x[:, 0] ** 2 + 0.1 * u ** 2)
    agent.solve()
    pooled, _ = guarded_solve(agent.G[0] + agent.G[1], agent.z[0] + agent.z[1], 1e-12, 1e-6)
    alone, _ = guarded_solve(agent.G[2], agent.z[2], 1e-12, 1e-6)
    np.testing.assert_allclose(agent.theta[0], pooled, rtol=1e-9, atol=1e-12)
    assert np.array_equal(agent.theta[0], agent.theta[1])
    np.testing.assert_allclose(agent.theta[2], alone, rtol=1e-9, atol=1e-12)


def test_pooling_agents_with_different_scaling_is_refused():
    basis = ChebyshevBasis([[-1.0, -1.0], [-2.0, -1.0]], [[1.0, 1.0], [2.0, 1.0]], [-1.0, -1.0], [1.0, 1.0], 2, 2)
    with pytest.raises(ValueError, match=r"pooled agents \[0, 1\] must share the basis scaling \(state_lo differs\)"):
        LSPIAgent(basis, LSPIAgentOptions(pool=(0, 1)))


def test_during_warmup_the_agent_acts_on_h0_while_it_improves_then_greedily():
    agent = _double_integrator_agent(LSPIAgentOptions(eps0=0.0, solve_every=5, warmup=20))
    assert agent.kernel is None
    agent.reset(np.random.default_rng(14))
    states = np.random.default_rng(15).uniform(-1.0, 1.0, (40, 1, 2))
    reward = None
    for x in states:
        u = agent.step(x, reward)
        reward = np.array([-(x[0] @ Q @ x[0])])
        if agent.transitions < 20:
            assert u[0] == 0.0
        else:
            assert agent.solves >= 4 and u[0] == agent.greedy(x)[0]
    assert agent.solves == 39 // 5


def test_exploration_decays_from_the_end_of_the_warmup():
    agent = _double_integrator_agent(LSPIAgentOptions(eps0=1.0, eps_decay=0.1, warmup=30))
    agent.transitions = 30
    assert agent.epsilon == 1.0
    agent.transitions = 40
    assert agent.epsilon == pytest.approx(np.exp(-1.0))
