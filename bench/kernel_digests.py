"""Torch's native CPU kernels against the AVX2 kernels (``lcd.machine.AVX2_KERNELS``): bits and time, side by side.

Runs ``bench/run_digests.py`` (tiny episodes of the run engine and the env,
each with a generation 1 of its own) in two fresh processes, one per kernel
setting, one after the other on the same machine, and prints each process's
kernel kind, its wall time, the wall-time ratio and how many digests the two
settings share. On an AVX2-only machine both settings are AVX2 and every
digest agrees; on an AVX-512 machine the native digests differ. With
``--reference`` the AVX2 setting's digests are checked against a file written
by ``run_digests.py --write`` on another machine (exit 1 on a difference):
the check that the AVX2 kernels carry a result's bits from one CPU to another.

Usage::

    .venv/bin/python bench/kernel_digests.py                                  # ~4 min on 2 cores
    .venv/bin/python bench/kernel_digests.py --reference results/reproducibility/tiny-digests-avx2.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lcd.machine import AVX2_KERNELS

HERE = Path(__file__).resolve().parent
PROBE = "import torch; print(torch.backends.cpu.get_cpu_capability())"


def _env(setting: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in AVX2_KERNELS}
    return {**env, **AVX2_KERNELS} if setting == "avx2" else env


def _run(setting: str, tmp: Path) -> tuple[str, float, dict[str, dict[str, str]]]:
    env = _env(setting)
    kind = subprocess.run([sys.executable, "-c", PROBE], env=env, check=True, capture_output=True,
                          text=True).stdout.strip()  # fmt: skip
    out = tmp / f"{setting}.json"
    start = time.perf_counter()
    subprocess.run([sys.executable, str(HERE / "run_digests.py"), "--write", str(out),
                    "--cache", str(tmp / f"cache-{setting}")], env=env, check=True,
                   stdout=subprocess.DEVNULL)  # fmt: skip
    return kind, time.perf_counter() - start, json.loads(out.read_text())


def _flat(d: dict[str, dict[str, str]]) -> dict[str, str]:
    return {f"{run}/{k}": v for run, kv in d.items() for k, v in kv.items()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--reference", type=Path, help="digests of the AVX2 kernels written on another machine")
    p.add_argument("--write", type=Path, help="write the AVX2 setting's digests here")
    args = p.parse_args(argv)
    if args.reference is not None and not args.reference.is_file():
        p.error(f"--reference {args.reference}: no such file")
    with tempfile.TemporaryDirectory() as tmp:
        results = {s: _run(s, Path(tmp)) for s in ("native", "avx2")}
    (kn, tn, dn), (ka, ta, da) = results["native"], results["avx2"]
    fn, fa = _flat(dn), _flat(da)
    same = sum(fn.get(k) == v for k, v in fa.items())
    print(f"native kernels: {kn}, {tn:.1f} s")
    print(f"AVX2 kernels:   {ka}, {ta:.1f} s")
    print(f"wall ratio AVX2 / native: {ta / tn:.2f}")
    print(f"digests equal under both settings: {same} of {len(fa)}")
    if args.write:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text(json.dumps(da, indent=1, sort_keys=True))
        print(f"wrote {args.write}")
    if args.reference is None:
        return 0
    fr = _flat(json.loads(args.reference.read_text()))
    diff = sorted(k for k in set(fr) | set(fa) if fr.get(k) != fa.get(k))
    for k in diff:
        print(f"differs from {args.reference}: {k}")
    equal = sum(fa.get(k) == v for k, v in fr.items())
    print(f"AVX2 kernels against the reference: {equal} of {len(fr)} digests equal")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
