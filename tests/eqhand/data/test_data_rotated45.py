"""Rotated45 (the real photos' 45-degree set): even k exact quarter turns, odd k quarter turns of one
interpolated image; points turned by Rz(-45 k). Checked against the synthetic re-renders at 45 k."""

import numpy as np
import torch

from eqhand.data.rotated45 import Rotated45
from eqhand.data.samples import record_to_sample
from eqhand.data.synthetic import SynthConfig, generate_val_family

CFG = SynthConfig(size=48)


class ListSet(torch.utils.data.Dataset):
    def __init__(self, items):
        self.items = items

    def __len__(self):
        return len(self.items)

    def __getitem__(self, i):
        return self.items[i]


def test_rotated45_matches_the_rerendered_45_degree_family():
    fam = generate_val_family(0, 2, CFG)
    ds = Rotated45(ListSet([record_to_sample(fam["val"][0])]))
    assert len(ds) == 8
    for k in range(8):
        got, ref = ds[k], record_to_sample(fam["val_rot45"][k])
        assert got["extra_rotation_deg"] == 45.0 * k
        assert torch.allclose(got["vertices"], ref["vertices"], atol=1e-3)
        assert torch.allclose(got["joints3d"], ref["joints3d"], atol=1e-3)
        if k % 2 == 0:
            # exact by construction: the same operations on the same values in one process
            assert torch.equal(got["image"], ref["image"]) and torch.equal(got["mask"], ref["mask"])
        else:  # interpolated: close to the re-render inside the central disc, not equal
            h = got["image"].shape[-1]
            yy, xx = np.mgrid[:h, :h] - (h - 1) / 2
            disc = torch.from_numpy(np.hypot(xx, yy) < 0.45 * h)
            diff = (got["image"] - ref["image"]).abs().mean(0)[disc]
            assert 0 < float(diff.mean()) < 0.05
            iou = (got["mask"] & ref["mask"]).sum() / (got["mask"] | ref["mask"]).sum()
            assert iou > 0.85
    # odd angles are exact quarter turns of one interpolated image
    # exact by construction: rot90 and flips move pixels, no arithmetic
    assert torch.equal(ds[3]["image"], torch.rot90(ds[1]["image"], 1, dims=(-2, -1)))


def test_negative_control_wrong_point_sign():
    fam = generate_val_family(0, 2, CFG)
    ds = Rotated45(ListSet([record_to_sample(fam["val"][0])]))
    ref = record_to_sample(fam["val_rot45"][1])
    from eqhand.render import rotate_points
    wrong = torch.from_numpy(rotate_points(fam["val"][0]["vertices"], -45.0))  # Rz(+45): the wrong sign
    assert not torch.allclose(wrong.float(), ref["vertices"], atol=1.0)
    assert torch.allclose(ds[1]["vertices"], ref["vertices"], atol=1e-3)
