"""Where result files may go: a request names a folder *inside* the operator's output root.

``output_root`` is set by the operator (a node parameter); a request's ``output_dir`` is a
relative name inside it.  Absolute paths, ``..`` components, symlinks that lead out of the root,
and names that are not plain path segments are refused before any work starts; the folder is
created and checked for writability up front, so a sweep never runs only to lose its result.

Writing (:meth:`OutputTarget.write`) cannot be redirected by a folder swapped for a symbolic link
while the work runs (issue #25, N4): the files are written into a private staging folder
(``mkdtemp``, mode 0700, a hidden ``.partial-*`` name no request can name) inside the root, then
moved into the target folder, which is reached from the root component by component with
``O_NOFOLLOW`` and ``dir_fd`` (a symlink anywhere on the way is refused), the main file last.
A failure removes the staging folder: partial outputs never look complete.  A staging folder
left by a killed process (``.partial-<pid>-*`` whose process is gone, or an older unnamed one)
is removed when the next output is prepared in that root (:func:`remove_stale_staging`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
import os
from pathlib import Path, PurePosixPath
import re
import shutil
import tempfile
import time

from ffsm_analysis.model.errors import InputError

_SEGMENT = re.compile(r'^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$')
MAX_DEPTH = 4
STAGING = '.partial-'
STALE_STAGING_S = 300.0   # a staging folder lives for one write (seconds): older is abandoned
_STAGING_PID = re.compile(r'^\.partial-(\d+)-')


class OutputPathError(InputError):
    """An output folder is refused; the message names the field and the reason."""


def default_output_root() -> Path:
    """The default output root: ``ffsm_output`` under the node's working directory."""
    return Path.cwd() / 'ffsm_output'


def resolve_output_dir(root: str | os.PathLike, name: str, field: str = 'output_dir',
                       create: bool = True) -> Path:
    """Absolute folder for request name ``name`` inside ``root`` (created and writable).

    Empty ``name``: a fresh timestamped folder ``sweep-YYYYmmdd-HHMMSS-ffffff``.  Each path
    segment must match ``[A-Za-z0-9][A-Za-z0-9._-]*`` (no ``..``, no hidden names), at most
    ``MAX_DEPTH`` segments.  The resolved folder (symlinks followed) must lie inside the
    resolved root.
    """
    return output_target(root, name, field, create).path


@dataclass(frozen=True)
class OutputTarget:
    """A validated output folder: the resolved root and the relative segments below it."""

    root: Path
    parts: tuple[str, ...]
    field: str = 'output_dir'

    @property
    def path(self) -> Path:
        """The absolute folder."""
        return self.root.joinpath(*self.parts)

    def write(self, produce: Callable[[Path], Sequence[os.PathLike | str]],
              last: str = '') -> Path:
        """Run ``produce(staging_folder)`` and move what it wrote into the target folder.

        ``last``: the file moved last (the one whose presence says the output is complete).
        Returns the target folder.  Raises :class:`OutputPathError` when the target cannot be
        reached without following a symbolic link, or is not writable.
        """
        staging = Path(tempfile.mkdtemp(prefix=f'{STAGING}{os.getpid()}-', dir=self.root))
        try:
            produce(staging)
            names = sorted(os.listdir(staging), key=lambda n: (n == last, n))
            with _open_dir(self.root) as root_fd, _walk(root_fd, self.parts, self.field,
                                                       create=True) as target_fd, \
                    _open_dir(staging) as staging_fd:
                for name in names:
                    os.replace(name, name, src_dir_fd=staging_fd, dst_dir_fd=target_fd)
        except OSError as exc:
            raise OutputPathError(f'{self.field}: writing the results failed: '
                                  f'{exc.strerror or exc}') from exc
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        return self.path


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:             # another user's process: alive
        return True
    return True


