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
    /// The centred coordinates of each reference level.
    pub(super) coords: Vec<LevelCoords>,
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
    pub(super) cx: &'a [f64],
    pub(super) cy: &'a [f64],
    /// `cx` in f32, for the per-pixel sums.
    pub(super) cx32: &'a [f32],
    /// Source centre.
    pub(super) centre: (f64, f64),
    /// Pyramid level (0 = finest).
    pub(super) index: usize,
}

/// The centred source coordinates of a level's columns and rows (kept in
/// the [`Workspace`] from estimate to estimate).
#[derive(Default)]
pub(super) struct LevelCoords {
    cx: Vec<f64>,
    cy: Vec<f64>,
    cx32: Vec<f32>,
}

impl LevelCoords {
    /// The coordinates of `level` relative to the source point `centre`.
    pub(super) fn fill(&mut self, level: &Level, centre: (f64, f64)) {
        let (w, h) = (level.width(), level.height());
        let map = level.map();
        self.cx.clear();
        self.cx
            .extend((0..w).map(|j| map.to_source(j as f64, 0.0).0 - centre.0));
        self.cx32.clear();
        self.cx32.extend(self.cx.iter().map(|&v| v as f32));
        self.cy.clear();
        self.cy
            .extend((0..h).map(|i| map.to_source(0.0, i as f64).1 - centre.1));
    }
}

impl<'a> RefLevel<'a> {
    /// `gradients` are [`Level::central_gradients`] of `level` per source
    /// pixel (`0.5 / step`), as [`Workspace::build`] makes them; `coords`
    /// are [`LevelCoords::fill`]ed from `level` and `centre`.
    pub(super) fn new(
        level: &'a Level,
        (gx, gy): &'a (Level, Level),
        coords: &'a LevelCoords,
        centre: (f64, f64),
        index: usize,
    ) -> Self {
        Self {
            level,
            gx,
            gy,
            cx: &coords.cx,
            cy: &coords.cy,
            cx32: &coords.cx32,
            centre,
            index,
        }
    }
}
