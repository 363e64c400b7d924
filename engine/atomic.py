"""One way to write a file that readers may be reading: never half a file.

The data goes to a temporary file beside the target (same file system, so the rename is atomic),
is flushed to disk, and is renamed over the target; a crash at any moment leaves the old file or
the new one, and no temporary file behind. The engine's `norms fmt` and studio, GUARDIAN's runs
and replay shards, DEWS's model files and STATE's outputs all write through here.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_atomically(path: str | Path, data: bytes | str) -> None:
    """Replace ``path`` with ``data`` (text is written as UTF-8)."""
    path = Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(data)
            out.flush()
            os.fsync(out.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
