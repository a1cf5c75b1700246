"""align: the CLI's numbers bit for bit, the spec as keyword arguments,
strictness, priors, errors, the GIL released."""

import threading
import time

import numpy as np
import pytest

import beenav
from conftest import L5_2000_B3, L5_2000_B4, L5_2010_B4, cli_json

# `beenav align` exits 3 for an estimate printed with status unreliable
OK_OR_UNRELIABLE = (0, 3)


@pytest.fixture(scope="module")
def pair():
    return beenav.load_image(L5_2000_B4), beenav.load_image(L5_2010_B4)


def shifted(image, dx, dy, margin=10):
    """(reference, live) crops of one image: a reference point p is at
    p + (dx, dy) in the live crop."""
    h, w = image.shape
    ref = image[margin : h - margin, margin : w - margin]
    live = image[margin - dy : h - margin - dy, margin - dx : w - margin - dx]
    return ref, live


def assert_same_numbers(ours, cli, skip=("estimator", "model")):
    assert set(ours) == set(cli)
    for key in cli:
        if key not in skip:
            assert ours[key] == cli[key], key


@pytest.mark.parametrize(
    "kwargs, flags",
    [
        ({}, []),
        ({"preset": "paper"}, ["--transform", "cei", "--estimator", "direct"]),
        ({"transform": "iei", "estimator": "retransform"}, ["--transform", "iei", "--estimator", "retransform"]),
        ({"global": "always", "ecc": {"max_iterations": 20}}, ["--global", "always", "--ecc-iterations", "20"]),
        ({"ref_altitude": 1500.0, "gsd_at_ref": 1.0}, ["--ref-altitude", "1500", "--gsd-at-ref", "1"]),
    ],
)
def test_equal_to_the_cli_bit_for_bit(pair, kwargs, flags):
    ours = beenav.align(*pair, **kwargs).to_dict()
    cli = cli_json("align", L5_2000_B4, L5_2010_B4, "--json", "--threads", "1", *flags, ok_codes=OK_OR_UNRELIABLE)
    assert_same_numbers(ours, cli)


def test_the_result_carries_the_estimate(pair):
    ref, live = shifted(pair[0], 3, -2)
    r = beenav.align(ref, live)
    assert r.ok and r.status == "ok" and r.reason is None
    # The default fits the affine and reports its nearest similarity.
    assert r.transform == "grad-mag" and r.estimator == "ecc" and r.model == "similarity"
    np.testing.assert_allclose(r.translation_px, (3, -2), atol=0.05)
    assert r.a.shape == (6,) and r.a.dtype == np.float64
    assert (r.a[2], r.a[5]) == r.translation_px
    np.testing.assert_allclose(r.matrix, [[1, 0, 3], [0, 1, -2]], atol=0.05)
    assert r.covariance.shape == (6, 6) and np.all(np.diag(r.covariance) >= 0)
    assert r.pose_covariance.shape == (4, 4)
    assert 0.9 < r.confidence <= 1 and r.n_points > 0 and r.rms >= 0


def test_the_affine_is_reported_when_asked(pair):
    ref, live = shifted(pair[0], 3, -2)
    r = beenav.align(ref, live, ecc={"nearest_similarity": False})
    assert r.ok and r.model == "affine"
    np.testing.assert_allclose(r.translation_px, (3, -2), atol=0.05)
    assert abs(r.scale - 1) < 1e-3 and abs(r.rotation_deg) < 0.1
    # 3 px east at 2.8 m/px: the live camera is 8.4 m west (pose_offset's frames)
    assert r.dx_m == pytest.approx(-3 * 2.8, abs=0.2) and r.z_live_m == pytest.approx(2000, abs=5)
    assert "status='ok'" in repr(r) or 'status="ok"' in repr(r)


def test_matrix_maps_reference_pixels_to_live_pixels():
    # an exact zoom about the centre, as the estimate would give it
    ref = np.random.default_rng(1).random((31, 41)).astype(np.float32)
    r = beenav.align(ref, ref, transform="identity", estimator="direct")
    m, (w, h) = r.matrix, (41, 31)
    a = r.a
    cx, cy = (w - 1) / 2, (h - 1) / 2
    for x, y in [(0, 0), (40, 30), (7, 22)]:
        u, v = a[0] * (x - cx) + a[1] * (y - cy) + a[2], a[3] * (x - cx) + a[4] * (y - cy) + a[5]
        np.testing.assert_allclose(m @ [x, y, 1], [x + u, y + v], atol=1e-9)


def test_threads_and_priors(pair):
    ref, live = shifted(pair[0], 4, 1)
    r = beenav.align(ref, live)
    for threads in (0, 2):
        assert beenav.align(ref, live, threads=threads).to_dict() == r.to_dict()
    from_prior = beenav.align(ref, live, prior=r, **{"global": "never"})
    np.testing.assert_allclose(from_prior.translation_px, (4, 1), atol=0.05)
    assert beenav.align(ref, live, prior=list(r.a)).to_dict() == beenav.align(ref, live, prior=r).to_dict()
    # the direct estimator ignores a prior
    assert beenav.align(ref, live, preset="paper", prior=[0, 0, 9, 0, 0, 9]).to_dict() == beenav.align(ref, live, preset="paper").to_dict()


