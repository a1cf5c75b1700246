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

/// Box sums of two quantities over a sliding window of rows.
pub(crate) struct SlidingBox {
    block: Block,
    /// The last `block rows` input rows of each quantity, as a ring.
    ring_a: Vec<f64>,
    ring_b: Vec<f64>,
    /// Scratch rows that `push` fills.
    new_a: Vec<f64>,
    new_b: Vec<f64>,
    /// Column sums over the window.
    col_a: Vec<f64>,
    col_b: Vec<f64>,
    /// Row prefixes of the column sums (`width + 1`).
    pre_a: Vec<f64>,
    pre_b: Vec<f64>,
    /// Box sums of the current window (`out_width`).
    pub(crate) box_a: Vec<f64>,
    pub(crate) box_b: Vec<f64>,
    pushed: usize,
}

impl SlidingBox {
    /// State for rows of `width` samples; the block must fit (checked by the
    /// caller) so `out_width ≥ 1`.
    pub(crate) fn new(width: usize, block: Block) -> Self {
        let out_width = (width - block.size[0]) / block.stride[0] + 1;
        let ring = width * block.size[1];
        Self {
            block,
            ring_a: vec![0.0; ring],
            ring_b: vec![0.0; ring],
            new_a: vec![0.0; width],
            new_b: vec![0.0; width],
            col_a: vec![0.0; width],
            col_b: vec![0.0; width],
            pre_a: vec![0.0; width + 1],
            pre_b: vec![0.0; width + 1],
            box_a: vec![0.0; out_width],
            box_b: vec![0.0; out_width],
            pushed: 0,
        }
    }

    /// Push the next input row: `fill(a, b)` writes its two quantities.
    /// Returns `true` when the window now covers the rows of an output row
    /// (after `block rows` pushes, then every `stride y` pushes); the box sums
    /// are then ready to be computed with [`SlidingBox::box_sums`].
    pub(crate) fn push(&mut self, fill: impl FnOnce(&mut [f64], &mut [f64])) -> bool {
        let width = self.col_a.len();
        let rows = self.block.size[1];
        fill(&mut self.new_a, &mut self.new_b);
        let slot = self.pushed % rows;
        let ring_a = &mut self.ring_a[slot * width..(slot + 1) * width];
        let ring_b = &mut self.ring_b[slot * width..(slot + 1) * width];
        if self.pushed < rows {
            for ((c, r), n) in self
                .col_a
                .iter_mut()
                .zip(ring_a.iter_mut())
                .zip(&self.new_a)
            {
                *c += *n;
                *r = *n;
            }
            for ((c, r), n) in self
                .col_b
                .iter_mut()
                .zip(ring_b.iter_mut())
                .zip(&self.new_b)
            {
                *c += *n;
                *r = *n;
            }
        } else {
            for ((c, r), n) in self
                .col_a
                .iter_mut()
                .zip(ring_a.iter_mut())
                .zip(&self.new_a)
            {
                *c += *n - *r;
                *r = *n;
            }
            for ((c, r), n) in self
                .col_b
                .iter_mut()
                .zip(ring_b.iter_mut())
                .zip(&self.new_b)
            {
                *c += *n - *r;
                *r = *n;
            }
        }
        self.pushed += 1;
        self.pushed >= rows && (self.pushed - rows) % self.block.stride[1] == 0
    }

    /// Compute `box_a`, `box_b`: the sums of both quantities over each block
    /// of the current window.
    pub(crate) fn box_sums(&mut self) {
        prefix(&self.col_a, &mut self.pre_a);
        prefix(&self.col_b, &mut self.pre_b);
        let [block_w, _] = self.block.size;
        let stride = self.block.stride[0];
        differences(&self.pre_a, block_w, stride, &mut self.box_a);
        differences(&self.pre_b, block_w, stride, &mut self.box_b);
    }
}

/// `pre[0] = 0`, `pre[j + 1] = pre[j] + col[j]`, four at a time so that the
/// carried dependency is one add per four samples.
#[inline]
fn prefix(col: &[f64], pre: &mut [f64]) {
    let mut carry = 0.0;
    pre[0] = 0.0;
    let mut cols = col.chunks_exact(4);
    let mut pres = pre[1..].chunks_exact_mut(4);
    for (c, p) in (&mut cols).zip(&mut pres) {
        let s0 = c[0];
        let s1 = s0 + c[1];
        let s2 = s1 + c[2];
        let s3 = s2 + c[3];
        p[0] = carry + s0;
        p[1] = carry + s1;
        p[2] = carry + s2;
        p[3] = carry + s3;
        carry += s3;
    }
    for (c, p) in cols.remainder().iter().zip(pres.into_remainder()) {
        carry += c;
        *p = carry;
    }
}

/// `out[j] = pre[j·stride + block] − pre[j·stride]`.
#[inline]
fn differences(pre: &[f64], block: usize, stride: usize, out: &mut [f64]) {
    if stride == 1 {
        for ((o, hi), lo) in out.iter_mut().zip(&pre[block..]).zip(pre) {
            *o = hi - lo;
        }
    } else {
        for ((o, hi), lo) in out
            .iter_mut()
            .zip(pre[block..].iter().step_by(stride))
            .zip(pre.iter().step_by(stride))
        {
            *o = hi - lo;
        }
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
