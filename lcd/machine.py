"""What a result's bits depend on beyond code and seed: the CPU, torch's CPU kernels, the numeric libraries.

One seed reproduces a result bit for bit only with all three the same.
Measured on the quick living room LR-1, seed 921, the paper's policy under
``LCD-v2`` (``results/reproducibility/PROVENANCE.md``):

- torch's CPU kernels: a CPU with AVX-512 trains generation 1 to other bits
  than one with AVX2 only; the three variables of ``AVX2_KERNELS``, read when
  torch first computes, hold ATen, MKL and oneDNN at AVX2, and with them a
  2-core AMD EPYC with AVX-512 trained the generation 1 of an AVX2-only AMD
  EPYC bit for bit (two rooms);
- the episode after it still differed (generation 1's test AP 0.2923 against
  0.2877), and so did it under each OpenCV release tried (4.14, 5.0, 5.1,
  with or without OpenCV's AVX-512 code): a result's machine is part of its
  provenance, which ``machine()`` names and the protocol's records carry.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

import torch

__all__ = ["AVX2_KERNELS", "LIBRARIES", "cpu_kernels", "kernel_env", "machine", "machine_id"]

AVX2_KERNELS: dict[str, str] = {
    "ATEN_CPU_CAPABILITY": "avx2",
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
}
"""The environment that holds torch's CPU kernels at AVX2 (set before torch first computes)."""

LIBRARIES = ("torch", "numpy", "opencv-python-headless", "pybullet")
"""The distributions whose releases change the numbers (each OpenCV release tried gave other test scores)."""


def cpu_kernels() -> str:
    """ATen's kernel kind in this process (``"AVX2"``, ``"AVX512"``, ``"DEFAULT"``, ...)."""
    return str(torch.backends.cpu.get_cpu_capability())


def kernel_env() -> dict[str, str]:
    """The variables of ``AVX2_KERNELS`` set in this process's environment, with their values."""
    return {k: os.environ[k] for k in AVX2_KERNELS if k in os.environ}


def _cpu() -> str:
    """Vendor, family, model and model name of the first CPU (``/proc/cpuinfo``), else the platform's name."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or platform.machine()
    first = text.split("\n\n", 1)[0]
    fields = dict(line.split(":", 1) for line in first.splitlines() if ":" in line)
    fields = {k.strip(): v.strip() for k, v in fields.items()}
    flags = set(fields.get("flags", "").split())
    isa = "avx512f" if "avx512f" in flags else "avx2" if "avx2" in flags else "no avx2"
    return (f"{fields.get('vendor_id', '?')} family {fields.get('cpu family', '?')} model "
            f"{fields.get('model', '?')} ({fields.get('model name', '?')}, {isa})")  # fmt: skip


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "absent"


@cache
def machine() -> dict[str, Any]:
    """The machine this process computes on, as records name it: CPU, torch's kernels (and the variables of
    ``AVX2_KERNELS`` that chose them), the releases of ``LIBRARIES``."""
    return {"cpu": _cpu(), "kernels": cpu_kernels(), "kernel_env": kernel_env(),
            "libraries": {name: _version(name) for name in LIBRARIES}}  # fmt: skip


def machine_id(description: dict[str, Any] | None = None) -> str:
    """A short name of ``description`` (default: this machine's): 12 hex digits of its JSON's SHA-256."""
    text = json.dumps(machine() if description is None else description, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]
