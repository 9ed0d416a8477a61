"""Claims on a study folder's runs, so that processes sharing the folder split its runs.

Before a process starts a run it claims it: it creates ``claims/<run folder>.claim``
holding its host, pid and lease, and only the process whose file creation succeeded
runs it (a hard link of a finished temporary file onto the claim's name, which fails if
the name exists: atomic on local file systems and on NFS, and the claim never exists
half written). The claim is removed once the run's row is in ``runs.csv`` (or when the
process stops: Ctrl-C, an error). A thread renews the process's claims (their mtime)
every `RENEW_S`; a claim is stale, and may be taken over, when its process is gone
(same host, pid not running) or its lease has run out (mtime older than its
``lease_s``: another host's process that died or was cut off). Taking over happens under
the folder lock (`folder_lock`), after judging the claim stale again there, so that two
processes never both take over one claim.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import threading
import time
from pathlib import Path
from types import TracebackType

from slungload.studies.folder_lock import folder_lock

__all__ = ["CLAIMS_FOLDER", "LEASE_S", "RENEW_S", "RunClaims", "claim_is_stale", "process_alive"]

CLAIMS_FOLDER = "claims"
"""The folder of claim files in a study folder."""

LEASE_S = 300.0
"""How long a claim holds without renewal, s: another host's claim older than this is stale."""

RENEW_S = 60.0
"""How often a process renews its claims, s."""


def process_alive(pid: int) -> bool:
    """Whether process `pid` of this host is running (a zombie, which has exited, is not).

    Parameters
    ----------
    pid : int
        The process id.

    Returns
    -------
    bool
        False once the process has exited.
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True  # no /proc (macOS): the signal test is all there is
    return stat[stat.rfind(")") + 2:][:1] != "Z"


def claim_is_stale(path: Path, host: str, now: float | None = None) -> bool:
    """Whether the claim file `path` may be taken over: its lease ran out, or its process,
    on this `host`, is gone.

    Parameters
    ----------
    path : pathlib.Path
        The claim file.
    host : str
        This host's name.
    now : float, optional
        The time, s since the epoch (default: now).

    Returns
    -------
    bool
        False for a claim that holds, or one that no longer exists.
    """
    try:
        mtime = path.stat().st_mtime
        owner = json.loads(path.read_text())
    except FileNotFoundError:
        return False
    except (OSError, ValueError):
        owner = {}
    if not isinstance(owner, dict):
        owner = {}
    lease_s = owner.get("lease_s", LEASE_S)
    if isinstance(lease_s, bool) or not isinstance(lease_s, (int, float)):
        lease_s = LEASE_S
    if (time.time() if now is None else now) > mtime + float(lease_s):
        return True
    return owner.get("host") == host and isinstance(owner.get("pid"), int) and not process_alive(owner["pid"])


class RunClaims:
    """This process's claims on the runs of the study folder `out_dir` (a context manager:
    leaving it releases every claim still held and stops the renewal).

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The study folder.
    lease_s : float
        The lease written into each claim, s.
    renew_s : float
        How often the claims are renewed, s.
    """

    def __init__(self, out_dir: str | Path, lease_s: float = LEASE_S, renew_s: float = RENEW_S) -> None:
        self.out_dir = Path(out_dir)
        self.folder = self.out_dir / CLAIMS_FOLDER
        self.folder.mkdir(parents=True, exist_ok=True)
        self.host, self.pid = socket.gethostname(), os.getpid()
        self.lease_s, self.renew_s = lease_s, renew_s
        self._token = f"{self.pid}-{time.time_ns()}"
        self._held: set[str] = set()
        self._guard = threading.Lock()
        self._stop = threading.Event()
        self._renewer = threading.Thread(target=self._renew_loop, name="slungload-claims", daemon=True)
        self._renewer.start()

    def __enter__(self) -> RunClaims:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def path(self, run: str) -> Path:
        """The claim file of a run.

        Parameters
        ----------
        run : str
            The run's folder name (`run_folder` of its key).

        Returns
        -------
        pathlib.Path
            ``claims/<run>.claim`` in the study folder.
        """
        return self.folder / f"{run}.claim"

    @property
    def held(self) -> frozenset[str]:
        """The run folders this process holds claims on."""
        with self._guard:
            return frozenset(self._held)

    def claim(self, run: str) -> bool:
        """Claim the run whose folder is `run`.

        Parameters
        ----------
        run : str
            The run's folder name (`run_folder` of its key).

        Returns
        -------
        bool
            True: this process holds the claim and runs the run; False: a live claim of
            another process holds it.
        """
        if self._create(run):
            return True
        if not claim_is_stale(self.path(run), self.host):
            return False
        with folder_lock(self.out_dir):
            if not claim_is_stale(self.path(run), self.host):
                return False
            self.path(run).unlink(missing_ok=True)
        return self._create(run)

    def _create(self, run: str) -> bool:
        body = json.dumps({"host": self.host, "pid": self.pid, "token": self._token, "lease_s": self.lease_s,
                           "claimed_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}) + "\n"
        target = self.path(run)
        scratch = self.folder / f".{self.host}-{self.pid}.tmp"
        scratch.write_text(body)
        try:
            os.link(scratch, target)
        except FileExistsError:
            return False
        except OSError as exc:
            if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV):
                raise
            # No hard links on this file system (FAT, some FUSE mounts): exclusive create.
            try:
                fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                return False
            with os.fdopen(fd, "w") as handle:
                handle.write(body)
        finally:
            scratch.unlink(missing_ok=True)
        with self._guard:
            self._held.add(run)
        return True

    def _owns(self, run: str) -> bool:
        try:
            return json.loads(self.path(run).read_text()).get("token") == self._token
        except (OSError, ValueError):
            return False

    def release(self, run: str) -> None:
        """Remove this process's claim on the run whose folder is `run` (once its row is recorded).

        A claim another process took over (this one's lease ran out) is left to it.

        Parameters
        ----------
        run : str
            The run's folder name.
        """
        with self._guard:
            self._held.discard(run)
        with folder_lock(self.out_dir):
            if self._owns(run):
                self.path(run).unlink(missing_ok=True)

    def renew(self) -> None:
        """Renew the lease of every claim held (set its mtime to now)."""
        for run in self.held:
            # A claim released meanwhile (its run recorded) needs no renewal.
            with contextlib.suppress(FileNotFoundError):
                os.utime(self.path(run))

    def _renew_loop(self) -> None:
        while not self._stop.wait(self.renew_s):
            self.renew()

    def close(self) -> None:
        """Release every claim still held (runs in flight that were not recorded) and stop renewing."""
        self._stop.set()
        self._renewer.join()
        for run in self.held:
            self.release(run)
