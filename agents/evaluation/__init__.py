"""Running agents on LCD episodes and summarising what they did; no trainer is imported here.

- ``episode.py``: one agent, one episode -> an :class:`~agents.evaluation.episode.Episode` and its table.
- ``load.py``: an agent from what a command names (a baseline, a saved model, a set of folds).
- ``backends.py``: where a comparison's episodes run (in-process, a process pool, Ray).
- ``compare.py``: agents x datasets x seeds -> episode records (resumable, with provenance), the
  summary, its table and plots.
- ``stats.py``: the paired tests over clusters (sign-flip p, Holm, bootstrap intervals, the gap share),
  Student's t interval (the per-kind table).
- ``learned.py``: the tables for learned agents: learned vs controls (Holm's family), the other score,
  the gap share to a control, the gains per workspace kind.
- ``admissions.py``: admission precision and recall per generation, its table and ``admissions.png``.
- ``report.py``: ``python -m agents.evaluation.report OUT`` remakes a comparison's outputs from its records.
"""
