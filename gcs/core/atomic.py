"""Atomic file output: a reader sees the old file or the whole new one, never half of one."""

from __future__ import annotations

import os
import secrets
from pathlib import Path

#: Permissions asked for a new file; the process umask takes away from them, as for any file
#: ``open(path, "w")`` creates (plans are shared with QGroundControl users: not 0600).
_NEW_FILE_MODE = 0o666


def _create_temp(folder: Path, name: str) -> tuple[int, Path]:
    """A new, empty, exclusively created temporary file next to ``name`` in ``folder``."""
    for _ in range(100):
        tmp = folder / f".{name}.{secrets.token_hex(4)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, _NEW_FILE_MODE), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name for {folder / name}")


def write_atomic(path: str | os.PathLike, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename.

    The parent folder is created if needed. Text is written as UTF-8. The file's permissions
    follow the umask. Returns the path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = _create_temp(path.parent, path.name)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
