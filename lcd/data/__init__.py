"""Frame, round and dataset types; the folder dataset format."""

from lcd.data.folder import FolderDataset, read_dataset, read_folder, write_dataset, write_folder
from lcd.data.png import DatasetError
from lcd.data.types import CameraIntrinsics, Dataset, Frame, PlacedObject, Round

__all__ = [
    "CameraIntrinsics",
    "Dataset",
    "DatasetError",
    "FolderDataset",
    "Frame",
    "PlacedObject",
    "Round",
    "read_dataset",
    "read_folder",
    "write_dataset",
    "write_folder",
]
