//! `beenav flow`: the Lucas–Kanade flow field from a reference to a live
//! image, as CSV or as a PNG of arrows over the dimmed reference.

use crate::error::CliError;
use crate::flags::{self, EntropyFlags, Kind, LkFlags, ThreadFlags};
use crate::io::{load_pair, write_atomically};
use clap::Args;
use entropy_flow::{FlowEstimator, FlowField, FlowPoint, InvalidReason, PointStatus};
use entropy_image::{Par, Plane, PlaneTransform};
use motion_model::AlignerSpec;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Arguments of `beenav flow`.
#[derive(Debug, Args)]
pub struct FlowArgs {
    /// Reference image (same formats and sample mapping as `entropy`).
    pub reference: PathBuf,
    /// Live image, the same size as the reference.
    pub live: PathBuf,
    /// Output file. `.csv`: one row per flow point, `x,y,u,v,valid,reason`
    /// (source pixels; the feature at (x, y) of the reference is at
    /// (x + u, y + v) in the live image; valid is 1 or 0, u = v = 0 and reason
    /// says why when 0). `.png`: the reference dimmed to half brightness, a
    /// yellow arrow per valid point and a red dot per invalid point; arrows
    /// are scaled so that the 95th percentile of the flow lengths spans 0.9
    /// grid cells (the factor is printed).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Plane the flow is computed on.
    #[arg(long, value_enum, default_value_t = Kind::Cei)]
    pub transform: Kind,
    /// Entropy-image parameters.
    #[command(flatten, next_help_heading = "Entropy image")]
    pub entropy: EntropyFlags,
    /// Lucas–Kanade parameters.
    #[command(flatten, next_help_heading = "Lucas–Kanade flow")]
    pub lk: LkFlags,
    /// Threads.
    #[command(flatten, next_help_heading = "Execution")]
    pub threads: ThreadFlags,
}

impl FlowArgs {
    /// The spec of these flags (its transform and flow estimator are used).
    fn spec(&self) -> AlignerSpec {
        let mut spec = AlignerSpec {
            transform: self.transform.into(),
            estimator: self.lk.estimator(),
            ..AlignerSpec::default()
        };
        self.entropy.apply(&mut spec);
        self.lk.apply(&mut spec);
        spec
    }
}

/// Output formats of `beenav flow`, chosen by the extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum FlowFormat {
    Csv,
    Png,
}

impl FlowFormat {
    fn from_path(path: &Path) -> Result<Self, CliError> {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match extension.as_deref() {
            Some("csv") => Ok(Self::Csv),
            Some("png") => Ok(Self::Png),
            _ => Err(CliError::UnknownExtension {
                path: path.to_path_buf(),
                expected: ".csv or .png",
            }),
        }
    }
}

/// Apply `transform` to `image`, naming `path` on failure.
pub(crate) fn transform_image(
    transform: &dyn PlaneTransform,
    image: &Plane,
    path: &Path,
    par: Par,
) -> Result<entropy_image::Mapped, CliError> {
    transform
        .apply(image, par)
        .map_err(|source| CliError::Entropy {
            kind: transform.name(),
            path: path.to_path_buf(),
            source,
        })
}

/// Run `beenav flow`.
///
/// # Errors
/// Unsupported output extension or invalid flow parameters (before any work),
/// unreadable, mismatched or constant inputs, transform and flow failures,
/// write failures.
pub fn run(args: &FlowArgs) -> Result<(), CliError> {
    let format = FlowFormat::from_path(&args.output)?;
    let spec = args.spec();
    let transform = spec.transform().map_err(flags::spec_error)?;
    let lk = spec.flow().map_err(flags::spec_error)?;
    let par = crate::parallelism(args.threads.threads)?;
    let (reference, live) = load_pair(&args.reference, &args.live)?;
    let r = transform_image(transform.as_ref(), &reference, &args.reference, par)?;
    let l = transform_image(transform.as_ref(), &live, &args.live, par)?;
    let field = lk.estimate(&r, &l, par).map_err(|source| CliError::Flow {
        reference: args.reference.clone(),
        live: args.live.clone(),
        source: Box::new(source),
    })?;
    for p in &field.points {
        for (what, value) in [("x", p.x), ("y", p.y), ("u", p.u), ("v", p.v)] {
            if !value.is_finite() {
                return Err(CliError::NonFinite {
                    what,
                    value: f64::from(value),
                    reference: args.reference.clone(),
                    live: args.live.clone(),
                });
            }
        }
    }
    let summary = format!(
        "{} flow points, {} valid",
        field.points.len(),
        field.n_valid()
    );
    match format {
        FlowFormat::Csv => {
            write_atomically(&args.output, |out| write_csv(&field, &args.output, out))?;
            println!("{summary}; wrote {}", args.output.display());
        }
        FlowFormat::Png => {
            let spacing = lk.config().grid_spacing as f64 * r.map.step[0];
            let factor = arrow_factor(&field, spacing);
            let picture = draw_arrows(&reference, &field, factor);
            write_atomically(&args.output, |out| {
                picture
                    .write_to(out, image::ImageFormat::Png)
                    .map_err(|source| CliError::Encode {
                        path: args.output.clone(),
                        source,
                    })
            })?;
            println!(
                "{summary}; arrows drawn {factor:.3}x their length; wrote {}",
                args.output.display()
            );
        }
    }
    Ok(())
}

