"""e3nn's own representation matrices in float64 (e3nn builds them from float32 generators unless
the default dtype is float64: then they are good to ~1e-15 instead of ~1e-6)."""

import torch


def e3nn_matrix(irreps, matrix: torch.Tensor) -> torch.Tensor:
    """``irreps.D_from_matrix(matrix)`` computed with float64 as torch's default dtype."""
    old = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        return irreps.D_from_matrix(matrix)
    finally:
        torch.set_default_dtype(old)
