//! The paper's reference rig: snapshots at a few fixed altitudes, other
//! altitudes formed by rescaling the nearest one.

use entropy_image::Plane;

use crate::{Camera, Map, Pose, SceneError};

/// Altitudes of the rig's snapshots.
#[derive(Clone, Debug, PartialEq)]
pub struct RigConfig {
    /// Snapshot altitudes, metres (finite, positive; any order, no duplicates
    /// needed).
    pub altitudes_m: Vec<f64>,
}

impl RigConfig {
    /// The paper's rig (section 3.1): seven snapshots "at each location, from
    /// the height of 1850 m to 2150 m, with 50 m as an interval".
    #[must_use]
    pub fn paper() -> Self {
        Self {
            altitudes_m: (0..7).map(|k| 1850.0 + 50.0 * f64::from(k)).collect(),
        }
    }
}

impl Default for RigConfig {
    /// [`RigConfig::paper`].
    fn default() -> Self {
        Self::paper()
    }
}

/// The paper's way of making reference images: a snapshot is taken at the
/// requested ground position `(x, y)` (and yaw) at the rig altitude `z_s`
/// nearest to the requested `z`, then resampled about its centre by the
/// altitude ratio with bilinear interpolation, so that the result has the
/// requested ground sampling `gsd(z)`:
///
/// ```text
/// out(i, j) = snapshot(c_s + (i − c)·z/z_s, c_s + (j − c)·z/z_s)     (bilinear)
/// ```
///
/// with `c = (N − 1)/2` and `c_s` the centre of a snapshot rendered a few
/// pixels larger than `N` so that every sample falls inside it. At a rig
/// altitude the result equals [`Camera::render`] exactly.
///
/// *Why the nearest snapshot, rescaled, and not a blend of the two bracketing
/// ones:* the two snapshots see the same ground at different scales, so a
/// pixel-wise blend superimposes two zooms (double edges) and its effective
/// scale is neither; rescaling one snapshot keeps the ground-sampling law
/// exact and only adds the mild blur of bilinear interpolation (and the
/// footprint area of `z_s` instead of `z`, ±1.4 % at most within the paper's
/// range), which is the realistic error of such a rig.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceRig {
    camera: Camera,
    altitudes_m: Vec<f64>,
}

impl ReferenceRig {
    /// A rig of `camera` at the altitudes of `config`.
    ///
    /// # Errors
    /// [`SceneError::InvalidParameter`] for no altitudes or an altitude that
    /// is not finite and positive.
    pub fn new(camera: Camera, config: &RigConfig) -> Result<Self, SceneError> {
        if config.altitudes_m.is_empty() {
            return Err(SceneError::InvalidParameter {
                name: "altitudes_m",
                value: 0.0,
                reason: "needs at least one altitude",
            });
        }
        if let Some(&bad) = config
            .altitudes_m
            .iter()
            .find(|z| !(z.is_finite() && **z > 0.0))
        {
            return Err(SceneError::InvalidParameter {
                name: "altitudes_m",
                value: bad,
                reason: "every altitude must be finite and > 0",
            });
        }
        let mut altitudes_m = config.altitudes_m.clone();
        altitudes_m.sort_by(f64::total_cmp);
        altitudes_m.dedup();
        Ok(Self {
            camera,
            altitudes_m,
        })
    }

    /// The paper's rig ([`RigConfig::paper`]) on `camera`.
    #[must_use]
    pub fn paper(camera: Camera) -> Self {
        Self {
            camera,
            altitudes_m: RigConfig::paper().altitudes_m,
        }
    }

    /// The camera that takes the snapshots (and sets `N` and `gsd`).
    #[must_use]
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The snapshot altitudes, ascending.
    #[must_use]
    pub fn altitudes_m(&self) -> &[f64] {
        &self.altitudes_m
    }

    /// The snapshot altitude used for a request at `z_m`: the nearest one
    /// (the lower on a tie; the end ones outside the range).
    #[must_use]
    pub fn snapshot_altitude(&self, z_m: f64) -> f64 {
        let mut best = self.altitudes_m[0];
        for &z in &self.altitudes_m[1..] {
            if (z - z_m).abs() < (best - z_m).abs() {
                best = z;
            }
        }
        best
    }

    /// The snapshot pose and size for a request (a margin of at least one
    /// pixel on each side beyond what the bilinear samples reach).
    fn snapshot(&self, pose: Pose) -> (Pose, u32, f64) {
        let z_s = self.snapshot_altitude(pose.z_m);
        let ratio = pose.z_m / z_s;
        let n = f64::from(self.camera.size());
        let reach = ((n - 1.0) / 2.0 * (ratio - 1.0)).max(0.0).ceil();
        // `reach` is tiny in practice; saturate rather than overflow on absurd
        // ratios (the footprint check then fails cleanly).
        let size = (n + 2.0 * (reach + 1.0)).min(f64::from(u32::MAX / 2)) as u32;
        (Pose { z_m: z_s, ..pose }, size, ratio)
    }

