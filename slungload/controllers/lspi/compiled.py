"""The LSPI tracker's whole control step as one CasADi Function compiled to C.

One call does, for all B agents of `LSPITracker`: the PD command, the agents' inputs
and rewards (the tracker's SX Function), the Chebyshev features and the exact greedy
action with the current theta (`kernel.build_step_function`), the statistics update
``G <- rho G + (1 - rho) beta I + phi_k (phi_k - gamma phi_next)^T``,
``z <- rho z + phi_k r`` (`agent` module docstring), and, when the K_theta-th
transition since the last improvement arrives, the guarded solve of every solve
group followed by the greedy action with the new theta and the features of the action
taken. The solve is a Switch branch: the other K_theta - 1 steps do not pay for it.

The solve (`_SOLVE_BODY`, C inside the generated file) is the first branch of
`agent.guarded_solve` on the same LAPACK routines (dlange, dgetrf, dgecon, dgetrs, whose
addresses SciPy exports, `lapack_addresses`), so its theta and its condition test are
those of `scipy.linalg.lapack` on the same matrix, to the bit. When that branch does not give a finite theta (singular,
``rcond < rcond_min``), the group is reported and the caller runs `guarded_solve` on it
(the regularised equations, or keeping theta, as the NumPy path does) and evaluates the
step again for the action.

The Function is generated to C and compiled once per configuration (cached with the
simulator's compiled step, `slungload.plant.codegen.cache_dir`). Without a C compiler
(or with ``SLUNGLOAD_COMPILE=0``) `compiled_step_function` returns None and the tracker
takes its interpreted path.
"""

from __future__ import annotations

import functools
import hashlib
import ctypes
import os
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from slungload.plant.codegen import cache_dir, compilation_enabled, find_compiler

__all__ = ["CompiledBuffers", "compiled_step_function", "compiler_available", "lapack_addresses",
           "solve_groups_layout"]

# Row-major A (n x n), rhs b (n), the LAPACK routines' addresses -> x (n), status (0: x is the
# solution; 1: the caller must solve). `guarded_solve`'s first branch, on the same routines:
# dlange, dgetrf, dgecon, dgetrs on the column-major copy. No early return: the generated
# code copies the outputs after the body.
_SOLVE_BODY = r"""
  typedef void (*q_getrf_t)(int *, int *, double *, int *, int *, int *);
  typedef void (*q_getrs_t)(char *, int *, int *, double *, int *, int *, double *, int *, int *);
  typedef void (*q_gecon_t)(char *, int *, double *, int *, double *, double *, double *, int *, int *);
  typedef double (*q_lange_t)(char *, int *, int *, double *, int *, double *);
  union { double d; q_getrf_t f; } q_getrf;
  union { double d; q_getrs_t f; } q_getrs;
  union { double d; q_gecon_t f; } q_gecon;
  union { double d; q_lange_t f; } q_lange;
  double q_a[@N@ * @N@], q_work[4 * @N@], q_anorm, q_rcond;
  int q_ipiv[@N@], q_iwork[@N@], q_n = @N@, q_one = 1, q_info = 0, q_i, q_j;
  char q_norm = '1', q_trans = 'N';
  q_getrf.d = lapack[0];
  q_getrs.d = lapack[1];
  q_gecon.d = lapack[2];
  q_lange.d = lapack[3];
  status[0] = 1.0;
  for (q_i = 0; q_i < q_n; ++q_i) x[q_i] = 0.0;
  for (q_i = 0; q_i < q_n; ++q_i)
    for (q_j = 0; q_j < q_n; ++q_j) q_a[q_j * q_n + q_i] = A[q_i * q_n + q_j];
  q_anorm = q_lange.f(&q_norm, &q_n, &q_n, q_a, &q_n, q_work);
  q_getrf.f(&q_n, &q_n, q_a, &q_n, q_ipiv, &q_info);
  if (q_info == 0) {
    q_gecon.f(&q_norm, &q_n, q_a, &q_n, &q_anorm, &q_rcond, q_work, q_iwork, &q_info);
    if (q_info == 0 && q_rcond >= @RCOND@) {
      for (q_i = 0; q_i < q_n; ++q_i) x[q_i] = b[q_i];
      q_getrs.f(&q_trans, &q_n, &q_one, q_a, &q_n, q_ipiv, x, &q_n, &q_info);
      if (q_info == 0) {
        status[0] = 0.0;
        for (q_i = 0; q_i < q_n; ++q_i) if (!isfinite(x[q_i])) status[0] = 1.0;
      }
    }
  }
"""


