//! The reference pyramid and the reference side of a level (gradients per
//! source pixel, centred coordinates), fixed while the estimate moves.
//!
//! The levels are [`entropy_image::pyramid`] box levels (2×2 means) with no
//! border, so sample `(j, i)` of a level is at `i·width + j` of its data.

use entropy_image::Mapped;
use entropy_image::pyramid::{Level, box_pyramid};

/// The pyramid of `plane`, finest first: at most `levels`, none with a side
/// below `min_side`.
pub(super) fn pyramid(plane: &Mapped, levels: usize, min_side: usize) -> Vec<Level> {
    box_pyramid(Level::from_mapped(plane, 0), levels, min_side)
}

/// The reference side of one level, fixed while the estimate moves.
pub(super) struct RefLevel<'a> {
    pub(super) level: &'a Level,
    /// Gradient per **source** pixel (central differences / step); zero on
    /// the border rows and columns, which are never used.
    pub(super) gx: Level,
    pub(super) gy: Level,
    /// Centred source coordinate of each column and row.
    pub(super) cx: Vec<f64>,
    pub(super) cy: Vec<f64>,
    /// `cx` in f32, for the per-pixel sums.
    pub(super) cx32: Vec<f32>,
    /// Source centre.
    pub(super) centre: (f64, f64),
    /// Pyramid level (0 = finest).
    pub(super) index: usize,
}

impl<'a> RefLevel<'a> {
    pub(super) fn new(level: &'a Level, centre: (f64, f64), index: usize) -> Self {
        let (w, h) = (level.width(), level.height());
        let map = level.map();
        let sx = (0.5 / map.step[0]) as f32;
        let sy = (0.5 / map.step[1]) as f32;
        let (gx, gy) = level.central_gradients([sx, sy]);
        let cx: Vec<f64> = (0..w)
            .map(|j| map.to_source(j as f64, 0.0).0 - centre.0)
            .collect();
        let cx32 = cx.iter().map(|&v| v as f32).collect();
        let cy = (0..h)
            .map(|i| map.to_source(0.0, i as f64).1 - centre.1)
            .collect();
        Self {
            level,
            gx,
            gy,
            cx,
            cy,
            cx32,
            centre,
            index,
        }
    }
}
