"""Writing a file so that it is either the old one or the whole new one.

Long jobs (sweeps, calibration) and the files users load (calibrations, gains)
are written through a temporary file in the same folder, flushed to disk and
renamed over the final name (``os.replace``, atomic on POSIX); the folder is
synced too, so the rename survives a crash. A killed process leaves at worst a
hidden ``.<name>.*.tmp`` file, never a half-written file under the real name.
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

_UMASK = os.umask(0)
os.umask(_UMASK)  # read once: setting it to read it would race with files other threads create


def make_folder(parent: Path, prefix: str) -> Path:
    """A new, uniquely named folder in ``parent`` with the usual permissions (0777 less the
    umask), not the private 0700 of ``tempfile.mkdtemp``: a staging folder that is renamed into
    place when complete."""
    folder = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    os.chmod(folder, 0o777 & ~_UMASK)
    return folder


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename, folder fsync).

    The file gets the usual permissions (0666 less the process's umask at import), not the private
    ones of a temporary file. On any error the temporary file is removed and
    ``path`` is left as it was.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o666 & ~_UMASK)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def write_text(path: str | Path, text: str) -> None:
    """:func:`write_bytes` of ``text`` in UTF-8."""
    write_bytes(path, text.encode("utf-8"))


def write_figure(path: str | Path, fig, dpi: int) -> None:
    """:func:`write_bytes` of a matplotlib figure, in the format of the file name's suffix."""
    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip("."), dpi=dpi)
    write_bytes(path, buf.getvalue())