/// The CSV name of an invalid point's reason.
fn reason_name(point: &FlowPoint) -> &'static str {
    match point.status {
        PointStatus::Valid => "",
        PointStatus::Invalid(InvalidReason::SmallEigenvalue { .. }) => "small_eigenvalue",
        PointStatus::Invalid(InvalidReason::OutOfBounds) => "out_of_bounds",
        PointStatus::Invalid(InvalidReason::ZeroPlane) => "zero_plane",
        PointStatus::Invalid(InvalidReason::Diverged) => "diverged",
        PointStatus::Invalid(_) => "invalid",
    }
}

fn write_csv(field: &FlowField, path: &Path, out: &mut BufWriter<File>) -> Result<(), CliError> {
    let write_error = |source| CliError::Write {
        path: path.to_path_buf(),
        source,
    };
    writeln!(out, "x,y,u,v,valid,reason").map_err(write_error)?;
    for p in &field.points {
        writeln!(
            out,
            "{},{},{},{},{},{}",
            p.x,
            p.y,
            p.u,
            p.v,
            u8::from(p.is_valid()),
            reason_name(p)
        )
        .map_err(write_error)?;
    }
    Ok(())
}

/// Arrow length factor: the 95th percentile of the valid flow lengths is
/// drawn as `0.9 · spacing` (source pixels), so arrows are visible yet rarely
/// reach the next grid point. 1 when there is no (non-zero) flow.
fn arrow_factor(field: &FlowField, spacing: f64) -> f64 {
    let mut lengths: Vec<f64> = field
        .valid_points()
        .map(|p| f64::from(p.u).hypot(f64::from(p.v)))
        .collect();
    if lengths.is_empty() {
        return 1.0;
    }
    lengths.sort_by(f64::total_cmp);
    let p95 = lengths[(lengths.len() - 1) * 95 / 100];
    if p95 > 1e-6 { 0.9 * spacing / p95 } else { 1.0 }
}

const ARROW: image::Rgb<u8> = image::Rgb([255, 220, 0]);
const INVALID: image::Rgb<u8> = image::Rgb([230, 40, 40]);

/// The reference at half brightness with the flow drawn on it.
fn draw_arrows(reference: &Plane, field: &FlowField, factor: f64) -> image::RgbImage {
    let mut picture = image::RgbImage::from_fn(reference.width(), reference.height(), |x, y| {
        let v = reference.get_pixel(x, y).0[0];
        let g = (v.clamp(0.0, 1.0) * 127.5).round() as u8;
        image::Rgb([g, g, g])
    });
    for p in &field.points {
        let (x0, y0) = (f64::from(p.x), f64::from(p.y));
        if !p.is_valid() {
            put(&mut picture, x0, y0, INVALID);
            continue;
        }
        let (dx, dy) = (factor * f64::from(p.u), factor * f64::from(p.v));
        let (x1, y1) = (x0 + dx, y0 + dy);
        line(&mut picture, x0, y0, x1, y1, ARROW);
        let length = dx.hypot(dy);
        if length >= 1.0 {
            // two barbs at ±150° from the direction, a third of the length (≤ 4 px)
            let head = (length / 3.0).min(4.0);
            let angle = dy.atan2(dx);
            for turn in [-2.618, 2.618] {
                let (s, c) = (angle + turn).sin_cos();
                line(&mut picture, x1, y1, x1 + head * c, y1 + head * s, ARROW);
            }
        }
    }
    picture
}

/// Set the pixel nearest `(x, y)` if it is inside the picture.
fn put(picture: &mut image::RgbImage, x: f64, y: f64, colour: image::Rgb<u8>) {
    let (x, y) = (x.round(), y.round());
    if x >= 0.0 && y >= 0.0 && x < f64::from(picture.width()) && y < f64::from(picture.height()) {
        picture.put_pixel(x as u32, y as u32, colour);
    }
}

/// A straight line sampled at least every half pixel, cut to the length of
/// the picture's diagonal.
fn line(picture: &mut image::RgbImage, x0: f64, y0: f64, x1: f64, y1: f64, c: image::Rgb<u8>) {
    let diagonal = f64::from(picture.width()).hypot(f64::from(picture.height()));
    let length = (x1 - x0).hypot(y1 - y0);
    let (x1, y1) = if length > diagonal {
        let t = diagonal / length;
        (x0 + t * (x1 - x0), y0 + t * (y1 - y0))
    } else {
        (x1, y1)
    };
    let steps = ((x1 - x0).abs().max((y1 - y0).abs()) * 2.0).ceil().max(1.0) as usize;
    for k in 0..=steps {
        let t = k as f64 / steps as f64;
        put(picture, x0 + t * (x1 - x0), y0 + t * (y1 - y0), c);
    }
}
