"""Packages the LCM message types with the host tools: at build time, lcm-gen (from the
lcm wheel the build requires, or the system's) generates the Python types from
../firmware/lcmtypes into phomo_host/_lcmtypes, so `pip install ./host` needs no build
tree. An editable install (make setup) finds them in the build tree instead."""
import glob
import os
import shutil
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = os.path.dirname(os.path.abspath(__file__))
LCM_DIR = os.path.join(HERE, "..", "firmware", "lcmtypes")


class BuildWithTypes(build_py):
    def run(self):
        super().run()
        files = sorted(glob.glob(os.path.join(LCM_DIR, "*.lcm")))
        if not files:
            raise SystemExit(f"phomo-host: no message definitions in {LCM_DIR} (install from the repository's host/)")
        gen = shutil.which("lcm-gen")
        if gen is None:
            raise SystemExit("phomo-host: lcm-gen not found (the lcm wheel provides it)")
        out = os.path.join(self.build_lib, "phomo_host", "_lcmtypes")
        os.makedirs(out, exist_ok=True)
        subprocess.run([gen, "--python", "--ppath", out, *files], check=True)


setup(cmdclass={"build_py": BuildWithTypes})
