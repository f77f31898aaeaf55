"""Object priors: the generic object bank (procedural and COCO) and the edge-image filter.

- :data:`GENERIC_CATEGORIES`: the paper's nine COCO categories.
- :func:`load_coco_priors` / :func:`load_coco_folder`: real COCO instance cut-outs
  (needs the ``coco`` extra), with a :class:`CocoReport` of what was kept and dropped.
- :func:`build_generic_bank` / :func:`generic_bank`: the embedded bank, rendered with pybullet.
- :class:`BankDefects` / :func:`apply_defects`: COCO-like cut-out defects for a share of the bank.
- :func:`edge_image`: the Sobel edge image of a crop.
- :class:`PriorFilter` with :class:`FilterConfig` / :func:`filter_config`: the object prior filter.
"""

from lcd.priors.bank import build_generic_bank, contact_sheet, generic_bank
from lcd.priors.categories import GENERIC_CATEGORIES
from lcd.priors.coco import load_coco_folder, load_coco_priors
from lcd.priors.coco_report import CocoLoadResult, CocoReport, MissingCategoryWarning
from lcd.priors.coco_schema import CocoFormatError
from lcd.priors.defects import DEFECT_KINDS, BankDefects, apply_defects
from lcd.priors.edges import EDGE_SIZES, edge_image, edge_images, sobel_magnitude
from lcd.priors.filter import FitReport, PriorFilter
from lcd.priors.filter_config import FILTER_PRESETS, FilterConfig, filter_config
from lcd.priors.types import ObjectPrior

__all__ = [
    "DEFECT_KINDS",
    "EDGE_SIZES",
    "FILTER_PRESETS",
    "GENERIC_CATEGORIES",
    "BankDefects",
    "CocoFormatError",
    "CocoLoadResult",
    "CocoReport",
    "FilterConfig",
    "FitReport",
    "MissingCategoryWarning",
    "ObjectPrior",
    "PriorFilter",
    "apply_defects",
    "build_generic_bank",
    "contact_sheet",
    "edge_image",
    "edge_images",
    "filter_config",
    "generic_bank",
    "load_coco_folder",
    "load_coco_priors",
    "sobel_magnitude",
]
