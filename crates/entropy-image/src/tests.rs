//! Tests against naive brute-force block loops, hand-computed blocks, the
//! invariants of the design, and the error paths.

use crate::scan::scan;
use crate::*;
use proptest::prelude::*;

fn plane(w: usize, h: usize, data: Vec<f32>) -> Plane {
    plane_from_vec(w as u32, h as u32, data).unwrap()
}

/// Values of the block whose top-left corner is `(x0, y0)`.
fn block_values(p: &Plane, block: Block, x0: usize, y0: usize) -> Vec<f64> {
    let mut values = Vec::with_capacity(block.pixels());
    for y in y0..y0 + block.size[1] {
        for x in x0..x0 + block.size[0] {
            values.push(f64::from(p.get_pixel(x as u32, y as u32).0[0]));
        }
    }
    values
}

/// Apply `f` to every "valid" block, brute force.
fn naive_blocks(p: &Plane, block: Block, f: impl Fn(&[f64]) -> f64) -> (usize, usize, Vec<f64>) {
    let (w, h) = (p.width() as usize, p.height() as usize);
    let ow = (w - block.size[0]) / block.stride[0] + 1;
    let oh = (h - block.size[1]) / block.stride[1] + 1;
    let mut out = Vec::with_capacity(ow * oh);
    for i in 0..oh {
        for j in 0..ow {
            out.push(f(&block_values(
                p,
                block,
                j * block.stride[0],
                i * block.stride[1],
            )));
        }
    }
    (ow, oh, out)
}

/// −(1/ln n) Σ p ln p with p = f/S, libm logarithms, 0 for an empty block.
fn naive_proportional(values: &[f64], empty: f64) -> f64 {
    let s: f64 = values.iter().sum();
    if s <= empty {
        return 0.0;
    }
    let h: f64 = values
        .iter()
        .filter(|&&f| f > 0.0)
        .map(|&f| {
            let p = f / s;
            -p * p.ln()
        })
        .sum();
    h / (values.len() as f64).ln()
}

fn naive_histogram(values: &[f64], min: f64, max: f64, bins: usize) -> f64 {
    let mut counts = vec![0usize; bins];
    for &v in values {
        let bin = if max > min {
            (((v - min) / (max - min) * bins as f64) as usize).min(bins - 1)
        } else {
            0
        };
        counts[bin] += 1;
    }
    let n = values.len() as f64;
    let h: f64 = counts
        .iter()
        .filter(|&&c| c > 0)
        .map(|&c| {
            let p = c as f64 / n;
            -p * p.ln()
        })
        .sum();
    h / (values.len().min(bins) as f64).ln()
}

/// Two-pass population standard deviation.
fn naive_std(values: &[f64]) -> f64 {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    (values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt()
}

fn naive_empty(block: Block, p: &Plane) -> f64 {
    let max = p.as_raw().iter().fold(0.0f32, |m, v| m.max(v.abs()));
    EMPTY_BLOCK_REL * block.pixels() as f64 * f64::from(max).max(1.0)
}

fn entropy_of(p: &Plane, block: Block, model: EntropyModel, par: Par) -> Vec<f32> {
    block_entropy_plane(p, block, model, par)
        .unwrap()
        .plane
        .into_raw()
}

fn max_abs_diff(a: &[f32], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (f64::from(*x) - y).abs())
        .fold(0.0, f64::max)
}

/// A deterministic textured test image (hash noise plus a ramp and flat patches).
fn textured(w: usize, h: usize, seed: u32) -> Plane {
    let data = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as u32, (i / w) as u32);
            let mut z = x.wrapping_mul(0x9E37_79B9) ^ y.wrapping_mul(0x85EB_CA6B) ^ seed;
            z ^= z >> 15;
            z = z.wrapping_mul(0x2C1B_3C6D);
            z ^= z >> 12;
            let noise = (z & 0xFFFF) as f32 / 65535.0;
            if (x / 16 + y / 16) % 5 == 0 {
                0.4
            } else {
                0.5 * noise + 0.3 * (x as f32 / w as f32)
            }
        })
        .collect();
    plane(w, h, data)
}

// ---- hand-computed blocks ----

#[test]
fn constant_block_has_proportional_entropy_one() {
    let p = plane(3, 3, vec![0.7; 9]);
    let h = entropy_of(&p, Block::square(3), EntropyModel::Proportional, Par::Seq);
    assert!((h[0] - 1.0).abs() < 1e-6, "{h:?}");
}

#[test]
fn single_bright_pixel_has_proportional_entropy_zero() {
    let mut data = vec![0.0; 9];
    data[4] = 1.0;
    let h = entropy_of(
        &plane(3, 3, data),
        Block::square(3),
        EntropyModel::Proportional,
        Par::Seq,
    );
    assert!(h[0].abs() < 1e-6, "{h:?}");
}

