"""Writing output files atomically: a temporary file beside the target, renamed at the end, so
an error or an interrupt leaves no half-written image or animation."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .errors import MsppError


@contextmanager
def atomic_output(path: str | Path) -> Iterator[str]:
    """Yield a temporary path in ``path``'s folder; on success it becomes ``path`` with the
    usual file mode (``0666 & ~umask``; mkstemp makes 0600 files), on error it is removed."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=".mspp-", suffix=path.suffix, dir=path.parent.resolve())
    except OSError as exc:
        raise MsppError(f"cannot write {path}: {exc.strerror or exc}") from None
    os.close(fd)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise MsppError(f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_image(image: np.ndarray, path: Path) -> None:
    """Write an ``(H, W, 3|4)`` uint8 image atomically (PNG, JPEG, TIFF, BMP by suffix)."""
    from PIL import Image

    path = Path(path)
    pil = Image.fromarray(image)
    if path.suffix.lower() in (".jpg", ".jpeg", ".bmp"):
        pil = pil.convert("RGB")
    with atomic_output(path) as tmp:
        pil.save(tmp)
