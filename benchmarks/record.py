"""Recording benchmark results: the machine, a section of RESULTS.md, and raw JSON."""

from __future__ import annotations

import os
import platform
import re
from importlib import metadata
from pathlib import Path

from jcor.fileio import write_json, write_text_atomic

HERE = Path(__file__).resolve().parent
RESULTS_MD = HERE / "RESULTS.md"
RAW_DIR = HERE / "results"
HEADER = (
    "# Benchmark results\n\n"
    "Each section is written by the benchmark named in it (`python -m benchmarks.<name>`), "
    "on the machine it names; figures are medians of repeated runs with their spread.\n"
)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info(
    packages=("numpy", "scipy", "nlopt", "opencv-contrib-python-headless", "pycolmap", "pyrender"),
) -> dict:
    """CPU, cores, Python and library versions."""
    versions = {}
    for name in packages:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "versions": versions,
    }


def machine_line(info: dict) -> str:
    libs = ", ".join(f"{k} {v}" for k, v in info["versions"].items())
    return f"Machine: {info['cpu']}, {info['cores']} cores, Python {info['python']}; {libs}."


def _cell(value) -> str:
    """A table cell, with ``|`` escaped so that it does not split the cell."""
    return str(value).replace("|", "\\|")


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def record(name: str, title: str, body_md: str, raw: dict) -> Path:
    """Replace the section ``## title`` of RESULTS.md and write ``results/<name>.json``."""
    text = RESULTS_MD.read_text(encoding="utf-8") if RESULTS_MD.exists() else HEADER
    section = f"## {title}\n\n{body_md.strip()}\n"
    pattern = re.compile(rf"^## {re.escape(title)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _m: section + "\n", text).rstrip() + "\n"
    else:
        text = text.rstrip() + "\n\n" + section
    write_text_atomic(RESULTS_MD, text)
    write_json(RAW_DIR / f"{name}.json", raw)
    return RESULTS_MD
