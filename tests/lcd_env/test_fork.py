"""Processes forked after the parent ran torch finish instead of deadlocking (lcd_env.forking).

GNU OpenMP's thread pool, started by torch's first parallel operator at more
than one thread, does not survive fork: without ``lcd_env.forking`` the child's
first parallel operator waits forever. Each case runs in a child interpreter
in its own session under a timeout, so a deadlock fails the test (and its
process group is killed) instead of hanging the suite.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

POOL = "torch.randn(1 << 20).abs().sum()  # a parallel region: GNU OpenMP starts its pool"

MECHANISM = f"""
import os, torch
import lcd_env  # noqa: F401  (installs the fork hooks)
torch.set_num_threads(2)
{POOL}
pid = os.fork()
if pid == 0:
    {POOL}
    torch.nn.functional.conv2d(torch.randn(4, 8, 32, 32), torch.randn(8, 8, 3, 3)).sum()  # oneDNN
    os._exit(0 if torch.get_num_threads() == 2 else 3)
_, status = os.waitpid(pid, 0)
{POOL}  # the parent's pool starts again
print(os.waitstatus_to_exitcode(status), torch.get_num_threads())
"""

PARENT = f"""
import json, sys, time
import numpy as np, torch, gymnasium as gym
import lcd_env  # noqa: F401
kw = json.loads(sys.argv[1])
env = gym.make("LCD-Tiny-v0", **kw)  # the parent steps an env (one thread: cheap), then runs torch at two
env.reset(seed=0)
env.step(np.ones(65, np.int8))
env.close()
torch.set_num_threads(2)
{POOL}
"""

VECTOR = {
    "gym-async": """
envs = gym.make_vec("LCD-Tiny-v0", num_envs=2, vectorization_mode="async", **kw)  # Gymnasium's default: fork
envs.reset(seed=[0, 0])
_, rewards, *_ = envs.step(np.ones((2, 65), np.int8))
""",
    "sb3-subproc-fork": """
import functools
from stable_baselines3.common.vec_env import SubprocVecEnv
envs = SubprocVecEnv([functools.partial(gym.make, "LCD-Tiny-v0", **kw)] * 2, start_method="fork")
envs.reset()
_, rewards, *_ = envs.step(np.ones((2, 65), np.int8))
""",
}

DONE = """
assert np.all(np.isfinite(rewards)), rewards
envs.close()
print("ok", torch.get_num_threads())
"""


def run_bounded(code: str, args: list[str], timeout_s: float) -> str:
    """stdout of ``python -c code *args``; the test fails (the process group killed) past ``timeout_s``."""
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code), *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )  # fmt: skip
    try:
        stdout, stderr = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the child and whatever it forked
        proc.communicate()
        pytest.fail(f"not finished in {timeout_s} s: a deadlock after fork")
    assert proc.returncode == 0, stderr[-3000:]
    return stdout


def test_a_fork_after_torch_ran_at_two_threads_keeps_two_threads_and_finishes():
    # without lcd_env's hooks this child never ends (measured: killed at 30 s; with them about 1 s)
    assert run_bounded(MECHANISM, [], timeout_s=60).split() == ["0", "2"]


@pytest.mark.slow  # two worker processes at two threads each: half a minute to minutes on 2 shared cores
@pytest.mark.parametrize("case", sorted(VECTOR))
def test_vector_env_forked_after_the_parent_stepped_an_env_resets_and_steps(case, tiny_kwargs):
    kw = {**tiny_kwargs, "seed_pool": [0]}  # every worker's episode: seed 0, cached by the parent's reset
    out = run_bounded(PARENT + VECTOR[case] + DONE, [json.dumps(kw)], timeout_s=600)
    assert out.split() == ["ok", "2"]  # the parent still runs torch at its two threads


def test_a_child_whose_parent_could_not_release_the_pool_runs_torch_at_one_thread():
    import torch

    from lcd_env import forking

    torch.set_num_threads(2)
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: as if the release had failed before this fork
        os.close(read)
        forking._released = False
        forking._after_fork_in_child()
        os.write(write, str(torch.get_num_threads()).encode())
        os._exit(0)
    os.close(write)
    try:
        os.waitpid(pid, 0)
        assert os.read(read, 10) == b"1"
    finally:
        os.close(read)
        torch.set_num_threads(1)


def test_this_torch_runs_on_libgomp_and_its_pool_can_be_released():
    import torch

    from lcd_env import forking

    assert torch.__config__.parallel_info().find("OpenMP") >= 0
    assert forking._libgomp_paths() and forking._find_pause() not in (None, False)
    assert forking.release_openmp_threads()
