//! The reference pyramid and the reference side of a level (gradients per
//! source pixel, centred coordinates), fixed while the estimate moves.
//!
//! The levels are [`entropy_image::pyramid`] box levels (2×2 means) with no
//! border, so sample `(j, i)` of a level is at `i·width + j` of its data.

use entropy_image::Mapped;
use entropy_image::pyramid::{Level, box_pyramid_into};

/// The planes of one estimate, kept per thread across estimates so that a
/// navigation step does not allocate them (about 1.4 MB at 256²): the two
/// pyramids and the reference gradients of each level.
#[derive(Default)]
pub(super) struct Workspace {
    pub(super) reference: Vec<Level>,
    pub(super) live: Vec<Level>,
    /// `(gx, gy)` of each reference level.
    pub(super) gradients: Vec<(Level, Level)>,
    /// The Gauss–Newton buffers of the levels.
    pub(super) scratch: super::solve::LevelScratch,
}

impl Workspace {
    /// Both pyramids (finest first, at most `levels`, none with a side below
    /// `min_side`; the live one as deep as the reference one) and the
    /// reference gradients per source pixel (see [`RefLevel`]).
    pub(super) fn build(
        &mut self,
        reference: &Mapped,
        live: &Mapped,
        levels: usize,
        min_side: usize,
    ) {
        box_pyramid_into(reference, levels, min_side, &mut self.reference);
        box_pyramid_into(live, self.reference.len(), min_side, &mut self.live);
        let n = self.reference.len();
        self.gradients.truncate(n);
        while self.gradients.len() < n {
            self.gradients.push((
                Level::from_mapped(reference, 0),
                Level::from_mapped(reference, 0),
            ));
        }
        for (level, (gx, gy)) in self.reference.iter().zip(&mut self.gradients) {
            let map = level.map();
            let sx = (0.5 / map.step[0]) as f32;
            let sy = (0.5 / map.step[1]) as f32;
            level.central_gradients_into([sx, sy], gx, gy);
        }
    }
}

/// The reference side of one level, fixed while the estimate moves.
pub(super) struct RefLevel<'a> {
    pub(super) level: &'a Level,
    /// Gradient per **source** pixel (central differences / step); zero on
    /// the border rows and columns, which are never used.
    pub(super) gx: &'a Level,
    pub(super) gy: &'a Level,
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
    /// `gradients` are [`Level::central_gradients`] of `level` per source
    /// pixel (`0.5 / step`), as [`Workspace::build`] makes them.
    pub(super) fn new(
        level: &'a Level,
        (gx, gy): &'a (Level, Level),
        centre: (f64, f64),
        index: usize,
    ) -> Self {
        let (w, h) = (level.width(), level.height());
        let map = level.map();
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
