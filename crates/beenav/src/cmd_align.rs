//! `beenav align`: the global affine motion from a reference to a live image
//! and the live camera's pose offset, as text or one JSON object.

use crate::error::CliError;
use crate::flags::{
    self, DirectFlags, EccFlags, EntropyFlags, FitFlags, Kind, LkFlags, RetransformFlags,
    ThreadFlags, check_real,
};
use crate::io::load_pair;
use clap::{Args, ValueEnum};
use motion_model::{
    AlignerSpec, EccModel, EstimatorKind, GroundSampling, ModelKind, MotionError, MotionEstimate,
    PoseCovariance, PoseOffset, Status, pose_offset, pose_offset_with_covariance,
};
use std::path::PathBuf;

/// How the motion is estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Estimator {
    /// Lucas–Kanade flow on a grid, then a least-squares fit with the
    /// automatic outlier threshold (the paper's pipeline).
    FlowFit,
    /// The six parameters straight from Hx·u + Hy·v + Ht = 0 over all
    /// pixels, Gauss–Newton coarse to fine (the most accurate measured).
    Direct,
    /// Direct, then warp the live image with the estimate, re-transform it
    /// and estimate the residual, a few rounds.
    Retransform,
    /// Global similarity (FFT phase correlation, Fourier–Mellin: any yaw,
    /// zoom 0.5–2×, shifts to half the side; see --global), then the
    /// enhanced correlation coefficient (normalised correlation with gain and
    /// bias, sign-invariant), coarse to fine, and matched corners as the
    /// start when no Fourier start gives an ok estimate (see
    /// --feature-start): the default, measured best on real imagery across
    /// sensors and under contrast inversion.
    Ecc,
}

impl Estimator {
    fn name(self) -> &'static str {
        match self {
            Self::FlowFit => "flow-fit",
            Self::Direct => "direct",
            Self::Retransform => "retransform",
            Self::Ecc => "ecc",
        }
    }
}

/// Which motion model is fitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    /// Six-parameter affine (paper eq. 8).
    Affine,
    /// Four-parameter similarity: scale, rotation, translation (flow-fit only).
    Similarity,
}

impl From<ModelArg> for ModelKind {
    fn from(model: ModelArg) -> Self {
        match model {
            ModelArg::Affine => ModelKind::Affine,
            ModelArg::Similarity => ModelKind::Similarity,
        }
    }
}

impl ModelArg {
    fn name(self) -> &'static str {
        match self {
            Self::Affine => "affine",
            Self::Similarity => "similarity",
        }
    }
}

/// The altitude at which `--gsd-at-ref` holds (the camera law of
/// `GroundSampling::paper`).
const LAW_ALTITUDE_M: f64 = 2000.0;