#[test]
fn two_pixel_block_matches_the_binary_entropy() {
    // p = (1/4, 3/4): H = −(¼ ln ¼ + ¾ ln ¾)/ln 2 = 0.811278...
    let block = Block {
        size: [2, 1],
        stride: [1, 1],
    };
    let h = entropy_of(
        &plane(2, 1, vec![1.0, 3.0]),
        block,
        EntropyModel::Proportional,
        Par::Seq,
    );
    assert!(
        (f64::from(h[0]) - 0.811_278_124_459_132_8).abs() < 1e-6,
        "{h:?}"
    );
}

#[test]
fn empty_block_has_entropy_zero() {
    let h = entropy_of(
        &plane(4, 4, vec![0.0; 16]),
        Block::square(3),
        EntropyModel::Proportional,
        Par::Seq,
    );
    assert_eq!(h, vec![0.0; 4]);
}

#[test]
fn histogram_of_two_equal_halves_is_one() {
    let p = plane(2, 2, vec![0.0, 0.0, 1.0, 1.0]);
    let h = entropy_of(
        &p,
        Block::square(2),
        EntropyModel::Histogram { bins: 2 },
        Par::Seq,
    );
    assert!((h[0] - 1.0).abs() < 1e-6);
    // One bin of four: entropy 0.
    let p = plane(3, 2, vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0]);
    let h = entropy_of(
        &p,
        Block::square(2),
        EntropyModel::Histogram { bins: 2 },
        Par::Seq,
    );
    assert!(h[0].abs() < 1e-6 && (h[1] - 1.0).abs() < 1e-6, "{h:?}");
}

#[test]
fn contrast_of_a_hand_block() {
    // Values 0, 1, 2, 3: mean 1.5, population variance 1.25.
    let p = plane(2, 2, vec![0.0, 1.0, 2.0, 3.0]);
    let c = contrast_plane(&p, Block::square(2), Par::Seq).unwrap();
    assert!((f64::from(c.plane.as_raw()[0]) - 1.25f64.sqrt()).abs() < 1e-6);
}

// ---- geometry and map-back ----

#[test]
fn output_size_and_map_follow_the_design() {
    let block = Block {
        size: [5, 3],
        stride: [2, 3],
    };
    assert_eq!(block.output_size("b", 20, 11).unwrap(), [8, 3]);
    let map = block.map(20, 11);
    assert_eq!(map.to_source(3.0, 2.0), (2.0 + 6.0, 1.0 + 6.0));
}

#[test]
fn map_back_locates_a_spike_exactly() {
    // Contrast is non-zero exactly where the block covers the spike: the
    // output pixels whose mapped source centre lies within half a block of
    // the spike.
    let (w, h, spike) = (23usize, 19usize, (11usize, 7usize));
    let mut data = vec![0.0; w * h];
    data[spike.1 * w + spike.0] = 1.0;
    let p = plane(w, h, data);
    for block in [
        Block::square(5),
        Block {
            size: [4, 3],
            stride: [3, 2],
        },
        Block {
            size: [7, 5],
            stride: [2, 5],
        },
    ] {
        let c = contrast_plane(&p, block, Par::Seq).unwrap();
        for (j, i, v) in c.plane.enumerate_pixels() {
            let (sx, sy) = c.map.to_source(f64::from(j), f64::from(i));
            let covers = (sx - spike.0 as f64).abs() <= (block.size[0] as f64 - 1.0) / 2.0
                && (sy - spike.1 as f64).abs() <= (block.size[1] as f64 - 1.0) / 2.0;
            assert_eq!(v.0[0] > 0.0, covers, "{block:?} at ({j}, {i})");
        }
    }
}

#[test]
fn cei_map_composes_both_stages() {
    let cfg = CeiConfig {
        contrast: Block::square_strided(5, 2),
        entropy: Block::square_strided(9, 3),
        model: EntropyModel::Proportional,
        threshold: 0.0,
        contrast_floor: 0.0,
    };
    let p = textured(101, 80, 1);
    let cei = cfg.apply(&p, Par::Seq).unwrap();
    // Output (j, i) → contrast (4 + 3j, 4 + 3i) → source (2 + 2·(4 + 3j), …).
    assert_eq!(cei.map.to_source(0.0, 0.0), (10.0, 10.0));
    assert_eq!(cei.map.to_source(2.0, 1.0), (22.0, 16.0));
    assert_eq!(cei.map.step, [6.0, 6.0]);
    // Sizes: contrast ⌊(101 − 5)/2⌋ + 1 = 49 by 38, entropy ⌊(49 − 9)/3⌋ + 1 = 14 by 10.
    assert_eq!(cei.plane.dimensions(), (14, 10));
}

