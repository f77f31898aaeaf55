"""Lifelong change detection: the domain (simulator, detector, knowledge base, filter, synthesis, metrics)."""
