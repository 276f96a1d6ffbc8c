"""The peer environment: a separate venv with aniposelib, and one for Pose2Sim on request.

aniposelib pins its own OpenCV build (non-headless ``opencv-contrib-python``) and may want other
numpy/OpenCV versions than jcor, so peers live in their own venv, made here from PyPI with pip,
and are run as subprocesses that read the benchmark's input files (npz) and write their
outputs (npz/json). Both sides therefore work on identical data in the same run.

    python -m benchmarks.peers [--venv DIR] [--pose2sim]   # create / check the venv

The default venv is ``benchmarks/.peer-venv`` (ignored by git); override it with the
``JCOR_PEER_VENV`` environment variable or ``--venv``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
import tempfile
import venv
from dataclasses import dataclass
from pathlib import Path

log = logging.getLogger(__name__)

HERE = Path(__file__).resolve().parent
DEFAULT_VENV = HERE / ".peer-venv"
PEER_PACKAGES = ("aniposelib",)
INSTALL_TIMEOUT_S = 1200
POSE2SIM_NOTE = (
    "not installed (install on request: `python -m benchmarks.peers --pose2sim`; it pulls "
    "opencv-python, PySide6, OpenSim, openvino and onnxruntime, so it gets a venv of its own)"
)


@dataclass(frozen=True)
class PeerEnv:
    """Where the peers run, and why one is unavailable.

    Attributes
    ----------
    python : Path or None
        The venv's interpreter; None when the venv could not be made.
    versions : dict
        Package -> version inside the venv (``"not installed"`` when absent).
    problems : dict
        Package -> one-line reason it is unavailable.
    """

    python: Path | None
    versions: dict
    problems: dict

    def available(self, package: str) -> bool:
        return self.python is not None and package not in self.problems

    def reason(self, package: str) -> str:
        return self.problems.get(package, "venv missing")


def venv_dir(path: str | os.PathLike | None = None) -> Path:
    return Path(path or os.environ.get("JCOR_PEER_VENV") or DEFAULT_VENV)


def _python(vdir: Path) -> Path:
    return vdir / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def _pip(python: Path, *args: str, timeout: float = INSTALL_TIMEOUT_S) -> tuple[bool, str]:
    try:
        proc = subprocess.run(
            [str(python), "-m", "pip", "--disable-pip-version-check", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )
    except subprocess.TimeoutExpired:
        return False, f"pip {' '.join(args)} timed out after {timeout:.0f} s"
    tail = (proc.stderr or proc.stdout).strip().splitlines()
    return proc.returncode == 0, (tail[-1] if tail else "")


_VERSIONS = r"""
import json
from importlib import metadata
out = {}
for n in ["aniposelib", "pose2sim", "numpy", "scipy", "opencv-contrib-python",
          "opencv-python", "opencv-contrib-python-headless", "numba"]:
    try:
        out[n] = metadata.version(n)
    except metadata.PackageNotFoundError:
        pass
