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
const MIN_STRIP_ROWS: usize = 512;
/// Output rows per strip: at least this many block heights, so that the
/// warm-up of each strip (block height − 1 rows) stays a small share.
const STRIP_BLOCK_HEIGHTS: usize = 8;

/// Output rows per independent strip for a block of `block_rows` rows.
pub(crate) fn strip_rows(block_rows: usize) -> usize {
    MIN_STRIP_ROWS.max(STRIP_BLOCK_HEIGHTS * block_rows)
}

/// Box sums of two quantities `(a, b) = quantities(v)` of the samples `v`
/// over a sliding window of rows. Each quantity has its own arrays (columns
/// side by side, not interleaved), so that every loop runs over contiguous
/// lanes of one quantity and vectorises: four f32 or two f64 per SSE
/// register.
pub(crate) struct SlidingBox {
    block: Block,
    /// The last `block rows` rows of both quantities, as a ring (empty when
    /// the caller supplies outgoing rows itself). Stored as f32: the ring's
    /// quantities are f32 (the sample and its f32-logarithm product), and
    /// the smaller ring stays in cache; the subtracted value is exactly the
    /// one that was added.
    ring_a: Vec<f32>,
    /// The ring of the second quantity, one row per slot (rows are swapped
    /// with `scratch`, not copied).
    ring_b: Vec<Vec<f32>>,
    /// The second quantity of the row being pushed.
    scratch: Vec<f32>,
    /// Column sums over the window.
    col_a: Vec<f64>,
    col_b: Vec<f64>,
    /// Row prefix of the column sums (`width + 1`).
    pre_a: Vec<f64>,
    pre_b: Vec<f64>,
    pushed: usize,
}

impl SlidingBox {
    /// State for rows of `width` samples; the block must fit (checked by the
    /// caller). `ring` keeps the window's rows for [`SlidingBox::push_ring`].
    pub(crate) fn new(width: usize, block: Block, ring: bool) -> Self {
        let ring_rows = if ring { block.size[1] } else { 0 };
        Self {
            block,
            ring_a: vec![0.0; width * ring_rows],
            ring_b: vec![vec![0.0; width]; ring_rows],
            scratch: vec![0.0; if ring { width } else { 0 }],
            col_a: vec![0.0; width],
            col_b: vec![0.0; width],
            pre_a: vec![0.0; width + 1],
            pre_b: vec![0.0; width + 1],
            pushed: 0,
        }
    }

    /// The state of [`SlidingBox::new`]`(width, block, ring)`, taken out of
    /// `slot` with its buffers (new when empty): every buffer zeroed at its
    /// length, no row pushed, so the results are the same bits as from a
    /// new state.
    pub(crate) fn reuse(slot: &mut Option<Self>, width: usize, block: Block, ring: bool) -> Self {
        let Some(mut state) = slot.take() else {
            return Self::new(width, block, ring);
        };
        let ring_rows = if ring { block.size[1] } else { 0 };
        state.block = block;
        zeroed(&mut state.ring_a, width * ring_rows);
        state.ring_b.resize_with(ring_rows, Vec::new);
        for row in &mut state.ring_b {
            zeroed(row, width);
        }
        zeroed(&mut state.scratch, if ring { width } else { 0 });
        zeroed(&mut state.col_a, width);
        zeroed(&mut state.col_b, width);
        zeroed(&mut state.pre_a, width + 1);
        zeroed(&mut state.pre_b, width + 1);
        state.pushed = 0;
        state
    }

    /// Whether the window is full, so the next push drops its oldest row.
    pub(crate) fn full(&self) -> bool {
        self.pushed >= self.block.size[1]
    }

    /// Count a push; `true` when the window covers an output row (after
    /// `block rows` pushes, then every `stride y` pushes).
    #[inline(always)]
    fn pushed_one(&mut self) -> bool {
        self.pushed += 1;
        let rows = self.block.size[1];
        self.pushed >= rows && (self.pushed - rows).is_multiple_of(self.block.stride[1])
    }

    /// Push row `new`; `old` is the row leaving the window, given exactly
    /// when [`SlidingBox::full`]. Returns `true` when an output row is ready
    /// for [`SlidingBox::finish`].
    #[inline(always)]
    pub(crate) fn push<F>(&mut self, new: &[f32], old: Option<&[f32]>, quantities: F) -> bool
    where
        F: Fn(f32) -> (f64, f64),
    {
        let cols = self.col_a.iter_mut().zip(self.col_b.iter_mut());
        match old {
            None => {
                for ((ca, cb), &v) in cols.zip(new) {
                    let (a, b) = quantities(v);
                    *ca += a;
                    *cb += b;
                }
            }
            Some(old) => {
                for ((ca, cb), (&v, &u)) in cols.zip(new.iter().zip(old)) {
                    let (a, b) = quantities(v);
                    let (a_old, b_old) = quantities(u);
                    *ca += a - a_old;
                    *cb += b - b_old;
                }
            }
        }
        self.pushed_one()
    }

