"""The paper's eight datasets (CS-1 ... COR-2) and selections of them."""

from __future__ import annotations

from lcd.sim.config import WORKSPACE_CODES, WORKSPACE_KINDS

CODE_TO_KIND = {code: kind for kind, code in WORKSPACE_CODES.items()}
ALL_DATASETS = tuple(f"{WORKSPACE_CODES[k]}-{g}" for k in WORKSPACE_KINDS for g in (1, 2))


def parse_datasets(spec: str | list[str]) -> list[tuple[str, int]]:
    """``"all"``, ``"LR-1,COR-2"`` or a list of names -> [(workspace kind, test group)], in paper order."""
    names = (
        list(ALL_DATASETS) if spec == "all" else (spec.split(",") if isinstance(spec, str) else list(spec))
    )
    out = []
    for name in (n.strip() for n in names):
        code, _, group = name.rpartition("-")
        if code not in CODE_TO_KIND or group not in ("1", "2"):
            raise ValueError(f"unknown dataset {name!r}; valid: {', '.join(ALL_DATASETS)} or 'all'")
        out.append((CODE_TO_KIND[code], int(group)))
    order = {d: i for i, d in enumerate(ALL_DATASETS)}
    return sorted(set(out), key=lambda kg: order[f"{WORKSPACE_CODES[kg[0]]}-{kg[1]}"])


def dataset_name(kind: str, test_group: int) -> str:
    return f"{WORKSPACE_CODES[kind]}-{test_group}"
