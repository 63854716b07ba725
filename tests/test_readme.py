"""The README's short example runs as printed, with the names it shows."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_short_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # it writes out/traj.png
    text = README.read_text(encoding="utf-8")
    code = re.search(r"## A short example\n\n```python\n(.*?)```", text, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    assert scope["sol"].success
    assert scope["table"].check().ok
    assert abs(scope["sol"].trajectory.qd).max() <= 2.0 + 1e-6  # the replaced velocity limit
    assert (tmp_path / "out" / "traj.png").stat().st_size > 0


def _commands(section: str) -> list[str]:
    text = README.read_text(encoding="utf-8")
    body = re.search(rf"## {section}\n(.*?)\n## ", text, re.S).group(1)
    return re.findall(r"```bash\n(.*?)\n```", body, re.S)


def test_ci_runs_the_readmes_test_command_exactly():
    (test_command,) = _commands("Tests")
    ci = (README.parent / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert test_command in ci, (test_command, ci)
    (run_command,) = _commands("Install and run")  # the run command needs no test extra
    assert "pip install -e . &&" in run_command and "[test" not in run_command
