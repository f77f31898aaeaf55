"""Digests of the generic bank's rendered priors, to check that a change leaves every prior bit-identical.

The lifelong runs' synthetic training pairs are pasted from these priors, so a
change to lcd/shapes, lcd/priors/objects.py or the studio must not move a bit.
Write the digests before the change, check them after:

    python bench/bank_digests.py --write /tmp/bank_digests.json     # before
    python bench/bank_digests.py --check /tmp/bank_digests.json     # after (exit 1 on a difference)

Each digest covers every prior of one bank (crop and mask bytes with dtypes
and shapes, category, source, filter score, meta). The banks: the tiny and
quick presets' (``lifelong_config``'s ``bank_per_category`` and ``bank_size``),
clean and with the default ``BankDefects``, seeds 0 and 1, and two priors per
category at 128 pixels. Digests depend on the machine's numerical libraries:
compare digests made on one machine.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from collections.abc import Sequence

from sim_digests import write_or_check  # the sibling script's write/check (bench/ is on sys.path)

from lcd.lifelong.config import lifelong_config
from lcd.priors.bank import generic_bank
from lcd.priors.defects import BankDefects
from lcd.priors.types import ObjectPrior

PRESETS = ("tiny", "quick")
SEEDS = (0, 1)


def bank_digest(priors: Sequence[ObjectPrior]) -> str:
    """sha256 over every prior's arrays (with dtypes and shapes), category, source, score and meta."""
    h = hashlib.sha256()
    for p in priors:
        for a in (p.rgb, p.mask):
            h.update(str((a.dtype, a.shape)).encode())
            h.update(a.tobytes())
        h.update(repr((p.category, p.source, p.filter_score)).encode())
        h.update(json.dumps(p.meta, sort_keys=True, default=repr).encode())
    return h.hexdigest()


def digests() -> dict[str, str]:
    cases = [(preset, lifelong_config(preset)) for preset in PRESETS]
    banks = [(f"{preset}/{cfg.bank_per_category}x{cfg.bank_size}", cfg.bank_per_category, cfg.bank_size)
             for preset, cfg in cases] + [("2x128", 2, 128)]  # fmt: skip
    out = {}
    for name, n, size in banks:
        for seed in SEEDS:
            out[f"{name}/seed{seed}/clean"] = bank_digest(generic_bank(n, seed, size=size))
            out[f"{name}/seed{seed}/defects"] = bank_digest(
                generic_bank(n, seed, size=size, defects=BankDefects())
            )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", metavar="JSON", help="write the digests here")
    mode.add_argument("--check", metavar="JSON", help="compare with digests written before")
    args = ap.parse_args()
    t0 = time.perf_counter()
    now = digests()
    print(f"{len(now)} banks in {time.perf_counter() - t0:.1f} s")
    write_or_check(now, args.write, args.check, "banks")


if __name__ == "__main__":
    main()
