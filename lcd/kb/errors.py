"""Errors of the knowledge base; every message names the file (or row) and the problem."""

from __future__ import annotations

__all__ = [
    "BlobError",
    "CommitError",
    "GenerationError",
    "KnowledgeBaseError",
    "LockedError",
    "SchemaVersionError",
]


class KnowledgeBaseError(RuntimeError):
    """A knowledge base cannot be opened, read or written; the message says which file and why."""


class SchemaVersionError(KnowledgeBaseError):
    """The database was written by another schema version than this code reads."""


class BlobError(KnowledgeBaseError):
    """A blob file is missing, does not match its hash, or is not a decodable PNG of the expected kind."""


class CommitError(KnowledgeBaseError):
    """A commit failed (e.g. the disk is full); the knowledge base is still at its previous generation.

    The underlying ``OSError`` (or other error) is the ``__cause__``.
    """


class GenerationError(KnowledgeBaseError, ValueError):
    """A generation number is out of order, already committed, or was never committed."""


class LockedError(KnowledgeBaseError):
    """Another process holds the knowledge base open for writing."""