/// Arguments of `beenav align`.
#[derive(Debug, Args)]
pub struct AlignArgs {
    /// Reference image (same formats and sample mapping as `entropy`).
    pub reference: PathBuf,
    /// Live image, the same size as the reference.
    pub live: PathBuf,
    /// Plane the motion is estimated on.
    #[arg(long, value_enum, default_value_t = Kind::Gradient)]
    pub transform: Kind,
    /// Motion estimator.
    #[arg(long, value_enum, default_value_t = Estimator::Ecc)]
    pub estimator: Estimator,
    /// Motion model fitted (the hidden alias `model` is its old spelling;
    /// with --estimator ecc, similarity sets --ecc-model similarity).
    #[arg(long, value_enum, alias = "model", default_value_t = ModelArg::Affine)]
    pub motion_model: ModelArg,
    /// Print one JSON object: {"a": [a1..a6], "scale", "rotation_deg",
    /// "translation_px": [tx, ty], "n_points", "n_inliers", "rms", "transform",
    /// "estimator", "model", "pose": {"dx_m", "dy_m", "z_live_m", "yaw_deg",
    /// "ref_altitude_m", "gsd_at_ref_m"}, "status": "ok" | "unreliable",
    /// "reason": null | text, "confidence": |zncc| in [0, 1], "covariance":
    /// 6×6 of a1..a6, "pose_covariance": 4×4 of (dx_m, dy_m, z_live_m,
    /// yaw_rad) or null}. When the status is unreliable the output is
    /// printed all the same, one line `beenav: unreliable estimate: <reason>`
    /// goes to stderr and the exit code is 3.
    #[arg(long)]
    pub json: bool,
    /// Altitude of the reference camera, metres (for the pose offset).
    #[arg(long, default_value_t = 2000.0)]
    pub ref_altitude: f64,
    /// Ground sampling of the camera at 2000 m altitude, metres per pixel:
    /// gsd(z) = M·z / 2000 m (GroundSampling::paper).
    #[arg(long, default_value_t = 2.8)]
    pub gsd_at_ref: f64,
    /// Entropy-image parameters.
    #[command(flatten, next_help_heading = "Entropy image")]
    pub entropy: EntropyFlags,
    /// Lucas–Kanade parameters.
    #[command(flatten, next_help_heading = "Lucas–Kanade flow (flow-fit)")]
    pub lk: LkFlags,
    /// Fit parameters.
    #[command(flatten, next_help_heading = "Flow fit (flow-fit)")]
    pub fit: FitFlags,
    /// Direct-estimator parameters.
    #[command(flatten, next_help_heading = "Direct estimator (direct, retransform)")]
    pub direct: DirectFlags,
    /// Re-transform parameters.
    #[command(flatten, next_help_heading = "Re-transforming (retransform)")]
    pub retransform: RetransformFlags,
    /// ECC and global-stage parameters.
    #[command(
        flatten,
        next_help_heading = "ECC estimator (ecc), global stage, gradient plane"
    )]
    pub ecc: EccFlags,
    /// Threads.
    #[command(flatten, next_help_heading = "Execution")]
    pub threads: ThreadFlags,
}

impl AlignArgs {
    /// The spec these arguments describe.
    fn spec(&self) -> AlignerSpec {
        let mut spec = AlignerSpec {
            transform: self.transform.into(),
            estimator: match self.estimator {
                Estimator::FlowFit => self.lk.estimator(),
                Estimator::Direct => EstimatorKind::Direct,
                Estimator::Retransform => EstimatorKind::Retransform,
                Estimator::Ecc => EstimatorKind::Ecc,
            },
            motion_model: self.motion_model.into(),
            ..AlignerSpec::default()
        };
        self.entropy.apply(&mut spec);
        self.lk.apply(&mut spec);
        self.fit.apply(&mut spec);
        self.direct.apply(&mut spec);
        self.retransform.apply(&mut spec);
        self.ecc.apply(&mut spec);
        if self.estimator == Estimator::Ecc && spec.motion_model == ModelKind::Similarity {
            spec.ecc.model = EccModel::Similarity;
            spec.motion_model = ModelKind::Affine;
        }
        spec
    }

    /// Check the spec and the pose flags before any file is read.
    fn validate(&self, spec: &AlignerSpec) -> Result<(), CliError> {
        match spec.validate() {
            Err(MotionError::InvalidSpec { field, .. }) if field == "motion_model" => {
                return Err(CliError::Incompatible {
                    what: "--motion-model similarity needs --estimator flow-fit: the direct and retransform estimators fit the affine model only",
                });
            }
            result => result.map_err(flags::spec_error)?,
        }
        check_real(
            "--ref-altitude",
            self.ref_altitude,
            0.0,
            true,
            "must be a finite altitude > 0 m",
        )?;
        check_real(
            "--gsd-at-ref",
            self.gsd_at_ref,
            0.0,
            true,
            "must be finite and > 0 m per pixel",
        )
    }