def lapack_addresses() -> np.ndarray:
    """The addresses of SciPy's dgetrf, dgetrs, dgecon and dlange, as the bits of 4 doubles.

    The compiled solve calls the very routines `scipy.linalg.lapack` wraps (SciPy's
    ``cython_lapack`` exports their addresses), so it computes the reference's numbers.

    Returns
    -------
    numpy.ndarray
        (4,) float64 whose bit patterns are the addresses.
    """
    from scipy.linalg import cython_lapack

    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype, get_pointer.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    addresses = []
    for name in ("dgetrf", "dgetrs", "dgecon", "dlange"):
        capsule = cython_lapack.__pyx_capi__[name]
        addresses.append(get_pointer(capsule, get_name(capsule)))
    return np.array(addresses, dtype=np.uint64).view(np.float64)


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
    return find_compiler() if compilation_enabled() else None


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
    lapack_in = ca.MX.sym("lapack", 4)  # `lapack_addresses`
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
        _SOLVE_BODY.replace("@N@", str(n)).replace("@RCOND@", repr(float(rcond_min))),
        ["A", "b", "lapack"], ["x", "status"], [ca.Sparsity.dense(n * n), ca.Sparsity.dense(n), ca.Sparsity.dense(4)],
        [ca.Sparsity.dense(n), ca.Sparsity.dense(1)], {"jit_options": {"directory": directory + os.sep}, "jit_cleanup": False, "buffered": False})
    th = ca.MX.sym("theta", b * n)
    lapack = ca.MX.sym("lapack", 4)
    parts: list[ca.MX] = [th[i * n:(i + 1) * n] for i in range(b)]
    status = []
    for group in groups:
        matrix = gs[group[0] * n * n:(group[0] + 1) * n * n]
        rhs = zs[group[0] * n:(group[0] + 1) * n]
        for i in group[1:]:
            matrix = matrix + gs[i * n * n:(i + 1) * n * n]
            rhs = rhs + zs[i * n:(i + 1) * n]
        solution, ok = solver(matrix, rhs, lapack)
        status.append(ok)
        for i in group:
            parts[i] = ca.if_else(ok == 0.0, solution, th[i * n:(i + 1) * n])
    improve = ca.Function("lspi_improve", [gs, zs, th, lapack], [ca.vertcat(*parts), ca.vertcat(*status)])
    keep = ca.Function("lspi_keep_theta", [gs, zs, th, lapack], [th, ca.MX.zeros(len(groups))])
    solve_switch = ca.Function.conditional("lspi_solve_if_due", [keep], improve)
    theta_new, solve_status = solve_switch(flags[2], g_new, z_new, theta, lapack_in)
    improved = ca.fmax(flags[1], flags[2])
    u, phi_taken, _ = step(x, theta_new, improved, explore, u_explore, phi_prev)
    # The tracker's command, clipped as `LSPITracker.act` clips it (min, then max).
    cmd = ca.fmax(ca.fmin(cmd + u, limit), -limit)
    finite = ca.sum1(1.0 - (ca.fabs(v) < np.inf))  # the number of entries of v that are not finite
    return ca.Function("lspi_tracker_step", [v, theta, g, z, phi_prev, flags, draw, may, u_explore, lapack_in],
                       [cmd, u, phi_taken, g_new, z_new, theta_new, solve_status, finite, x],
                       ["v", "theta", "G", "z", "phi_prev", "flags", "draw", "may_explore", "u_explore", "lapack"],
                       ["cmd", "u", "phi_taken", "G_next", "z_next", "theta_next", "solve_status", "finite",
                        "x"])


def _key(io: ca.Function, step: ca.Function, b: int, n: int, groups: list[list[int]], rho: float, beta: float,
         rcond_min: float, limit: float) -> str:
    """What the generated code depends on: the SX parts' code, the layout and the solve's source."""
    text = "\n".join((io.serialize(), step.serialize(), f"{b} {n} {solve_groups_layout(groups)} {rho!r} {beta!r} "
                      f"{rcond_min!r} {limit!r}", _SOLVE_BODY, _UPDATE_BODY, Path(__file__).read_text(), ca.__version__))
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
        may_explore, u_explore, lapack`` (`lapack_addresses`); outputs ``cmd`` (the clipped command; meaningful for a
        PD base), ``u, phi_taken, G_next, z_next, theta_next, solve_status, finite, x``
        (the agents' inputs)), or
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
                del function, generator  # their compiled pieces leave the folder before it goes
                c_file = Path(build) / "lspi_tracker_step.c"
                c_file.write_text("#include <math.h>\n" + source)
                built = Path(build) / library.name
                result = subprocess.run([compiler, "-O2", "-ffp-contract=off", "-fPIC", "-shared", str(c_file), "-o", str(built), "-lm"],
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
    x : numpy.ndarray
        Where the agents' inputs (B, d) land at every call.
    """

    def __init__(self, function: ca.Function, b: int, n: int, groups: int, size_v: int, x: np.ndarray) -> None:
        self.v = np.zeros(size_v)
        self.flags = np.zeros(4)
        self.draw = np.zeros(b)
        self.may_explore = np.ones(b)
        self.u_explore = np.zeros(b)
        self.lapack = lapack_addresses()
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
                                     self.flags, self.draw, self.may_explore, self.u_explore, self.lapack)):
                buffer.set_arg(k, memoryview(arr.reshape(-1)))
            for k, arr in enumerate((self.cmd, self.u, self.phi[other], self.G[other], self.z[other],
                                     self.theta[other], self.status, self.finite, x)):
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
