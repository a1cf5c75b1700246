//! The planned aligner: configuration, results and the two estimators.

use entropy_image::Plane;
use entropy_image::pyramid::box_reduce;
use entropy_image::sample::PlaneView;
use realfft::num_complex::Complex32;

use crate::GlobalError;
use crate::correlate::{
    Confidence, PEAK_EXCLUSION_RADIUS, Peak, cross_power, find_peak, peak_weights,
};
use crate::fft2::{Fft2, Planners, fast_len};
use crate::logpolar::LogPolar;
use crate::overlap::{OverlapEstimate, OverlapWork};
use crate::prepare::{mean, tukey, warp, windowed};

/// Smallest accepted side of an input image and of its working copy, pixels.
pub const MIN_SIDE: u32 = 16;

/// Peak-to-sidelobe ratio below which an estimate should be called
/// unreliable (see [`Confidence::psr`]; measured on real photographs:
/// unrelated pairs stay below it, real matches clear it by far).
pub const MIN_RELIABLE_PSR: f64 = 8.0;

/// Settings of the global stage. [`GlobalConfig::default`] is the tuned
/// default (on the Brighton Beach photographs): 128-pixel working copies,
/// Tukey window with 50 % taper, peak smoothed to σ = 1 px, at most 256
/// angles × 128 log radii (fewer on a smaller working copy, as its spectrum
/// resolves: [`GlobalConfig::polar_angles`]), scale 0.5–2×.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlobalConfig {
    /// Images whose longer side exceeds this are box-downsampled by the
    /// smallest integer factor that brings them within it.
    pub max_side: u32,
    /// Tukey window taper fraction in `[0, 1]` (`1` = Hann, `0` = none).
    pub window_taper: f64,
    /// Width (standard deviation, pixels) of the Gaussian the correlation
    /// peak is smoothed to (`0` = pure phase correlation).
    pub peak_sigma: f64,
    /// Angular samples of the log-polar grid over 180° at most (a fast FFT
    /// length is best: 2ᵃ3ᵇ5ᶜ); a working size below `polar_angles / 2`
    /// pixels gets `2·side` of them, rounded up to a fast length (no more
    /// than its spectrum resolves).
    pub polar_angles: usize,
    /// Log-radial samples of the log-polar grid at most; a working size below
    /// it gets `side` of them, rounded up to a fast length.
    pub polar_radii: usize,
    /// Smallest scale (live / reference) searched.
    pub min_scale: f64,
    /// Largest scale searched.
    pub max_scale: f64,
}

impl Default for GlobalConfig {
    fn default() -> Self {
        Self {
            max_side: 128,
            window_taper: 0.5,
            peak_sigma: 1.0,
            polar_angles: 256,
            polar_radii: 128,
            min_scale: 0.5,
            max_scale: 2.0,
        }
    }
}

impl GlobalConfig {
    fn validate(&self) -> Result<(), GlobalError> {
        let checks: [(&'static str, f64, bool, &'static str); 7] = [
            (
                "max_side",
                f64::from(self.max_side),
                self.max_side >= MIN_SIDE,
                "at least 16",
            ),
            (
                "window_taper",
                self.window_taper,
                (0.0..=1.0).contains(&self.window_taper),
                "0 to 1",
            ),
            (
                "peak_sigma",
                self.peak_sigma,
                (0.0..=8.0).contains(&self.peak_sigma),
                "0 to 8",
            ),
            (
                "polar_angles",
                self.polar_angles as f64,
                (16..=4096).contains(&self.polar_angles),
                "16 to 4096",
            ),
            (
                "polar_radii",
                self.polar_radii as f64,
                (16..=4096).contains(&self.polar_radii),
                "16 to 4096",
            ),
            (
                "min_scale",
                self.min_scale,
                self.min_scale > 0.0 && self.min_scale <= 1.0,
                "in (0, 1]",
            ),
            (
                "max_scale",
                self.max_scale,
                self.max_scale >= 1.0 && self.max_scale.is_finite(),
                "at least 1",
            ),
        ];
        first_invalid(checks)
    }
}

/// The first failed check of `(field, value, ok, expected)` as
/// [`GlobalError::InvalidConfig`], in order.
pub(crate) fn first_invalid(
    checks: impl IntoIterator<Item = (&'static str, f64, bool, &'static str)>,
) -> Result<(), GlobalError> {
    match checks.into_iter().find(|check| !check.2) {
        Some((field, value, _, expected)) => Err(GlobalError::InvalidConfig {
            field,
            value,
            expected,
        }),
        None => Ok(()),
    }
}

