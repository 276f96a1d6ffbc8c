"""The README's commands and CI stay in step: CI runs exactly the README's test command."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```\n(python3 -m venv[^\n]*)\n```", text)


def test_readme_starts_with_the_demo_and_the_test_command():
    demo, tests = _readme_commands()[:2]
    assert demo.endswith("jcor demo")
    assert "pip install -e '.[test]'" in tests and tests.endswith("pytest")


def test_ci_runs_exactly_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert _readme_commands()[1] in ci
