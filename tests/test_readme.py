"""The README's commands are the ones CI runs: every command line of its bash blocks appears,
as written, in .ci/run or .ci/readme, or is covered by a named test."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: README lines with placeholders (a user's own bag) -> the test that runs the same command.
COVERED_BY_TESTS = {
    "ratslam2 import bag my_run.bag": "tests/analysis/test_import_bag.py",
    "ratslam2 compare --scenarios my_run.npz": "tests/analysis/test_import_bag.py",
    'pip install -e ".[bag]"': "tests/analysis/test_import_bag.py",
}


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    lines = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        lines += [line.strip() for line in block.splitlines()
                  if line.strip() and not line.strip().startswith("#")]
    return lines


def test_every_readme_command_runs_in_ci_or_a_test():
    ci = (ROOT / ".ci" / "run").read_text() + (ROOT / ".ci" / "readme").read_text()
    commands = _readme_commands()
    assert len(commands) >= 10  # the blocks were found
    missing = []
    for line in commands:
        covered = [t for prefix, t in COVERED_BY_TESTS.items() if line.startswith(prefix)]
        if covered:
            assert (ROOT / covered[0]).is_file()
        elif line not in ci:
            missing.append(line)
    assert not missing, f"README commands no CI step runs: {missing}"


def test_the_readme_states_the_main_job_s_measured_time():
    text = (ROOT / "README.md").read_text()
    assert "TIME_" not in text and "MEASURED_NOTE" not in text
    assert re.search(r"`ratslam2 compare` \d+ s", text)
