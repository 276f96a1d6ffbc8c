"""Without a usable OpenGL platform the user is told what to install (real failure: OSMesa
is requested in a subprocess; skipped where libOSMesa happens to be installed)."""

import ctypes.util
import os
import subprocess
import sys

import pytest


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is not None, reason="OSMesa is installed")
def test_missing_platform_says_what_to_install(tmp_path):
    env = {**os.environ, "PYOPENGL_PLATFORM": "osmesa"}
    code = (
        "import sys\n"
        "from jcor.cli import main\n"
        f"sys.exit(main(['render', 'small', '-o', {str(tmp_path / 'out')!r}, '--no-progress']))\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 1
    assert "apt-get install libegl1 libgl1-mesa-dri" in r.stderr
    assert "libosmesa6" in r.stderr and "PYOPENGL_PLATFORM=osmesa" in r.stderr
    assert "Traceback" not in r.stderr
