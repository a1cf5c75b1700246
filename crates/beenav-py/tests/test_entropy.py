"""iei / cei / transform: equal to the Rust results bit for bit, every dtype
and layout, every error naming its parameter."""

import numpy as np
import pytest

import beenav
from conftest import CROP, GOLDEN, bit_equal, run_cli


@pytest.fixture(scope="module")
def crop():
    return beenav.load_image(CROP)


def cli_plane(tmp_path, *args):
    out = tmp_path / "out.npy"
    run_cli("entropy", CROP, "-o", out, "--threads", "1", *args)
    return np.load(out)


def test_load_image_reads_the_crop_as_v_over_255(crop):
    assert crop.dtype == np.float32 and crop.shape == (64, 64)
    u8 = np.round(crop * 255).astype(np.uint8)
    assert bit_equal(u8.astype(np.float32) / np.float32(255), crop)


@pytest.mark.parametrize("kind", ["iei", "cei"])
def test_golden_and_cli_bit_for_bit(crop, tmp_path, kind):
    ours = getattr(beenav, kind)(crop)
    assert bit_equal(ours, cli_plane(tmp_path, "--kind", kind))
    golden = np.load(GOLDEN / f"olinda-l7-b4-{kind}-paper.npy")
    # the golden test's tolerance (room for another compiler's vectorisation)
    np.testing.assert_allclose(ours, golden, rtol=0, atol=1e-5)


def test_parameters_match_the_cli_flags(crop, tmp_path):
    ours = beenav.iei(crop, block=7, stride=2, threshold=0.2)
    assert bit_equal(ours, cli_plane(tmp_path, "--kind", "iei", "--block", "7", "--stride", "2", "--threshold", "0.2"))
    ours = beenav.cei(crop, contrast_block=3, block=(7, 7), entropy_model="histogram", histogram_bins=16, contrast_floor=0.0)
    theirs = cli_plane(tmp_path, "--kind", "cei", "--contrast-block", "3", "--block", "7",
                       "--entropy-model", "histogram", "--bins", "16", "--contrast-floor", "0")
    assert bit_equal(ours, theirs)
    assert bit_equal(beenav.transform(crop), cli_plane(tmp_path, "--kind", "gradient"))
    assert bit_equal(beenav.transform(crop, "identity"), crop)


def test_rectangular_blocks_and_the_output_size(crop):
    out = beenav.iei(crop, block=(9, 5), stride=(2, 1))
    assert out.shape == ((64 - 5) // 1 + 1, (64 - 9) // 2 + 1)
    assert out.dtype == np.float32 and out.min() >= 0 and out.max() <= 1


def test_dtypes_are_converted_as_the_cli_decodes_images(crop):
    reference = beenav.cei(crop)
    u8 = np.round(crop * 255).astype(np.uint8)
    assert bit_equal(beenav.cei(u8), reference)                       # v/255
    assert bit_equal(beenav.cei(u8.astype(np.uint16) * 257), reference)  # v/65535
    assert bit_equal(beenav.cei(crop.astype(np.float64)), reference)  # narrowed
    assert bit_equal(beenav.cei(crop.tolist()), beenav.cei(np.asarray(crop.tolist())))


def test_non_contiguous_arrays(crop):
    reference = beenav.iei(crop)
    big = np.zeros((128, 192), np.float32)
    big[::2, ::3] = crop
    view = big[::2, ::3]
    assert not view.flags.c_contiguous
    assert bit_equal(beenav.iei(view), reference)
    assert bit_equal(beenav.iei(np.asfortranarray(crop)), reference)
    flipped = crop[::-1, :]
    assert bit_equal(beenav.iei(flipped), beenav.iei(np.ascontiguousarray(flipped)))
    assert bit_equal(beenav.iei(big.astype(np.float64)[::2, ::3]), reference)


def test_threads_give_the_same_numbers(crop):
    reference = beenav.cei(crop)
    for threads in (0, 2, 3):
        assert bit_equal(beenav.cei(crop, threads=threads), reference)


def test_input_is_not_modified(crop):
    before = crop.copy()
    beenav.cei(crop)
    assert bit_equal(crop, before)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda img: beenav.iei(img, block=1), "block"),
        (lambda img: beenav.iei(img, block=-3), "block"),
        (lambda img: beenav.iei(img, block="nine"), "block"),
        (lambda img: beenav.iei(img, stride=10), "stride"),
        (lambda img: beenav.iei(img, threshold=1.5), "threshold"),
        (lambda img: beenav.iei(img, entropy_model="shannon"), "entropy_model"),
        (lambda img: beenav.iei(img, histogram_bins=1), "histogram_bins"),
        (lambda img: beenav.iei(img, threads=-1), "threads"),
        (lambda img: beenav.cei(img, contrast_floor=-0.1), "contrast_floor"),
        (lambda img: beenav.cei(img, contrast_block=0), "contrast_block"),
        (lambda img: beenav.cei(img, contrast_stride=9), "contrast_stride"),
        (lambda img: beenav.iei(img, block=65), "image"),
        (lambda img: beenav.iei(img[None]), "image"),
        (lambda img: beenav.iei(img[:0]), "image"),
        (lambda img: beenav.transform(img, "nope"), "kind"),
        (lambda img: beenav.transform(img, foo=1), "foo"),
        (lambda img: beenav.transform(img, gradient_radius=0), "gradient_radius"),
    ],
)
def test_value_errors_name_the_parameter(crop, call, name):
    with pytest.raises(ValueError, match=name):
        call(crop)


def test_non_finite_samples_are_named_with_their_pixel(crop):
    bad = crop.copy()
    bad[3, 5] = np.nan
    with pytest.raises(ValueError, match=r"image: value NaN at row 3, column 5"):
        beenav.iei(bad)
    with pytest.raises(ValueError, match="image"):
        beenav.iei(np.full((16, 16), 1e300))  # beyond float32


def test_unsupported_dtypes_are_type_errors(crop):
    with pytest.raises(TypeError, match="int32"):
        beenav.iei(crop.astype(np.int32))
    with pytest.raises(TypeError, match="complex"):
        beenav.iei(crop.astype(np.complex64))