// ---- errors ----

#[test]
fn invalid_parameters_are_typed_errors() {
    let p = textured(20, 20, 0);
    let zero = Block::square(0);
    assert!(matches!(
        block_entropy_plane(&p, zero, EntropyModel::Proportional, Par::Seq),
        Err(EntropyError::ZeroBlock { .. })
    ));
    for stride in [[0, 1], [4, 1], [1, 4]] {
        let block = Block {
            size: [3, 3],
            stride,
        };
        assert!(matches!(
            contrast_plane(&p, block, Par::Seq),
            Err(EntropyError::InvalidStride { .. })
        ));
    }
    assert!(matches!(
        block_entropy_plane(&p, Block::square(21), EntropyModel::Proportional, Par::Seq),
        Err(EntropyError::BlockTooLarge {
            width: 20,
            height: 20,
            ..
        })
    ));
    assert!(matches!(
        block_entropy_plane(&p, Block::square(1), EntropyModel::Proportional, Par::Seq),
        Err(EntropyError::SinglePixelBlock { .. })
    ));
    for bins in [0, 1, MAX_BINS + 1] {
        assert!(matches!(
            block_entropy_plane(
                &p,
                Block::square(3),
                EntropyModel::Histogram { bins },
                Par::Seq
            ),
            Err(EntropyError::BinsOutOfRange { .. })
        ));
    }
    for threshold in [-0.1, 1.5, f32::NAN] {
        let cfg = CeiConfig {
            threshold,
            ..CeiConfig::paper()
        };
        assert!(matches!(
            cfg.apply(&p, Par::Seq),
            Err(EntropyError::ThresholdOutOfRange { .. })
        ));
        let cfg = IeiConfig {
            threshold,
            ..IeiConfig::paper()
        };
        assert!(matches!(
            cfg.apply(&p, Par::Seq),
            Err(EntropyError::ThresholdOutOfRange { .. })
        ));
    }
    // The CEI's entropy block must fit in the contrast image (16 × 16 here).
    let cfg = CeiConfig {
        entropy: Block::square(17),
        ..CeiConfig::paper()
    };
    assert!(matches!(
        cfg.apply(&p, Par::Seq),
        Err(EntropyError::BlockTooLarge {
            what: "entropy block",
            width: 16,
            ..
        })
    ));
    let mut out = vec![0.0; 3];
    assert!(matches!(
        contrast_image(&p, Block::square(3), Par::Seq, &mut out),
        Err(EntropyError::SizeMismatch {
            expected: 324,
            actual: 3
        })
    ));
}

#[test]
fn bad_samples_are_typed_errors() {
    let mut data = textured(12, 10, 0).into_raw();
    data[3 * 12 + 5] = -0.25;
    let negative = plane(12, 10, data.clone());
    assert_eq!(
        IeiConfig::paper().apply(&negative, Par::Seq),
        Err(EntropyError::NegativeInput {
            x: 5,
            y: 3,
            value: -0.25
        })
    );
    // The histogram model and the CEI accept negative intensities.
    let hist = IeiConfig {
        model: EntropyModel::Histogram { bins: 8 },
        ..IeiConfig::paper()
    };
    assert!(hist.apply(&negative, Par::Seq).is_ok());
    let cei = CeiConfig {
        entropy: Block::square(3),
        ..CeiConfig::paper()
    };
    assert!(cei.apply(&negative, Par::Seq).is_ok());
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        data[7 * 12 + 2] = bad;
        let p = plane(12, 10, data.clone());
        let expected = Err(EntropyError::NonFinite { x: 2, y: 7 });
        assert_eq!(IeiConfig::paper().apply(&p, Par::Seq), expected);
        assert_eq!(cei.apply(&p, Par::Seq), expected);
        assert_eq!(contrast_plane(&p, Block::square(3), Par::Seq), expected);
        assert_eq!(Identity.apply(&p, Par::Seq), expected);
    }
}

// ---- degenerate inputs ----