    /// Push row `new`, taking the outgoing row from the ring (the state must
    /// have been made with `ring = true`). The second quantity is `b(v)`;
    /// the first is the sample itself.
    ///
    /// Two passes: `b` over the row in f32 lanes (four per register, the
    /// expensive part), then the f64 column update (two per register).
    #[inline(always)]
    pub(crate) fn push_ring<F>(&mut self, new: &[f32], b: F) -> bool
    where
        F: Fn(f32) -> f32,
    {
        self.push_ring_rows(new, |row, scratch| {
            for (t, &v) in scratch.iter_mut().zip(row) {
                *t = b(v);
            }
        })
    }

    /// [`SlidingBox::push_ring`] with the second quantity made a whole row
    /// at a time: `b_row(new, scratch)` writes `b(v)` of every sample (the
    /// SIMD kernels' entry).
    #[inline(always)]
    pub(crate) fn push_ring_rows<F>(&mut self, new: &[f32], b_row: F) -> bool
    where
        F: FnOnce(&[f32], &mut [f32]),
    {
        let width = self.col_a.len();
        let slot = self.pushed % self.block.size[1];
        b_row(new, &mut self.scratch[..width]);
        let ring_a = &mut self.ring_a[slot * width..(slot + 1) * width];
        let ring_b = &mut self.ring_b[slot];
        let cols = self.col_a.iter_mut().zip(self.col_b.iter_mut());
        let rows = new.iter().zip(&self.scratch);
        if self.pushed < self.block.size[1] {
            for ((ca, cb), (&a, &b)) in cols.zip(rows) {
                *ca += f64::from(a);
                *cb += f64::from(b);
            }
        } else {
            let rings = ring_a.iter().zip(ring_b.iter());
            for (((ca, cb), (&a, &b)), (&ra, &rb)) in cols.zip(rows).zip(rings) {
                *ca += f64::from(a) - f64::from(ra);
                *cb += f64::from(b) - f64::from(rb);
            }
        }
        ring_a.copy_from_slice(new);
        std::mem::swap(ring_b, &mut self.scratch);
        self.pushed_one()
    }

    /// The column sums of both quantities over the current window.
    #[inline(always)]
    pub(crate) fn columns(&self) -> (&[f64], &[f64]) {
        (&self.col_a, &self.col_b)
    }

    /// For each block of the current window, `out[j] = finish(Σa, Σb)`.
    #[inline(always)]
    pub(crate) fn finish<G>(&mut self, out: &mut [f32], finish: G)
    where
        G: Fn(f64, f64) -> f32,
    {
        prefix2(&self.col_a, &self.col_b, &mut self.pre_a, &mut self.pre_b);
        let block_w = self.block.size[0];
        let stride = self.block.stride[0];
        let (pa, pb) = (&self.pre_a, &self.pre_b);
        if stride == 1 {
            let hi = pa[block_w..].iter().zip(&pb[block_w..]);
            for ((o, (ha, hb)), (la, lb)) in out.iter_mut().zip(hi).zip(pa.iter().zip(pb)) {
                *o = finish(ha - la, hb - lb);
            }
        } else {
            let hi = pa[block_w..].iter().zip(&pb[block_w..]).step_by(stride);
            let lo = pa.iter().zip(pb).step_by(stride);
            for ((o, (ha, hb)), (la, lb)) in out.iter_mut().zip(hi).zip(lo) {
                *o = finish(ha - la, hb - lb);
            }
        }
    }

    /// The box sums of the current window as f32: `sa[j] = Σa`,
    /// `sb[j] = Σb` of block `j` (taken in f64, rounded once), for a caller
    /// whose finish runs in f32 lanes.
    #[inline(always)]
    pub(crate) fn sums_f32(&mut self, sa: &mut [f32], sb: &mut [f32]) {
        prefix2(&self.col_a, &self.col_b, &mut self.pre_a, &mut self.pre_b);
        let block_w = self.block.size[0];
        let stride = self.block.stride[0];
        for (out, pre) in [(sa, &self.pre_a), (sb, &self.pre_b)] {
            if stride == 1 {
                for ((o, hi), lo) in out.iter_mut().zip(&pre[block_w..]).zip(pre.iter()) {
                    *o = (hi - lo) as f32;
                }
            } else {
                let hi = pre[block_w..].iter().step_by(stride);
                for ((o, hi), lo) in out.iter_mut().zip(hi).zip(pre.iter().step_by(stride)) {
                    *o = (hi - lo) as f32;
                }
            }
        }
    }
}

