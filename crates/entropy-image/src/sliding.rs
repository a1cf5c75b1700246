//! Streaming box sums: column sums over a sliding window of rows, updated by
//! one add and one subtract per pixel, and horizontal sums as differences of a
//! row prefix. Cost per pixel does not depend on the block size; memory is
//! `O(block rows × width)` per task.
//!
//! The work is cut into strips of output rows whose height depends only on
//! the image and the block, never on the number of threads, and every strip
//! starts afresh: the sequential and the rayon paths do the same floating
//! point operations in the same order, so their results are bit-identical.
//! Fresh strips also bound the rounding drift of the running sums.

use crate::Block;

/// Output rows per strip: at least this many.
const MIN_STRIP_ROWS: usize = 256;
/// Output rows per strip: at least this many block heights, so that the
/// warm-up of each strip (block height − 1 rows) stays a small share.
const STRIP_BLOCK_HEIGHTS: usize = 8;

/// Output rows per independent strip for a block of `block_rows` rows.
pub(crate) fn strip_rows(block_rows: usize) -> usize {
    MIN_STRIP_ROWS.max(STRIP_BLOCK_HEIGHTS * block_rows)
}

/// Box sums of two quantities `(a, b) = quantities(v)` of the samples `v`
/// over a sliding window of rows. The two quantities are stored interleaved
/// (`[a, b]` per column) so that every loop, the horizontal prefix included,
/// runs both in one SIMD register.
pub(crate) struct SlidingBox {
    block: Block,
    /// The last `block rows` rows of both quantities, as a ring (empty when
    /// the caller supplies outgoing rows itself). Stored as f32: the ring's
    /// quantities are f32-exact (the sample and its f32-logarithm product,
    /// rounded once), and the smaller ring stays in cache; the subtracted
    /// value is exactly the one that was added.
    ring: Vec<[f32; 2]>,
    /// Column sums over the window.
    col: Vec<[f64; 2]>,
    /// Row prefix of the column sums (`width + 1`).
    pre: Vec<[f64; 2]>,
    pushed: usize,
}

#[inline(always)]
fn add(x: [f64; 2], y: [f64; 2]) -> [f64; 2] {
    [x[0] + y[0], x[1] + y[1]]
}

impl SlidingBox {
    /// State for rows of `width` samples; the block must fit (checked by the
    /// caller). `ring` keeps the window's rows for [`SlidingBox::push_ring`].
    pub(crate) fn new(width: usize, block: Block, ring: bool) -> Self {
        let ring_len = if ring { width * block.size[1] } else { 0 };
        Self {
            block,
            ring: vec![[0.0f32; 2]; ring_len],
            col: vec![[0.0; 2]; width],
            pre: vec![[0.0; 2]; width + 1],
            pushed: 0,
        }
    }

    /// Whether the window is full, so the next push drops its oldest row.
    pub(crate) fn full(&self) -> bool {
        self.pushed >= self.block.size[1]
    }

    /// Count a push; `true` when the window covers an output row (after
    /// `block rows` pushes, then every `stride y` pushes).
    fn pushed_one(&mut self) -> bool {
        self.pushed += 1;
        let rows = self.block.size[1];
        self.pushed >= rows && (self.pushed - rows).is_multiple_of(self.block.stride[1])
    }

    /// Push row `new`; `old` is the row leaving the window, given exactly
    /// when [`SlidingBox::full`]. Returns `true` when an output row is ready
    /// for [`SlidingBox::finish`].
    #[inline]
    pub(crate) fn push<F>(&mut self, new: &[f32], old: Option<&[f32]>, quantities: F) -> bool
    where
        F: Fn(f32) -> (f64, f64),
    {
        match old {
            None => {
                for (c, &v) in self.col.iter_mut().zip(new) {
                    let (a, b) = quantities(v);
                    *c = add(*c, [a, b]);
                }
            }
            Some(old) => {
                for (c, (&v, &u)) in self.col.iter_mut().zip(new.iter().zip(old)) {
                    let (a, b) = quantities(v);
                    let (a_old, b_old) = quantities(u);
                    *c = add(*c, [a - a_old, b - b_old]);
                }
            }
        }
        self.pushed_one()
    }