def test_dtypes_and_layouts(pair):
    ref, live = shifted(pair[0], 2, 2)
    reference = beenav.align(ref, live).to_dict()
    assert beenav.align(ref.astype(np.float64), live.astype(np.float64)).to_dict() == reference
    assert not ref.flags.c_contiguous  # a crop of a larger array
    assert beenav.align(np.ascontiguousarray(ref), np.ascontiguousarray(live)).to_dict() == reference
    u8 = lambda a: np.round(a * 255).astype(np.uint8)
    assert beenav.align(u8(ref), u8(live)).to_dict() == reference


def test_unreliable_estimates_and_strictness(pair):
    # band 3 of 2000 against band 4 of 2010: the default aligner flags it
    # or not; a noise image against the map never aligns
    noise = np.random.default_rng(7).random(pair[0].shape).astype(np.float32)
    r = beenav.align(pair[0], noise, **{"global": "never"})
    assert r.status == "unreliable" and not r.ok and r.reason
    with pytest.raises(beenav.AlignmentError, match="unreliable estimate") as raised:
        beenav.align(pair[0], noise, strict=True, **{"global": "never"})
    assert raised.value.result.to_dict() == r.to_dict()
    # an ok estimate passes strict
    assert beenav.align(*shifted(pair[0], 1, 1), strict=True).ok


def test_an_estimator_failure_is_an_alignment_error():
    flat = np.full((64, 64), 0.5, np.float32)
    with pytest.raises(beenav.AlignmentError) as raised:
        beenav.align(flat, flat, transform="identity", estimator="direct")
    assert raised.value.result is None
    assert issubclass(beenav.AlignmentError, RuntimeError)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"foo": 1}, "foo"),
        ({"transform": "sobel"}, "transform"),
        ({"estimator": 3}, "estimator"),
        ({"ecc": {"max_iterations": 0}}, "ecc.max_iterations"),
        ({"ecc": {"bogus": 1}}, "ecc"),
        ({"threshold": 2.0}, "threshold"),
        ({"motion_model": "similarity"}, "motion_model"),
        ({"entropy_block": {"size": [1, 1], "stride": [1, 1]}}, "entropy_block.size"),
        ({"preset": "fastest"}, "preset"),
        ({"prior": [1, 2]}, "prior"),
        ({"prior": "identity"}, "prior"),
        ({"ref_altitude": -5.0}, "ref_altitude"),
        ({"gsd_at_ref": float("nan")}, "gsd_at_ref"),
        ({"threads": -2}, "threads"),
        ({"lk": {"window_sigma": float("inf")}}, "lk"),
    ],
)
def test_value_errors_name_the_parameter(pair, kwargs, name):
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        beenav.align(*pair, **kwargs)


def test_input_errors_name_reference_or_live(pair):
    with pytest.raises(ValueError, match="live"):
        beenav.align(pair[0], pair[1][:-1])
    with pytest.raises(ValueError, match="reference"):
        beenav.align(pair[0][:5, :5], pair[1][:5, :5], preset="paper")
    with pytest.raises(TypeError, match="live"):
        beenav.align(pair[0], pair[1].astype(np.int64))


def test_spec_defaults_are_the_library_presets():
    default, paper = beenav.spec_defaults(), beenav.spec_defaults("paper")
    assert (default["transform"], default["estimator"], default["global"]) == ("gradient", "ecc", "auto")
    assert (paper["transform"], paper["estimator"]) == ("cei", "direct")
    assert default["entropy_block"] == {"size": [9, 9], "stride": [1, 1]}
    assert {k for k in default if default[k] != paper[k]} == {"transform", "estimator"}
    # every default written back is the same spec
    assert beenav.align(np.eye(40, dtype=np.float32), np.eye(40, dtype=np.float32), **default).to_dict() == \
        beenav.align(np.eye(40, dtype=np.float32), np.eye(40, dtype=np.float32)).to_dict()


def main_thread_runs_during(call):
    """How often the main thread ran while `call` ran in another thread
    (stamps at least 0.1 ms apart, strictly inside the call's span)."""
    span, stamps = [], []

    def work():
        start = time.perf_counter()
        call()
        span.extend([start, time.perf_counter()])

    worker = threading.Thread(target=work)
    worker.start()
    last = 0.0
    while worker.is_alive():
        now = time.perf_counter()
        if now - last > 1e-4:
            stamps.append(now)
            last = now
    worker.join()
    start, end = span
    margin = 1e-3
    return sum(start + margin < t < end - margin for t in stamps), end - start


def test_the_gil_is_released_during_the_computation(pair):
    big = np.tile(pair[0], (10, 10))
    for call in (lambda: beenav.align(big, big[::-1]), lambda: beenav.cei(big), lambda: beenav.navigate(iterations=1)):
        inside, seconds = main_thread_runs_during(call)
        # held, the GIL would keep the main thread out for the whole call
        assert inside > 10, (inside, seconds)
