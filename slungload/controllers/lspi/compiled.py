"""The LSPI tracker's whole control step as one CasADi Function compiled to C.

One call does, for all B agents of `LSPITracker`: the PD command, the agents' inputs
and rewards (the tracker's SX Function), the Chebyshev features and the exact greedy
action with the current theta (`kernel.build_step_function`), the statistics update
``G <- rho G + (1 - rho) beta I + phi_k (phi_k - gamma phi_next)^T``,
``z <- rho z + phi_k r`` (`agent` module docstring), and, when the K_theta-th
transition since the last improvement arrives, the guarded solve of every solve
group followed by the greedy action with the new theta and the features of the action
taken. The solve is a Switch branch: the other K_theta - 1 steps do not pay for it.

The solve (`_SOLVE_BODY`, C inside the generated file): LU with partial pivoting,
the 1-norm, Hager's estimate of ``||G^-1||_1`` (Hager, "Condition estimates", SIAM J.
Sci. Stat. Comput. 5, 1984; the estimator LAPACK's gecon refines) and the triangular
solves. It accepts theta when the estimated reciprocal condition number is at least
``_RCOND_MARGIN`` times ``rcond_min`` and theta is finite. Otherwise it reports the
group, and the caller runs the reference `guarded_solve` on it (which then decides
between LU, the regularised equations and keeping theta, exactly as the NumPy path
does) and evaluates the step again for the action. Both estimates bound
``||G^-1||_1`` from below, so the margin keeps every matrix the reference would not
solve by LU out of the compiled solve.

The Function is generated to C and compiled once per configuration (cached with the
simulator's compiled step, `slungload.plant.integrator.cache_dir`). Without a C compiler
(or with ``SLUNGLOAD_COMPILE=0``) `compiled_step_function` returns None and the tracker
takes its interpreted path.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from slungload.plant.integrator import cache_dir

__all__ = ["CompiledBuffers", "compiled_step_function", "compiler_available", "solve_groups_layout"]

_RCOND_MARGIN = 1e3

# Row-major A (n x n), rhs b (n) -> x (n), status (0: x is the LU solution; 1: the caller
# must solve). Hager's estimator: at most five pairs of solves with A and A^T.
_SOLVE_BODY = r"""
  const int q_n = @N@;
  double q_lu[@N@ * @N@], q_y[@N@], q_w[@N@], q_xv[@N@];
  int q_piv[@N@];
  int q_i, q_j, q_k, q_it, q_jmax;
  double q_anorm = 0.0, q_est = 0.0, q_rcond, q_s, q_big, q_v;
  for (q_i = 0; q_i < q_n * q_n; ++q_i) q_lu[q_i] = A[q_i];
  for (q_j = 0; q_j < q_n; ++q_j) {
    q_s = 0.0;
    for (q_i = 0; q_i < q_n; ++q_i) q_s += fabs(A[q_i * q_n + q_j]);
    if (!(q_s <= q_anorm)) q_anorm = q_s;
  }
  status[0] = 1.0;
  for (q_i = 0; q_i < q_n; ++q_i) x[q_i] = 0.0;
  if (!isfinite(q_anorm)) goto q_done;
  for (q_k = 0; q_k < q_n; ++q_k) {
    q_jmax = q_k; q_big = fabs(q_lu[q_k * q_n + q_k]);
    for (q_i = q_k + 1; q_i < q_n; ++q_i) { q_v = fabs(q_lu[q_i * q_n + q_k]); if (q_v > q_big) { q_big = q_v; q_jmax = q_i; } }
    q_piv[q_k] = q_jmax;
    if (q_big == 0.0) goto q_done;
    if (q_jmax != q_k) for (q_j = 0; q_j < q_n; ++q_j) { q_v = q_lu[q_k * q_n + q_j]; q_lu[q_k * q_n + q_j] = q_lu[q_jmax * q_n + q_j]; q_lu[q_jmax * q_n + q_j] = q_v; }
    for (q_i = q_k + 1; q_i < q_n; ++q_i) {
      double q_l = q_lu[q_i * q_n + q_k] / q_lu[q_k * q_n + q_k];
      q_lu[q_i * q_n + q_k] = q_l;
      for (q_j = q_k + 1; q_j < q_n; ++q_j) q_lu[q_i * q_n + q_j] -= q_l * q_lu[q_k * q_n + q_j];
    }
  }
