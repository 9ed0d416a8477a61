"""CasADi Functions generated to C, compiled once per machine and cached on disk.

The simulator's control step (`slungload.plant.integrator`), the closed loop's compiled
step (`slungload.compiled_loop`) and the real-time iteration MPC's linearisation
(`slungload.controllers.mpc.rti`) run through here; the LSPI tracker's compiled step
(`slungload.controllers.lspi.compiled`, an extension module) is cached in the same
folder. The library's
name is a hash of the generated source and the CasADi version, so a changed Function
or CasADi builds a new one; several processes may build at once (the last rename wins
atomically). ``SLUNGLOAD_COMPILE=0`` turns compilation off; without a writable cache
folder or a working compiler the caller gets None and uses CasADi's interpreter.
`bind_buffer` runs a Function, compiled or not, on arrays bound once, without copies.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["MAX_COMPILED_INSTRUCTIONS", "bind_buffer", "cache_dir", "compilation_enabled", "compile_function",
           "find_compiler"]

MAX_COMPILED_INSTRUCTIONS = 60_000
"""The largest unrolled (SX) Function `compile_function` compiles: about 50 inner steps of
the plant in one control step (the shipped scenarios take 10, about 11,000 instructions).
The C compiler's time and memory grow faster than the function (minutes and gigabytes for
one of a few hundred inner steps, enough to take down a test worker); CasADi's interpreter
runs a larger one instead."""


def cache_dir() -> Path:
    """Folder holding compiled code.

    Returns
    -------
    pathlib.Path
        ``$SLUNGLOAD_CACHE_DIR``, or ``~/.cache/slungload`` when it is unset.
    """
    return Path(os.environ.get("SLUNGLOAD_CACHE_DIR") or Path.home() / ".cache" / "slungload")


def compilation_enabled() -> bool:
    """Whether generated code may be compiled.

    Returns
    -------
    bool
        False when the user turned compilation off (``SLUNGLOAD_COMPILE=0``).
    """
    return os.environ.get("SLUNGLOAD_COMPILE", "1") != "0"


def find_compiler() -> str | None:
    """The C compiler: ``$CC``, else ``gcc``, else ``cc``.

    Returns
    -------
    str or None
        Its path, or None when none is on the ``PATH``.
    """
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def compile_function(function: ca.Function, what: str, compiler: str) -> ca.Function | None:
    """`function` generated to C, compiled (once; then loaded from the cache) and loaded.

    Parameters
    ----------
    function : casadi.Function
        The Function; its name names the library and the loaded Function.
    what : str
        What it is, for the warnings (e.g. ``"simulator"``).
    compiler : str
        Path of the C compiler (`find_compiler`).

    Returns
    -------
    casadi.Function or None
        The compiled Function, or None (with a RuntimeWarning) when the build fails or
        the cache folder is not writable; None without a warning for an SX Function of more
        than `MAX_COMPILED_INSTRUCTIONS` instructions.
    """
    if function.is_a("SXFunction") and function.n_instructions() > MAX_COMPILED_INSTRUCTIONS:
        return None
    name = function.name()
    generator = ca.CodeGenerator(f"{name}.c")
    generator.add(function)
    source = generator.dump()
    casadi_version = ca.__version__  # type: ignore[attr-defined]  # casadi's stubs leave out its __version__
    key = hashlib.sha256((source + casadi_version).encode()).hexdigest()[:20]
    library = cache_dir() / f"{name}_{key}.so"
    if not library.exists():
        try:
            library.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=library.parent) as build:
                c_file = Path(build) / f"{name}.c"
                c_file.write_text(source)
                built = Path(build) / library.name
                result = subprocess.run([compiler, "-O2", "-fPIC", "-shared", str(c_file), "-o", str(built)],
                                        capture_output=True, text=True)
                if result.returncode != 0:
                    warnings.warn(f"compiling the {what} failed, using CasADi's interpreter: {result.stderr[:200]}",
                                  RuntimeWarning, stacklevel=3)
                    return None
                os.replace(built, library)
        except OSError as exc:
            warnings.warn(f"cannot write the compiled {what} to {library.parent} ({exc}); using CasADi's "
                          "interpreter (set SLUNGLOAD_CACHE_DIR to a writable folder)", RuntimeWarning, stacklevel=3)
            return None
    return ca.external(name, str(library))


def bind_buffer(function: ca.Function, arguments: Sequence[np.ndarray], results: Sequence[np.ndarray],
                ) -> tuple[ca.FunctionBuffer, Callable[[], None]]:
    """A buffer that evaluates `function` from `arguments` into `results`, in place.

    Parameters
    ----------
    function : casadi.Function
        The Function, compiled or not.
    arguments, results : sequence of numpy.ndarray
        One float64 array per input and per output, in order, each holding the entries in
        the order CasADi stores them (column-major). Their memory is bound, not copied: the
        caller writes the inputs into these arrays and reads the outputs from them.

    Returns
    -------
    buffer : casadi.FunctionBuffer
        The buffer; the caller keeps it alive as long as it calls `evaluate`.
    evaluate : callable
        Evaluates the Function once, without arguments.
    """
    buffer, evaluate = function.buffer()
    for i, array in enumerate(arguments):
        buffer.set_arg(i, array.data)  # type: ignore[call-arg]  # the stubs ask for a size the binding reads off the buffer
    for i, array in enumerate(results):
        buffer.set_res(i, array.data)  # type: ignore[call-arg]  # as set_arg
    return buffer, evaluate