    /// Whether [`ReferenceRig::render`] at `pose` stays on `map`.
    #[must_use]
    pub fn contains(&self, map: &Map, pose: Pose) -> bool {
        if !(pose.z_m.is_finite() && pose.z_m > 0.0) {
            return false;
        }
        let (snapshot_pose, size, _) = self.snapshot(pose);
        self.camera.with_size(size).contains(map, snapshot_pose)
    }

    /// The reference image at `pose`, as the rig makes it (see the type's
    /// docs).
    ///
    /// # Errors
    /// [`SceneError::InvalidPose`] and [`SceneError::OutOfMap`] as
    /// [`Camera::render`], for the snapshot.
    pub fn render(&self, map: &Map, pose: Pose) -> Result<Plane, SceneError> {
        let mut out = Plane::new(0, 0);
        self.render_into(map, pose, &mut out)?;
        Ok(out)
    }

    /// [`ReferenceRig::render`] into `out`, its buffer reused (a loop of
    /// images of one size allocates nothing): the same image.
    ///
    /// # Errors
    /// As [`ReferenceRig::render`]; `out` then holds no meaningful image.
    ///
    /// # Examples
    ///
    /// ```
    /// use nav_scene::{Camera, CameraConfig, Map, Plane, Pose, ReferenceRig};
    ///
    /// let texture = (0..300 * 300).map(|k| ((k % 300 * 7 + k / 300 * 13) % 17) as f32 / 17.0);
    /// let plane = Plane::from_raw(300, 300, texture.collect()).ok_or("size")?;
    /// let map = Map::from_plane(plane, 2.8)?;
    /// let camera = Camera::new(CameraConfig { size_px: 32, ..CameraConfig::paper() })?;
    /// let rig = ReferenceRig::paper(camera);
    /// let mut out = Plane::new(0, 0);
    /// for z_m in [1900.0, 1960.0] {
    ///     let pose = Pose { x_m: 420.0, y_m: 420.0, z_m, yaw_rad: 0.0 };
    ///     rig.render_into(&map, pose, &mut out)?;
    ///     assert_eq!(out, rig.render(&map, pose)?);
    /// }
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn render_into(&self, map: &Map, pose: Pose, out: &mut Plane) -> Result<(), SceneError> {
        if !(pose.z_m.is_finite() && pose.z_m > 0.0) {
            return Err(SceneError::InvalidPose {
                x_m: pose.x_m,
                y_m: pose.y_m,
                z_m: pose.z_m,
                yaw_rad: pose.yaw_rad,
            });
        }
        let (snapshot_pose, size, ratio) = self.snapshot(pose);
        // the snapshot in this thread's buffer (no allocation and zeroing
        // per image; a nested render gets its own)
        SNAPSHOT.with(|cell| match cell.try_borrow_mut() {
            Ok(mut buffers) => {
                self.resample_snapshot(map, snapshot_pose, size, ratio, &mut buffers, out)
            }
            Err(_) => self.resample_snapshot(
                map,
                snapshot_pose,
                size,
                ratio,
                &mut SnapshotBuffers::default(),
                out,
            ),
        })
    }

    /// [`ReferenceRig::render`] after the pose check: the snapshot of `size`
    /// at `snapshot_pose` into `buffers`, resampled at `ratio` into `out`.
    fn resample_snapshot(
        &self,
        map: &Map,
        snapshot_pose: Pose,
        size: u32,
        ratio: f64,
        buffers: &mut SnapshotBuffers,
        out: &mut Plane,
    ) -> Result<(), SceneError> {
        let SnapshotBuffers {
            snapshot,
            taps,
            lerped,
        } = buffers;
        if snapshot.dimensions() != (size, size) {
            *snapshot = Plane::new(size, size);
        }
        self.camera
            .with_size(size)
            .render_into(map, snapshot_pose, snapshot)?;
        let n = self.camera.size() as usize;
        let c = (n as f64 - 1.0) / 2.0;
        let centre_s = (f64::from(size) - 1.0) / 2.0;
        let sw = size as usize;
        let src = snapshot.as_raw();
        // Sample positions per axis (the same along rows and columns).
        taps_into(centre_s, c, ratio, n, sw, taps);
        let values = pulp::Arch::new().dispatch(Resample {
            src,
            sw,
            taps,
            lerped,
            out: std::mem::replace(out, Plane::new(0, 0)).into_raw(),
        });
        let side = n as u32;
        *out = Plane::from_raw(side, side, values).ok_or(SceneError::BufferSize {
            width: side,
            height: side,
            expected: side,
        })?;
        Ok(())
    }
}