#define LSPI_SOLVE(r) \
  for (q_k = 0; q_k < q_n; ++q_k) if (q_piv[q_k] != q_k) { q_v = r[q_k]; r[q_k] = r[q_piv[q_k]]; r[q_piv[q_k]] = q_v; } \
  for (q_i = 1; q_i < q_n; ++q_i) { q_s = r[q_i]; for (q_j = 0; q_j < q_i; ++q_j) q_s -= q_lu[q_i * q_n + q_j] * r[q_j]; r[q_i] = q_s; } \
  for (q_i = q_n - 1; q_i >= 0; --q_i) { q_s = r[q_i]; for (q_j = q_i + 1; q_j < q_n; ++q_j) q_s -= q_lu[q_i * q_n + q_j] * r[q_j]; r[q_i] = q_s / q_lu[q_i * q_n + q_i]; }
#define LSPI_SOLVE_T(r) \
  for (q_i = 0; q_i < q_n; ++q_i) { q_s = r[q_i]; for (q_j = 0; q_j < q_i; ++q_j) q_s -= q_lu[q_j * q_n + q_i] * r[q_j]; r[q_i] = q_s / q_lu[q_i * q_n + q_i]; } \
  for (q_i = q_n - 2; q_i >= 0; --q_i) { q_s = r[q_i]; for (q_j = q_i + 1; q_j < q_n; ++q_j) q_s -= q_lu[q_j * q_n + q_i] * r[q_j]; r[q_i] = q_s; } \
  for (q_k = q_n - 1; q_k >= 0; --q_k) if (q_piv[q_k] != q_k) { q_v = r[q_k]; r[q_k] = r[q_piv[q_k]]; r[q_piv[q_k]] = q_v; }
  for (q_i = 0; q_i < q_n; ++q_i) q_xv[q_i] = 1.0 / q_n;
  for (q_it = 0; q_it < 5; ++q_it) {
    for (q_i = 0; q_i < q_n; ++q_i) q_y[q_i] = q_xv[q_i];
    LSPI_SOLVE(q_y)
    q_s = 0.0;
    for (q_i = 0; q_i < q_n; ++q_i) { q_s += fabs(q_y[q_i]); q_w[q_i] = q_y[q_i] >= 0.0 ? 1.0 : -1.0; }
    if (!(q_s <= q_est)) q_est = q_s;
    LSPI_SOLVE_T(q_w)
    q_jmax = 0; q_big = fabs(q_w[0]); q_s = 0.0;
    for (q_i = 0; q_i < q_n; ++q_i) { q_s += q_w[q_i] * q_xv[q_i]; if (fabs(q_w[q_i]) > q_big) { q_big = fabs(q_w[q_i]); q_jmax = q_i; } }
    if (q_it > 0 && q_big <= q_s) break;
    for (q_i = 0; q_i < q_n; ++q_i) q_xv[q_i] = 0.0;
    q_xv[q_jmax] = 1.0;
  }
  q_rcond = 1.0 / (q_anorm * q_est);
  if (!(q_rcond >= @RCOND@)) goto q_done;
  for (q_i = 0; q_i < q_n; ++q_i) q_y[q_i] = b[q_i];
  LSPI_SOLVE(q_y)
#undef LSPI_SOLVE
#undef LSPI_SOLVE_T
  for (q_i = 0; q_i < q_n; ++q_i) if (!isfinite(q_y[q_i])) goto q_done;
  for (q_i = 0; q_i < q_n; ++q_i) x[q_i] = q_y[q_i];
  status[0] = 0.0;
