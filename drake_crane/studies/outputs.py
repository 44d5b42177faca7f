"""Output paths that no failure can corrupt: checked before a run, locked, written atomically.

* ``check_output`` refuses, before any work, a path that cannot be written as
  the file or directory it must be (a file where a directory is wanted, a
  path under a file, an unwritable parent); it creates nothing.
* ``locked`` holds an exclusive ``fcntl.flock`` on a lock file for the run
  (``DIR/.drake-crane.lock``, or ``.NAME.lock`` beside a file), so that a
  second live run on the same output stops at once with a ``ConfigError``; the
  directories it had to create go again if the run fails.
* ``atomic_path`` and ``staged`` write under a temporary name in the same
  directory and ``os.replace`` it, so a reader sees the old result or the
  new one, never half of one.
"""

import contextlib
import fcntl
import os
import shutil
import tempfile
from pathlib import Path

from drake_crane.config import ConfigError

LOCK_NAME = ".drake-crane.lock"
NAME_MAX = 255  # bytes in one path component (Linux, macOS)
TEMP_SLACK = 32  # what a temporary name adds to the name it stands for


def _exists(path: Path, flag) -> bool:
    try:
        return path.exists() or path.is_symlink()
    except (OSError, ValueError) as e:
        raise ConfigError(f"{flag} {path}: {getattr(e, 'strerror', None) or e}") from None


def _writable(directory: Path) -> str:
    """Why no file can be made in ``directory`` ("" if one can): a file is made and removed.

    ``os.access`` would say yes to root on a read-only mount or in ``/proc``.
    """
    try:
        fd, probe = tempfile.mkstemp(prefix=".drake-crane-probe-", dir=directory)
    except OSError as e:
        return e.strerror or str(e)
    os.close(fd)
    os.unlink(probe)
    return ""


def check_output(path, kind="file", suffixes=(), flag="--out") -> Path:
    """``path`` if it can be written as a ``kind`` ("file" or "dir"); a ``ConfigError`` if not.

    ``suffixes`` (lower case, with the dot) are the file types the command
    writes. Nothing is created or changed.
    """
    path = Path(path)
    if kind == "file" and suffixes and path.suffix.lower() not in suffixes:
        raise ConfigError(f"{flag} {path}: must end in {' or '.join(suffixes)}")
    if len(os.fsencode(path.name)) + TEMP_SLACK > NAME_MAX:
        limit = NAME_MAX - TEMP_SLACK
        raise ConfigError(f"{flag} {path}: the name must be shorter than {limit} bytes")
    if _exists(path, flag):
        if kind == "dir" and not path.is_dir():
            raise ConfigError(f"{flag} {path}: exists and is not a directory")
        if kind == "file" and path.is_dir():
            raise ConfigError(f"{flag} {path}: is a directory; give a file name")
        if kind == "file" and not path.is_file():
            raise ConfigError(f"{flag} {path}: exists and is not a regular file")
        directory = path if kind == "dir" else path.parent
        why = _writable(directory)
        if why:
            raise ConfigError(f"{flag} {path}: cannot write in {directory} ({why})")
        return path
    ancestor = path.absolute().parent
    while not _exists(ancestor, flag):
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigError(f"{flag} {path}: {ancestor} is not a directory")
    why = _writable(ancestor)
    if why:
        raise ConfigError(f"{flag} {path}: cannot create it in {ancestor} ({why})")
    return path


def lock_file(path, kind="file") -> Path:
    """The lock file of an output: inside a directory, beside a file."""
    path = Path(path)
    return path / LOCK_NAME if kind == "dir" else path.with_name(f".{path.name}.lock")


def _make_dirs(directory: Path) -> list:
    """Create ``directory`` and its missing parents; return those created, deepest last."""
    missing = []
    while not directory.exists():
        missing.append(directory)
        directory = directory.parent
    for d in reversed(missing):
        d.mkdir(exist_ok=True)
    return list(reversed(missing))


@contextlib.contextmanager
def locked(path, kind="file", flag="--out"):
    """Hold the output ``path`` exclusively for the block.

    A second holder gets a ``ConfigError`` naming the first one's process.
    The lock file goes when the block ends; if the block fails, so do the
    directories this call created (when they are empty).
    """
    path = Path(path)
    lock = lock_file(path, kind)
    created = _make_dirs(lock.parent)
    try:
        while True:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
                os.close(fd)
                raise ConfigError(
                    f"{flag} {path}: another drake-crane run (pid {holder}) is writing it; "
                    "wait for it or choose another"
                ) from None
            # The previous holder may have removed the file between open and flock.
            if os.path.exists(lock) and os.path.samestat(os.fstat(fd), os.stat(lock)):
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        try:
            yield path
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(lock)
            os.close(fd)
    except BaseException:
        for d in reversed(created):
            with contextlib.suppress(OSError):
                d.rmdir()
        raise


@contextlib.contextmanager
def atomic_path(path):
    """A temporary path beside ``path`` (same suffix) to write; renamed onto ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_atomic(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


@contextlib.contextmanager
def staged(out_dir):
    """A temporary directory inside ``out_dir`` to write a run's files into.

    On success each file replaces its namesake in ``out_dir`` (one
    ``os.replace`` each) and the directory goes; on failure it goes with what
    it holds. If a file cannot be placed, the error says where the results
    were kept, so that no finished run is lost.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".partial-", dir=out_dir))
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    files = sorted(p for p in stage.iterdir() if p.is_file())
    for f in files:
        if (out_dir / f.name).is_dir():
            raise ConfigError(
                f"--out {out_dir}: {out_dir / f.name} is a directory; the results are in {stage}"
            )
    for f in files:
        os.replace(f, out_dir / f.name)
    shutil.rmtree(stage, ignore_errors=True)


def placed(out_dir, paths) -> list:
    """The final paths, in ``out_dir``, of files written into a ``staged`` directory."""
    return [Path(out_dir) / Path(p).name for p in paths]
