"""Writing results so that a kill at any instant leaves either the old complete result or
the new complete one under its name, never a half-written one: build aside, then rename."""
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def directory(final):
    """Yields a fresh directory beside `final`; on success it replaces `final` (the old one,
    if any, is moved aside and removed after the swap). On an exception the new one is
    removed and `final` is left as it was."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.part-", dir=final.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if final.exists():
        old = final.parent / f".{final.name}.old-{os.getpid()}"
        os.replace(final, old)
    os.replace(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_text(path, text):
    """Writes a file aside, fsyncs it and renames it into place."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
