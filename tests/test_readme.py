"""The README's contract with a fresh machine, and the CI script that runs it."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _first_block() -> list[str]:
    text = (ROOT / "README.md").read_text()
    first = re.search(r"```(?:bash|sh)?\n(.*?)```", text, re.S)
    assert first, "README.md must open with a fenced code block"
    assert text.index("```") < text.index("\n## "), "the code block must come before any section"
    return [line for line in first.group(1).splitlines() if line.strip()]


def test_readme_opens_with_exactly_two_commands():
    lines = _first_block()
    assert len(lines) == 2, lines
    assert "exotwin demo" in lines[0] and "pytest" in lines[1]
    assert all(line.startswith("bash scripts/setup.sh") for line in lines)


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    assert _first_block()[1] in ci


def test_setup_installs_cpu_torch_first():
    setup = (ROOT / "scripts" / "setup.sh").read_text()
    assert setup.index("torch==2.13.0") < setup.index('-e ".[dev]"')
