"""Size limits of the code (issue 18's house rules): no module over 400 lines, no class over 250, no function
over 60, docstrings (every bare string statement) excluded; over ``lcd``, ``lcd_env`` and ``agents``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIMITS = {"module": 400, "class": 250, "function": 60}
FILES = sorted(p for package in ("lcd", "lcd_env", "agents") for p in (ROOT / package).rglob("*.py"))


def _docstring_lines(tree: ast.AST) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Expr)
            and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str)
        ):
            lines.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
    return lines


def oversized(path: Path) -> list[str]:
    """What in ``path`` is over :data:`LIMITS`, as 'kind name: lines' (docstrings not counted)."""
    text = path.read_text()
    tree = ast.parse(text, filename=str(path))
    docs = _docstring_lines(tree)
    out = []
    n = len(set(range(1, len(text.splitlines()) + 1)) - docs)
    if n > LIMITS["module"]:
        out.append(f"module {path.name}: {n}")
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            kind = "class" if isinstance(node, ast.ClassDef) else "function"
            n = len(set(range(node.lineno, (node.end_lineno or node.lineno) + 1)) - docs)
            if n > LIMITS[kind]:
                out.append(f"{kind} {node.name}: {n}")
    return out


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_class_or_function_is_over_its_size(path):
    assert not oversized(path), (
        f"{path.relative_to(ROOT)} over {LIMITS} (docstrings excluded): {oversized(path)}"
    )


def test_the_size_check_counts_code_not_docstrings(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(60))
    src = tmp_path / "m.py"
    src.write_text(f'"""Module."""\n\n\ndef f():\n    """Doc\n\n    more doc.\n    """\n{body}\n')
    assert oversized(src) == [
        "function f: 61"
    ]  # the def line and 60 statements; the 4 docstring lines not counted
    src.write_text(f"def f():\n{body[: body.rindex(chr(10))]}\n")
    assert oversized(src) == []
