"""The README's library example runs as written (with a short duration)."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_library_example_runs(capsys):
    text = README.read_text()
    section = text[text.index("## Library API") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert "DURATION = 40.0" in code
    exec(
        compile(code.replace("DURATION = 40.0", "DURATION = 0.5"), "README", "exec"), {}
    )
    out = capsys.readouterr().out
    assert "theta_hat - theta (m):" in out