    fn sampling(&self) -> GroundSampling {
        GroundSampling {
            metres_per_px_at: self.gsd_at_ref,
            reference_altitude_m: LAW_ALTITUDE_M,
        }
    }
}

/// Run `beenav align`.
///
/// # Errors
/// Incompatible options or invalid flow parameters (before any work),
/// unreadable, mismatched or constant inputs, transform, estimation and pose
/// failures, a non-finite result.
pub fn run(args: &AlignArgs) -> Result<(), CliError> {
    let spec = args.spec();
    args.validate(&spec)?;
    let aligner = spec.build().map_err(flags::spec_error)?;
    let transform = spec.transform().map_err(flags::spec_error)?.name();
    let par = crate::parallelism(args.threads.threads)?;
    let (reference, live) = load_pair(&args.reference, &args.live)?;
    let estimate = aligner
        .align(&reference, &live, par)
        .map_err(|source| attribute(args, transform, source))?;
    let pose =
        pose_offset(&estimate.affine, args.ref_altitude, &args.sampling()).map_err(|source| {
            CliError::Pose {
                reference: args.reference.clone(),
                live: args.live.clone(),
                source: Box::new(source),
            }
        })?;
    // the pose covariance needs a finite parameter covariance
    let pose_covariance = pose_offset_with_covariance(
        &estimate.affine,
        &estimate.covariance,
        args.ref_altitude,
        &args.sampling(),
    )
    .ok()
    .map(|(_, c)| c);
    let report = Report::new(&estimate, &pose, pose_covariance, transform);
    report.check_finite(args)?;
    if args.json {
        println!("{}", report.json(args));
    } else {
        print!("{}", report.text(args));
    }
    match estimate.status {
        Status::Ok => Ok(()),
        Status::Unreliable(reason) => Err(CliError::Unreliable {
            reason: reason.to_string(),
        }),
        // a later status: unreliable with its debug text
        other => Err(CliError::Unreliable {
            reason: format!("{other:?}"),
        }),
    }
}

/// An alignment error wrapped with the files; a transform failure names the
/// image the aligner says caused it.
fn attribute(args: &AlignArgs, transform: &'static str, source: MotionError) -> CliError {
    match source {
        MotionError::Transform { which, source } => CliError::Entropy {
            kind: transform,
            path: if which == "live" {
                args.live.clone()
            } else {
                args.reference.clone()
            },
            source,
        },
        source => CliError::Align {
            reference: args.reference.clone(),
            live: args.live.clone(),
            source: Box::new(source),
        },
    }
}

/// Everything printed.
struct Report {
    transform: &'static str,
    a: [f64; 6],
    scale: f64,
    rotation_deg: f64,
    translation: [f64; 2],
    n_points: usize,
    n_inliers: usize,
    rms: f64,
    pose: PoseOffset,
    status: Option<String>,
    confidence: f64,
    covariance: [[f64; 6]; 6],
    pose_covariance: Option<PoseCovariance>,
}

impl Report {
    fn new(
        estimate: &MotionEstimate,
        pose: &PoseOffset,
        pose_covariance: Option<PoseCovariance>,
        transform: &'static str,
    ) -> Self {
        let affine = &estimate.affine;
        let (tx, ty) = affine.translation();
        Self {
            transform,
            a: affine.a,
            scale: affine.similarity_scale(),
            rotation_deg: affine.rotation_rad().to_degrees(),
            translation: [tx, ty],
            n_points: estimate.n_points,
            n_inliers: estimate.n_inliers,
            rms: estimate.rms,
            pose: *pose,
            status: match estimate.status {
                Status::Ok => None,
                Status::Unreliable(reason) => Some(reason.to_string()),
                other => Some(format!("{other:?}")),
            },
            confidence: estimate.confidence,
            covariance: estimate.covariance,
            pose_covariance,
        }
    }