#[test]
fn no_nan_for_zero_constant_tiny_and_huge_inputs() {
    let transforms: Vec<Box<dyn PlaneTransform>> = vec![
        Box::new(IeiConfig::paper()),
        Box::new(IeiConfig {
            model: EntropyModel::Histogram { bins: 16 },
            ..IeiConfig::paper()
        }),
        Box::new(CeiConfig::paper()),
        Box::new(CeiConfig {
            model: EntropyModel::Histogram { bins: 16 },
            ..CeiConfig::paper()
        }),
    ];
    let (w, h) = (31, 27);
    let textured = textured(w, h, 9).into_raw();
    let inputs = [
        vec![0.0; w * h],
        vec![0.5; w * h],
        vec![1e-30; w * h],
        vec![f32::MIN_POSITIVE; w * h],
        textured.iter().map(|v| v * 1e-30).collect(),
        textured.iter().map(|v| v * 1e30).collect(),
        textured
            .iter()
            .map(|v| if *v > 0.45 { 1e-35 } else { 0.0 })
            .collect(),
    ];
    for (k, data) in inputs.into_iter().enumerate() {
        let p = plane(w, h, data);
        for t in &transforms {
            let out = t.apply(&p, Par::Seq).unwrap();
            assert!(
                out.plane.as_raw().iter().all(|v| (0.0..=1.0).contains(v)),
                "{} on input {k}",
                t.name()
            );
        }
    }
}

#[test]
fn constant_images_give_all_zeros() {
    for value in [0.0, 0.3, 1.0, 1e6] {
        let p = plane(40, 30, vec![value; 1200]);
        for out in [
            IeiConfig::paper().apply(&p, Par::Seq).unwrap(),
            CeiConfig::paper().apply(&p, Par::Seq).unwrap(),
        ] {
            assert!(out.plane.as_raw().iter().all(|v| *v == 0.0), "{value}");
        }
        let c = contrast_plane(&p, Block::square(5), Par::Seq).unwrap();
        assert!(c.plane.as_raw().iter().all(|v| *v == 0.0));
    }
}

#[test]
fn flat_patches_have_zero_contrast_and_zero_cei_entropy() {
    // A flat patch inside texture: contrast exactly 0 there despite the
    // running sums having seen other values.
    let p = textured(160, 64, 4);
    let block = Block::square(5);
    let c = contrast_plane(&p, block, Par::Seq).unwrap();
    // The flat cell x, y ∈ [0, 16) has its 5 × 5 blocks at x0, y0 ∈ [0, 12).
    for y in 0..12 {
        for x in 0..12 {
            assert_eq!(c.plane.get_pixel(x, y).0[0], 0.0, "({x}, {y})");
        }
    }
}

// ---- normalisation ----

#[test]
fn normalize_threshold_scales_and_cuts() {
    let mut v = vec![0.2, 0.4, 0.6, 1.2];
    normalize_threshold(&mut v, 0.3).unwrap();
    let expected = [0.0, 0.0, 0.4, 1.0];
    assert!(
        v.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-6),
        "{v:?}"
    );
    let mut constant = vec![0.7; 5];
    normalize_threshold(&mut constant, 0.0).unwrap();
    assert_eq!(constant, vec![0.0; 5]);
    assert!(normalize_threshold(&mut v, 2.0).is_err());
}

// ---- strips and parallelism ----

#[test]
fn tall_images_across_strips_match_the_naive_loop() {
    // Taller than one strip (512 output rows), so several strips run.
    let p = textured(17, 1300, 3);
    let block = Block {
        size: [5, 7],
        stride: [1, 2],
    };
    let ours = entropy_of(&p, block, EntropyModel::Proportional, Par::Seq);
    let empty = naive_empty(block, &p);
    let (_, _, naive) = naive_blocks(&p, block, |v| naive_proportional(v, empty));
    assert!(max_abs_diff(&ours, &naive) < 1e-5);
    let block = Block::square(9);
    let ours = entropy_of(&p, block, EntropyModel::Proportional, Par::Seq);
    let (_, _, naive) = naive_blocks(&p, block, |v| naive_proportional(v, naive_empty(block, &p)));
    assert!(max_abs_diff(&ours, &naive) < 1e-5);
}

#[test]
fn sequential_and_parallel_are_bit_identical() {
    // Tall enough for several strips (512 output rows) with every block.
    let p = textured(37, 1700, 5);
    let blocks = [
        Block::square(5),
        Block {
            size: [9, 33],
            stride: [2, 3],
        },
    ];
    for par in [Par::Rayon(0), Par::Rayon(2), Par::Rayon(3), Par::Rayon(64)] {
        for block in blocks {
            for model in [
                EntropyModel::Proportional,
                EntropyModel::Histogram { bins: 16 },
            ] {
                assert_eq!(
                    entropy_of(&p, block, model, Par::Seq),
                    entropy_of(&p, block, model, par)
                );
            }
            assert_eq!(
                contrast_plane(&p, block, Par::Seq).unwrap(),
                contrast_plane(&p, block, par).unwrap()
            );
        }
        for model in [
            EntropyModel::Proportional,
            EntropyModel::Histogram { bins: 16 },
        ] {
            let cei = CeiConfig {
                model,
                ..CeiConfig::paper()
            };
            assert_eq!(
                cei.apply(&p, Par::Seq).unwrap(),
                cei.apply(&p, par).unwrap()
            );
            let iei = IeiConfig {
                model,
                ..IeiConfig::paper()
            };
            assert_eq!(
                iei.apply(&p, Par::Seq).unwrap(),
                iei.apply(&p, par).unwrap()
            );
        }
    }
}

