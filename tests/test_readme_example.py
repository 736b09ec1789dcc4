"""The README's engine example runs as written and finds a plan."""
from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_engine_example_runs(capsys):
    text = README.read_text()
    section = text[text.index("## Your own problem"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    sol = scope["solution"]
    assert sol.solved and [a.name for a in sol.plan] == ["take", "put"]
    x = sol.plan[1].args[1]
    assert ((x - 0.5) ** 2).sum() ** 0.5 > 0.3
    assert "take" in capsys.readouterr().out
