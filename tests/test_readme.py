"""The README's short example runs as printed, with the names it shows."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_short_example_runs():
    text = README.read_text(encoding="utf-8")
    code = re.search(r"## A short example\n\n```python\n(.*?)```", text, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    assert scope["sol"].success
    assert scope["table"].check().ok
    assert abs(scope["sol"].trajectory.qd).max() <= 2.0 + 1e-6  # the replaced velocity limit