print(json.dumps(out))
"""


def _versions(python: Path) -> dict:
    proc = subprocess.run(
        [str(python), "-c", _VERSIONS], capture_output=True, text=True, timeout=120, check=False
    )
    try:
        return json.loads(proc.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return {}


def _imports(python: Path, module: str) -> str | None:
    """None if ``module`` imports in the venv, else the last line of the error."""
    proc = subprocess.run(
        [str(python), "-c", f"import {module}"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    if proc.returncode == 0:
        return None
    tail = proc.stderr.strip().splitlines()
    return tail[-1] if tail else f"import {module} failed"


def ensure_peers(path: str | os.PathLike | None = None, *, install: bool = True) -> PeerEnv:
    """Make (or reuse) the peer venv and report what is usable.

    Parameters
    ----------
    path : path, optional
        The venv folder (default :func:`venv_dir`).
    install : bool
        Create the venv and pip-install missing peers; False only inspects.
    """
    vdir = venv_dir(path)
    py = _python(vdir)
    problems: dict[str, str] = {}
    if not py.exists():
        if not install:
            return PeerEnv(None, {}, {p: f"no peer venv at {vdir}" for p in PEER_PACKAGES})
        log.info("creating the peer venv %s", vdir)
        try:
            venv.EnvBuilder(with_pip=True, clear=False).create(vdir)
        except (OSError, subprocess.CalledProcessError) as exc:
            reason = f"could not create venv {vdir}: {exc}"
            return PeerEnv(None, {}, {p: reason for p in PEER_PACKAGES})
    modules = {"aniposelib": "aniposelib"}
    for pkg in PEER_PACKAGES:
        if _imports(py, modules[pkg]) is None:
            continue
        if not install:
            problems[pkg] = f"{pkg} not installed in {vdir}"
            continue
        log.info("pip install %s into %s", pkg, vdir)
        ok, msg = _pip(py, "install", pkg)
        if not ok:
            problems[pkg] = f"pip install {pkg} failed: {msg}"
            continue
        err = _imports(py, modules[pkg])
        if err is not None:
            problems[pkg] = f"{pkg} installed but does not import: {err}"
    return PeerEnv(py, _versions(py), problems)


def ensure_pose2sim(path: str | os.PathLike | None = None, *, install: bool = False) -> PeerEnv:
    """Pose2Sim in a venv of its own, nested in the peer venv's folder.

    Its dependencies include ``opencv-python`` (which would overwrite aniposelib's
    ``opencv-contrib-python`` module), PySide6, OpenSim, openvino and onnxruntime, so it is
    only installed on request (``install=True``, ``python -m benchmarks.peers --pose2sim``).
    Only its triangulation (``Pose2Sim.common.weighted_triangulation``) takes arrays.
    """
    vdir = venv_dir(path) / "pose2sim-venv"
    py = _python(vdir)
    if not py.exists():
        if not install:
            return PeerEnv(None, {}, {"pose2sim": POSE2SIM_NOTE})
        try:
            venv.EnvBuilder(with_pip=True).create(vdir)
        except (OSError, subprocess.CalledProcessError) as exc:
            return PeerEnv(None, {}, {"pose2sim": f"could not create venv {vdir}: {exc}"})
    problems = {}
    if _imports(py, "Pose2Sim.common") is not None:
        if install:
            ok, msg = _pip(py, "install", "pose2sim")
            if not ok:
                problems["pose2sim"] = f"pip install pose2sim failed: {msg}"
        else:
            problems["pose2sim"] = f"pose2sim not installed in {vdir}"
        if "pose2sim" not in problems and (err := _imports(py, "Pose2Sim.common")) is not None:
            problems["pose2sim"] = f"pose2sim installed but does not import: {err}"
    return PeerEnv(py, _versions(py), problems)


def run_peer(env: PeerEnv, script: str, inputs: dict, timeout: float = 1800) -> dict:
    """Run ``script`` in the peer venv on ``inputs`` (arrays, saved as npz).

    The script gets two arguments, the input ``.npz`` and an output ``.npz`` path, and must
    write its results there. Returns the output arrays (0-d ones as Python scalars).

    Raises
    ------
    RuntimeError
        When the peer process fails (its stderr tail is in the message).
    """
    import numpy as np

    if env.python is None:
        raise RuntimeError("no peer venv")
    with tempfile.TemporaryDirectory(prefix="jcor-peer-") as tmp:
        src, dst, code = Path(tmp) / "in.npz", Path(tmp) / "out.npz", Path(tmp) / "peer.py"
        np.savez(src, **inputs)
        code.write_text(script, encoding="utf-8")
        proc = subprocess.run(
            [str(env.python), str(code), str(src), str(dst)],
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )
        if proc.returncode != 0 or not dst.exists():
            tail = "\n".join(proc.stderr.strip().splitlines()[-5:])
            raise RuntimeError(f"peer process failed (exit {proc.returncode}): {tail}")
        with np.load(dst) as out:
            return {k: (out[k].item() if out[k].ndim == 0 else out[k]) for k in out.files}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--venv", default=None, help=f"venv folder (default {DEFAULT_VENV})")
    ap.add_argument("--pose2sim", action="store_true", help="also try to install Pose2Sim")
    ap.add_argument("--check", action="store_true", help="inspect only, install nothing")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    env = ensure_peers(args.venv, install=not args.check)
    p2s = ensure_pose2sim(args.venv, install=args.pose2sim and not args.check)
    for e in (env, p2s):
        log.info("python: %s", e.python)
        log.info("versions: %s", json.dumps(e.versions))
        for pkg, why in e.problems.items():
            log.info("%s unavailable: %s", pkg, why)
    return 0 if env.available("aniposelib") else 1


if __name__ == "__main__":
    sys.exit(main())
