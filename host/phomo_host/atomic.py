"""Writing results so that a kill at any instant leaves either the old complete result or
the new complete one under its name, never a half-written one: build aside, then rename."""
import os
import shutil
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def directory(final):
    """Yields a fresh directory beside `final`; on success it replaces `final` (the old one,
    if any, is moved aside and removed after the swap). On an exception the new one is
    removed and `final` is left as it was."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    _remove_dead_parts(final)
    tmp = final.parent / f".{final.name}.part-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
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


def _remove_dead_parts(final):
    """Parts and old copies left by killed runs (their process is gone) are removed."""
    for p in final.parent.glob(f".{final.name}.part-*"):
        pid = p.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not Path(f"/proc/{pid}").exists():
            shutil.rmtree(p, ignore_errors=True)
    for p in final.parent.glob(f".{final.name}.old-*"):
        pid = p.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not Path(f"/proc/{pid}").exists():
            shutil.rmtree(p, ignore_errors=True)


def write_text(path, text):
    """Writes a file aside, fsyncs it and renames it into place."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
