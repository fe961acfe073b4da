"""Write files so that a failure or an interruption never leaves a partial or corrupt output behind.

The writer fills a temporary file beside the target, ``.NAME.aogpu-tmp-XXXXXXXX[.ext]``, and
renames it onto the target only when it is complete. On an error, Ctrl-C or SIGTERM the
temporary is removed. SIGKILL cannot be caught, so the next write of the same target removes
temporaries of that target older than :data:`STALE_SECONDS`: regular files of this user whose
name is exactly that pattern for that target (or the ``.NAME.XXXXXXXX.tmp[.ext]`` that earlier
versions used). Anything else in the folder, and a fresh temporary (another writer's, still
working), is left alone.
"""

from __future__ import annotations

import os
import re
import secrets
import stat
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Optional

from .errors import OutputError
from .interrupt import deferred, test_pause

TMP_MARK = ".aogpu-tmp-"
#: a temporary of the same target older than this (seconds, by mtime) is a leftover
STALE_SECONDS = 60.0


def temp_pattern(target_name: str) -> "re.Pattern[str]":
    """The names of this target's temporaries: these, and the mkstemp names earlier versions used."""
    name = re.escape(target_name)
    ext = r"(?:\.[A-Za-z0-9]{1,16})?"
    return re.compile(rf"\.{name}(?:\.aogpu-tmp-[0-9a-f]{{8}}|\.[a-z0-9_]{{8}}\.tmp){ext}")


def remove_stale(folder: os.PathLike | str, target_name: str, now: Optional[float] = None) -> list[Path]:
    """Remove ``target_name``'s temporaries in ``folder`` older than :data:`STALE_SECONDS`;
    returns the paths removed. Errors (a folder that can't be listed, a file gone meanwhile)
    are not this write's failure and are passed over."""
    pattern = temp_pattern(target_name)
    prefix = f".{target_name}."
    now = time.time() if now is None else now
    uid = os.getuid() if hasattr(os, "getuid") else None
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(prefix) or not pattern.fullmatch(entry.name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if not stat.S_ISREG(st.st_mode) or (uid is not None and st.st_uid != uid):
                continue
            if now - st.st_mtime > STALE_SECONDS:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


def _create_temp(target: Path, parent: Path, suffix: str) -> Path:
    for _ in range(100):
        tmp = parent / f".{target.name}{TMP_MARK}{secrets.token_hex(4)}{suffix}"
        try:
            # Mode 0666 less the umask: the file gets the permissions a plain open() gives.
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(f"cannot write {target}: {exc.strerror or exc}") from None
        os.close(fd)
        return tmp
    raise OutputError(f"cannot write {target}: no free temporary name in {parent}")


@contextmanager
def atomic_paths(*targets: tuple[os.PathLike | str, str]) -> Iterator[list[Path]]:
    """Yield a temporary path beside each ``(path, suffix)``; rename them onto their paths, in
    order, only when the block succeeds, and remove them otherwise.

    ``suffix`` keeps an extension some writers insist on (``np.savez`` appends ``.npz``). The
    renames are one step a signal cannot split (it is delivered after the last one).
    """
    resolved = []
    for path, suffix in targets:
        target = Path(path)
        parent = target.parent if str(target.parent) else Path(".")
        if not parent.is_dir():
            raise OutputError(f"cannot write {target}: folder {parent} does not exist")
        resolved.append((target, parent, suffix))
    first = resolved[0][0]
    tmps: list[Path] = []
    committed = False
    try:
        with deferred():  # a signal between creating a temporary and recording it would leave it
            for target, parent, suffix in resolved:
                remove_stale(parent, target.name)
                tmps.append(_create_temp(target, parent, suffix))
        try:
            yield list(tmps)
        except OSError as exc:  # the writer failed (disk full, quota, I/O error)
            raise OutputError(f"cannot write {first}: {exc.strerror or exc}") from None
        test_pause("write")
        with deferred():
            for tmp, (target, _, _) in zip(tmps, resolved):
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise OutputError(f"cannot write {target}: {exc.strerror or exc}") from None
            committed = True
    finally:
        if not committed:
            with deferred():
                for tmp in tmps:
                    try:
                        tmp.unlink()
                    except FileNotFoundError:
                        pass


@contextmanager
def atomic_path(path: os.PathLike | str, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    ``suffix`` keeps an extension some writers insist on (``np.savez`` appends ``.npz``).
    """
    with atomic_paths((path, suffix)) as (tmp,):
        yield tmp