q_done:;
"""


# learn = 0 copies; otherwise the statistics update of `LSPIAgent._accumulate`.
_UPDATE_BODY = r"""
  int q_a, q_i, q_j, q_o;
  double q_g;
  if (learn[0] == 0.0) {
    for (q_i = 0; q_i < @B@ * @N@ * @N@; ++q_i) G_next[q_i] = G[q_i];
    for (q_i = 0; q_i < @B@ * @N@; ++q_i) z_next[q_i] = z[q_i];
  } else {
    for (q_a = 0; q_a < @B@; ++q_a) {
      const double *q_phi = phi + q_a * @N@, *q_diff = diff + q_a * @N@;
      for (q_i = 0; q_i < @N@; ++q_i) {
        q_o = (q_a * @N@ + q_i) * @N@;
        for (q_j = 0; q_j < @N@; ++q_j) {
          q_g = G[q_o + q_j];
#if @FORGET@
          q_g *= @RHO@;
          if (q_i == q_j) q_g += @BETA@;
#endif
          G_next[q_o + q_j] = q_g + q_phi[q_i] * q_diff[q_j];
        }
        q_g = z[q_a * @N@ + q_i];
#if @FORGET@
        q_g *= @RHO@;
#endif
        z_next[q_a * @N@ + q_i] = q_g + q_phi[q_i] * r[q_a];
      }
    }
  }
"""


def solve_groups_layout(groups: list[list[int]]) -> str:
    """The solve groups as text (part of the cache key).

    Parameters
    ----------
    groups : list of list of int
        The agents solved together.

    Returns
    -------
    str
        E.g. ``"0+1,2"``.
    """
    return ",".join("+".join(str(i) for i in g) for g in groups)


def compiler_available() -> bool:
    """Whether a C compiler is there and compiling is not switched off (``SLUNGLOAD_COMPILE=0``).

    Returns
    -------
    bool
        True when `compiled_step_function` can build.
    """
    return _compiler() is not None


def _compiler() -> str | None:
    if os.environ.get("SLUNGLOAD_COMPILE", "1") == "0":
        return None
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def _build(io: ca.Function, step: ca.Function, b: int, n: int, groups: list[list[int]], rho: float,
           beta: float, rcond_min: float, limit: float, directory: str) -> ca.Function:
    """The whole step as one MX Function (module docstring); io and step are SX Functions.
    Building the solve's C body compiles it once in `directory`."""
    v = ca.MX.sym("v", io.size1_in(0))
    theta = ca.MX.sym("theta", b * n)
    g = ca.MX.sym("G", b * n * n)
    z = ca.MX.sym("z", b * n)
    phi_prev = ca.MX.sym("phi_prev", b * n)
    # learn, improved (a solve happened), due (improve this step), eps (the exploration level)
    flags = ca.MX.sym("flags", 4)
    draw = ca.MX.sym("draw", b)  # uniform draws in [0, 1): agent i explores when draw_i < eps and may_i
    may = ca.MX.sym("may_explore", b)
    u_explore = ca.MX.sym("u_explore", b)
    explore = (draw < flags[3]) * may
    cmd, x, reward = io(v)
    zeros = ca.MX.zeros(b)
    _, _, diff = step(x, theta, flags[1], zeros, zeros, phi_prev)

    # The update in one pass over G (C, row-major blocks), in the NumPy path's order of
    # operations: scale by rho, add (1 - rho) beta on the diagonal, add phi_i diff_j.
    updater = ca.Function.jit(
        "lspi_update",
        _UPDATE_BODY.replace("@B@", str(b)).replace("@N@", str(n)).replace("@RHO@", repr(float(rho)))
        .replace("@BETA@", repr(float((1.0 - rho) * beta))).replace("@FORGET@", "1" if rho < 1.0 else "0"),
        ["G", "z", "phi", "diff", "r", "learn"], ["G_next", "z_next"],
        [ca.Sparsity.dense(b * n * n), ca.Sparsity.dense(b * n), ca.Sparsity.dense(b * n), ca.Sparsity.dense(b * n),
         ca.Sparsity.dense(b), ca.Sparsity.dense(1)], [ca.Sparsity.dense(b * n * n), ca.Sparsity.dense(b * n)],
        {"jit_options": {"directory": directory + os.sep}, "jit_cleanup": False, "buffered": False})
    g_new, z_new = updater(g, z, phi_prev, diff, reward, flags[0])
    gs, zs = ca.MX.sym("G", b * n * n), ca.MX.sym("z", b * n)

    solver = ca.Function.jit(
        "lspi_guarded_lu",
        _SOLVE_BODY.replace("@N@", str(n)).replace("@RCOND@", repr(float(_RCOND_MARGIN * rcond_min))),
        ["A", "b"], ["x", "status"], [ca.Sparsity.dense(n * n), ca.Sparsity.dense(n)],
        [ca.Sparsity.dense(n), ca.Sparsity.dense(1)], {"jit_options": {"directory": directory + os.sep}, "jit_cleanup": False, "buffered": False})
    th = ca.MX.sym("theta", b * n)
    parts: list[ca.MX] = [th[i * n:(i + 1) * n] for i in range(b)]
    status = []
    for group in groups:
        matrix = gs[group[0] * n * n:(group[0] + 1) * n * n]
        rhs = zs[group[0] * n:(group[0] + 1) * n]
        for i in group[1:]:
            matrix = matrix + gs[i * n * n:(i + 1) * n * n]
            rhs = rhs + zs[i * n:(i + 1) * n]
        solution, ok = solver(matrix, rhs)
        status.append(ok)
        for i in group:
            parts[i] = ca.if_else(ok == 0.0, solution, th[i * n:(i + 1) * n])
    improve = ca.Function("lspi_improve", [gs, zs, th], [ca.vertcat(*parts), ca.vertcat(*status)])
    keep = ca.Function("lspi_keep_theta", [gs, zs, th], [th, ca.MX.zeros(len(groups))])
    solve_switch = ca.Function.conditional("lspi_solve_if_due", [keep], improve)
    theta_new, solve_status = solve_switch(flags[2], g_new, z_new, theta)
    improved = ca.fmax(flags[1], flags[2])
    u, phi_taken, _ = step(x, theta_new, improved, explore, u_explore, phi_prev)
    # The tracker's command, clipped as `LSPITracker.act` clips it (min, then max).
    cmd = ca.fmax(ca.fmin(cmd + u, limit), -limit)
    finite = ca.sum1(v * 0.0)  # NaN when some input is not finite
    return ca.Function("lspi_tracker_step", [v, theta, g, z, phi_prev, flags, draw, may, u_explore],
                       [cmd, u, phi_taken, g_new, z_new, theta_new, solve_status, finite],
                       ["v", "theta", "G", "z", "phi_prev", "flags", "draw", "may_explore", "u_explore"],
                       ["cmd", "u", "phi_taken", "G_next", "z_next", "theta_next", "solve_status", "finite"])