/// A similarity `x' = s·R(θ)·x + t` in centred source pixels: the reference
/// point `x` (relative to the centre `((w − 1)/2, (h − 1)/2)`) lies at `x'`
/// in the live image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    /// `s`, live size over reference size.
    pub scale: f64,
    /// `θ`, radians, positive from +x toward +y, in `(−π, π]`.
    pub rotation_rad: f64,
    /// `t = (tx, ty)`, source pixels: where the reference centre lands,
    /// relative to the live centre.
    pub translation: [f64; 2],
}

impl Similarity {
    /// No motion.
    #[must_use]
    pub fn identity() -> Self {
        Self {
            scale: 1.0,
            rotation_rad: 0.0,
            translation: [0.0, 0.0],
        }
    }

    /// The six-parameter affine flow `[a1, …, a6]` with
    /// `u = a1·x + a2·y + a3`, `v = a4·x + a5·y + a6` (reference → live,
    /// centred source pixels): `a1 = a5 = s·cos θ − 1`, `a4 = −a2 = s·sin θ`,
    /// `(a3, a6) = t`.
    #[must_use]
    pub fn affine(&self) -> [f64; 6] {
        let (sin, cos) = self.rotation_rad.sin_cos();
        let (s, t) = (self.scale, self.translation);
        [s * cos - 1.0, -s * sin, t[0], s * sin, s * cos - 1.0, t[1]]
    }

    /// Where the reference point `(x, y)` (centred) lands in the live image.
    #[must_use]
    pub fn map_point(&self, x: f64, y: f64) -> (f64, f64) {
        let a = self.affine();
        (
            x + a[0] * x + a[1] * y + a[2],
            y + a[3] * x + a[4] * y + a[5],
        )
    }
}

/// The result of [`GlobalAligner::translation`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TranslationEstimate {
    /// `(tx, ty)`, source pixels: the reference point `x` lies at `x + t` in
    /// the live image.
    pub translation: [f64; 2],
    /// The correlation peak is negative: the live image has inverted
    /// contrast.
    pub inverted: bool,
    /// Strength of the peak.
    pub confidence: Confidence,
}

impl TranslationEstimate {
    /// `confidence.psr ≥` [`MIN_RELIABLE_PSR`]: the translation peak is
    /// distinct. It does not say that a translation explains the pair: a
    /// view turned by a few degrees or zoomed by a few per cent keeps a
    /// distinct peak while its corners move several pixels more than the
    /// translation (`cargo xtask align-real`'s translation-only row: 21–25
    /// such cases more than 16 px off per seed, session 9). Refine it
    /// (ECC, or [`GlobalAligner::similarity`]) or assess it before trusting
    /// it as a pose.
    #[must_use]
    pub fn is_reliable(&self) -> bool {
        self.confidence.psr >= MIN_RELIABLE_PSR
    }
}

/// The result of [`GlobalAligner::similarity`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimilarityEstimate {
    /// The similarity found.
    pub similarity: Similarity,
    /// The same as six affine parameters (see [`Similarity::affine`]).
    pub affine: [f64; 6],
    /// The final correlation peak is negative: inverted contrast.
    pub inverted: bool,
    /// Strength of the final translation peak, after de-rotation: the figure
    /// that says whether the whole estimate holds.
    pub confidence: Confidence,
    /// Strength of the log-polar (rotation and scale) peak.
    pub rotation_confidence: Confidence,
    /// Strength of the translation peak of the rejected 180° twin: close to
    /// `confidence` when the 180° ambiguity was not resolved clearly.
    pub twin_confidence: Confidence,
}

impl SimilarityEstimate {
    /// `confidence.psr ≥` [`MIN_RELIABLE_PSR`].
    #[must_use]
    pub fn is_reliable(&self) -> bool {
        self.confidence.psr >= MIN_RELIABLE_PSR
    }
}

