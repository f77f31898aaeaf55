"""The knowledge base: a persistent, versioned store of what the detector is trained from.

An SQLite index (WAL mode) with content-addressed PNG blobs beside it (see
docs/kb.md). It holds reference frames (:class:`ReferenceEntry`), generic
object priors with the filter's verdict (:class:`PriorEntry`) and the
detector's own detections (:class:`DetectedEntry`), each with provenance.
Generations are versions: :meth:`KnowledgeBase.commit` adds one atomically
and :meth:`KnowledgeBase.entries` reads any committed generation back,
byte-identical. :func:`verify` checks a store; :func:`info` describes it.

Example::

    with KnowledgeBase("run/kb", create=True) as kb:
        kb.commit(0, [ReferenceEntry.from_frame(f, "reference") for f in ref.frames], policy="init")
        kb.commit(1, [DetectedEntry(...)], policy="paper")
        refs = kb.entries(kind="reference")
"""

from lcd.kb.errors import (
    BlobError,
    CommitError,
    GenerationError,
    KnowledgeBaseError,
    LockedError,
    SchemaVersionError,
)
from lcd.kb.report import VerifyReport, info, verify
from lcd.kb.schema import SCHEMA_VERSION
from lcd.kb.store import FAULT_STEPS, CleanupReport, GenerationInfo, KnowledgeBase
from lcd.kb.types import (
    KINDS,
    PRIOR_SOURCES,
    DetectedEntry,
    Entry,
    PriorEntry,
    ReferenceEntry,
    RejectedEntry,
    entries_equal,
)

__all__ = [
    "FAULT_STEPS",
    "KINDS",
    "PRIOR_SOURCES",
    "SCHEMA_VERSION",
    "BlobError",
    "CleanupReport",
    "CommitError",
    "DetectedEntry",
    "Entry",
    "GenerationError",
    "GenerationInfo",
    "KnowledgeBase",
    "KnowledgeBaseError",
    "LockedError",
    "PriorEntry",
    "ReferenceEntry",
    "RejectedEntry",
    "SchemaVersionError",
    "VerifyReport",
    "entries_equal",
    "info",
    "verify",
]