def _key(io: ca.Function, step: ca.Function, b: int, n: int, groups: list[list[int]], rho: float, beta: float,
         rcond_min: float, limit: float) -> str:
    """What the generated code depends on: the SX parts' code, the layout and the solve's source."""
    text = "\n".join((io.serialize(), step.serialize(), f"{b} {n} {solve_groups_layout(groups)} {rho!r} {beta!r} "
                      f"{rcond_min!r} {limit!r} {_RCOND_MARGIN!r}", _SOLVE_BODY, _UPDATE_BODY, Path(__file__).read_text(), ca.__version__))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


@functools.lru_cache(maxsize=32)
def _load(library: str) -> ca.Function:
    return ca.external("lspi_tracker_step", library)


def compiled_step_function(io: ca.Function, step: ca.Function, b: int, n: int, groups: list[list[int]],
                           rho: float, beta: float, rcond_min: float, limit: float) -> ca.Function | None:
    """The tracker's step compiled to a shared library (built on first use, then cached).

    Parameters
    ----------
    io : casadi.Function
        The tracker's SX Function ``v -> (cmd, x, reward)``.
    step : casadi.Function
        The agents' SX Function (`kernel.build_step_function`).
    b, n : int
        Agents and features per agent.
    groups : list of list of int
        The agents solved together (pooled agents share one solve).
    rho, beta, rcond_min : float
        Forgetting, ``beta_Gamma`` and the guarded solve's threshold (`LSPIAgentOptions`).
    limit : float
        The command limit (m/s^2): ``cmd`` is ``clip(cmd_pd + u, -limit, limit)``.

    Returns
    -------
    casadi.Function or None
        The compiled Function (inputs ``v, theta, G, z, phi_prev, flags, draw,
        may_explore, u_explore``; outputs ``cmd`` (the clipped command; meaningful for a
        PD base), ``u, phi_taken, G_next, z_next, theta_next, solve_status, finite``), or
        None without a compiler (a warning says why when the build failed).
    """
    compiler = _compiler()
    if compiler is None:
        return None
    library = cache_dir() / f"lspi_tracker_step_{_key(io, step, b, n, groups, rho, beta, rcond_min, limit)}.so"
    if not library.exists():
        try:
            library.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=library.parent) as build:
                function = _build(io, step, b, n, groups, rho, beta, rcond_min, limit, build)
                generator = ca.CodeGenerator("lspi_tracker_step.c")
                generator.add(function)
                source = generator.dump()
                c_file = Path(build) / "lspi_tracker_step.c"
                c_file.write_text("#include <math.h>\n" + source)
                built = Path(build) / library.name
                result = subprocess.run([compiler, "-O2", "-fPIC", "-shared", str(c_file), "-o", str(built), "-lm"],
                                        capture_output=True, text=True)
                if result.returncode != 0:
                    warnings.warn("compiling the LSPI tracker step failed, using the interpreted path: "
                                  f"{result.stderr[:200]}", RuntimeWarning, stacklevel=3)
                    return None
                os.replace(built, library)  # atomic: concurrent builds, the last one wins
        except (OSError, RuntimeError) as exc:
            warnings.warn(f"cannot build the compiled LSPI tracker step in {library.parent} ({exc}); using the "
                          "interpreted path", RuntimeWarning, stacklevel=3)
            return None
    return _load(str(library))