/// Everything sized by one input size: plans, tables and buffers.
struct Workspace {
    width: usize,
    height: usize,
    factor: usize,
    /// Working (downsampled) size.
    ww: usize,
    wh: usize,
    fft: Fft2,
    polar_fft: Fft2,
    polar: LogPolar,
    window_x: Vec<f32>,
    window_y: Vec<f32>,
    window_rho: Vec<f32>,
    ones_theta: Vec<f32>,
    weights: Vec<f32>,
    polar_weights: Vec<f32>,
    reference: Vec<f32>,
    live: Vec<f32>,
    warped: Vec<f32>,
    padded: Vec<f32>,
    surface: Vec<f32>,
    magnitude: Vec<f32>,
    spec_reference: Vec<Complex32>,
    spec_live: Vec<Complex32>,
    spec_cross: Vec<Complex32>,
    polar_reference: Vec<f32>,
    polar_live: Vec<f32>,
    polar_padded: Vec<f32>,
    polar_surface: Vec<f32>,
    polar_spec_reference: Vec<Complex32>,
    polar_spec_live: Vec<Complex32>,
    polar_spec_cross: Vec<Complex32>,
    /// `e^{−2πi kx (ww − 1)/nx}` and `e^{−2πi ky (wh − 1)/ny}`.
    ramp_x: Vec<Complex32>,
    ramp_y: Vec<Complex32>,
}

/// The log-polar grid of an `nx × ny` spectrum: `(radii, angles)`, the
/// configured [`GlobalConfig::polar_radii`] and
/// [`GlobalConfig::polar_angles`] at most, and no finer than the spectrum
/// itself resolves: `n = max(nx, ny)` log-radial samples (the spectrum has
/// `n/2` radii, so this is 2× oversampled) and `2n` angles over 180° (its
/// outer circle has `πn/2` samples on a half-turn), each rounded up to a
/// fast FFT length. At the default 128-px working size this is the
/// configured 128 × 256; a smaller image (a 48-px navigation camera, a
/// 96-px working size) gets a smaller grid, with a log-polar resampling and
/// two FFTs that cost in proportion.
pub(crate) fn polar_grid(config: &GlobalConfig, nx: usize, ny: usize) -> (usize, usize) {
    let n = nx.max(ny);
    (
        config.polar_radii.min(fast_len(n)),
        config.polar_angles.min(fast_len(2 * n)),
    )
}

/// `e^{−2πi k p / n}` for `k ∈ 0..len`.
fn phase_ramp(len: usize, p: usize, n: usize) -> Vec<Complex32> {
    (0..len)
        .map(|k| {
            let phase = -std::f64::consts::TAU * ((k * p) % n) as f64 / n as f64;
            Complex32::new(phase.cos() as f32, phase.sin() as f32)
        })
        .collect()
}

impl Workspace {
    fn new(config: &GlobalConfig, planners: &mut Planners, width: usize, height: usize) -> Self {
        let max_side = config.max_side as usize;
        let factor = width.max(height).div_ceil(max_side).max(1);
        let (ww, wh) = (width / factor, height / factor);
        let (nx, ny) = (fast_len(ww), fast_len(wh));
        let fft = Fft2::new(planners, nx, ny);
        let (n_rho, n_theta) = polar_grid(config, nx, ny);
        let polar_fft = Fft2::new(planners, n_rho, n_theta);
        let polar = LogPolar::new(nx, ny, n_rho, n_theta);
        let zero = Complex32::new(0.0, 0.0);
        Self {
            width,
            height,
            factor,
            ww,
            wh,
            window_x: tukey(ww, config.window_taper),
            window_y: tukey(wh, config.window_taper),
            window_rho: tukey(n_rho, 1.0),
            ones_theta: vec![1.0; n_theta],
            weights: peak_weights(nx, ny, config.peak_sigma),
            polar_weights: peak_weights(n_rho, n_theta, config.peak_sigma),
            reference: vec![0.0; ww * wh],
            live: vec![0.0; ww * wh],
            warped: vec![0.0; ww * wh],
            padded: vec![0.0; nx * ny],
            surface: vec![0.0; nx * ny],
            magnitude: vec![0.0; fft.spectrum_len()],
            spec_reference: vec![zero; fft.spectrum_len()],
            spec_live: vec![zero; fft.spectrum_len()],
            spec_cross: vec![zero; fft.spectrum_len()],
            polar_reference: vec![0.0; n_rho * n_theta],
            polar_live: vec![0.0; n_rho * n_theta],
            polar_padded: vec![0.0; n_rho * n_theta],
            polar_surface: vec![0.0; n_rho * n_theta],
            polar_spec_reference: vec![zero; polar_fft.spectrum_len()],
            polar_spec_live: vec![zero; polar_fft.spectrum_len()],
            polar_spec_cross: vec![zero; polar_fft.spectrum_len()],
            ramp_x: phase_ramp(nx / 2 + 1, ww - 1, nx),
            ramp_y: phase_ramp(ny, wh - 1, ny),
            fft,
            polar_fft,
            polar,
        }
    }