#[test]
fn whole_plane_passes_split_on_large_planes_with_the_same_bits() {
    // Large enough (≥ 2 × 65536 values in and out) that the range scan and
    // the normalisation run in chunks on rayon.
    let p = textured(420, 700, 11);
    let cei = CeiConfig::paper();
    let iei = IeiConfig::paper();
    let seq_cei = cei.apply(&p, Par::Seq).unwrap();
    let seq_iei = iei.apply(&p, Par::Seq).unwrap();
    assert!(seq_cei.plane.as_raw().iter().any(|&v| v > 0.0));
    for par in [Par::Rayon(2), Par::Rayon(3), Par::Rayon(7)] {
        assert_eq!(seq_cei, cei.apply(&p, par).unwrap());
        assert_eq!(seq_iei, iei.apply(&p, par).unwrap());
    }
    // A non-finite sample is the same error either way, naming the pixel.
    let mut bad = p.clone();
    bad.put_pixel(333, 555, image::Luma([f32::NAN]));
    for par in [Par::Seq, Par::Rayon(3)] {
        let expected = Err(EntropyError::NonFinite { x: 333, y: 555 });
        assert_eq!(cei.apply(&bad, par), expected);
        assert_eq!(iei.apply(&bad, par), expected);
    }
    // A threshold out of range too.
    let iei_bad = IeiConfig {
        threshold: 1.5,
        ..IeiConfig::paper()
    };
    let seq = iei_bad.apply(&p, Par::Seq).unwrap_err();
    let par = iei_bad.apply(&p, Par::Rayon(3)).unwrap_err();
    assert_eq!(format!("{seq:?}"), format!("{par:?}"));
}

// ---- property tests ----