class CompiledBuffers:
    """Two sets of the learner's arrays and two CasADi buffers that read one set and write the
    other, so the statistics are updated without a copy; `flip` after every call.

    Parameters
    ----------
    function : casadi.Function
        `compiled_step_function`'s result.
    b, n, groups : int, int, int
        Agents, features per agent, solve groups.
    size_v : int
        Entries of the tracker's input vector.
    """

    def __init__(self, function: ca.Function, b: int, n: int, groups: int, size_v: int) -> None:
        self.v = np.zeros(size_v)
        self.flags = np.zeros(4)
        self.draw = np.zeros(b)
        self.may_explore = np.ones(b)
        self.u_explore = np.zeros(b)
        self.finite = np.zeros(1)
        self.cmd = np.zeros(3)
        self.u = np.zeros(b)
        self.status = np.zeros(groups)
        self.theta = [np.zeros((b, n)) for _ in range(2)]
        self.G = [np.zeros((b, n, n)) for _ in range(2)]
        self.z = [np.zeros((b, n)) for _ in range(2)]
        self.phi = [np.zeros((b, n)) for _ in range(2)]
        self.current = 0
        self._buffers = []
        for side in (0, 1):
            buffer, evaluate = function.buffer()
            other = 1 - side
            for k, arr in enumerate((self.v, self.theta[side], self.G[side], self.z[side], self.phi[side],
                                     self.flags, self.draw, self.may_explore, self.u_explore)):
                buffer.set_arg(k, memoryview(arr.reshape(-1)))
            for k, arr in enumerate((self.cmd, self.u, self.phi[other], self.G[other], self.z[other],
                                     self.theta[other], self.status, self.finite)):
                buffer.set_res(k, memoryview(arr.reshape(-1)))
            # The buffer objects must outlive their use: they live as long as this object.
            self._buffers.append((buffer, evaluate))

    def evaluate(self) -> None:
        """One call on the current set; the results land in the other set, which becomes current."""
        self._buffers[self.current][1]()
        self.current = 1 - self.current

    def undo(self) -> None:
        """Make the set before the last call current again (its arrays were only read)."""
        self.current = 1 - self.current