    /// Windowed FFT of a working-size image into `out`.
    fn spectrum(&mut self, which: Which, out: Which) -> Result<(), GlobalError> {
        let nx = self.fft.nx();
        let image = match which {
            Which::Reference => &self.reference,
            Which::Live => &self.live,
            Which::Warped => &self.warped,
        };
        windowed(
            image,
            self.ww,
            self.wh,
            &self.window_x,
            &self.window_y,
            nx,
            &mut self.padded,
        );
        let target = match out {
            Which::Reference => &mut self.spec_reference,
            Which::Live | Which::Warped => &mut self.spec_live,
        };
        self.fft.forward(&self.padded, self.wh, target)
    }

    /// Log-polar spectrum of `spec_reference` or `spec_live`, transformed.
    fn polar_spectrum(&mut self, which: Which) -> Result<(), GlobalError> {
        let (spec, lp, out) = match which {
            Which::Reference => (
                &self.spec_reference,
                &mut self.polar_reference,
                &mut self.polar_spec_reference,
            ),
            Which::Live | Which::Warped => (
                &self.spec_live,
                &mut self.polar_live,
                &mut self.polar_spec_live,
            ),
        };
        self.polar.sample(spec, &mut self.magnitude, lp);
        let (n_rho, n_theta) = (self.polar.n_rho, self.polar.n_theta);
        windowed(
            lp,
            n_rho,
            n_theta,
            &self.window_rho,
            &self.ones_theta,
            n_rho,
            &mut self.polar_padded,
        );
        self.polar_fft.forward(&self.polar_padded, n_theta, out)
    }

    /// Replace `spec_live` (of the windowed image `g`) by the spectrum of
    /// its point reflection about the image centre, `g(p − x)`.
    fn reflect_live_spectrum(&mut self) {
        let ny = self.fft.ny();
        for (kx, column) in self.spec_live.chunks_exact_mut(ny).enumerate() {
            let rx = self.ramp_x[kx];
            for (value, ry) in column.iter_mut().zip(&self.ramp_y) {
                *value = value.conj() * rx * ry;
            }
        }
    }

    /// Phase correlation of `spec_reference` against `spec_live`.
    fn correlate(&mut self) -> Result<Peak, GlobalError> {
        cross_power(
            &self.spec_reference,
            &self.spec_live,
            &self.weights,
            &mut self.spec_cross,
        );
        self.fft.inverse(&mut self.spec_cross, &mut self.surface)?;
        let (nx, ny) = (self.fft.nx(), self.fft.ny());
        Ok(find_peak(&self.surface, nx, ny, nx / 2, ny / 2))
    }

    /// Source-pixel translation (about the true centre) of the similarity
    /// `m` (2×2, scale included) with working-pixel translation `t_work`
    /// about the working grid's centre.
    fn to_source(&self, m: [[f64; 2]; 2], t_work: [f64; 2]) -> [f64; 2] {
        let f = self.factor as f64;
        let t = [f * t_work[0], f * t_work[1]];
        // The working grid covers source pixels 0..f·ww, centred at
        // (f·ww − 1)/2 instead of (w − 1)/2: t_c = t_c2 − (M − I)(c2 − c).
        let d = [
            (f * self.ww as f64 - self.width as f64) / 2.0,
            (f * self.wh as f64 - self.height as f64) / 2.0,
        ];
        [
            t[0] - ((m[0][0] - 1.0) * d[0] + m[0][1] * d[1]),
            t[1] - (m[1][0] * d[0] + (m[1][1] - 1.0) * d[1]),
        ]
    }
}

#[derive(Clone, Copy)]
enum Which {
    Reference,
    Live,
    Warped,
}

