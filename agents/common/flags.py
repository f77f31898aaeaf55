"""argparse flags generated from dataclasses of arguments: one flag per field, its help taken from the field.

:func:`add_arguments` adds a flag per field of one or more dataclasses (their
union; a field in two of them must have one type): ``n_steps`` becomes
``--n-steps``, a ``bool`` field ``--x`` / ``--no-x``. The help text is the
field's ``metadata["help"]``, else the docstring under it (cleanrl's
convention), then its default. The value is converted by the field's
annotation (resolved with :func:`typing.get_type_hints`): ``int``, ``float``,
``str``; ``X | None`` as ``X``; ``tuple[int, ...]`` (or of ``float``,
``str``) comma-separated; ``dict[...]`` a JSON object. Any other type raises
a ``TypeError`` naming the field when the parser is built, not when a user
gives the flag; a bad value is argparse's usage error (exit status 2).

Every flag defaults to None, so :func:`given` tells the flags a user gave from
those left out, and the dataclass keeps its own defaults for the others.
:func:`main` is the ``python -m agents.<name>`` entry point of a trainer.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import json
import sys
import textwrap
import types
import typing
from collections.abc import Callable, Sequence
from typing import Any

EXIT_FAILURE, EXIT_USAGE = 1, 2


def field_docs(cls: type) -> dict[str, str]:
    """The docstrings under a dataclass's fields (cleanrl's convention), read from its source and its bases'."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__[:-1]):
        body = ast.parse(textwrap.dedent(inspect.getsource(klass))).body[0].body  # type: ignore[attr-defined]
        for node, after in zip(body, body[1:]):
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                if isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant):
                    docs[node.target.id] = " ".join(str(after.value.value).split())
    return docs


def field_help(cls: type) -> dict[str, str]:
    """Each field's help text: ``metadata["help"]`` where it has one, else its docstring, else ''."""
    docs = field_docs(cls)
    return {f.name: str(f.metadata.get("help", docs.get(f.name, ""))) for f in dataclasses.fields(cls)}


