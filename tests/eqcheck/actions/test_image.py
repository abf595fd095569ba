"""ImageRotation: counter-clockwise on screen, exact rot90 at multiples of 90 degrees (odd and
even sizes), grid_sample otherwise, circular mask, validation."""

import doctest
import math

import pytest
import torch

import eqcheck.actions.image as image_module
from eqcheck.actions import ImageRotation
from eqcheck.actions.image import disc_mask, quarter_turns
from eqcheck.errors import InvalidArgument, ShapeMismatch
from eqcheck.groups import SO2, SO3, C

C8 = C(8)
G45, G90 = C8.element(index=1), C8.element(index=2)


def coords(S):
    """(x, y) of every pixel centre in the y-up frame at the image centre, float64 (S, S)."""
    c = (S - 1) / 2
    r = torch.arange(S, dtype=torch.float64)
    rows, cols = torch.meshgrid(r, r, indexing="ij")
    return cols - c, c - rows


def rel_error(a, b, region):
    return ((a - b)[..., region].norm() / b[..., region].norm()).item()


def test_doctest():
    assert doctest.testmod(image_module).failed == 0


def test_counter_clockwise_on_screen():
    """A bright pixel at the top-right corner goes to the top-left corner after +90 degrees."""
    x = torch.zeros(1, 1, 3, 3)
    x[..., 0, 2] = 1.0
    y = ImageRotation(C(4))(C(4).element(index=1), x)
    assert y[0, 0, 0, 0] == 1.0 and y.sum() == 1.0
    # exact by construction: rot90 and flips move pixels, no arithmetic
    assert torch.equal(y, torch.rot90(x, 1, dims=(-2, -1)))


@pytest.mark.parametrize("S", [1, 2, 5, 8, 9, 16])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_multiples_of_90_are_exact_permutations(S, dtype):
    act = ImageRotation(SO2())
    x = torch.rand(2, 3, S, S, generator=torch.Generator().manual_seed(S)).to(dtype)
    for k in range(4):
        g = SO2().element(degrees=90 * k)
        assert act.is_exact(g)
        y = act(g, x)
        # exact by construction: rot90 and flips move pixels, no arithmetic
        assert y.dtype == dtype and torch.equal(y, torch.rot90(x, k, dims=(-2, -1)))
        # exact by construction: the same values, sorted
        assert torch.equal(y.flatten().sort().values, x.flatten().sort().values)
    g = SO2().element(degrees=90)
    assert torch.equal(act(g, act(g, act(g, act(g, x)))), x)  # g^4 = e, exactly