/// The global aligner: holds FFT plans, tables and scratch for the last
/// image size seen, so repeated calls at one size allocate nothing.
pub struct GlobalAligner {
    config: GlobalConfig,
    planners: Planners,
    workspace: Option<Workspace>,
    overlap: Option<OverlapWork>,
    /// The identity of the images loaded last (see [`CandidateSearch`]).
    loaded: u64,
}

/// Identities of loads, unique over the process: a [`CandidateSearch`]
/// resumes only on the aligner and the load it came from.
static LOADS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// A [`GlobalAligner::similarity_candidates_resumable`] search, to be
/// continued by [`GlobalAligner::resume_similarity_candidates`] as long as
/// the aligner has loaded no other images since.
#[derive(Clone, Debug, PartialEq)]
pub struct CandidateSearch {
    /// The load the search ran on (0: never resumable).
    load: u64,
    /// The candidates so far, strongest first.
    found: Vec<SimilarityEstimate>,
    /// The log-polar surface had no further peak.
    exhausted: bool,
}

impl CandidateSearch {
    /// The candidates found so far, strongest first.
    #[must_use]
    pub fn candidates(&self) -> &[SimilarityEstimate] {
        &self.found
    }
}

impl std::fmt::Debug for GlobalAligner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GlobalAligner")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl GlobalAligner {
    /// An aligner with `config`.
    ///
    /// # Errors
    /// [`GlobalError::InvalidConfig`] for a field out of range.
    pub fn new(config: GlobalConfig) -> Result<Self, GlobalError> {
        config.validate()?;
        Ok(Self {
            config,
            planners: Planners::new(),
            workspace: None,
            overlap: None,
            loaded: 0,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &GlobalConfig {
        &self.config
    }

    /// Check the pair, downsample it into the workspace (planned for this
    /// size on first use) and return the workspace.
    fn load(&mut self, reference: &Plane, live: &Plane) -> Result<&mut Workspace, GlobalError> {
        // whatever the workspace held is gone from here on
        self.loaded = 0;
        check_pair(reference, live)?;
        let (width, height) = (reference.width() as usize, reference.height() as usize);
        let factor = width
            .max(height)
            .div_ceil(self.config.max_side as usize)
            .max(1);
        let (ww, wh) = (width / factor, height / factor);
        if ww < MIN_SIDE as usize || wh < MIN_SIDE as usize {
            return Err(GlobalError::TooSmall {
                width: ww as u32,
                height: wh as u32,
                min_side: MIN_SIDE,
            });
        }
        let stale = self
            .workspace
            .as_ref()
            .is_none_or(|w| w.width != width || w.height != height);
        if stale {
            self.workspace = Some(Workspace::new(
                &self.config,
                &mut self.planners,
                width,
                height,
            ));
        }
        let ws = self.workspace.as_mut().ok_or(GlobalError::Fft {
            len: 0,
            detail: "workspace missing".to_owned(),
        })?;
        for (image, plane, out) in [
            ("reference", reference, &mut ws.reference),
            ("live", live, &mut ws.live),
        ] {
            let view = PlaneView::of_plane(plane).ok_or(GlobalError::EmptyImage {
                image,
                width: plane.width(),
                height: plane.height(),
            })?;
            box_reduce(&view, factor, out);
        }
        Ok(ws)
    }

    /// Pure translation by phase correlation: any shift up to half the
    /// image side, contrast inversion detected and reported.
    ///
    /// # Errors
    /// [`GlobalError`] for an empty, too small or non-finite image, or a
    /// size mismatch.
    pub fn translation(
        &mut self,
        reference: &Plane,
        live: &Plane,
    ) -> Result<TranslationEstimate, GlobalError> {
        let ws = self.load(reference, live)?;
        ws.spectrum(Which::Reference, Which::Reference)?;
        ws.spectrum(Which::Live, Which::Live)?;
        let peak = ws.correlate()?;
        let identity = [[1.0, 0.0], [0.0, 1.0]];
        Ok(TranslationEstimate {
            translation: ws.to_source(identity, peak.shift),
            inverted: peak.confidence.peak < 0.0,
            confidence: peak.confidence,
        })
    }

    /// Up to `count` translations from the strongest distinct peaks of the
    /// overlap-normalised cross-correlation (module `overlap` of the crate
    /// docs), strongest `|r|` first: no window, so shifts of a third of the
    /// side and more are found as well as small ones; only shifts whose
    /// overlap is at least `min_overlap` of the image area are searched
    /// ([`crate::DEFAULT_MIN_OVERLAP`]). Peaks within
    /// [`PEAK_EXCLUSION_RADIUS`] working pixels of a stronger one are
    /// skipped. It does not see rotation or scale: it is meant for the
    /// small-rotation case a similarity peak misses (consecutive frames,
    /// far shifts). Cost: two forward and one inverse FFT of twice the
    /// working size per axis, and a pass over the shifts — measured with
    /// `cargo bench -p benches --bench bench_global -- overlap` (one thread,
    /// loaded 2-core machine): 1.65 ms at 256², 2.0 ms at 512², against
    /// 0.19 and 0.52 ms for [`GlobalAligner::translation`].
    ///
    /// # Errors
    /// As [`GlobalAligner::translation`], and
    /// [`GlobalError::InvalidConfig`] for `min_overlap` outside `(0, 1]`.
    pub fn overlap_candidates(
        &mut self,
        reference: &Plane,
        live: &Plane,
        count: usize,
        min_overlap: f64,
    ) -> Result<Vec<OverlapEstimate>, GlobalError> {
        if !(min_overlap > 0.0 && min_overlap <= 1.0) {
            return Err(GlobalError::InvalidConfig {
                field: "min_overlap",
                value: min_overlap,
                expected: "above 0, at most 1",
            });
        }
        self.load(reference, live)?;
        let Some(ws) = self.workspace.as_ref() else {
            return Err(GlobalError::Fft {
                len: 0,
                detail: "workspace missing".to_owned(),
            });
        };
        let (ww, wh) = (ws.ww, ws.wh);
        if self.overlap.as_ref().is_some_and(|o| !o.fits(ww, wh)) {
            self.overlap = None;
        }
        let planners = &mut self.planners;
        let work = self
            .overlap
            .get_or_insert_with(|| OverlapWork::new(planners, ww, wh));
        work.correlate(&ws.reference, &ws.live, min_overlap)?;
        let identity = [[1.0, 0.0], [0.0, 1.0]];
        Ok(work
            .peaks(count, PEAK_EXCLUSION_RADIUS)
            .into_iter()
            .map(|(shift, ncc, overlap)| OverlapEstimate {
                translation: ws.to_source(identity, shift),
                ncc,
                overlap,
            })
            .collect())
    }

    /// Similarity (any rotation, scale within the configured range, shift up
    /// to half the side) by the log-polar Fourier–Mellin method, the 180°
    /// twin resolved by a translation correlation of each.
    ///
    /// # Errors
    /// [`GlobalError`] for an empty, too small or non-finite image, or a
    /// size mismatch.
    pub fn similarity(
        &mut self,
        reference: &Plane,
        live: &Plane,
    ) -> Result<SimilarityEstimate, GlobalError> {
        let mut candidates = self.similarity_candidates(reference, live, 1)?;
        candidates.pop().ok_or(GlobalError::Fft {
            len: 0,
            detail: "no rotation peak".to_owned(),
        })
    }

    /// Up to `count` similarity candidates from the strongest distinct peaks
    /// of the log-polar correlation (rotation and scale), strongest first,
    /// each with its own translation correlation and 180° twin resolved: the
    /// first is [`GlobalAligner::similarity`]'s estimate. A far shift leaves
    /// little common content, and the true rotation peak is then often not
    /// the strongest; a local refinement of each candidate, keeping the one
    /// that correlates, recovers it (`motion_model::GlobalEccAligner`).
    /// Peaks closer than [`PEAK_EXCLUSION_RADIUS`] bins to a stronger one are
    /// skipped. Each extra candidate costs one warp, one forward and two
    /// inverse FFTs of the working size.
    ///
    /// # Errors
    /// As [`GlobalAligner::similarity`].
    pub fn similarity_candidates(
        &mut self,
        reference: &Plane,
        live: &Plane,
        count: usize,
    ) -> Result<Vec<SimilarityEstimate>, GlobalError> {
        self.similarity_candidates_resumable(reference, live, count)
            .map(|search| search.found)
    }

    /// [`GlobalAligner::similarity_candidates`], as a search that
    /// [`GlobalAligner::resume_similarity_candidates`] can extend to more
    /// candidates without computing its log-polar stage again.
    ///
    /// # Errors
    /// As [`GlobalAligner::similarity`].
    pub fn similarity_candidates_resumable(
        &mut self,
        reference: &Plane,
        live: &Plane,
        count: usize,
    ) -> Result<CandidateSearch, GlobalError> {
        let (min_scale, max_scale) = (self.config.min_scale, self.config.max_scale);
        let ws = self.load(reference, live)?;
        ws.spectrum(Which::Reference, Which::Reference)?;
        ws.spectrum(Which::Live, Which::Live)?;
        ws.polar_spectrum(Which::Reference)?;
        ws.polar_spectrum(Which::Live)?;

        cross_power(
            &ws.polar_spec_reference,
            &ws.polar_spec_live,
            &ws.polar_weights,
            &mut ws.polar_spec_cross,
        );
        ws.polar_fft
            .inverse(&mut ws.polar_spec_cross, &mut ws.polar_surface)?;
        let mut search = CandidateSearch {
            load: 0,
            found: Vec::with_capacity(count),
            exhausted: false,
        };
        ws.more_candidates(&mut search, count, min_scale, max_scale)?;
        // only a search that ran to its end may resume
        let load = LOADS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.loaded = load;
        search.load = load;
        Ok(search)
    }

    /// `search` extended to `count` candidates: the very candidates
    /// [`GlobalAligner::similarity_candidates`] with `count` gives on the
    /// search's images (the same operations on the same workspace, so the
    /// same bits), without its log-polar stage again; each extra candidate
    /// costs its own translation correlation. `None` when this aligner has
    /// loaded other images since `search` (or `search` is from another
    /// aligner, or was itself cut short to fewer candidates than it had
    /// found): search afresh then.
    ///
    /// # Errors
    /// As [`GlobalAligner::similarity`].
    pub fn resume_similarity_candidates(
        &mut self,
        search: &CandidateSearch,
        count: usize,
    ) -> Option<Result<CandidateSearch, GlobalError>> {
        if search.load == 0 || search.load != self.loaded {
            return None;
        }
        let mut more = search.clone();
        if more.found.len() > count {
            // fewer than found: the surface is past them (their peaks are
            // suppressed), so the shorter search cannot go on
            more.found.truncate(count);
            more.load = 0;
            return Some(Ok(more));
        }
        if more.found.len() == count || more.exhausted {
            return Some(Ok(more));
        }
        let (min_scale, max_scale) = (self.config.min_scale, self.config.max_scale);
        let ws = self.workspace.as_mut()?;
        // a failure leaves the workspace part-way: never resumed again
        self.loaded = 0;
        Some(
            ws.more_candidates(&mut more, count, min_scale, max_scale)
                .map(|()| {
                    self.loaded = search.load;
                    more
                }),
        )
    }
}
/// Zero the ±[`PEAK_EXCLUSION_RADIUS`] box (circular) around `peak` of the
/// `nx × ny` surface `r`, so the next search finds the next distinct peak.
fn suppress(r: &mut [f32], nx: usize, ny: usize, peak: &Peak) {
    let radius = PEAK_EXCLUSION_RADIUS as i64;
    let (cx, cy) = (peak.shift[0].round() as i64, peak.shift[1].round() as i64);
    for dy in -radius..=radius {
        let y = (cy + dy).rem_euclid(ny as i64) as usize;
        for dx in -radius..=radius {
            let x = (cx + dx).rem_euclid(nx as i64) as usize;
            r[y * nx + x] = 0.0;
        }
    }
}

impl Workspace {
    /// Candidates `search.found.len()..count` of the log-polar surface,
    /// whose peaks of the earlier ones are suppressed (every peak found is
    /// suppressed, so that a search goes on where it stopped).
    fn more_candidates(
        &mut self,
        search: &mut CandidateSearch,
        count: usize,
        min_scale: f64,
        max_scale: f64,
    ) -> Result<(), GlobalError> {
        let (n_rho, n_theta) = (self.polar.n_rho, self.polar.n_theta);
        let log_range = min_scale.ln().abs().max(max_scale.ln().abs());
        let rho_limit = ((log_range / self.polar.log_step).ceil() as usize + 1).min(n_rho / 2);
        for k in search.found.len()..count {
            let polar_peak = find_peak(&self.polar_surface, n_rho, n_theta, rho_limit, n_theta / 2);
            if k > 0 && polar_peak.confidence.peak.abs() <= 0.0 {
                search.exhausted = true;
                break;
            }
            suppress(&mut self.polar_surface, n_rho, n_theta, &polar_peak);
            search
                .found
                .push(self.similarity_at(&polar_peak, min_scale, max_scale)?);
        }
        Ok(())
    }

    /// The similarity of the log-polar peak `polar_peak`: de-rotate and
    /// de-scale the live image, correlate it and its 180° twin with the
    /// reference (whose spectrum is loaded), keep the stronger.
    fn similarity_at(
        &mut self,
        polar_peak: &Peak,
        min_scale: f64,
        max_scale: f64,
    ) -> Result<SimilarityEstimate, GlobalError> {
        let ws = self;
        let n_theta = ws.polar.n_theta;
        // |F_live|(ln ρ, θ) = |F_ref|(ln ρ + ln s, θ − α): the log-polar
        // image moves by (−ln s, α).
        let scale = (-polar_peak.shift[0] * ws.polar.log_step)
            .exp()
            .clamp(min_scale, max_scale);
        let alpha = polar_peak.shift[1] * std::f64::consts::PI / n_theta as f64;

        let live_mean = mean(&ws.live);
        let (sin, cos) = alpha.sin_cos();
        let m = [[scale * cos, -scale * sin], [scale * sin, scale * cos]];
        warp(&ws.live, ws.ww, ws.wh, m, live_mean, &mut ws.warped);
        ws.spectrum(Which::Warped, Which::Warped)?;
        let first = ws.correlate()?;
        // The 180° twin: warp(live, −M)(x) = warp(live, M)(2c − x), and
        // windowing commutes with that reflection, so its spectrum is
        // e^{−2πi k·p/n} · conj(G(k)) with p = (ww − 1, wh − 1): no second
        // warp, no second forward FFT.
        ws.reflect_live_spectrum();
        let second = ws.correlate()?;
        let m_twin = [[-m[0][0], -m[0][1]], [-m[1][0], -m[1][1]]];
        let (angle, m, peak, twin) = if second.confidence.peak.abs() > first.confidence.peak.abs() {
            (alpha + std::f64::consts::PI, m_twin, second, first)
        } else {
            (alpha, m, first, second)
        };
        // live(c + M·x) = ref(x − M⁻¹t): the de-rotated live image is
        // shifted by d = M⁻¹t, so t = M·d.
        let d = peak.shift;
        let t_work = [
            m[0][0] * d[0] + m[0][1] * d[1],
            m[1][0] * d[0] + m[1][1] * d[1],
        ];
        let similarity = Similarity {
            scale,
            rotation_rad: wrap_angle(angle),
            translation: ws.to_source(m, t_work),
        };
        Ok(SimilarityEstimate {
            similarity,
            affine: similarity.affine(),
            inverted: peak.confidence.peak < 0.0,
            confidence: peak.confidence,
            rotation_confidence: polar_peak.confidence,
            twin_confidence: twin.confidence,
        })
    }
}

/// An angle in `(−π, π]`.
fn wrap_angle(angle: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let a = angle.rem_euclid(tau);
    if a > std::f64::consts::PI { a - tau } else { a }
}

pub(crate) fn check_pair(reference: &Plane, live: &Plane) -> Result<(), GlobalError> {
    for (image, plane) in [("reference", reference), ("live", live)] {
        let (width, height) = plane.dimensions();
        if width == 0 || height == 0 {
            return Err(GlobalError::EmptyImage {
                image,
                width,
                height,
            });
        }
    }
    if reference.dimensions() != live.dimensions() {
        return Err(GlobalError::SizeMismatch {
            ref_width: reference.width(),
            ref_height: reference.height(),
            live_width: live.width(),
            live_height: live.height(),
        });
    }
    let (width, height) = reference.dimensions();
    if width < MIN_SIDE || height < MIN_SIDE {
        return Err(GlobalError::TooSmall {
            width,
            height,
            min_side: MIN_SIDE,
        });
    }
    for (image, plane) in [("reference", reference), ("live", live)] {
        // the block-wise test of entropy-image (the first bad sample's
        // position only when there is one)
        if let Err(error) = entropy_image::check_finite(plane) {
            let (x, y) = match error {
                entropy_image::EntropyError::NonFinite { x, y } => (x, y),
                _ => (0, 0),
            };
            return Err(GlobalError::NonFinite { image, x, y });
        }
    }
    Ok(())
}