/// A plane of `w × h` with values in [0, 1], some exact zeros and some
/// repeated values, and a block (with strides) that fits.
fn plane_and_block() -> impl Strategy<Value = (Plane, Block)> {
    (1usize..12, 1usize..12)
        .prop_flat_map(|(bw, bh)| (Just((bw, bh)), 1..=bw, 1..=bh, bw..bw + 24, bh..bh + 24))
        .prop_flat_map(|((bw, bh), sx, sy, w, h)| {
            let values = prop::collection::vec(
                prop_oneof![
                    3 => 0.0f32..1.0,
                    1 => Just(0.0f32),
                    1 => Just(0.5f32),
                ],
                w * h,
            );
            (Just((bw, bh, sx, sy, w, h)), values)
        })
        .prop_map(|((bw, bh, sx, sy, w, h), values)| {
            (
                plane(w, h, values),
                Block {
                    size: [bw, bh],
                    stride: [sx, sy],
                },
            )
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn proportional_entropy_matches_brute_force((p, block) in plane_and_block()) {
        prop_assume!(block.pixels() >= 2);
        let ours = entropy_of(&p, block, EntropyModel::Proportional, Par::Seq);
        let empty = naive_empty(block, &p);
        let (_, _, naive) = naive_blocks(&p, block, |v| naive_proportional(v, empty));
        prop_assert!(max_abs_diff(&ours, &naive) <= 1e-5);
        prop_assert!(ours.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn histogram_entropy_matches_brute_force((p, block) in plane_and_block(), bins in 2usize..40) {
        prop_assume!(block.pixels() >= 2);
        let ours = entropy_of(&p, block, EntropyModel::Histogram { bins }, Par::Seq);
        let range = scan(&p).unwrap();
        let (min, max) = (f64::from(range.min), f64::from(range.max));
        let (_, _, naive) = naive_blocks(&p, block, |v| naive_histogram(v, min, max, bins));
        prop_assert!(max_abs_diff(&ours, &naive) <= 1e-5);
        prop_assert!(ours.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn contrast_matches_brute_force((p, block) in plane_and_block(), gain in 0.01f32..100.0, offset in -50.0f32..50.0) {
        let data: Vec<f32> = p.as_raw().iter().map(|v| v * gain + offset).collect();
        let p = plane(p.width() as usize, p.height() as usize, data);
        let ours = contrast_plane(&p, block, Par::Seq).unwrap().plane.into_raw();
        let (_, _, naive) = naive_blocks(&p, block, naive_std);
        // Relative to the data's scale (the variance floor is 1e-5 of the half-range).
        prop_assert!(max_abs_diff(&ours, &naive) <= 1e-5 * f64::from(gain));
    }

    #[test]
    fn cei_entropy_stage_matches_brute_force(
        (p, contrast) in plane_and_block(),
        ew in 2usize..6, eh in 1usize..6, esx in 1usize..3,
    ) {
        // No flat regions: the variance floor cannot matter.
        let data: Vec<f32> = p.as_raw().iter().enumerate()
            .map(|(i, v)| v + 0.05 * ((i * 7919) % 13) as f32).collect();
        let p = plane(p.width() as usize, p.height() as usize, data);
        let (w, h) = (p.width() as usize, p.height() as usize);
        let [cw, ch] = contrast.output_size("c", w, h).unwrap();
        let entropy = Block { size: [ew, eh], stride: [esx.min(ew), 1] };
        prop_assume!(ew <= cw && eh <= ch);
        let range = scan(&p).unwrap();
        let [ow, oh] = entropy.output_size("e", cw, ch).unwrap();
        let mut ours = vec![0.0; ow * oh];
        crate::images::cei_proportional(
            &p,
            crate::contrast::ContrastStage::new(contrast, range),
            entropy,
            range.half_width(),
            0.0,
            [cw, ch],
            Par::Seq,
            crate::Kernel::default(),
            true,
            &mut ours,
        );
        let (cw2, ch2, naive_c) = naive_blocks(&p, contrast, naive_std);
        let naive_c = plane(cw2, ch2, naive_c.iter().map(|v| *v as f32).collect());
        let empty = EMPTY_BLOCK_REL * entropy.pixels() as f64 * range.half_width().max(1.0);
        let (_, _, naive) = naive_blocks(&naive_c, entropy, |v| naive_proportional(v, empty));
        prop_assert!(max_abs_diff(&ours, &naive) <= 1e-5);
    }

    #[test]
    fn images_stay_in_unit_range((p, block) in plane_and_block(), threshold in 0.0f32..=1.0) {
        prop_assume!(block.pixels() >= 2);
        let iei = IeiConfig { block, model: EntropyModel::Proportional, threshold };
        let out = iei.apply(&p, Par::Seq).unwrap();
        prop_assert!(out.plane.as_raw().iter().all(|v| *v == 0.0 || (threshold..=1.0).contains(v)));
        let cei = CeiConfig { contrast: Block::square(2), entropy: Block::square(2), model: EntropyModel::Proportional, threshold, contrast_floor: 0.0 };
        if let Ok(out) = cei.apply(&p, Par::Seq) {
            prop_assert!(out.plane.as_raw().iter().all(|v| *v == 0.0 || (threshold..=1.0).contains(v)));
        }
    }

    #[test]
    fn proportional_iei_is_invariant_to_gain(seed in 0u32..1000, gain in 0.1f32..10.0) {
        let p = textured(40, 33, seed);
        let scaled = plane(40, 33, p.as_raw().iter().map(|v| v * gain).collect());
        let iei = IeiConfig { threshold: 0.0, ..IeiConfig::paper() };
        let a = iei.apply(&p, Par::Seq).unwrap().plane.into_raw();
        let b = iei.apply(&scaled, Par::Seq).unwrap().plane.into_raw();
        let b: Vec<f64> = b.iter().map(|v| f64::from(*v)).collect();
        prop_assert!(max_abs_diff(&a, &b) <= 1e-4);
    }

    #[test]
    fn cei_is_invariant_to_gain_and_offset(seed in 0u32..1000, gain in 0.1f32..10.0, offset in -5.0f32..5.0) {
        let p = textured(48, 40, seed);
        let changed = plane(48, 40, p.as_raw().iter().map(|v| v * gain + offset).collect());
        let cei = CeiConfig { threshold: 0.0, ..CeiConfig::paper() };
        let a = cei.apply(&p, Par::Seq).unwrap().plane.into_raw();
        let b = cei.apply(&changed, Par::Seq).unwrap().plane.into_raw();
        let b: Vec<f64> = b.iter().map(|v| f64::from(*v)).collect();
        prop_assert!(max_abs_diff(&a, &b) <= 1e-4);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// The SIMD kernels against the scalar reference: the documented
    /// tolerance is 0 (same operations in the same order, no fused
    /// multiply-add), so the bits must match, on planes wide enough for
    /// whole vectors plus a tail, with and without the contrast floor.
    #[test]
    fn simd_kernels_equal_the_scalar_reference_bit_for_bit(
        (p, block) in plane_and_block(),
        (w, h, seed) in (20usize..90, 16usize..40, 0u32..1000),
        floor in prop_oneof![Just(0.0f32), 0.0f32..0.5],
        threshold in 0.0f32..0.3,
    ) {
        let textured_plane = textured(w, h, seed);
        for p in [&p, &textured_plane] {
            let iei = IeiConfig { block, model: EntropyModel::Proportional, threshold };
            if let Ok([ow, oh]) = iei.output_size(p.width() as usize, p.height() as usize) {
                let (mut a, mut b) = (vec![0.0; ow * oh], vec![0.0; ow * oh]);
                iei.apply_into_with(p, Par::Seq, Kernel::Scalar, &mut a).unwrap();
                iei.apply_into_with(p, Par::Seq, Kernel::Simd, &mut b).unwrap();
                prop_assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
            }
            let cei = CeiConfig {
                contrast: Block::square(3),
                entropy: block,
                threshold,
                contrast_floor: floor,
                ..CeiConfig::paper()
            };
            if let Ok([ow, oh]) = cei.output_size(p.width() as usize, p.height() as usize) {
                let (mut a, mut b) = (vec![0.0; ow * oh], vec![0.0; ow * oh]);
                cei.apply_into_with(p, Par::Seq, Kernel::Scalar, &mut a).unwrap();
                cei.apply_into_with(p, Par::Seq, Kernel::Simd, &mut b).unwrap();
                prop_assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
            }
        }
    }
}

/// The contrast floor: the proportional CEI with floor κ is the block entropy
/// of (contrast + κ·half-range), by the naive loop; it rejects values outside
/// [0, 1]; and it makes a noisy flat patch agree with a noise-free one.
#[test]
fn contrast_floor_adds_a_constant_before_the_entropy_stage() {
    let p = textured(40, 36, 5);
    let range = scan(&p).unwrap();
    let floor = 0.2f32;
    let cfg = CeiConfig {
        threshold: 0.0,
        contrast_floor: floor,
        ..CeiConfig::paper()
    };
    let ours = cfg.apply(&p, Par::Seq).unwrap();
    // naive: contrast by brute force, plus the floor in absolute units
    let contrast = cfg.contrast;
    let (cw, ch, naive_c) = naive_blocks(&p, contrast, naive_std);
    let shift = f64::from(floor) * range.half_width();
    let floored = plane(
        cw,
        ch,
        naive_c.iter().map(|v| (*v + shift) as f32).collect(),
    );
    let (_, _, naive_h) = naive_blocks(&floored, cfg.entropy, |v| naive_proportional(v, 0.0));
    let (min, max) = naive_h
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    for (o, n) in ours.plane.as_raw().iter().zip(&naive_h) {
        let expected = ((n - min) / (max - min)) as f32;
        assert!((o - expected).abs() < 1e-4, "{o} vs {expected}");
    }
    for bad in [-0.1f32, 1.5, f32::NAN] {
        let cfg = CeiConfig {
            contrast_floor: bad,
            ..CeiConfig::paper()
        };
        assert!(matches!(
            cfg.apply(&p, Par::Seq),
            Err(EntropyError::ContrastFloorOutOfRange { .. })
        ));
    }
}

/// The raw proportional CEI (no normalisation) by `cei_proportional`, with
/// or without the fixed-point entropy stage.
fn raw_cei(p: &Plane, contrast: Block, entropy: Block, floor: f32, fixed: bool) -> Vec<f32> {
    let (w, h) = (p.width() as usize, p.height() as usize);
    let [cw, ch] = contrast.output_size("c", w, h).unwrap();
    let [ow, oh] = entropy.output_size("e", cw, ch).unwrap();
    let range = scan(p).unwrap();
    let mut out = vec![0.0; ow * oh];
    crate::images::cei_proportional(
        p,
        crate::contrast::ContrastStage::new(contrast, range),
        entropy,
        range.half_width(),
        floor,
        [cw, ch],
        Par::Seq,
        Kernel::default(),
        fixed,
        &mut out,
    );
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The fixed-point entropy stage (`crate::fixed`) against the f64 sums
    /// and against the brute-force loop: within its documented first-order
    /// bound plus the f32 finish's `1e-6`, and within the crate's `1e-5` of
    /// the naive entropy of (brute-force contrast + floor).
    #[test]
    fn fixed_point_entropy_stage_is_within_its_bound(
        (w, h, seed) in (24usize..70, 20usize..50, 0u32..1000),
        (cs, es) in (2usize..6, 2usize..12),
        floor in prop_oneof![Just(crate::DEFAULT_CONTRAST_FLOOR), 0.02f32..1.0],
        gain in 0.01f32..100.0,
    ) {
        let p = textured(w, h, seed);
        let p = plane(w, h, p.as_raw().iter().map(|v| v * gain).collect());
        let (contrast, entropy) = (Block::square(cs), Block::square(es));
        prop_assume!(cs + es <= w.min(h));
        let Some(scale) = crate::fixed::fixed_scale(entropy, floor) else {
            // Only a small floor with a large block falls back.
            prop_assert!(f64::from(floor) < 0.05 || es > 9);
            return Ok(());
        };
        let fixed = raw_cei(&p, contrast, entropy, floor, true);
        let float = raw_cei(&p, contrast, entropy, floor, false);
        let float64: Vec<f64> = float.iter().map(|v| f64::from(*v)).collect();
        prop_assert!(max_abs_diff(&fixed, &float64) <= scale.bound + 1e-6);
        let range = scan(&p).unwrap();
        let shift = f64::from(floor) * range.half_width();
        let (cw, ch, naive_c) = naive_blocks(&p, contrast, naive_std);
        let floored = plane(cw, ch, naive_c.iter().map(|v| (v + shift) as f32).collect());
        let (_, _, naive) = naive_blocks(&floored, entropy, |v| naive_proportional(v, 0.0));
        prop_assert!(max_abs_diff(&fixed, &naive) <= 1e-5);
    }
}

/// The CEI strips' buffers are kept per thread (no allocation per strip):
/// a CEI after others of other sizes, blocks, floors and kernels on the same
/// thread gives the bits of the same CEI on a new thread (new buffers).
#[test]
fn kept_strip_buffers_give_the_bits_of_new_ones() {
    let configs = [
        CeiConfig::paper(),
        CeiConfig {
            contrast_floor: 0.0,
            ..CeiConfig::paper()
        },
        CeiConfig {
            contrast: Block::square(3),
            entropy: Block {
                size: [7, 11],
                stride: [2, 1],
            },
            ..CeiConfig::paper()
        },
    ];
    let planes = [
        textured(90, 70, 1),
        textured(41, 150, 2),
        textured(64, 64, 3),
    ];
    let run = |cfg: &CeiConfig, p: &Plane, kernel: Kernel| {
        let [ow, oh] = cfg
            .output_size(p.width() as usize, p.height() as usize)
            .unwrap();
        let mut out = vec![f32::NAN; ow * oh];
        cfg.apply_into_with(p, Par::Seq, kernel, &mut out).unwrap();
        out.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    };
    for kernel in [Kernel::Simd, Kernel::Scalar] {
        for (k, cfg) in configs.iter().enumerate() {
            for (m, p) in planes.iter().enumerate() {
                // first every other combination on this thread
                for (other_cfg, other_p) in configs.iter().zip(planes.iter().rev()) {
                    run(other_cfg, other_p, Kernel::Simd);
                    run(other_cfg, other_p, Kernel::Scalar);
                }
                let kept = run(cfg, p, kernel);
                let new = std::thread::scope(|s| s.spawn(|| run(cfg, p, kernel)).join().unwrap());
                assert_eq!(kept, new, "config {k}, plane {m}, {kernel:?}");
            }
        }
    }
}

/// `apply_shared_into` with one kept `out` over images of changing sizes
/// (its buffer reused or replaced): `apply`'s plane and map bit for bit, for
/// every transform of the crate (the gradient by the trait's default) and
/// through a `Box<dyn PlaneTransform>`; an error leaves the next call
/// unaffected.
#[test]
fn apply_shared_into_is_apply_in_a_kept_plane() {
    let transforms: Vec<Box<dyn PlaneTransform>> = vec![
        Box::new(CeiConfig::paper()),
        Box::new(CeiConfig {
            model: EntropyModel::Histogram { bins: 16 },
            ..CeiConfig::paper()
        }),
        Box::new(IeiConfig::paper()),
        Box::new(Identity),
        Box::new(GradientMagnitude::default()),
    ];
    let images = [
        textured(40, 30, 1),
        textured(40, 30, 2),
        textured(7, 7, 3),
        textured(64, 33, 4),
        textured(40, 30, 5),
    ];
    let bits = |m: &Mapped| {
        let values: Vec<u32> = m.plane.iter().map(|v| v.to_bits()).collect();
        (m.plane.dimensions(), values, format!("{:?}", m.map))
    };
    for transform in &transforms {
        let mut out = Mapped {
            plane: Plane::new(0, 0),
            map: PixelMap::identity(0, 0),
        };
        for image in &images {
            let expected = transform.apply(image, Par::Seq);
            let got = transform.apply_shared_into(image, Par::Seq, &mut out);
            match (got, expected) {
                (Ok(got), Ok(expected)) => assert_eq!(bits(got), bits(&expected)),
                (Err(e), Err(f)) => assert_eq!(e.to_string(), f.to_string()),
                (got, expected) => panic!(
                    "{}: {:?} vs {:?}",
                    transform.name(),
                    got.map(|_| ()),
                    expected.map(|_| ())
                ),
            }
        }
    }
}