def _optional_of(tp: Any) -> Any:
    """``X`` for ``X | None`` (or ``Optional[X]``), else ``tp`` itself."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        rest = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(rest) == 1:
            return rest[0]
    return tp


def _sequence_of(kind: type) -> Callable[[str], tuple[Any, ...]]:
    def parse(text: str) -> tuple[Any, ...]:
        try:
            return tuple(kind(x) for x in text.split(",") if x.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected comma-separated {kind.__name__} values, got {text!r}"
            ) from None

    return parse


def _json_object(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r} ({exc})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value


def converter(tp: Any) -> tuple[Callable[[str], Any], str] | None:
    """(parse, metavar) of a flag for a field annotated ``tp``; None for a switch (``bool``).

    ``TypeError`` for a type without a parser.
    """
    base = _optional_of(tp)
    origin, targs = typing.get_origin(base), typing.get_args(base)
    if base is bool:
        return None
    if base in (int, float, str):
        return base, base.__name__.upper()
    if origin is tuple and len(targs) == 2 and targs[1] is Ellipsis and targs[0] in (int, float, str):
        return _sequence_of(targs[0]), f"{targs[0].__name__.upper()}S"
    if base is dict or origin is dict:
        return _json_object, "JSON"
    raise TypeError(f"no command-line parser for a field of type {tp!r}")


def _fields(classes: Sequence[type]) -> dict[str, tuple[type, dataclasses.Field[Any], Any]]:
    """name -> (first class that has it, its field, its resolved type) over ``classes``; one type per name."""
    out: dict[str, tuple[type, dataclasses.Field[Any], Any]] = {}
    for cls in classes:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if f.name in out and out[f.name][2] != hints[f.name]:
                raise TypeError(
                    f"field {f.name!r} is {out[f.name][2]!r} in {out[f.name][0].__name__} "
                    f"but {hints[f.name]!r} in {cls.__name__}: one flag needs one type"
                )
            out.setdefault(f.name, (cls, f, hints[f.name]))
    return out


def _shown_default(name: str, classes: Sequence[type]) -> str:
    """' (default X)', ' (default per agent)' when the classes differ, '' without a default."""
    values = set()
    for cls in classes:
        for f in dataclasses.fields(cls):
            if f.name == name and f.default is not dataclasses.MISSING and f.default is not None:
                values.add(",".join(map(str, f.default)) if isinstance(f.default, tuple) else str(f.default))
    if len(values) == 1:
        return f" (default {next(iter(values))})"
    return " (default per agent)" if values else ""


def add_arguments(
    parser: argparse.ArgumentParser,
    classes: Sequence[type],
    required: Sequence[str] = (),
    choices: dict[str, Sequence[str]] | None = None,
) -> None:
    """One flag per field of ``classes``; ``required`` fields must be given (no default shown), ``choices`` limit some."""
    helps: dict[str, str] = {}
    for cls in classes:
        helps = {**field_help(cls), **{k: v for k, v in helps.items() if v}}
    for name, (cls, _, tp) in _fields(classes).items():
        flag = "--" + name.replace("_", "-")
        shown = "" if name in required else _shown_default(name, classes)
        text = (helps.get(name, "") + shown).strip().replace("%", "%%")
        try:
            conv = converter(tp)
        except TypeError as exc:
            raise TypeError(f"{cls.__name__}.{name}: {exc}") from None
        if conv is None:
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=None, help=text)
        else:
            parse, metavar = conv
            parser.add_argument(flag, type=parse, default=None, required=name in required, metavar=metavar,
                                choices=(choices or {}).get(name), help=text)  # fmt: skip


def given(ns: argparse.Namespace, classes: Sequence[type]) -> dict[str, Any]:
    """The fields of ``classes`` whose flags were given in ``ns``, with their values."""
    return {name: getattr(ns, name) for name in _fields(classes) if getattr(ns, name, None) is not None}


def build(cls: type, values: dict[str, Any], default_out: str | None = None) -> Any:
    """``cls(**values)``, ``values`` checked to be fields of ``cls`` (``ValueError`` naming the foreign flags).

    ``default_out``: the ``out`` of a run whose ``--out`` was not given.
    """
    own = {f.name for f in dataclasses.fields(cls)}
    foreign = sorted(set(values) - own)
    if foreign:
        flags = ", ".join("--" + n.replace("_", "-") for n in foreign)
        raise ValueError(f"{flags}: not an option of agent {values.get('agent', '')}".rstrip())
    if default_out is not None and "out" not in values:
        values = {**values, "out": default_out}
    return cls(**values)


def one_line(exc: BaseException) -> str:
    """``exc`` as one line: an ``OSError`` as 'FILE: problem', any other error's message with its whitespace folded."""
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename is not None else ""
        text = f"{where}{exc.strerror}" + (f" (to {exc.filename2})" if exc.filename2 is not None else "")
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


EXPECTED_FAILURES = (ValueError, RuntimeError, OSError, ArithmeticError, ImportError)
"""What a command reports in one line with exit status 1: bad files, full disks, divergence, a missing extra."""


def main(cls: type, train: Callable[[Any], Any], agents: Sequence[str], argv: list[str] | None = None,
         prog: str | None = None, description: str | None = None) -> int:  # fmt: skip
    """``python -m agents.<name>``: parse ``cls``'s flags, train, print where the model went; the exit status.

    ``agents``: the values ``--agent`` may take. 2 for a usage error (a bad
    flag, or arguments ``cls`` refuses), 1 for a runtime failure, with one
    line ``PROG: error: ...`` and no traceback.
    """
    first = (description or "").strip().splitlines()
    parser = argparse.ArgumentParser(prog=prog, description=first[0] if first else None)
    add_arguments(parser, (cls,), choices={"agent": agents})
    ns = parser.parse_args(argv)
    values = given(ns, (cls,))
    try:
        args = build(cls, values, default_out=f"runs/agents/{values['agent']}" if "agent" in values else None)
    except ValueError as exc:
        parser.error(one_line(exc))
    try:
        result = train(args)
    except EXPECTED_FAILURES as exc:
        print(f"{parser.prog}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_FAILURE
    print(f"model: {result.model}; sidecar: {result.sidecar}")
    return 0
