"""The LSPI tracker's whole control step as one call of a compiled CPython extension.

One call of ``Step.step(t, estimate, reference)`` does, for all B agents of
`LSPITracker`: the reference sample (the shipped trajectories' formulas in C,
`reference_formula`; any other reference through its ``sample``), the agents' inputs,
the PD command and the rewards (the tracker's SX Function), the exploration draws (from
the NumPy Generator's bit generator itself, so the stream is the one ``Generator.random``
and ``Generator.uniform`` give), the Chebyshev features and the exact greedy action
(`kernel.build_step_function`), the statistics update
``G <- rho G + (1 - rho) beta I + phi_k (phi_k - gamma phi_next)^T``,
``z <- rho z + phi_k r`` in place (`agent` module docstring) and, when the K_theta-th
transition since the last improvement arrives, the guarded solve of every solve group
followed by the greedy action with the new theta; it returns the clipped command. The
counters stay the `LSPIAgent`'s attributes and ``G``, ``z`` and theta its arrays, so
everything else (``stats``, ``save``, replay) sees them as before. The draws do not take
the Generator's lock: do not draw from the tracker's Generator in another thread while
it steps.

The solve is the first branch of `agent.guarded_solve` on the same LAPACK routines
(dlange, dgetrf, dgecon, dgetrs, whose addresses SciPy exports, `lapack_addresses`), so
theta and the condition test are those of `scipy.linalg.lapack` on the same matrix, to
the bit. dgecon runs only when a cheap upper bound on ``||G^-1||_1`` from the LU factors
cannot show the test passes (``native_step.c``, ``surely_conditioned``: the decision is
the same). When that branch does not give a finite theta (singular, ``rcond <
rcond_min``) the step hands the group back: the tracker runs `guarded_solve` on it (the
regularised equations, or keeping theta, as the NumPy path does) and ``Step.finish``
completes the step.

The C source (``native_step.c``, with the CasADi-generated C of the SX parts) is
compiled once per configuration and cached with the simulator's compiled step
(`slungload.plant.codegen.cache_dir`). Without a C compiler or the Python headers (or
with ``SLUNGLOAD_COMPILE=0``) `compiled_step_type` returns None and the tracker takes
its interpreted path.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import importlib.machinery
import importlib.util
import math
import os
import subprocess
import sys
import sysconfig
import tempfile
import warnings
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from slungload.plant.codegen import cache_dir, compilation_enabled, find_compiler
from slungload.trajectories import Circle, Figure8, Hover, Line, Step

__all__ = ["compiled_step_type", "compiler_available", "lapack_addresses", "reference_formula"]

_SOURCE = Path(__file__).with_name("native_step.c")
# No FMA contraction and no fused sincos: the C must round as the interpreted path does.
_FLAGS = ("-O3", "-ffp-contract=off", "-fno-builtin-sin", "-fno-builtin-cos", "-fno-builtin-sincos",
          "-fvisibility=hidden", "-fPIC", "-shared")


def lapack_addresses() -> tuple[int, int, int, int]:
    """The addresses of SciPy's dgetrf, dgetrs, dgecon and dlange.

    The compiled solve calls the very routines `scipy.linalg.lapack` wraps (SciPy's
    ``cython_lapack`` exports their addresses), so it computes the reference's numbers.

    Returns
    -------
    tuple of 4 int
        The function addresses.
    """
    from scipy.linalg import cython_lapack

    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype, get_pointer.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    capi = cython_lapack.__pyx_capi__

    def address(capsule: object) -> int:
        return int(get_pointer(capsule, get_name(capsule)))

    return address(capi["dgetrf"]), address(capi["dgetrs"]), address(capi["dgecon"]), address(capi["dlange"])


def reference_formula(reference: Any) -> tuple[int, tuple[float, ...]]:
    """How the compiled step samples `reference`: a shipped trajectory's formula, or its ``sample``.

    The codes and parameters match ``native_step.c`` (``REF_*``); the C evaluates each
    formula in the order of operations of the class's ``sample``, so the samples are
    equal to the bit (tests/test_lspi_compiled.py flies each).

    Parameters
    ----------
    reference : Reference
        The load trajectory.

    Returns
    -------
    tuple
        ``(code, parameters)``; code 0 (any other reference, including a subclass) calls
        ``reference.sample(t)`` from C.
    """
    kind = type(reference)
    if kind is Line:
        w = 2.0 * math.pi / reference.period_s
        return 1, (*np.asarray(reference.start, dtype=float), *np.subtract(reference.end, reference.start, dtype=float),
                   w)
    if kind is Circle:
        return 2, (*np.asarray(reference.center, dtype=float), float(reference.radius_m),
                   2.0 * math.pi / reference.period_s)
    if kind is Figure8:
        return 3, (*np.asarray(reference.center, dtype=float), float(reference.amplitude_m),
                   2.0 * math.pi / reference.period_s)
    if kind is Hover:
        return 4, tuple(np.asarray(reference.position, dtype=float))
    if kind is Step:
        return 5, (*np.asarray(reference.start, dtype=float), *np.asarray(reference.end, dtype=float),
                   float(reference.t_step_s))
    return 0, ()


def compiler_available() -> bool:
    """Whether a C compiler and the Python headers are there and compiling is not switched off.

    Returns
    -------
    bool
        True when `compiled_step_type` can build (``SLUNGLOAD_COMPILE=0`` switches it off).
    """
    return _compiler() is not None and _python_headers() is not None


def _compiler() -> str | None:
    return find_compiler() if compilation_enabled() else None


def _python_headers() -> str | None:
    include = sysconfig.get_paths().get("include")
    return include if include and (Path(include) / "Python.h").exists() else None


@functools.cache
def _c_source() -> str:
    """``native_step.c``, read once."""
    return _SOURCE.read_text()


@functools.cache
def _code_version() -> str:
    """What the built code depends on besides its configuration: the C, this module, the versions."""
    casadi_version: str = ca.__version__  # type: ignore[attr-defined]  # set at import; casadi's stubs omit it
    return "\n".join((_c_source(), Path(__file__).read_text(), casadi_version, np.__version__, sys.version,
                      repr(_FLAGS)))


def _c_array(values: Any) -> str:
    return "{" + ", ".join(repr(float(v)) if isinstance(v, float) else str(v) for v in values) + "}"


def _defines(io: ca.Function, step: ca.Function, agent: Any, limit: float, pd_in_io: bool,
             swing_limit: float | None, integral_scale: float | None, dt_s: float) -> dict[str, str]:
    """The configuration the C is compiled for (``SL_*`` in ``native_step.c``)."""
    o, basis, groups = agent.options, agent.basis, agent.solve_groups
    lo, hi = np.asarray(basis.action_lo, dtype=float), np.asarray(basis.action_hi, dtype=float)
    defines = {
        "SL_B": str(basis.agents), "SL_N": str(basis.n), "SL_D": str(basis.state_dim), "SL_GROUPS": str(len(groups)),
        "SL_GROUP_OFFSET": _c_array(np.cumsum([0] + [len(g) for g in groups]).tolist()),
        "SL_GROUP_MEMBER": _c_array(i for g in groups for i in g),
        "SL_ACTION_LO": _c_array(lo.tolist()), "SL_ACTION_RANGE": _c_array(np.subtract(hi, lo).tolist()),
        "SL_FORGET": "1" if o.forgetting < 1.0 else "0", "SL_RHO": repr(float(o.forgetting)),
        "SL_BETA_DIAG": repr(float((1.0 - o.forgetting) * o.beta_gamma)), "SL_RCOND_MIN": repr(float(o.rcond_min)),
        "SL_EPS0": repr(float(o.eps0)), "SL_EPS_DECAY": repr(float(o.eps_decay)), "SL_EPS_MIN": repr(float(o.eps_min)),
        "SL_WARMUP": str(int(o.warmup)), "SL_SOLVE_EVERY": str(int(o.solve_every)), "SL_LIMIT": repr(float(limit)),
        "SL_PD_IN_IO": "1" if pd_in_io else "0", "SL_USE_INTEGRAL": "0" if integral_scale is None else "1",
        "SL_INTEGRAL_SCALE": repr(float(integral_scale or 0.0)), "SL_DT": repr(float(dt_s)),
        "SL_IO": io.name(), "SL_KSTEP": step.name(),
    }
    if swing_limit is not None:
        defines["SL_SWING_LIMIT"] = repr(float(swing_limit))
    for prefix, function in (("SL_IO", io), ("SL_KSTEP", step)):
        defines.update({f"{prefix}_ARGS": str(function.sz_arg()), f"{prefix}_RES": str(function.sz_res()),
                        f"{prefix}_IW": str(function.sz_iw()), f"{prefix}_W": str(function.sz_w())})
    return defines


def _source(io: ca.Function, step: ca.Function, defines: dict[str, str], module: str) -> str:
    generator = ca.CodeGenerator("lspi_parts.c")
    generator.add(io)
    generator.add(step)
    head = ["#define PY_SSIZE_T_CLEAN", "#include <Python.h>", "#include <stdint.h>",
            "#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION", "#include <numpy/arrayobject.h>",
            "#define CASADI_SYMBOL_EXPORT", f"#define SL_MODULE {module}"]
    head += [f"#define {name} {value}" for name, value in defines.items()]
    return "\n".join(head) + "\n" + generator.dump() + "\n" + _c_source()


@functools.lru_cache(maxsize=32)
def _load(module: str, library: str) -> type:
    loader = importlib.machinery.ExtensionFileLoader(module, library)
    spec = importlib.util.spec_from_file_location(module, library, loader=loader)
    assert spec is not None
    extension = importlib.util.module_from_spec(spec)
    loader.exec_module(extension)
    return extension.Step


def compiled_step_type(io: ca.Function, step: ca.Function, agent: Any, limit: float, pd_in_io: bool,
                       swing_limit: float | None, integral_scale: float | None, dt_s: float) -> type | None:
    """The compiled step's class for this configuration (built on first use, then cached).

    Parameters
    ----------
    io : casadi.Function
        The tracker's SX Function ``v -> (cmd, x, reward)``.
    step : casadi.Function
        The agents' SX Function (`kernel.build_step_function`).
    agent : LSPIAgent
        The agents (their basis, solve groups and `LSPIAgentOptions` are compiled in).
    limit : float
        The command limit (m/s^2): the command is ``clip(cmd_pd + u, -limit, limit)``.
    pd_in_io : bool
        Whether `io` computes the PD base's command (otherwise the step returns the
        corrections ``u`` (B,) and the tracker adds its base's command).
    swing_limit : float or None
        ``exploration_swing_limit_rad`` (rad).
    integral_scale : float or None
        ``error_integral_scale_ms`` when the error integral is an input, else None.
    dt_s : float
        The control step (s), for the error integral.

    Returns
    -------
    type or None
        ``Step``: ``Step(agent, lapack_addresses())``, with ``step(t, estimate,
        reference)`` (the command (3,) m/s^2, or an int the tracker handles),
        ``finish()``, ``bind()``, ``set_reference(reference, code, parameters)``,
        ``reset()``, ``correction()`` and ``handed_back()``; or None without a compiler
        or the Python headers (a warning says why when the build failed).
    """
    compiler, headers = _compiler(), _python_headers()
    if compiler is None or headers is None:
        return None
    defines = _defines(io, step, agent, limit, pd_in_io, swing_limit, integral_scale, dt_s)
    text = "\n".join((io.serialize(), step.serialize(), repr(sorted(defines.items())), _code_version()))
    module = "_lspi_step_" + hashlib.sha256(text.encode()).hexdigest()[:20]
    library = cache_dir() / (module + (sysconfig.get_config_var("EXT_SUFFIX") or ".so"))
    if not library.exists():
        try:
            library.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=library.parent) as build:
                c_file = Path(build) / f"{module}.c"
                c_file.write_text(_source(io, step, defines, module))
                built = Path(build) / library.name
                result = subprocess.run([compiler, *_FLAGS, f"-I{headers}", f"-I{np.get_include()}", str(c_file),
                                         "-o", str(built), "-lm"], capture_output=True, text=True)
                if result.returncode != 0:
                    warnings.warn("compiling the LSPI tracker step failed, using the interpreted path: "
                                  f"{result.stderr[:300]}", RuntimeWarning, stacklevel=3)
                    return None
                os.replace(built, library)  # atomic: concurrent builds, the last one wins
        except OSError as exc:
            warnings.warn(f"cannot build the compiled LSPI tracker step in {library.parent} ({exc}); using the "
                          "interpreted path", RuntimeWarning, stacklevel=3)
            return None
    return _load(module, str(library))