/// [`ReferenceRig::render`]'s buffers: the snapshot, the taps and the
/// lerped rows (every value rewritten for each image, so the result does
/// not depend on them).
struct SnapshotBuffers {
    snapshot: Plane,
    taps: Vec<(usize, f32)>,
    lerped: LerpedRows<f32>,
}

impl Default for SnapshotBuffers {
    fn default() -> Self {
        Self {
            snapshot: Plane::new(0, 0),
            taps: Vec::new(),
            lerped: LerpedRows::new(0),
        }
    }
}

thread_local! {
    /// [`ReferenceRig::render`]'s buffers, kept from image to image.
    static SNAPSHOT: std::cell::RefCell<SnapshotBuffers> =
        std::cell::RefCell::new(SnapshotBuffers::default());
}

/// The two snapshot rows an output row lerps between, each already lerped
/// along the row at the taps, kept from one output row to the next: the
/// output rows' snapshot rows only move down, so a snapshot row is lerped
/// once however many output rows read it.
struct LerpedRows<T> {
    /// Snapshot row of `upper` and of `lower` (`usize::MAX`: none yet).
    rows: [usize; 2],
    upper: Vec<T>,
    lower: Vec<T>,
}

impl<T: Copy + Default> LerpedRows<T> {
    fn new(len: usize) -> Self {
        Self {
            rows: [usize::MAX; 2],
            upper: vec![T::default(); len],
            lower: vec![T::default(); len],
        }
    }

    /// The state of [`LerpedRows::new`]`(len)` in these buffers (no row
    /// lerped yet, so every value is written before it is read).
    fn reset(&mut self, len: usize) {
        self.rows = [usize::MAX; 2];
        for row in [&mut self.upper, &mut self.lower] {
            row.clear();
            row.resize(len, T::default());
        }
    }

    /// Rows `iy` and `iy + 1` lerped by `lerp(row, out)`, reusing those
    /// already lerped.
    #[inline(always)]
    fn at(&mut self, iy: usize, mut lerp: impl FnMut(usize, &mut [T])) -> (&[T], &[T]) {
        if self.rows != [iy, iy + 1] {
            if self.rows[1] == iy {
                std::mem::swap(&mut self.upper, &mut self.lower);
            } else {
                lerp(iy, &mut self.upper);
            }
            lerp(iy + 1, &mut self.lower);
            self.rows = [iy, iy + 1];
        }
        (&self.upper, &self.lower)
    }
}

/// [`taps_into`] as a new `Vec` (the tests').
#[cfg(test)]
fn taps(centre_s: f64, c: f64, ratio: f64, n: usize, sw: usize) -> Vec<(usize, f32)> {
    let mut taps = Vec::new();
    taps_into(centre_s, c, ratio, n, sw, &mut taps);
    taps
}

/// The `n` sample positions of one axis into `taps` (its buffer reused):
/// the source cell `i` (kept inside a `sw`-pixel side) and the fraction
/// within it of output pixel `k` at `centre_s + (k − c)·ratio`.
fn taps_into(centre_s: f64, c: f64, ratio: f64, n: usize, sw: usize, taps: &mut Vec<(usize, f32)>) {
    taps.clear();
    taps.extend((0..n).map(|k| {
        let p = centre_s + (k as f64 - c) * ratio;
        let i = (p.floor().max(0.0) as usize).min(sw - 2);
        (i, (p - i as f64) as f32)
    }));
}

/// [`resample_with`] compiled for the dispatched instruction set (pulp; the same
/// operations per pixel, so the same bits on every one).
struct Resample<'a> {
    src: &'a [f32],
    sw: usize,
    taps: &'a [(usize, f32)],
    lerped: &'a mut LerpedRows<f32>,
    /// The buffer the image is written into.
    out: Vec<f32>,
}

impl pulp::WithSimd for Resample<'_> {
    type Output = Vec<f32>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Vec<f32> {
        let mut out = self.out;
        resample_with(self.src, self.sw, self.taps, self.lerped, &mut out);
        out
    }
}

/// [`resample_with`] with new lerped rows (the tests').
#[cfg(test)]
fn resample(src: &[f32], sw: usize, taps: &[(usize, f32)]) -> Vec<f32> {
    let mut out = Vec::new();
    resample_with(src, sw, taps, &mut LerpedRows::new(0), &mut out);
    out
}

