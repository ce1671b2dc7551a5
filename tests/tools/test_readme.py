"""The README's example commands run as written (issue 14), from a scratch directory, with
build/bin standing for the build tree's tools."""
import json
import os
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))


def example_commands():
    text = (ROOT / "README.md").read_text()
    block = text[text.index("Example (after `make`"):].split("\n\n")[1]
    joined = re.sub(r"\\\n\s*", "", block)  # continuation lines
    return [re.sub(r"\s+#.*$", "", line).strip() for line in joined.splitlines() if line.strip()]


def test_readme_example_runs_as_written(tmp_path):
    cmds = example_commands()
    assert len(cmds) == 2 and all(c.startswith("build/bin/") for c in cmds), cmds
    for c in cmds:
        res = subprocess.run(c.replace("build/bin/", f"{BUILD}/bin/"), shell=True, cwd=tmp_path, capture_output=True,
                             text=True, timeout=120)
        assert res.returncode == 0, (c, res.stderr)
    out = json.loads(res.stdout)
    assert out["order"] == 8 and "m80" in out["moments"] and len(out["L_moments"]["m00"]) == 6, list(out)
