"""A core install (no sb3-contrib, the `rl` extra's) loads and runs the shipped agents; MaskablePPO names the extra."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]

WITHOUT_SB3_CONTRIB = textwrap.dedent(
    """
    import importlib.abc, json, sys

    class HideSb3Contrib(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "sb3_contrib" or name.startswith("sb3_contrib."):
                raise ImportError(f"No module named {name!r} (hidden by the test)")
            return None

    sys.meta_path.insert(0, HideSb3Contrib())
    import numpy as np

    import agents.cli, agents.commands, agents.evaluation.compare, agents.ppo, agents.trainers  # noqa: F401
    from agents.common.loading import load_learned
    from agents.evaluation.load import load_agent
    from lcd_env.encoding import N_FEATURES, STATE_NAMES

    out = {}
    for path in ("agents/models/imitation-cv/fold0", "agents/models/reinforce-cv/fold1"):
        agent = load_learned(path)
        k = agent.meta["max_candidates"]
        rng = np.random.default_rng(0)
        valid = np.zeros(k, np.float32)
        valid[:5] = 1.0
        obs = {"candidates": (rng.random((k, N_FEATURES)) * valid[:, None]).astype(np.float32), "valid": valid,
               "state": rng.random(len(STATE_NAMES)).astype(np.float32)}
        action = agent.act(obs)
        out[path] = {"shape": list(action.shape), "dtype": str(action.dtype), "padded": int(action[5:-1].sum())}
    out["set"] = load_agent("agents/models/reinforce-cv", seed=0).name  # a set of folds: the fold for seed 0
    try:
        load_learned(sys.argv[1])
    except ImportError as exc:
        out["maskable"] = str(exc)
    out["imported"] = sorted(m for m in sys.modules if m.split(".")[0] == "sb3_contrib")
    print(json.dumps(out))
    """
)


def test_the_shipped_agents_load_and_act_without_sb3_contrib(tmp_path):
    maskable = tmp_path / "maskable"
    maskable.mkdir()
    (maskable / "model.zip").write_bytes(b"not read: sb3-contrib is missing")
    (maskable / "model.json").write_text(
        json.dumps({"format": "lcd.agent/1", "agent": "maskable-ppo-set", "model_file": "model.zip"})
    )
    run = subprocess.run([sys.executable, "-c", WITHOUT_SB3_CONTRIB, str(maskable)], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout.splitlines()[-1])
    for path in ("agents/models/imitation-cv/fold0", "agents/models/reinforce-cv/fold1"):
        assert out[path] == {"shape": [257], "dtype": "int8", "padded": 0}
    assert out["set"] == "agents/models/reinforce-cv"
    assert out["maskable"].startswith(f"{maskable / 'model.zip'}: a MaskablePPO model needs sb3-contrib")
    assert out["maskable"].endswith("pip install 'lcd[rl]'")
    assert out["imported"] == []
