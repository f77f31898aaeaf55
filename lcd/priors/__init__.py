"""Object priors: the generic object bank (procedural and COCO) and the edge-image filter."""

from lcd.priors.types import ObjectPrior

__all__ = ["ObjectPrior"]
