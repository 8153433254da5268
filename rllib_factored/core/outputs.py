"""Where a command writes, checked before it does any work, and a run folder held by one command at a time.

A read-only ``--storage-path`` used to fail after Ray started, an experiment name ``../../x`` wrote outside the
storage path, ``rllib graph discover --out`` into a missing folder lost a whole fit, and two ``rllib train`` runs
into one folder both exited 0 with one ``tuner.pkl`` left. :func:`check_folder` and :func:`check_file` say what
is wrong with a place before any collection, fit or training; :func:`check_name` keeps a name to one folder;
:class:`RunLock` refuses a second command while another one's process holds the run folder.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import socket
import sys
import tempfile
from pathlib import Path

LOCK = ".rllib_factored.lock"


def check_folder(path, what: str) -> Path:
    """``path`` as a folder this process can write into: there and writable, or creatable (its nearest existing
    ancestor a writable folder); a ValueError naming ``what`` and the reason otherwise. Nothing is created."""
    path = Path(path).expanduser().absolute()
    if path.exists():
        if not path.is_dir():
            raise ValueError(f"{what} {str(path)!r} is a file, not a folder")
        if not _writable(path):
            raise ValueError(f"{what} {str(path)!r} is not writable")
        return path
    ancestor = path.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"{what} {str(path)!r} cannot be made: {str(ancestor)!r} is a file")
    if not _writable(ancestor):
        raise ValueError(f"{what} {str(path)!r} cannot be made: {str(ancestor)!r} is not writable")
    return path


def check_file(path, what: str) -> Path:
    """``path`` as a file this process can write: its folder there and writable, and not itself a folder."""
    path = Path(path).expanduser().absolute()
    if path.is_dir():
        raise ValueError(f"{what} {str(path)!r} is a folder, not a file")
    if not path.parent.is_dir():
        raise ValueError(f"{what} {str(path)!r}: the folder {str(path.parent)!r} does not exist")
    if not _writable(path.parent) or (path.exists() and not os.access(path, os.W_OK)):
        raise ValueError(f"{what} {str(path)!r} is not writable")
    return path


#: What a folder name may not hold: Tune's own rule for its trial folders (a path separator, and what Windows, rsync
#: and URIs reserve: ``:`` breaks ``s3://`` paths and some filesystems).
UNSAFE = re.compile(r'[/()<>:"\\|?*\0]')


def safe_name(name: str) -> str:
    """``name`` with each character :data:`UNSAFE` forbids replaced by ``_``, as Tune names trial folders."""
    return UNSAFE.sub("_", name)


def check_name(name: str, what: str) -> str:
    """``name`` as one folder's name inside the storage path: not empty, not ``.`` or ``..``, nothing
    :data:`UNSAFE` forbids."""
    if not isinstance(name, str) or not name.strip() or name in (".", "..") or UNSAFE.search(name) or \
            (os.sep != "/" and os.sep in name):
        raise ValueError(f"{what} {name!r} must be one folder's name (not empty, no '/', ':' or any of "
                         f"( ) < > \" \\ | ? *, not '.' or '..'): it names the folder the run writes inside "
                         f"--storage-path")
    return name


class RunLock:
    """Holds ``<run folder>/.rllib_factored.lock`` (the holder's host and pid) while entered. Another live
    process's lock is a ValueError naming it; a lock whose process is gone (a killed run) is taken over."""

    def __init__(self, folder, what: str):
        self.folder, self.what = Path(folder), what
        self.path = self.folder / LOCK
        self._held = False

    def __enter__(self):
        self.folder.mkdir(parents=True, exist_ok=True)
        me = {"host": socket.gethostname(), "pid": os.getpid()}
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                holder = _holder(self.path)
                if holder is not None and _alive(holder):
                    raise ValueError(f"{self.what}: {str(self.folder)!r} is in use by another run (pid "
                                     f"{holder['pid']} on {holder['host']}); wait for it, or give another "
                                     f"--storage-path or experiment name") from None
                self.path.unlink(missing_ok=True)  # its holder is gone
                continue
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            self._held = True
            return self
        raise ValueError(f"{self.what}: could not take the lock {str(self.path)!r}")

    def __exit__(self, *exc):
        if self._held:
            self._held = False
            try:
                self.path.unlink(missing_ok=True)
            except OSError as e:  # the storage went read-only mid-run: the run's own error is the one to show
                print(f"rllib: warning: {self.what}: could not remove the lock {str(self.path)!r} ({e.strerror}); "
                      f"the next run takes it over once this process is gone", file=sys.stderr)


def _holder(path: Path) -> dict | None:
    try:
        holder = json.loads(path.read_text())
        return holder if isinstance(holder.get("pid"), int) else None
    except (OSError, ValueError, AttributeError):
        return None


def _alive(holder: dict) -> bool:
    """Whether the holder's process runs; a holder on another host (a shared file system) counts as alive."""
    if holder.get("host") != socket.gethostname():
        return True
    try:
        os.kill(holder["pid"], 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _writable(folder: Path) -> bool:
    """Whether a file can be made in ``folder`` (tried: ``os.access`` says yes to root on a read-only mode)."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def check_ray_address(address: str | None, seconds: float = 10.0) -> None:
    """A Ray address given as ``host:port`` (``--address``, else ``RAY_ADDRESS``; ``ray://`` too) must have
    something listening, within ``seconds``: ``ray.init`` would retry for minutes, deaf to SIGTERM. ``auto``,
    ``local`` and no address are Ray's own to resolve."""
    address = address or os.environ.get("RAY_ADDRESS")
    if not address or address in ("auto", "local"):
        return
    where = address.removeprefix("ray://")
    host, _, port = where.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"--address {address!r}: expected host:port (or ray://host:port, auto)")
    try:
        socket.create_connection((host, int(port)), timeout=seconds).close()
    except OSError as e:
        raise ValueError(f"--address {address!r}: nothing listens there ({e.strerror or type(e).__name__}, "
                         f"within {seconds:.0f} s): start a cluster (ray start --head) or give its address") from None



@contextlib.contextmanager
def ray_session(address: str | None = None):
    """Ray for one command: the Ray this process already runs (a notebook's, a test session's ``ray.init()``),
    left running after it; else a new local Ray, or the cluster at ``address`` (default ``RAY_ADDRESS``), ended
    after it. A command given an address other than the Ray this process is connected to is refused."""
    import ray

    if ray.is_initialized():
        wanted = address or os.environ.get("RAY_ADDRESS")
        running = ray.get_runtime_context().gcs_address
        if wanted and wanted not in ("auto", "local") and wanted.removeprefix("ray://") != running:
            raise ValueError(f"--address {wanted!r}: this process is already connected to the Ray at {running}")
        yield
        return
    ray.init(address=address, include_dashboard=False, log_to_driver=False)  # address None -> RAY_ADDRESS
    try:
        yield
    finally:
        ray.shutdown()
