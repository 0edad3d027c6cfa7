"""Writing files so that a crash never leaves a truncated one behind."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray


def atomic_write(path: Path, write: Callable[[BinaryIO], object]) -> Path:
    """Write ``path`` through ``write(stream)`` on a temporary file, then rename it.

    The temporary file lives in the same folder (so the rename is atomic), is flushed to
    disk before the rename, and gets the usual ``0644`` permissions (``mkstemp`` would
    leave ``0600``). On any error the temporary file is removed and ``path`` is untouched.
    """
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def atomic_savez(path: Path, arrays: dict[str, NDArray]) -> Path:
    """:func:`numpy.savez` (uncompressed) written with :func:`atomic_write`."""
    return atomic_write(path, lambda stream: np.savez(stream, **arrays))  # type: ignore[arg-type]
