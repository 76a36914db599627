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


def read_csv_exact(path, **options):
    """pandas.read_csv with every float read back exactly as written (repr round trip), so a
    design read from a results file scores as it did. pandas 3 parses so by default; pandas 2's
    default parser may be an ulp off, and its round-trip parser is asked for by name."""
    import pandas as pd
    if int(pd.__version__.split(".")[0]) < 3:
        options.setdefault("float_precision", "round_trip")
    return pd.read_csv(path, **options)


def quoted_cell(text) -> str:
    """A file's cell as an error message quotes it: characters a terminal would not show come as
    escapes, and a NUL byte is named, so a message never echoes '1<NUL>1' as '11'."""
    text = str(text)
    shown = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return f"'{shown}'" + (" (it holds a NUL byte: is the file binary or corrupted?)" if "\x00" in text else "")
