"""Digests of simulated rounds, to check that a change to lcd/sim leaves every frame bit-identical.

Generation-1 detector caches and experiment results are keyed by the frames'
bytes, so a simulator change must not move a single bit. Write the digests
before the change, check them after:

    python bench/sim_digests.py --write /tmp/sim_digests.json     # before
    python bench/sim_digests.py --check /tmp/sim_digests.json     # after (exit 1 on a difference)

Each digest covers every frame of a round (rgb, depth, instance ids, change
mask, pose, intrinsics, reference index) and its objects, groups and meta.
The rounds: reference, group1, group2, val_group1, val_group2 and two extra
rounds of the four workspaces (tiny preset, seeds 0 and 1) and of the living
room at the quick preset; ``--reverse`` drives them in the opposite order
(a round must not depend on the ones driven before it). Digests depend on
the machine's numerical libraries: compare digests made on one machine.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time

from lcd.data.types import Round
from lcd.sim.config import WORKSPACE_KINDS
from lcd.sim.simulator import Workspace

ROUNDS = ["reference", "group1", "group2", "val_group1", "val_group2", "extra_000_g12", "extra_001_g1"]
CASES = [(kind, seed, "tiny") for seed in (0, 1) for kind in WORKSPACE_KINDS] + [("living_room", 0, "quick")]


def round_digest(rnd: Round) -> str:
    """sha256 over every frame's arrays (with dtypes and shapes) and the round's objects and meta."""
    h = hashlib.sha256()
    for f in rnd.frames:
        for a in (f.rgb, f.depth, f.instance_ids, f.change_mask, f.pose):
            if a is not None:
                h.update(str((a.dtype, a.shape)).encode())
                h.update(a.tobytes())
        h.update(repr((f.index, f.intrinsics, f.reference_index)).encode())
    h.update(repr((rnd.objects, rnd.groups)).encode())
    h.update(json.dumps(rnd.meta, sort_keys=True).encode())
    return h.hexdigest()


def digests(reverse: bool = False) -> dict[str, str]:
    out = {}
    for kind, seed, preset in CASES:
        with Workspace(kind, seed=seed, preset=preset) as ws:
            for name in ROUNDS[::-1] if reverse else ROUNDS:
                out[f"{kind}/{seed}/{preset}/{name}"] = round_digest(ws.drive(name))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", metavar="JSON", help="write the digests here")
    mode.add_argument("--check", metavar="JSON", help="compare with digests written before")
    ap.add_argument("--reverse", action="store_true", help="drive each workspace's rounds in reverse order")
    args = ap.parse_args()
    t0 = time.perf_counter()
    now = digests(args.reverse)
    print(f"{len(now)} rounds in {time.perf_counter() - t0:.1f} s")
    write_or_check(now, args.write, args.check, "rounds")


def write_or_check(now: dict[str, str], write: str | None, check: str | None, noun: str) -> None:
    """Write ``now`` to ``write``, or compare it with the digests in ``check`` (exit 1 on a difference)."""
    if write:
        with open(write, "w") as f:
            json.dump(now, f, indent=1, sort_keys=True)
        return
    assert check is not None
    with open(check) as f:
        before = json.load(f)
    differ = sorted(k for k in before if before[k] != now.get(k))
    if differ:
        print(f"{len(differ)} of {len(before)} {noun} differ: {', '.join(differ)}")
        sys.exit(1)
    print(f"all {len(before)} {noun} bit-identical")


if __name__ == "__main__":
    main()
