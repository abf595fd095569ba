import numpy as np
from PIL import Image

from eqhand.data.dataset import make_synthetic
from eqhand.data.grid import draw_tile, make_grid


def test_grid_png_with_mesh_overlay(tmp_path):
    ds = make_synthetic(5, size=32, seed=0)
    out = make_grid(ds, tmp_path / "grid.png", n=16, tile=64)
    img = np.asarray(Image.open(out))
    assert img.shape == (2 * 64, 4 * 64, 3)  # 5 samples on a 4-column grid
    tile = np.asarray(draw_tile(ds[0], ds_faces(), tile=64))
    plain = np.asarray(Image.fromarray((ds[0]["image"].numpy().transpose(1, 2, 0) * 255).round().astype(np.uint8))
                       .resize((64, 64), Image.NEAREST))
    changed = (np.abs(tile.astype(int) - plain.astype(int)).sum(-1) > 30).mean()
    assert 0.05 < changed < 0.8  # the overlay marks the hand, not the whole tile
    assert not list(tmp_path.glob(".*tmp*"))


def ds_faces():
    from eqhand.hand import template

    return template().faces
