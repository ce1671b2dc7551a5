"""The host tools install on their own (issue 14): `pip install ./host` into a clean venv
(no build tree on its path) gives working phomo-log, phomo-plot and phomo-monitor, with the
message types generated at build time and packaged."""
import os
import subprocess
import sys
import venv
from pathlib import Path

import lcm

ROOT = Path(__file__).resolve().parents[2]


def test_pip_install_host_into_a_clean_venv(tmp_path):
    env_dir = tmp_path / "v"
    venv.create(env_dir, with_pip=True)
    pip = subprocess.run([env_dir / "bin" / "pip", "install", "-q", ROOT / "host"], capture_output=True, text=True,
                         timeout=600)
    assert pip.returncode == 0, pip.stderr
    packaged = list((env_dir / "lib").glob("python*/site-packages/phomo_host/_lcmtypes/phomo/twist_t.py"))
    assert packaged, "the generated types are packaged"
    log = tmp_path / "t.lcmlog"
    sys.path.insert(0, str(Path(os.environ.get("PHOMO_BUILD", ROOT / "build")) / "python"))
    from phomo import twist_t
    t = twist_t()
    t.frame_id, t.linear, t.angular, t.instance = "camera", [0.1, 0, 0], [0, 0, 0], 7
    f = lcm.EventLog(str(log), "w", overwrite=True)
    f.write_event(1, "PHOMO_TWIST", t.encode())
    f.close()
    env = {k: v for k, v in os.environ.items() if k not in ("PHOMO_BUILD", "PYTHONPATH")}
    for tool in ("phomo-log", "phomo-plot", "phomo-monitor", "phomo-shards"):
        v = subprocess.run([env_dir / "bin" / tool, "--version"], capture_output=True, text=True, env=env, cwd=tmp_path)
        assert v.returncode == 0 and v.stdout.strip() == f"{tool} 0.4.0", v.stderr
    info = subprocess.run([env_dir / "bin" / "phomo-log", "info", log, "--json"], capture_output=True, text=True, env=env,
                          cwd=tmp_path)
    assert info.returncode == 0, info.stderr
    assert '"type": "twist_t"' in info.stdout
