"""``python -m lcd``: the ``lcd`` command line (:func:`agents.cli.main`), the same as the installed script.

The one module of ``lcd`` that reaches a layer above it: an entry point, run by
the interpreter and imported by nothing (``tests/test_layering.py`` exempts it
by name and checks that no module imports it), so the library stays free of
Gymnasium and the agents.
"""

from agents.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
