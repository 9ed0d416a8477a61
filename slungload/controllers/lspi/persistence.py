"""Files of a learned `LSPIAgent`: one ``.npz`` holding a JSON header (format, version,
basis, options, counters) and the arrays theta, G, z (and the window with one).

The format is versioned: a file of another format or version is refused with a one-line
`ValueError`, never read wrongly.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from slungload.controllers.lspi.basis import ChebyshevBasis
from slungload.controllers.lspi.quadratic import QuadraticBasis

__all__ = [
    "FILE_FORMAT",
    "FILE_VERSION",
    "WINDOW_ARRAYS",
    "Basis",
    "write_agent_file",
    "basis_from_dict",
    "read_agent_file",
]

FILE_FORMAT = "slungload-lspi-agent"
FILE_VERSION = 1
WINDOW_ARRAYS = ("window_phi", "window_reward", "window_psi_next")

Basis = ChebyshevBasis | QuadraticBasis


def write_agent_file(path: str | Path, basis: Mapping[str, Any], options: Mapping[str, Any], transitions: int,
                     solves: int, arrays: Mapping[str, np.ndarray]) -> Path:
    """Write an agent file.

    Parameters
    ----------
    path : str or Path
        The file to write.
    basis : Mapping
        The basis as its ``to_dict`` gives it.
    options : Mapping
        The agent's options as a dict.
    transitions, solves : int
        The agent's counters.
    arrays : Mapping
        ``theta``, ``G``, ``z`` and, with a window, the window's arrays.

    Returns
    -------
    Path
        `path`.
    """
    path = Path(path)
    header = {"format": FILE_FORMAT, "version": FILE_VERSION, "basis": dict(basis), "config": dict(options),
              "transitions": transitions, "solves": solves}
    with path.open("wb") as f:
        np.savez(f, allow_pickle=False, header=np.array(json.dumps(header)), **arrays)  # read back without pickle
    return path


def basis_from_dict(data: Mapping[str, Any]) -> Basis:
    """The basis a ``to_dict`` gave.

    Parameters
    ----------
    data : Mapping
        `ChebyshevBasis.to_dict` or `QuadraticBasis.to_dict` output.

    Returns
    -------
    ChebyshevBasis or QuadraticBasis
        The basis.
    """
    if data.get("kind") == QuadraticBasis.kind:
        return QuadraticBasis(np.array(data["state_lo"]), np.array(data["state_hi"]), np.array(data["action_lo"]),
                              np.array(data["action_hi"]), np.array(data["active"], dtype=bool))
    return ChebyshevBasis(np.array(data["state_lo"]), np.array(data["state_hi"]), np.array(data["action_lo"]),
                          np.array(data["action_hi"]), tuple(int(k) for k in data["state_order"]),
                          int(data["action_order"]), np.array(data["active"], dtype=bool))


def read_agent_file(path: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Header and arrays of a saved agent.

    Parameters
    ----------
    path : str or Path
        A file `write_agent_file` wrote.

    Returns
    -------
    tuple
        The header (dict; the options under ``"config"``) and the arrays (dict of
        numpy.ndarray); `ValueError` for another format or version.
    """
    try:
        with np.load(Path(path), allow_pickle=False) as data:
            header = json.loads(str(data["header"]))
            arrays = {k: data[k] for k in ("theta", "G", "z")}
            arrays.update({k: data[k] for k in WINDOW_ARRAYS if k in data})
    except (OSError, KeyError, ValueError, json.JSONDecodeError) as exc:
        if isinstance(exc, FileNotFoundError):
            raise
        raise ValueError(f"{path}: not a saved LSPI agent ({exc})") from None
    if header.get("format") != FILE_FORMAT:
        raise ValueError(f"{path}: format {header.get('format')!r} is not {FILE_FORMAT!r}")
    if header.get("version") != FILE_VERSION:
        raise ValueError(f"{path}: LSPI agent file version {header.get('version')!r}, "
                         f"this slungload reads {FILE_VERSION}")
    return header, arrays
