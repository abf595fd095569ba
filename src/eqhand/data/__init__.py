"""Data: the synthetic generator, its on-disk format, torch Datasets, the real-world loader of
Ge et al. 2019, the sample grid and the ``eqhand data`` subcommands.

The data pipeline, one idea per module: :mod:`.samples` (record -> sample dict), :mod:`.resize`
(exact block averaging), :mod:`.dataset` (synthetic datasets), :mod:`.realworld`, :mod:`.splits`
(named splits), :mod:`.rotated` (exact 90-degree views), :mod:`.batches` (collate). torch is
imported only by those modules, not by this package.
"""

from .errors import DataError, DataFileError, IncompleteDatasetError
from .synthetic import GENERATOR_VERSION, VAL_SPLITS, SynthConfig, generate_sample, generate_val_family, rotate_record

__all__ = [
    "DataError", "DataFileError", "GENERATOR_VERSION", "IncompleteDatasetError", "SynthConfig", "VAL_SPLITS",
    "generate_sample", "generate_val_family", "rotate_record",
]
