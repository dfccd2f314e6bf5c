"""The README's Python examples run as written (the brief: examples that run as written)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_readme_has_python_examples() -> None:
    """The README keeps at least the steady, the gait-cycle and the wear examples."""
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_smoke_readme_example_runs(
    index: int, capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each ```python block executes and prints finite numbers (in a scratch folder: one writes a file)."""
    monkeypatch.chdir(tmp_path)
    exec(compile(BLOCKS[index], f"README.md block {index}", "exec"), {})
    printed = capsys.readouterr().out.split()
    assert printed, "the example printed nothing"
    numbers = [float(tok.strip(",")) for tok in printed[:2] if re.fullmatch(r"[-+0-9.eE]+,?", tok)]
    assert numbers and all(x == x and abs(x) < float("inf") for x in numbers)