    /// Every printed number must be finite.
    fn check_finite(&self, args: &AlignArgs) -> Result<(), CliError> {
        const NAMES: [&str; 6] = ["a1", "a2", "a3", "a4", "a5", "a6"];
        let named = NAMES.iter().copied().zip(self.a).chain([
            ("scale", self.scale),
            ("rotation_deg", self.rotation_deg),
            ("rms", self.rms),
            ("pose dx_m", self.pose.dx_m),
            ("pose dy_m", self.pose.dy_m),
            ("pose z_live_m", self.pose.z_live_m),
            ("pose yaw", self.pose.yaw_rad),
        ]);
        for (what, value) in named {
            if !value.is_finite() {
                return Err(CliError::NonFinite {
                    what,
                    value,
                    reference: args.reference.clone(),
                    live: args.live.clone(),
                });
            }
        }
        Ok(())
    }

    fn json(&self, args: &AlignArgs) -> serde_json::Value {
        serde_json::json!({
            "a": self.a,
            "scale": self.scale,
            "rotation_deg": self.rotation_deg,
            "translation_px": self.translation,
            "n_points": self.n_points,
            "n_inliers": self.n_inliers,
            "rms": self.rms,
            "transform": self.transform,
            "estimator": args.estimator.name(),
            "model": args.motion_model.name(),
            "pose": {
                "dx_m": self.pose.dx_m,
                "dy_m": self.pose.dy_m,
                "z_live_m": self.pose.z_live_m,
                "yaw_deg": self.pose.yaw_rad.to_degrees(),
                "ref_altitude_m": args.ref_altitude,
                "gsd_at_ref_m": args.gsd_at_ref,
            },
            "status": if self.status.is_some() { "unreliable" } else { "ok" },
            "reason": self.status,
            "confidence": self.confidence,
            "covariance": self.covariance,
            "pose_covariance": self.pose_covariance,
        })
    }

    fn text(&self, args: &AlignArgs) -> String {
        let a = &self.a;
        let rms_unit = match args.estimator {
            Estimator::FlowFit => "px (flow residual)",
            _ => "px (intensity residual / RMS gradient)",
        };
        format!(
            "{transform} / {estimator} / {model}: {reference} -> {live}\n\
             affine (reference -> live; x, y from the image centre, source pixels):\n\
             \x20 u = {a1:+.6}·x {a2:+.6}·y {a3:+.4}\n\
             \x20 v = {a4:+.6}·x {a5:+.6}·y {a6:+.4}\n\
             scale {scale:.6}, rotation {rotation:.4}°, translation ({tx:.4}, {ty:.4}) px\n\
             points {n_points}, inliers {n_inliers}, rms {rms:.4} {rms_unit}\n\
             pose offset of the live camera (reference at {z_ref} m, {gsd} m/px at {law} m):\n\
             \x20 dx {dx:.3} m, dy {dy:.3} m, altitude {z:.2} m, yaw {yaw:.4}°\n\
             status {status}, confidence {confidence:.3}\n",
            transform = self.transform,
            estimator = args.estimator.name(),
            model = args.motion_model.name(),
            reference = args.reference.display(),
            live = args.live.display(),
            a1 = a[0],
            a2 = a[1],
            a3 = a[2],
            a4 = a[3],
            a5 = a[4],
            a6 = a[5],
            scale = self.scale,
            rotation = self.rotation_deg,
            tx = self.translation[0],
            ty = self.translation[1],
            n_points = self.n_points,
            n_inliers = self.n_inliers,
            rms = self.rms,
            z_ref = args.ref_altitude,
            gsd = args.gsd_at_ref,
            law = LAW_ALTITUDE_M,
            dx = self.pose.dx_m,
            dy = self.pose.dy_m,
            z = self.pose.z_live_m,
            yaw = self.pose.yaw_rad.to_degrees(),
            status = self
                .status
                .as_deref()
                .map_or("ok".to_owned(), |r| format!("unreliable ({r})")),
            confidence = self.confidence,
        )
    }
}
