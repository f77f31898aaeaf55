"""What every agent and trainer shares, as stable-baselines3's ``common/``: nothing here imports an algorithm.

- ``agent.py``: the agent protocol (``reset(seed)``, ``act(observation) -> action``).
- ``sidecar.py``: the learned agents' names, the ``model.json`` sidecar, sets of folds, the held-out rule.
- ``loading.py``: a saved model (folder, model file or sidecar) -> :class:`~agents.common.loading.LearnedAgent`.
- ``networks.py``: the torch networks (running normalisation, the set encoder, the candidate scorer).
- ``policies.py``: stable-baselines3's actor-critic with the set network (PPO).
- ``maskable.py``: the same for sb3-contrib's MaskablePPO (the only module that imports sb3-contrib).
- ``scorer.py``: the candidate scorer as an acting agent, saved as a ``state_dict``.
- ``training.py``: the scorer trainers' shared loop (the run around it, periodic evaluation, checkpoints).
- ``envs.py``: the envs trainers train and evaluate on (seed pool, seed cycle wrappers).
- ``toy.py``: a toy env with LCD-v0's spaces that steps in microseconds (learning tests).
- ``args.py``: the arguments every trainer takes (``CommonArgs``), its result, its logger.
- ``flags.py``: argparse flags generated from a dataclass of arguments (``lcd train``, ``python -m agents.<name>``).
"""
