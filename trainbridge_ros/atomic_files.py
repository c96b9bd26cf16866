"""Output files written whole or not at all, with a failure that names the file.

Every tool's results (CSV, JSON, Markdown, figures) go through a temporary file in the same folder that is
renamed over the target once complete: a full disk, a crash or Ctrl-C leaves the old file or none, never half
of one (a truncated PNG or JSON looks like a result). The temporary file is removed when the write fails.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


def replace_atomically(path: Path, write: Callable[[IO[bytes]], None], durable: bool = True) -> None:
    """Run write(file) on a temporary file beside `path`, then rename it over `path`.

    durable: fsync before the rename, so the new content survives a power cut too (a resumable store needs
    it; a file rewritten many times a second may skip it).

    Raises:
        OSError: with `path` as its filename (e.g. "No space left on device: 'out/sweep.csv'").
    """
    path = Path(path)
    # one name per process and thread; created with the umask's permissions, as open() would (mkstemp: 0600)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            if durable:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_atomic(path: Path, text: str, durable: bool = True) -> None:
    """Replace `path` by `text` (UTF-8) so that a reader sees the old or the new content, never half of it."""
    data = text.encode("utf-8")
    replace_atomically(path, lambda fh: fh.write(data), durable)


def save_figure_atomic(fig: Any, path: Path, **savefig_kwargs: Any) -> None:
    """matplotlib's savefig through a temporary file (the format from the target's suffix)."""
    fmt = Path(path).suffix.lstrip(".") or None
    replace_atomically(path, lambda fh: fig.savefig(fh, format=fmt, **savefig_kwargs))
