"""End to end against OpenCV's findTransformECC on a fixture pair with a
known warp (opencv-python-headless is installed by scripts/test.sh for this
file only)."""

import numpy as np
import pytest

import beenav
from conftest import L5_2000_B4

cv2 = pytest.importorskip("cv2")

MARGIN = 10


def corner_error(m1, m2, w, h):
    corners = np.array([[0, 0, 1], [w - 1, 0, 1], [0, h - 1, 1], [w - 1, h - 1, 1]], float).T
    return np.abs(m1 @ corners - m2 @ corners).max()


@pytest.fixture(scope="module")
def warped_pair():
    """The 2000 Landsat 5 NIR tile and the same ground under a known affine
    (2° rotation, 2 % zoom, (1.7, −1.2) px), both cropped by MARGIN so that
    no border fill enters; `truth` maps crop pixels reference → live."""
    image = beenav.load_image(L5_2000_B4)
    h, w = image.shape
    centre = ((w - 1) / 2, (h - 1) / 2)
    m = cv2.getRotationMatrix2D(centre, 2.0, 1.02)
    m[:, 2] += (1.7, -1.2)
    live = cv2.warpAffine(image, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    crop = (slice(MARGIN, h - MARGIN), slice(MARGIN, w - MARGIN))
    a = m[:, :2]
    truth = np.hstack([a, (a @ [MARGIN, MARGIN] + m[:, 2] - MARGIN)[:, None]])
    return np.ascontiguousarray(image[crop]), np.ascontiguousarray(live[crop]), truth


def test_beenav_and_opencv_ecc_agree_with_the_truth(warped_pair):
    ref, live, truth = warped_pair
    h, w = ref.shape
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-6)
    _, warp = cv2.findTransformECC(ref, live, np.eye(2, 3, dtype=np.float32), cv2.MOTION_AFFINE, criteria, None, 5)
    ours = beenav.align(ref, live, transform="identity", estimator="ecc", **{"global": "never"}, strict=True)
    default = beenav.align(ref, live, strict=True)
    errors = {
        "opencv": corner_error(warp.astype(float), truth, w, h),
        "beenav ecc on intensities": corner_error(ours.matrix, truth, w, h),
        "beenav default": corner_error(default.matrix, truth, w, h),
        "beenav vs opencv": corner_error(ours.matrix, warp.astype(float), w, h),
    }
    print(errors)
    assert errors["opencv"] < 0.1, errors
    assert errors["beenav ecc on intensities"] < 0.1, errors
    assert errors["beenav default"] < 0.2, errors
    assert errors["beenav vs opencv"] < 0.15, errors