@pytest.mark.parametrize("interpolation", ["bilinear", "nearest", "bicubic"])
@pytest.mark.parametrize("S", [5, 8, 9])
def test_interpolation_agrees_with_rot90_at_90_degrees(interpolation, S):
    act = ImageRotation(SO2(), interpolation=interpolation)
    x = torch.rand(1, 2, S, S, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    for k in range(4):
        g = SO2().element(degrees=90 * k)
        y64 = act.interpolate(g, x)
        assert (y64 - torch.rot90(x, k, dims=(-2, -1))).abs().max() < 1e-12
        y32 = act.interpolate(g, x.float())
        assert (y32 - torch.rot90(x.float(), k, dims=(-2, -1))).abs().max() < 1e-5


def test_bilinear_rotates_a_linear_ramp_exactly_and_counter_clockwise():
    """Bilinear interpolation reproduces linear functions, so the 45-degree rotation of a ramp
    equals the analytic rotation inside the disc; the clockwise answer is far off (negative control)."""
    S, t = 17, math.pi / 4
    x, y = coords(S)

    def ramp(x, y):
        return 0.3 * x - 0.7 * y + 2.0

    img = ramp(x, y)[None, None]
    ccw = ramp(math.cos(t) * x + math.sin(t) * y, -math.sin(t) * x + math.cos(t) * y)[None, None]
    cw = ramp(math.cos(t) * x - math.sin(t) * y, math.sin(t) * x + math.cos(t) * y)[None, None]
    inner = x**2 + y**2 <= ((S - 1) / 2) ** 2
    out = ImageRotation(C8)(G45, img)
    assert (out - ccw)[..., inner].abs().max() < 1e-12
    assert (out - cw)[..., inner].abs().max() > 1.0


def smooth_image(S):
    x, y = coords(S)
    f = torch.exp(-((x - 4) ** 2 + (y - 2) ** 2) / 30) + 0.7 * torch.exp(-((x + 5) ** 2 + (y + 3) ** 2) / 20)
    return f[None, None]


def interpolation_error_45(act, img):
    """Relative error, inside the disc, of two 45-degree rotations against the exact 90-degree one."""
    S = img.shape[-1]
    x, y = coords(S)
    inner = x**2 + y**2 <= ((S - 1) / 2 - 1) ** 2
    return rel_error(act(G45, act(G45, img)), act(G90, img), inner)


def test_45_degree_error_smooth_vs_white_noise():
    """The measured interpolation error: small on a smooth image, large on white noise."""
    S = 33
    act = ImageRotation(C8, mask="circle")
    smooth = smooth_image(S)
    noise = torch.rand(1, 1, S, S, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    e_smooth, e_noise = interpolation_error_45(act, smooth), interpolation_error_45(act, noise)
    print(f"45-degree bilinear interpolation error (45+45 vs 90, {S}x{S}): smooth {e_smooth:.4f}, noise {e_noise:.4f}")
    assert e_smooth < 0.05 and e_noise > 0.15 and e_noise > 5 * e_smooth
    # The smooth image also matches its analytic rotation.
    x, y = coords(S)
    t = math.pi / 4
    xs, ys = math.cos(t) * x + math.sin(t) * y, -math.sin(t) * x + math.cos(t) * y
    truth = (torch.exp(-((xs - 4) ** 2 + (ys - 2) ** 2) / 30) + 0.7 * torch.exp(-((xs + 5) ** 2 + (ys + 3) ** 2) / 20))
    inner = x**2 + y**2 <= ((S - 1) / 2 - 1) ** 2
    assert rel_error(act(G45, smooth), truth[None, None], inner) < 0.02


def test_is_exact():
    act = ImageRotation(C8)
    assert [act.is_exact(g) for g in C8.elements()] == [True, False] * 4
    assert [g.index for g in act.exact_elements()] == [0, 2, 4, 6]
    cont = ImageRotation(SO2())
    assert cont.is_exact(SO2().element(radians=math.pi / 2 + 1e-13))
    assert not cont.is_exact(SO2().element(radians=math.pi / 2 + 1e-6))
    assert [g.degrees for g in cont.exact_elements()] == [0, 90, 180, 270]
    assert quarter_turns(C(12).element(index=9)) == 3 and quarter_turns(C(12).element(index=1)) is None
    assert act.is_exact(C(4).element(index=1))  # C4 embeds into C8


def test_circle_mask():
    for S in (1, 2, 5, 8, 9):
        m = disc_mask(S)
        assert torch.equal(m, torch.rot90(m, 1, dims=(0, 1))) and m.any()  # booleans: the disc mask is symmetric
    m9 = disc_mask(9)
    assert not m9[0, 0] and m9[0, 4] and m9[4, 4] and m9.sum() < 81
    act = ImageRotation(C8, mask="circle")
    x = torch.rand(2, 3, 9, 9, generator=torch.Generator().manual_seed(1))
    # exact by construction: masked pixels are multiplied by 0
    assert torch.equal(act.mask(x)[..., ~m9], torch.zeros_like(x[..., ~m9]))
    # exact by construction: the identity only applies the 0/1 mask
    assert torch.equal(act(C8.identity(), x), act.mask(x))
    # exact elements compose exactly on masked images, and the masked region is invariant
    # exact by construction: rot90 and flips move pixels, no arithmetic
    assert torch.equal(act(G90, act(G90, x)), act(G90 * G90, x))
    # exact by construction: masked pixels are multiplied by 0
    assert torch.equal(act(G45, x)[..., ~m9], torch.zeros_like(x[..., ~m9]))
    b = torch.ones(9, 9, dtype=torch.bool)
    assert torch.equal(act.mask(b), m9)  # works on bool masks too
    assert ImageRotation(C8).mask(x) is x


def test_shapes_dtypes_and_purity():
    act = ImageRotation(C8)
    x = torch.rand(2, 4, 3, 6, 6, generator=torch.Generator().manual_seed(2))
    x0 = x.clone()
    for g in (C8.identity(), G45, G90):
        y = act(g, x)
        assert y.shape == x.shape and y.dtype == x.dtype and y is not x
    assert torch.equal(x, x0)  # exact by construction: the input must be left untouched
    assert act(G45, torch.rand(7, 7)).shape == (7, 7)
    # exact by construction: rot90 and flips move pixels, no arithmetic
    assert torch.equal(act(G90, torch.arange(9).reshape(3, 3)), torch.rot90(torch.arange(9).reshape(3, 3)))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda():
    act = ImageRotation(C8, mask="circle")
    x = torch.rand(2, 3, 9, 9, device="cuda")
    for g in (G45, G90):
        y = act(g, x)
        assert y.device == x.device
        assert torch.allclose(y.cpu(), act(g, x.cpu()), atol=1e-5)


def test_validation_messages():
    act = ImageRotation(C8)
    with pytest.raises(ShapeMismatch, match=r"expected a square image \(H == W\).*got H=4, W=5"):
        act(G90, torch.zeros(1, 4, 5))
    with pytest.raises(ShapeMismatch, match=r"\(\.\.\., C, H, W\) \(at least 2 axes\), got shape \(5,\)"):
        act(G90, torch.zeros(5))
    with pytest.raises(InvalidArgument, match="expected an image tensor"):
        act(G90, [[0.0]])
    with pytest.raises(InvalidArgument, match=r"interpolating C8\[1\] \(45°\) needs a floating-point image"):
        act(G45, torch.zeros(3, 3, dtype=torch.int64))
    with pytest.raises(InvalidArgument, match="group must be C\\(N\\) or SO2\\(\\), got SO\\(3\\)"):
        ImageRotation(SO3())
    with pytest.raises(InvalidArgument, match="interpolation must be one of"):
        ImageRotation(C8, interpolation="linear")
    with pytest.raises(InvalidArgument, match="mask must be one of"):
        ImageRotation(C8, mask="square")
    with pytest.raises(InvalidArgument, match="does not embed into C8"):
        act(SO2().element(degrees=10), torch.zeros(3, 3))
