"""agents.common.loading: a PPO model loads by its sidecar's agent name, whatever module its policy lived in."""

from __future__ import annotations

import base64
import json
import sys
import types
import zipfile

import numpy as np

from agents import ppo
from agents.common.loading import load_learned
from agents.common.policies import SetPolicy
from agents.common.toy import ToyAdmissionEnv


def _move_policy_class(zip_path, module: str) -> None:
    """Rewrite the zip's pickled ``policy_class`` as a class of ``module`` (which no longer exists afterwards)."""
    import cloudpickle

    gone = types.ModuleType(module)
    moved = type("SetPolicy", (SetPolicy,), {"__module__": module})
    gone.SetPolicy = moved  # type: ignore[attr-defined]
    sys.modules[module] = gone
    try:
        pickled = base64.b64encode(cloudpickle.dumps(moved)).decode()
    finally:
        del sys.modules[module]
    with zipfile.ZipFile(zip_path) as z:
        members = {name: z.read(name) for name in z.namelist()}
    data = json.loads(members["data"])
    data["policy_class"] = {**data["policy_class"], ":serialized:": pickled, "__module__": module}
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(zip_path, "w") as z:
        for name, body in members.items():
            z.writestr(name, body)


def test_a_set_policy_model_saved_under_another_module_path_loads_and_acts_the_same(tmp_path):
    args = ppo.Args(agent="ppo-set", env="toy", max_candidates=8, timesteps=32, n_steps=32, batch_size=32,
                    n_epochs=1, eval_freq=0, checkpoint_freq=0, progress_bar=False, tensorboard=False,
                    out=str(tmp_path))  # fmt: skip
    res = ppo.train(args)
    env = ToyAdmissionEnv(max_candidates=8)
    observations = [env.reset(seed=s)[0] for s in range(10)]
    before = [load_learned(tmp_path, env).act(o) for o in observations]
    _move_policy_class(res.model, "agents_policies_of_an_older_lcd")
    agent = load_learned(tmp_path, env)
    assert type(agent.model.policy) is SetPolicy
    assert all(np.array_equal(a, agent.act(o)) for a, o in zip(before, observations))
