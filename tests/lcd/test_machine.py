"""``lcd.machine``: the AVX2 environment holds torch at AVX2 kernels in a fresh process; ``cpu_kernels`` names
the process's own."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from lcd.machine import AVX2_KERNELS, cpu_kernels, kernel_env

ROOT = Path(__file__).resolve().parents[2]
PROBE = "from lcd.machine import cpu_kernels, kernel_env; print(cpu_kernels(), sorted(kernel_env()))"


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    return {
        f for line in text.splitlines() if line.startswith("flags") for f in line.split(":", 1)[1].split()
    }


def _probe(env: dict[str, str]) -> str:
    env = {**env, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True,
                         timeout=120)  # fmt: skip
    return out.stdout.strip()


@pytest.mark.skipif(platform.machine() != "x86_64" or "avx2" not in _cpu_flags(),
                    reason="the AVX2 kernels need an x86-64 CPU with AVX2")  # fmt: skip
def test_the_avx2_environment_holds_a_fresh_process_at_avx2_kernels():
    plain = {k: v for k, v in os.environ.items() if k not in AVX2_KERNELS}
    pinned = _probe({**plain, **AVX2_KERNELS})
    assert pinned == f"AVX2 {sorted(AVX2_KERNELS)}"
    native = _probe(plain)
    # the CPU's own best without the variables: AVX512 where the CPU has it (the case they exist for)
    assert native == ("AVX512 []" if "avx512f" in _cpu_flags() else "AVX2 []"), native


def test_cpu_kernels_names_this_process_and_kernel_env_only_the_three_variables(monkeypatch):
    assert cpu_kernels() == _probe(dict(os.environ)).split()[0]
    monkeypatch.setenv("MKL_ENABLE_INSTRUCTIONS", "AVX2")
    monkeypatch.delenv("ATEN_CPU_CAPABILITY", raising=False)
    monkeypatch.delenv("ONEDNN_MAX_CPU_ISA", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert kernel_env() == {"MKL_ENABLE_INSTRUCTIONS": "AVX2"}


def test_machine_names_the_cpu_the_kernels_and_the_library_releases_and_its_id_follows_it():
    from importlib import metadata

    from lcd.machine import LIBRARIES, machine, machine_id

    m = machine()
    assert m["kernels"] == cpu_kernels() and m["kernel_env"] == kernel_env()
    assert m["libraries"] == {name: metadata.version(name) for name in LIBRARIES}
    if Path("/proc/cpuinfo").is_file():
        assert " family " in m["cpu"] and " model " in m["cpu"], m["cpu"]
    assert machine_id() == machine_id(m) and len(machine_id()) == 12
    other = {**m, "libraries": {**m["libraries"], "opencv-python-headless": "0.0"}}
    assert machine_id(other) != machine_id()