def remove_stale_staging(root: str | os.PathLike) -> int:
    """Delete the staging folders in ``root`` whose writer is gone; returns how many.

    A staging folder is named ``.partial-<pid>-*`` by :meth:`OutputTarget.write`; one whose
    process no longer runs (a node killed mid-write), or one without a pid (written before the
    pid was part of the name), is partial output that nothing will finish.  It must also be
    older than ``STALE_STAGING_S`` (a writer in another PID namespace sharing the root looks
    gone but is not that slow).  Only directories directly in ``root`` are touched, never
    through a symbolic link.
    """
    removed = 0
    now = time.time()
    try:
        entries = list(os.scandir(root))
    except OSError:
        return 0
    for entry in entries:
        if not entry.name.startswith(STAGING) or not entry.is_dir(follow_symlinks=False):
            continue
        m = _STAGING_PID.match(entry.name)
        if m is not None and (int(m.group(1)) == os.getpid() or _process_alive(int(m.group(1)))):
            continue
        try:
            if now - entry.stat(follow_symlinks=False).st_mtime < STALE_STAGING_S:
                continue
        except OSError:
            continue
        shutil.rmtree(entry.path, ignore_errors=True)
        removed += 1
    return removed


class _Fd:
    """A directory file descriptor as a context manager."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def __enter__(self) -> int:
        return self.fd

    def __exit__(self, *_: object) -> None:
        os.close(self.fd)


def _open_dir(path: os.PathLike | str) -> _Fd:
    return _Fd(os.open(path, os.O_RDONLY | os.O_DIRECTORY))


def _walk(root_fd: int, parts: Sequence[str], field: str, create: bool) -> _Fd:
    """The folder ``root/parts`` opened segment by segment without following any symlink."""
    fd = os.dup(root_fd)
    try:
        for p in parts:
            if create:
                try:
                    os.mkdir(p, 0o755, dir_fd=fd)
                except FileExistsError:
                    pass
            try:
                nxt = os.open(p, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=fd)
            except OSError as exc:
                raise OutputPathError(f'{field}: segment {p!r} is a symbolic link or not a '
                                      f'folder ({exc.strerror or exc}); refused') from exc
            os.close(fd)
            fd = nxt
        return _Fd(fd)
    except BaseException:
        os.close(fd)
        raise


def output_target(root: str | os.PathLike, name: str, field: str = 'output_dir',
                  create: bool = True) -> OutputTarget:
    """Validate ``name`` (see :func:`resolve_output_dir`) and return its :class:`OutputTarget`."""
    root_p = Path(root).expanduser()
    if not root_p.is_absolute():
        root_p = Path.cwd() / root_p
    if not isinstance(name, str):
        raise OutputPathError(f'{field}: expected a string')
    if not name:
        stamp = datetime.now(UTC).strftime('%Y%m%d-%H%M%S-%f')
        name = f'sweep-{stamp}'
    if '\x00' in name or '\\' in name:
        raise OutputPathError(f'{field}: invalid characters in {name!r}')
    rel = PurePosixPath(name)
    if rel.is_absolute() or name.startswith('~'):
        raise OutputPathError(f'{field}: must be a relative name inside the output root, got '
                              f'{name!r}')
    parts = [p for p in rel.parts if p != '.']
    if not parts or len(parts) > MAX_DEPTH:
        raise OutputPathError(f'{field}: expected 1 to {MAX_DEPTH} path segments, got {name!r}')
    for p in parts:
        if p == '..' or not _SEGMENT.match(p):
            raise OutputPathError(f'{field}: segment {p!r} is not allowed (letters, digits, '
                                  "'.', '_', '-'; no '..' or hidden names)")
    try:
        root_p.mkdir(parents=True, exist_ok=True)
        real_root = root_p.resolve(strict=True)
    except OSError as exc:
        raise OutputPathError(f'{field}: output root {str(root_p)!r} is not usable: '
                              f'{exc.strerror or exc}') from exc
    target = real_root.joinpath(*parts)
    # Resolve what exists (symlinks included) and require it to stay inside the root.
    real = target.resolve(strict=False)
    if real != real_root and real_root not in real.parents:
        raise OutputPathError(f'{field}: {name!r} leads outside the output root')
    if real.exists() and not real.is_dir():
        raise OutputPathError(f'{field}: {name!r} exists and is not a folder')
    target = OutputTarget(real_root, tuple(parts), field)
    if not create:
        return target
    remove_stale_staging(real_root)     # a killed writer's staging folder is never finished
    try:
        with _open_dir(real_root) as root_fd, _walk(root_fd, parts, field, True) as fd:
            probe = f'.write-test-{os.getpid()}'
            os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW,
                             0o600, dir_fd=fd))
            os.unlink(probe, dir_fd=fd)
    except OSError as exc:
        raise OutputPathError(f'{field}: cannot write to {name!r} in the output root: '
                              f'{exc.strerror or exc}') from exc
    return target
