//! Golden entropy images of a real Landsat crop: the IEI and CEI of the
//! paper's configurations (`IeiConfig::paper()`, `CeiConfig::paper()`) of
//! `fixtures/crops/olinda-l7-b4-x232-y208-64x64.png`, held against the
//! committed `fixtures/golden/*.npy` (see `fixtures/README.md`).
//!
//! Tolerance: every sample within [`TOLERANCE`] (absolute). The planes hold
//! normalised entropies in [0, 1]; 1e-5 is about 80 f32 ulps near 1 — room
//! for another compiler's vectorisation or FMA contraction of the f64 sums,
//! far below any change of the method (today's build matches exactly).
//!
//! Regenerate on purpose (after an intended change of the numbers):
//!
//! ```text
//! REGENERATE=1 cargo test -p entropy-image --release --test golden
//! ```
//!
//! Without it a missing golden fails, with a message saying so.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the test failing

use entropy_image::{CeiConfig, IeiConfig, Mapped, Par, PixelMap, Plane, PlaneTransform};
use test_kit::golden::{self, Outcome};

/// Largest accepted `|computed − golden|`, per sample.
const TOLERANCE: f32 = 1e-5;
/// The command that rewrites these goldens.
const REGENERATE_WITH: &str = "REGENERATE=1 cargo test -p entropy-image --release --test golden";
/// The input: band 4 (near-infrared) of the Olinda ETM+ tile, 64 × 64 from (232, 208).
const CROP: &str = "crops/olinda-l7-b4-x232-y208-64x64.png";

fn crop() -> Plane {
    let path = golden::fixtures_dir().join(CROP);
    image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_luma32f()
}

fn hold(name: &str, mapped: &Mapped) {
    let path = golden::fixtures_dir().join("golden").join(name);
    match golden::check(&path, &mapped.plane, TOLERANCE, REGENERATE_WITH) {
        Ok(Outcome::Written) => eprintln!("golden: wrote {}", path.display()),
        Ok(outcome) => eprintln!("golden: {name}: {outcome:?}"),
        Err(message) => panic!("{message}"),
    }
}

#[test]
fn the_crop_is_the_documented_one() {
    let plane = crop();
    assert_eq!(plane.dimensions(), (64, 64));
    // 8-bit samples as v/255: the brightest land and the dark sea are both there.
    let (lo, hi) = plane
        .as_raw()
        .iter()
        .fold((f32::MAX, f32::MIN), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    assert!(lo < 0.1 && hi > 0.2, "range {lo}..{hi}");
}

#[test]
fn iei_of_the_olinda_crop_matches_its_golden() {
    let iei = IeiConfig::paper().apply(&crop(), Par::Seq).unwrap();
    // A 9 × 9 valid block operator: 56 × 56, centred 4 px in.
    assert_eq!(iei.plane.dimensions(), (56, 56));
    assert_eq!(
        iei.map,
        PixelMap {
            origin: [4.0, 4.0],
            step: [1.0, 1.0],
            source_size: [64, 64]
        }
    );
    hold("olinda-l7-b4-iei-paper.npy", &iei);
}

#[test]
fn cei_of_the_olinda_crop_matches_its_golden() {
    let cei = CeiConfig::paper().apply(&crop(), Par::Seq).unwrap();
    // 5 × 5 contrast then 9 × 9 entropy: 52 × 52, centred 6 px in.
    assert_eq!(cei.plane.dimensions(), (52, 52));
    assert_eq!(
        cei.map,
        PixelMap {
            origin: [6.0, 6.0],
            step: [1.0, 1.0],
            source_size: [64, 64]
        }
    );
    hold("olinda-l7-b4-cei-paper.npy", &cei);
}
