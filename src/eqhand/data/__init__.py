"""Data: the synthetic generator, its on-disk format, torch Datasets, the real-world loader of
Ge et al. 2019, the sample grid and the ``eqhand data`` subcommands.

Heavy imports (torch) happen only in :mod:`.dataset` and :mod:`.realworld`.
"""

from .errors import DataError, DataFileError, IncompleteDatasetError
from .synthetic import GENERATOR_VERSION, VAL_SPLITS, SynthConfig, generate_sample, generate_val_family, rotate_record

__all__ = [
    "DataError", "DataFileError", "GENERATOR_VERSION", "IncompleteDatasetError", "SynthConfig", "VAL_SPLITS",
    "generate_sample", "generate_val_family", "rotate_record",
]
