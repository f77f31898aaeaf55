"""The import contract: ``agents`` -> ``lcd_env`` -> ``lcd``, and ``lcd`` needs no RL package.

Read from the source (every ``import`` and ``from ... import`` statement,
including those inside functions), so an import that only runs on some path
still counts.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {
    "lcd": {"gymnasium", "stable_baselines3", "sb3_contrib", "ray", "lcd_env", "agents"},
    "lcd_env": {"stable_baselines3", "sb3_contrib", "ray", "agents"},
}


def imported_packages(path: Path) -> set[str]:
    """The top-level packages ``path`` imports (relative imports are inside its own package)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_module_imports_a_layer_above_it(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"no modules under {package}/"
    bad = {
        str(f.relative_to(ROOT)): sorted(imported_packages(f) & FORBIDDEN[package])
        for f in files
        if imported_packages(f) & FORBIDDEN[package]
    }
    assert not bad, f"{package} imports what it must not: {bad}"


def test_the_contract_sees_imports_inside_functions(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("def f():\n    import gymnasium as gym\n    from ray.util import x\n    from . import y\n")
    assert imported_packages(src) == {"gymnasium", "ray"}
