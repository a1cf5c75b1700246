//! Golden planes under the workspace's `fixtures/golden/`, after imageproc's
//! regression tests: a test computes a plane and holds it against the
//! committed `.npy` within a stated tolerance; setting `REGENERATE=1`
//! rewrites the golden instead — on purpose, never by accident. A missing
//! golden without `REGENERATE=1` is a failure whose message says how to
//! make it.
//!
//! Goldens are 2-D little-endian float32 `.npy` arrays (rows × columns, C
//! order): exact, and read by numpy as they are.

use std::path::{Path, PathBuf};

use crate::Plane;

/// The environment variable that makes [`check`] rewrite goldens.
pub const REGENERATE_VAR: &str = "REGENERATE";

/// The workspace's `fixtures/` directory.
pub fn fixtures_dir() -> PathBuf {
    let kit = Path::new(env!("CARGO_MANIFEST_DIR"));
    // crates/test-kit → the workspace root
    kit.ancestors().nth(2).unwrap_or(kit).join("fixtures")
}

/// Whether this run rewrites goldens (`REGENERATE=1`).
pub fn regenerating() -> bool {
    std::env::var_os(REGENERATE_VAR).is_some_and(|v| v == "1")
}

/// What [`check`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Outcome {
    /// The plane matched the golden; the largest absolute difference.
    Matched {
        /// `max |actual − golden|` over the plane.
        max_abs_difference: f32,
    },
    /// `REGENERATE=1`: the golden was (re)written from the plane.
    Written,
}

/// Hold `actual` against the golden at `path` (every sample within
/// `tolerance`, absolute), or rewrite the golden when [`regenerating`].
/// `regenerate_with` is the command that rewrites it, named in the message
/// of a missing or different golden.
///
/// # Errors
/// A message naming the golden: missing (and how to regenerate it),
/// unreadable, of another shape, or differing somewhere by more than
/// `tolerance` (the worst pixel, its values and how many differ).
pub fn check(
    path: &Path,
    actual: &Plane,
    tolerance: f32,
    regenerate_with: &str,
) -> Result<Outcome, String> {
    check_or_write(path, actual, tolerance, regenerate_with, regenerating())
}

/// [`check`] with the switch given.
fn check_or_write(
    path: &Path,
    actual: &Plane,
    tolerance: f32,
    regenerate_with: &str,
    regenerate: bool,
) -> Result<Outcome, String> {
    if regenerate {
        write_npy(path, actual)?;
        return Ok(Outcome::Written);
    }
    if !path.exists() {
        return Err(format!(
            "golden {} is missing: make it on purpose with `{regenerate_with}`",
            path.display()
        ));
    }
    let golden = read_npy(path)?;
    if golden.dimensions() != actual.dimensions() {
        return Err(format!(
            "golden {} is {:?}, the plane is {:?} (regenerate on purpose with `{regenerate_with}`)",
            path.display(),
            golden.dimensions(),
            actual.dimensions()
        ));
    }
    let mut worst = (0.0_f32, 0_u32, 0_u32);
    let mut n_over = 0_usize;
    for (x, y, pixel) in actual.enumerate_pixels() {
        let expected = golden.get_pixel(x, y).0[0];
        // NaN on either side counts as an infinite difference.
        let difference = match (pixel.0[0] - expected).abs() {
            d if d.is_nan() => f32::INFINITY,
            d => d,
        };
        if difference > tolerance {
            n_over += 1;
        }
        if difference > worst.0 {
            worst = (difference, x, y);
        }
    }
    if n_over > 0 {
        let (difference, x, y) = worst;
        return Err(format!(
            "{n_over} samples differ from golden {} by more than {tolerance}; worst at ({x}, {y}): {} against {} (|Δ| = {difference}); if the change is intended, regenerate with `{regenerate_with}`",
            path.display(),
            actual.get_pixel(x, y).0[0],
            golden.get_pixel(x, y).0[0],
        ));
    }
    Ok(Outcome::Matched {
        max_abs_difference: worst.0,
    })
}

