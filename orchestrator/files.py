"""Files and the errors they raise: an OS error that names no file is given the path it was about."""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path


@contextmanager
def naming(path: str | Path):
    """OS errors raised inside carry `path` when they name no file (a failed write to an
    open file does not), so that the user is told which file or folder failed."""
    try:
        yield
    except OSError as error:
        if error.filename is None and error.errno is not None:
            raise OSError(error.errno, error.strerror, str(path)) from error
        raise
