"""Write a simulated workspace as a folder dataset with its two paper datasets and a contact sheet."""

from __future__ import annotations

import os
from dataclasses import asdict
from pathlib import Path
from typing import cast

from lcd.data.folder import write_folder
from lcd.data.png import write_png
from lcd.sim.simulator import Workspace, extra_round_names
from lcd.viz import contact_sheet, pick_frames

BASE_ROUNDS = ("reference", "group1", "group2", "val_group1", "val_group2")


def export_workspace(
    ws: Workspace,
    root: str | os.PathLike[str],
    extra_rounds: int = 0,
    extra_groups: str = "mixed",
    sheet_frames: int = 6,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Render every round of ``ws`` and write them under ``root`` with datasets ``<code>-1`` and ``<code>-2``.

    Also writes ``contact_sheet.png``: reference | live | change overlay for
    ``sheet_frames`` frames of round ``group1``.
    """
    root = Path(root)
    names = list(BASE_ROUNDS) + extra_round_names(extra_rounds, extra_groups)
    rounds = [ws.drive(n, progress=progress) for n in names]
    extras = names[len(BASE_ROUNDS) :]
    datasets = {
        f"{ws.code}-{g}": {
            "reference": "reference",
            "retrain": f"group{3 - g}",
            "validation": f"val_group{3 - g}",
            "test": f"group{g}",
            "extra": extras,
        }
        for g in (1, 2)
    }
    meta = {"simulator": {"kind": ws.kind, "seed": ws.seed, "config": asdict(ws.cfg)}}
    write_folder(root, rounds, datasets, ws.kind, meta, overwrite=overwrite)
    by_name = {r.name: r for r in rounds}
    live = pick_frames(by_name["group1"].frames, sheet_frames)
    ref = by_name["reference"].frames
    # the simulator gives every frame of a live round its reference frame's index
    sheet = contact_sheet(
        [(ref[cast(int, f.reference_index)], f) for f in live],
        title=f"{ws.code} seed {ws.seed}: group 1 round",
    )
    write_png(root / "contact_sheet.png", sheet)
    return root
