"""Gymnasium framing of the lifelong change detection loop."""
