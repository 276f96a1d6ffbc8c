"""The README stays true: CI runs exactly its test command, and its Python example runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```\n(python3 -m venv[^\n]*)\n```", text)


def _readme_section(title: str) -> str:
    text = (ROOT / "README.md").read_text()
    return text.split(f"\n## {title}\n", 1)[1].split("\n## ", 1)[0]


def test_readme_starts_with_the_demo_and_the_test_command():
    demo, tests = _readme_commands()[:2]
    assert demo.endswith("jcor demo")
    assert "pip install -e '.[test]'" in tests and tests.endswith("pytest")


def test_ci_runs_exactly_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert _readme_commands()[1] in ci


def test_readme_python_example_prints_what_the_readme_shows(tmp_path, monkeypatch, capsys):
    """The "From Python" snippet, run on a C3D of the default synthetic hand."""
    import numpy as np

    from recon.formats import write_trajectory
    from recon.trajectory import Trajectory
    from synth_render.hand import HandModel

    section = _readme_section("From Python")
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    shown = re.search(r"prints:\n\n```\n(.*?)```", section, re.S).group(1)
    angles = np.linspace(0.0, 1.0, 200)[:, None] * [70.0, 100.0, 80.0]  # DIP, PIP, MCP flex
    markers = HandModel().markers_wrist(angles)
    positions = np.stack(list(markers.values()), axis=1)
    traj = Trajectory(markers=tuple(markers), positions=positions, rate_hz=120.0)
    write_trajectory(tmp_path / "trial.c3d", traj)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert capsys.readouterr().out == shown
