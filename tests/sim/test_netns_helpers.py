"""The test helpers' own contract: what a test read line by line and what finish() reads after
are the whole output, none lost in between (CI of 2026-12-23 failed on a monitor's output that
began mid-line: Popen.communicate() had skipped what readline had buffered)."""
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from netns import finish, wait_for_stderr  # noqa: E402

TWO_AT_ONCE = "import sys; sys.stdout.write('first\\nsecond\\n'); sys.stderr.write('up\\nmore\\n')"


def test_finish_returns_what_readline_left_in_the_buffers():
    p = subprocess.Popen([sys.executable, "-c", TWO_AT_ONCE], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline() == "first\n"  # one write: the wrapper's buffer holds 'second' too
    assert wait_for_stderr(p, "up") == "up\n"
    out, err = finish(p, timeout=60)
    assert (out, err, p.returncode) == ("second\n", "more\n", 0)


def test_finish_writes_the_input_and_kills_a_process_past_its_time():
    p = subprocess.Popen([sys.executable, "-c", "import sys; print(int(sys.stdin.readline()) + 1)"],
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert finish(p, "41\n", timeout=60) == ("42\n", "")
    hung = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        finish(hung, timeout=0.5)
        raise AssertionError("finish returned from a process that never ends")
    except subprocess.TimeoutExpired:
        assert hung.returncode is not None  # killed and reaped
