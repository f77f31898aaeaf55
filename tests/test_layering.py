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
# ``python -m lcd`` hands over to the command line in ``agents``: an entry point that no module imports
ENTRY_POINTS = {ROOT / "lcd" / "__main__.py"}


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
    files = sorted(set((ROOT / package).rglob("*.py")) - ENTRY_POINTS)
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


def imports_entry_point(path: Path) -> bool:
    """Whether ``path`` imports ``lcd.__main__`` (absolutely, or relatively from inside ``lcd``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) and any(a.name == "lcd.__main__" for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom):
            if node.module == "lcd.__main__" or (
                node.module == "lcd" and any(a.name == "__main__" for a in node.names)
            ):
                return True
            if node.level and (node.module or "").endswith("__main__"):
                return True
    return False


def test_the_entry_point_is_imported_by_no_module():
    files = sorted(p for package in ("lcd", "lcd_env", "agents") for p in (ROOT / package).rglob("*.py"))
    assert not [str(f.relative_to(ROOT)) for f in files if imports_entry_point(f)]


def test_the_entry_point_check_sees_an_import(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("from lcd.__main__ import main\n")
    assert imports_entry_point(src)
    src.write_text("from lcd import __main__\n")
    assert imports_entry_point(src)