    /// Push row `new`, taking the outgoing row from the ring (the state must
    /// have been made with `ring = true`).
    #[inline]
    pub(crate) fn push_ring<F>(&mut self, new: &[f32], quantities: F) -> bool
    where
        F: Fn(f32) -> (f64, f64),
    {
        let width = self.col.len();
        let slot = self.pushed % self.block.size[1];
        let ring = &mut self.ring[slot * width..(slot + 1) * width];
        if self.pushed < self.block.size[1] {
            for ((c, r), &v) in self.col.iter_mut().zip(ring.iter_mut()).zip(new) {
                let (a, b) = quantities(v);
                let (a, b) = (a as f32, b as f32);
                *c = add(*c, [f64::from(a), f64::from(b)]);
                *r = [a, b];
            }
        } else {
            for ((c, r), &v) in self.col.iter_mut().zip(ring.iter_mut()).zip(new) {
                let (a, b) = quantities(v);
                let (a, b) = (a as f32, b as f32);
                *c = add(
                    *c,
                    [
                        f64::from(a) - f64::from(r[0]),
                        f64::from(b) - f64::from(r[1]),
                    ],
                );
                *r = [a, b];
            }
        }
        self.pushed_one()
    }

    /// For each block of the current window, `out[j] = finish(Σa, Σb)`.
    #[inline]
    pub(crate) fn finish<G>(&mut self, out: &mut [f32], finish: G)
    where
        G: Fn(f64, f64) -> f32,
    {
        prefix(&self.col, &mut self.pre);
        let block_w = self.block.size[0];
        let stride = self.block.stride[0];
        let pre = &self.pre;
        if stride == 1 {
            for ((o, hi), lo) in out.iter_mut().zip(&pre[block_w..]).zip(pre) {
                *o = finish(hi[0] - lo[0], hi[1] - lo[1]);
            }
        } else {
            let hi = pre[block_w..].iter().step_by(stride);
            for ((o, hi), lo) in out.iter_mut().zip(hi).zip(pre.iter().step_by(stride)) {
                *o = finish(hi[0] - lo[0], hi[1] - lo[1]);
            }
        }
    }
}

/// `pre[0] = 0`, `pre[j + 1] = pre[j] + col[j]`, four columns at a time so
/// that the carried dependency is one add per four columns.
#[inline]
fn prefix(col: &[[f64; 2]], pre: &mut [[f64; 2]]) {
    let mut carry = [0.0; 2];
    pre[0] = carry;
    let mut cols = col.chunks_exact(4);
    let mut pres = pre[1..].chunks_exact_mut(4);
    for (c, p) in (&mut cols).zip(&mut pres) {
        let s1 = add(c[0], c[1]);
        let s2 = add(s1, c[2]);
        let s3 = add(s2, c[3]);
        p[0] = add(carry, c[0]);
        p[1] = add(carry, s1);
        p[2] = add(carry, s2);
        p[3] = add(carry, s3);
        carry = add(carry, s3);
    }
    for (c, p) in cols.remainder().iter().zip(pres.into_remainder()) {
        carry = add(carry, *c);
        *p = carry;
    }
}

/// Run `work(first_output_row, rows)` over strips of `strip` output rows of
/// `out` (row length `out_width`), sequentially or on rayon. The strips are
/// the same either way; rayon groups consecutive strips into at most
/// `par.tasks()` tasks.
pub(crate) fn run_strips<F>(
    out: &mut [f32],
    out_width: usize,
    strip: usize,
    par: crate::Par,
    work: F,
) where
    F: Fn(usize, &mut [f32]) + Sync,
{
    use rayon::prelude::*;
    let strip_len = strip * out_width;
    match par {
        crate::Par::Seq => {
            for (index, rows) in out.chunks_mut(strip_len).enumerate() {
                work(index * strip, rows);
            }
        }
        crate::Par::Rayon(_) => {
            let n_strips = out.len().div_ceil(strip_len);
            let per_task = n_strips.div_ceil(par.tasks().max(1)).max(1);
            out.par_chunks_mut(per_task * strip_len)
                .enumerate()
                .for_each(|(task, group)| {
                    for (index, rows) in group.chunks_mut(strip_len).enumerate() {
                        work((task * per_task + index) * strip, rows);
                    }
                });
        }
    }
}