/// `pre[0] = 0`, `pre[j + 1] = pre[j] + col[j]` for both quantities at once
/// (the pair `[a, b]` shares one SIMD register), four columns at a time so
/// that the carried dependency is one add per four columns.
#[inline(always)]
fn prefix2(col_a: &[f64], col_b: &[f64], pre_a: &mut [f64], pre_b: &mut [f64]) {
    #[inline(always)]
    fn add(x: [f64; 2], y: [f64; 2]) -> [f64; 2] {
        [x[0] + y[0], x[1] + y[1]]
    }
    let n = col_a.len();
    let (col_b, pre_a, pre_b) = (&col_b[..n], &mut pre_a[..=n], &mut pre_b[..=n]);
    pre_a[0] = 0.0;
    pre_b[0] = 0.0;
    let mut carry = [0.0; 2];
    let quads = n / 4;
    for q in 0..quads {
        let j = 4 * q;
        let (ca, cb) = (&col_a[j..j + 4], &col_b[j..j + 4]);
        let c0 = [ca[0], cb[0]];
        let s1 = add(c0, [ca[1], cb[1]]);
        let s2 = add(s1, [ca[2], cb[2]]);
        let s3 = add(s2, [ca[3], cb[3]]);
        let p = [
            add(carry, c0),
            add(carry, s1),
            add(carry, s2),
            add(carry, s3),
        ];
        let (pa, pb) = (&mut pre_a[j + 1..j + 5], &mut pre_b[j + 1..j + 5]);
        for k in 0..4 {
            pa[k] = p[k][0];
            pb[k] = p[k][1];
        }
        carry = p[3];
    }
    for j in 4 * quads..n {
        carry = add(carry, [col_a[j], col_b[j]]);
        pre_a[j + 1] = carry[0];
        pre_b[j + 1] = carry[1];
    }
}

/// `buf` as `vec![T::default(); len]` makes it, in `buf`'s storage (no
/// allocation when its capacity suffices).
pub(crate) fn zeroed<T: Copy + Default>(buf: &mut Vec<T>, len: usize) {
    buf.clear();
    buf.resize(len, T::default());
}

/// `buf`'s storage taken out as `vec![T::default(); len]` (no allocation
/// when its capacity suffices; `buf` is left empty).
pub(crate) fn take_zeroed<T: Copy + Default>(buf: &mut Vec<T>, len: usize) -> Vec<T> {
    let mut taken = std::mem::take(buf);
    zeroed(&mut taken, len);
    taken
}

/// [`run_strips`] with the strips' results merged in strip order:
/// `merge(…merge(merge(init, r₀), r₁)…)`, without collecting them on the
/// sequential path.
pub(crate) fn run_strips_fold<F, R, M>(
    out: &mut [f32],
    out_width: usize,
    strip: usize,
    par: crate::Par,
    init: R,
    merge: M,
    work: F,
) -> R
where
    F: Fn(usize, &mut [f32]) -> R + Sync,
    R: Send,
    M: Fn(R, R) -> R,
{
    match par {
        crate::Par::Seq => out
            .chunks_mut(strip * out_width)
            .enumerate()
            .fold(init, |acc, (index, rows)| {
                merge(acc, work(index * strip, rows))
            }),
        crate::Par::Rayon(_) => run_strips(out, out_width, strip, par, work)
            .into_iter()
            .fold(init, merge),
    }
}

/// Run `work(first_output_row, rows)` over strips of `strip` output rows of
/// `out` (row length `out_width`), sequentially or on rayon, and return the
/// strips' results in strip order. The strips are the same either way; rayon
/// groups consecutive strips into at most `par.tasks()` tasks.
pub(crate) fn run_strips<F, R>(
    out: &mut [f32],
    out_width: usize,
    strip: usize,
    par: crate::Par,
    work: F,
) -> Vec<R>
where
    F: Fn(usize, &mut [f32]) -> R + Sync,
    R: Send,
{
    use rayon::prelude::*;
    let strip_len = strip * out_width;
    match par {
        crate::Par::Seq => out
            .chunks_mut(strip_len)
            .enumerate()
            .map(|(index, rows)| work(index * strip, rows))
            .collect(),
        crate::Par::Rayon(_) => {
            let n_strips = out.len().div_ceil(strip_len);
            let per_task = n_strips.div_ceil(par.tasks().max(1)).max(1);
            let groups: Vec<Vec<R>> = out
                .par_chunks_mut(per_task * strip_len)
                .enumerate()
                .map(|(task, group)| {
                    group
                        .chunks_mut(strip_len)
                        .enumerate()
                        .map(|(index, rows)| work((task * per_task + index) * strip, rows))
                        .collect()
                })
                .collect();
            groups.into_iter().flatten().collect()
        }
    }
}
