//! Transforms computed once for images that many aligners see: a
//! [`TransformMemo`] holds a transform and a set of source planes (e.g. the
//! reference images of a flight, which every method flown over it shares),
//! and computes each source's transform at most once, on first use, for
//! every [`MemoTransform`] handle over it — across aligners and threads.
//!
//! **Exact by construction.** A handle serves a memoised transform only for
//! an input plane equal *bit for bit* (same size, same `f32` bit patterns)
//! to a source; every other plane is transformed as usual. A transform is a
//! pure function of its input's bits (and sequential == parallel bit for
//! bit, so the `Par` of whichever caller computes it does not matter), so a
//! memoised result is the very plane the caller would have computed: an
//! aligner over a handle gives the same estimate as over the plain
//! transform, bit for bit. There is no hash: the key is the plane itself,
//! found from a hint (the source after the last one served, as a flight
//! asks for its references in order) and otherwise by a scan that rejects a
//! non-matching source on a few sampled pixels before comparing all of them.
//!
//! # Examples
//!
//! ```
//! use std::sync::Arc;
//! use entropy_image::{Par, plane_from_vec};
//! use motion_model::{AlignerSpec, MemoTransform, TransformMemo};
//!
//! let n = 64u32;
//! let texture = |dx: f32| {
//!     let data = (0..n * n)
//!         .map(|k| {
//!             let (x, y) = ((k % n) as f32 - dx, (k / n) as f32);
//!             0.5 + 0.3 * (0.31 * x + 0.17 * y).sin() + 0.15 * (0.23 * y - 0.41 * x).sin()
//!         })
//!         .collect();
//!     plane_from_vec(n, n, data)
//! };
//! let (reference, live) = (Arc::new(texture(0.0)?), texture(1.0)?);
//! let spec = AlignerSpec::paper();
//! let memo = Arc::new(TransformMemo::new(spec.transform()?, [Arc::clone(&reference)]));
//!
//! // two aligners of the same transform share the reference's CEI
//! let plain = spec.build()?.align(&reference, &live, Par::Seq)?;
//! for _ in 0..2 {
//!     let aligner = spec.build_with_transform(Box::new(MemoTransform::new(Arc::clone(&memo))))?;
//!     assert_eq!(aligner.align(&reference, &live, Par::Seq)?, plain);
//! }
//! assert_eq!(memo.computed(), 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::borrow::Cow;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use entropy_image::{EntropyError, Mapped, Par, Plane, PlaneTransform};

/// Pixels compared first, spread over the plane, before a full comparison.
const PROBES: usize = 16;

/// A transform and source planes whose transforms it computes at most once
/// (see the module docs).
pub struct TransformMemo {
    transform: Box<dyn PlaneTransform>,
    sources: Vec<Arc<Plane>>,
    /// Per source: its transform, `None` when the transform failed (the
    /// error is then recomputed for the caller, not stored).
    planes: Vec<OnceLock<Option<Mapped>>>,
}

impl std::fmt::Debug for TransformMemo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TransformMemo")
            .field("transform", &self.transform.name())
            .field("sources", &self.sources.len())
            .field("computed", &self.computed())
            .finish()
    }
}

impl TransformMemo {
    /// A memo of `transform` over `sources` (nothing is computed yet).
    #[must_use]
    pub fn new(
        transform: Box<dyn PlaneTransform>,
        sources: impl IntoIterator<Item = Arc<Plane>>,
    ) -> Self {
        let sources: Vec<Arc<Plane>> = sources.into_iter().collect();
        let planes = sources.iter().map(|_| OnceLock::new()).collect();
        Self {
            transform,
            sources,
            planes,
        }
    }

    /// How many sources have had their transform computed so far.
    #[must_use]
    pub fn computed(&self) -> usize {
        self.planes.iter().filter(|p| p.get().is_some()).count()
    }

    /// The index of a source equal to `src` bit for bit, looking at `hint`
    /// first.
    fn find(&self, src: &Plane, hint: usize) -> Option<usize> {
        let n = self.sources.len();
        let start = if hint < n { hint } else { 0 };
        (start..n)
            .chain(0..start)
            .find(|&k| same_bits(&self.sources[k], src))
    }

    /// Source `k`'s transform: computed on first use, then borrowed.
    fn transformed(
        &self,
        k: usize,
        src: &Plane,
        par: Par,
    ) -> Result<Cow<'_, Mapped>, EntropyError> {
        let memoised =
            self.planes[k].get_or_init(|| self.transform.apply(&self.sources[k], par).ok());
        match memoised {
            Some(mapped) => Ok(Cow::Borrowed(mapped)),
            None => self.transform.apply(src, par).map(Cow::Owned),
        }
    }
}

/// Whether two planes have the same size and the same bits: the same
/// address at once, else a few sampled
/// pixels first (a different image almost always differs there), then all.
fn same_bits(a: &Plane, b: &Plane) -> bool {
    // one plane (a source handed back by address): the same bits
    if std::ptr::eq(a, b) {
        return true;
    }
    if a.dimensions() != b.dimensions() {
        return false;
    }
    let (a, b) = (a.as_raw(), b.as_raw());
    let step = (a.len() / PROBES).max(1);
    let probe_equal = (0..a.len())
        .step_by(step)
        .all(|k| a[k].to_bits() == b[k].to_bits());
    probe_equal && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// A [`PlaneTransform`] over a shared [`TransformMemo`]: a source's
/// memoised transform for a plane equal to it bit for bit, the memo's
/// transform for any other plane. One handle per aligner (each keeps its
/// own hint); any number over one memo.
#[derive(Debug)]
pub struct MemoTransform {
    memo: Arc<TransformMemo>,
    /// The source after the last one served.
    hint: AtomicUsize,
}

impl MemoTransform {
    /// A handle on `memo`.
    #[must_use]
    pub fn new(memo: Arc<TransformMemo>) -> Self {
        Self {
            memo,
            hint: AtomicUsize::new(0),
        }
    }
}

impl PlaneTransform for MemoTransform {
    fn apply(&self, src: &Plane, par: Par) -> Result<Mapped, EntropyError> {
        self.apply_shared(src, par).map(Cow::into_owned)
    }

    /// A source's memoised transform borrowed (no copy of the plane).
    fn apply_shared(&self, src: &Plane, par: Par) -> Result<Cow<'_, Mapped>, EntropyError> {
        match self.memo.find(src, self.hint.load(Ordering::Relaxed)) {
            Some(k) => {
                self.hint.store(k + 1, Ordering::Relaxed);
                self.memo.transformed(k, src, par)
            }
            None => self.memo.transform.apply(src, par).map(Cow::Owned),
        }
    }

    /// A source's memoised transform borrowed; any other plane transformed
    /// into `out` by the memo's transform.
    fn apply_shared_into<'a>(
        &'a self,
        src: &Plane,
        par: Par,
        out: &'a mut Mapped,
    ) -> Result<&'a Mapped, EntropyError> {
        match self.memo.find(src, self.hint.load(Ordering::Relaxed)) {
            Some(k) => {
                self.hint.store(k + 1, Ordering::Relaxed);
                match self.memo.transformed(k, src, par)? {
                    Cow::Borrowed(mapped) => Ok(mapped),
                    Cow::Owned(mapped) => {
                        *out = mapped;
                        Ok(out)
                    }
                }
            }
            None => self.memo.transform.apply_shared_into(src, par, out),
        }
    }

    fn name(&self) -> &'static str {
        self.memo.transform.name()
    }
}
