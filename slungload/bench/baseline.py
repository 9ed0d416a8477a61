"""Timing another checkout of slungload beside this one (``SLUNGLOAD_BENCH_BASELINE``).

A bench group that compares with earlier code runs a short script with the other
checkout first on ``PYTHONPATH``, in a subprocess, and reads the JSON object the script
prints last; `commit_of` labels either side's code.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

__all__ = ["BASELINE_ENV", "commit_of", "run_in_checkout"]

BASELINE_ENV = "SLUNGLOAD_BENCH_BASELINE"
"""Environment variable: a folder holding another checkout of slungload to time beside this one."""


def run_in_checkout(folder: str, script: str, *args: str) -> dict[str, Any]:
    """Run `script` with the checkout in `folder` imported, and return the JSON object it printed last.

    Parameters
    ----------
    folder : str
        Another checkout of slungload.
    script : str
        Python source; it prints one JSON object on its last line of output.
    *args : str
        Its command-line arguments (``sys.argv[1:]``).

    Returns
    -------
    dict
        The object the script printed.
    """
    env = dict(os.environ, PYTHONPATH=folder)
    out = subprocess.run([sys.executable, "-c", script, *args], cwd=folder, env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def commit_of(folder: str | Path) -> str:
    """The git commit checked out in `folder`, marked when tracked files have uncommitted changes.

    Parameters
    ----------
    folder : str or Path
        A folder inside a git checkout.

    Returns
    -------
    str
        The short hash (12 digits), with ``+uncommitted changes`` when so, or
        ``"unknown commit"`` outside a git checkout.
    """
    try:
        head = subprocess.run(["git", "-C", str(folder), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(folder), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown commit"
    if head.returncode != 0 or not head.stdout.strip():
        return "unknown commit"
    return head.stdout.strip() + ("+uncommitted changes" if dirty else "")
