"""The README's Python example runs as written (in a scratch folder)."""

import os
import re
from pathlib import Path

README = Path(__file__).resolve().parents[3] / "README.md"


def test_the_readme_example_runs(tmp_path, capsys):
    text = README.read_text()
    section = text[text.index("\n## Python\n"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        exec(compile(code, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)
    printed = capsys.readouterr().out.split()
    assert printed[:3] == ["(2,", "180,", "320)"], printed
    assert int(printed[3]) > 0
    assert (tmp_path / "runs/py/localize/refined.tum").is_file()