/// Read a 2-D float32 `.npy` (C order) as a plane.
///
/// # Errors
/// A message naming the file if it cannot be read or is not such an array.
pub fn read_npy(path: &Path) -> Result<Plane, String> {
    let fail = |why: String| format!("golden {}: {why}", path.display());
    let bytes = std::fs::read(path).map_err(|e| fail(e.to_string()))?;
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| fail(format!("bad header: {e}")))?;
    let [rows, columns] = *npy.shape() else {
        return Err(fail(format!("shape {:?} is not 2-D", npy.shape())));
    };
    if npy.order() != npyz::Order::C {
        return Err(fail("not in C order".into()));
    }
    let values: Vec<f32> = npy
        .try_data::<f32>()
        .map_err(|_| fail("not float32".into()))?
        .collect::<std::io::Result<_>>()
        .map_err(|e| fail(format!("bad data: {e}")))?;
    let (width, height) = (
        u32::try_from(columns).map_err(|_| fail("too wide".into()))?,
        u32::try_from(rows).map_err(|_| fail("too tall".into()))?,
    );
    Plane::from_raw(width, height, values).ok_or_else(|| fail("wrong number of values".into()))
}

/// Write `plane` as a 2-D float32 `.npy` (C order), through a temporary
/// file and a rename, creating the directory.
///
/// # Errors
/// A message naming the file if it cannot be written.
pub fn write_npy(path: &Path, plane: &Plane) -> Result<(), String> {
    use npyz::WriterBuilder;
    let fail = |e: std::io::Error| format!("golden {}: {e}", path.display());
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(fail)?;
    }
    let mut bytes = Vec::new();
    let shape = [u64::from(plane.height()), u64::from(plane.width())];
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&shape)
        .writer(&mut bytes)
        .begin_nd()
        .map_err(fail)?;
    writer
        .extend(plane.as_raw().iter().copied())
        .map_err(fail)?;
    writer.finish().map_err(fail)?;
    let temporary = path.with_extension("npy.tmp");
    std::fs::write(&temporary, &bytes).map_err(fail)?;
    std::fs::rename(&temporary, path).map_err(fail)
}

#[cfg(test)]
mod tests {
    use super::{Outcome, check_or_write, read_npy, write_npy};
    use crate::Plane;

    #[test]
    fn a_golden_is_written_only_on_purpose_and_then_held() {
        let dir = std::env::temp_dir().join(format!("test-kit-check-{}", std::process::id()));
        let path = dir.join("g.npy");
        let plane = Plane::from_fn(4, 4, |x, y| image::Luma([(x + 4 * y) as f32]));
        let missing = check_or_write(&path, &plane, 1e-6, "REGEN CMD", false).unwrap_err();
        assert!(
            missing.contains("missing") && missing.contains("REGEN CMD"),
            "{missing}"
        );
        assert!(!path.exists());
        let written = check_or_write(&path, &plane, 1e-6, "REGEN CMD", true).unwrap();
        assert_eq!(written, Outcome::Written);
        let held = check_or_write(&path, &plane, 1e-6, "REGEN CMD", false).unwrap();
        assert_eq!(
            held,
            Outcome::Matched {
                max_abs_difference: 0.0
            }
        );
        let mut moved = plane.clone();
        moved.get_pixel_mut(2, 3).0[0] += 0.5;
        let differs = check_or_write(&path, &moved, 1e-6, "REGEN CMD", false).unwrap_err();
        assert!(
            differs.contains("1 samples") && differs.contains("(2, 3)"),
            "{differs}"
        );
        moved.get_pixel_mut(2, 3).0[0] = f32::NAN;
        assert!(check_or_write(&path, &moved, 1e-6, "REGEN CMD", false).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn npy_round_trips_exactly() {
        let dir = std::env::temp_dir().join(format!("test-kit-golden-{}", std::process::id()));
        let path = dir.join("plane.npy");
        let plane = Plane::from_fn(5, 3, |x, y| image::Luma([x as f32 * 0.1 - y as f32 / 3.0]));
        write_npy(&path, &plane).unwrap();
        let back = read_npy(&path).unwrap();
        assert_eq!(back.dimensions(), (5, 3));
        assert_eq!(back.as_raw(), plane.as_raw());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