/// The `n × n` (`n = taps.len()`) bilinear resampling of the square
/// snapshot `src` (rows `sw` apart) at `taps` along both axes (left sample,
/// fraction; the left samples nondecreasing). Each snapshot row is lerped
/// along the taps once ([`LerpedRows`], kept in `lerped` from image to
/// image and reset first) with the same operations as lerping both rows
/// per output row, so the same bits (test
/// `resample_equals_the_per_row_lerps`). Into `out`, its buffer reused.
#[inline(always)]
fn resample_with(
    src: &[f32],
    sw: usize,
    taps: &[(usize, f32)],
    lerped: &mut LerpedRows<f32>,
    out: &mut Vec<f32>,
) {
    let n = taps.len();
    // (filled row by row: no zeroing first)
    out.clear();
    out.reserve(n * n);
    let lerp_row = |r: usize, row: &mut [f32]| {
        let line = &src[r * sw..(r + 1) * sw];
        for (value, &(ix, fx)) in row.iter_mut().zip(taps) {
            *value = line[ix] + fx * (line[ix + 1] - line[ix]);
        }
    };
    lerped.reset(n);
    for &(iy, fy) in taps {
        let (upper, lower) = lerped.at(iy, &lerp_row);
        out.extend(
            upper
                .iter()
                .zip(lower)
                .map(|(&upper, &lower)| upper + fy * (lower - upper)),
        );
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// The resampling as it was: both rows lerped per output pixel.
    fn resample_per_row(src: &[f32], sw: usize, taps: &[(usize, f32)]) -> Vec<f32> {
        let n = taps.len();
        let mut out = vec![0.0_f32; n * n];
        for (out_row, &(iy, fy)) in out.chunks_exact_mut(n.max(1)).zip(taps) {
            let top = &src[iy * sw..(iy + 1) * sw];
            let bottom = &src[(iy + 1) * sw..(iy + 2) * sw];
            for (pixel, &(ix, fx)) in out_row.iter_mut().zip(taps) {
                let upper = top[ix] + fx * (top[ix + 1] - top[ix]);
                let lower = bottom[ix] + fx * (bottom[ix + 1] - bottom[ix]);
                *pixel = upper + fy * (lower - upper);
            }
        }
        out
    }

    proptest! {
        #[test]
        fn resample_equals_the_per_row_lerps(
            sw in 2_usize..24,
            seed in proptest::collection::vec(-3.0_f32..3.0, 24 * 24),
            n in 0_usize..30,
            centre in 0.0_f64..1.0,
            ratio in 0.2_f64..2.5,
        ) {
            let src = &seed[..sw * sw];
            let c = (n as f64 - 1.0) / 2.0;
            let centre_s = centre * (sw as f64 - 1.0);
            let taps = taps(centre_s, c, ratio, n, sw);
            let bits = |v: Vec<f32>| v.into_iter().map(f32::to_bits).collect::<Vec<_>>();
            prop_assert_eq!(bits(resample(src, sw, &taps)), bits(resample_per_row(src, sw, &taps)));
        }
    }
}

/// How an image is made: the direct camera at the requested altitude, or the
/// paper's rig. A simulator holds one for its reference images.
#[derive(Clone, Debug, PartialEq)]
pub enum Imager {
    /// [`Camera::render`] at the requested pose.
    Camera(Camera),
    /// [`ReferenceRig::render`]: the nearest snapshot altitude, rescaled.
    Rig(ReferenceRig),
}

impl Imager {
    /// The image at `pose`.
    ///
    /// # Errors
    /// As [`Camera::render`] / [`ReferenceRig::render`].
    pub fn render(&self, map: &Map, pose: Pose) -> Result<Plane, SceneError> {
        match self {
            Imager::Camera(camera) => camera.render(map, pose),
            Imager::Rig(rig) => rig.render(map, pose),
        }
    }

    /// [`Imager::render`] into `out`, its buffer reused when it has the
    /// image's size (replaced otherwise): the same image.
    ///
    /// # Errors
    /// As [`Imager::render`]; `out` then holds no meaningful image.
    pub fn render_into(&self, map: &Map, pose: Pose, out: &mut Plane) -> Result<(), SceneError> {
        match self {
            Imager::Camera(camera) => {
                let n = camera.size();
                if out.dimensions() != (n, n) {
                    *out = Plane::new(n, n);
                }
                camera.render_into(map, pose, out)
            }
            Imager::Rig(rig) => rig.render_into(map, pose, out),
        }
    }

    /// Whether [`Imager::render`] at `pose` stays on `map`.
    #[must_use]
    pub fn contains(&self, map: &Map, pose: Pose) -> bool {
        match self {
            Imager::Camera(camera) => camera.contains(map, pose),
            Imager::Rig(rig) => rig.contains(map, pose),
        }
    }

    /// The camera that sets the image size and ground sampling.
    #[must_use]
    pub fn camera(&self) -> &Camera {
        match self {
            Imager::Camera(camera) => camera,
            Imager::Rig(rig) => rig.camera(),
        }
    }
}
