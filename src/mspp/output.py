"""Writing output files atomically: a temporary file beside the target, renamed at the end, so
an error or an interrupt leaves no half-written image or animation."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_output(path: str | Path) -> Iterator[str]:
    """Yield a temporary path in ``path``'s folder; on success it becomes ``path`` with the
    usual file mode (``0666 & ~umask``; mkstemp makes 0600 files), on error it is removed."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=".mspp-", suffix=path.suffix, dir=path.parent.resolve())
    os.close(fd)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
