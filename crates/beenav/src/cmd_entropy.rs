//! `beenav entropy`: an image's IEI, CEI or identity plane, to PNG or NPY.

use crate::error::CliError;
use crate::flags::{self, EntropyFlags, Kind, Model, ThreadFlags};
use crate::io::{OutputFormat, load_luma, save_plane};
use clap::Args;
use motion_model::AlignerSpec;
use std::path::PathBuf;

/// Arguments of `beenav entropy`.
#[derive(Debug, Args)]
pub struct EntropyArgs {
    /// Input image (any format the image crate reads: PNG, JPEG, TIFF, BMP,
    /// PNM); colour converts to luma, 8-bit samples map to [0, 1] by v/255,
    /// 16-bit by v/65535, float samples are taken as they are.
    pub input: PathBuf,
    /// Output file: .png (8-bit, values scaled from [0, 1]) or .npy (exact f32,
    /// shape rows × columns).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Which plane to compute.
    #[arg(long, value_enum)]
    pub kind: Kind,
    /// Entropy-image parameters.
    #[command(flatten, next_help_heading = "Entropy image")]
    pub entropy: EntropyFlags,
    /// The old spelling of --entropy-model (hidden; `align --model` is the
    /// motion model's old spelling).
    #[arg(long, value_enum, conflicts_with = "entropy_model", hide = true)]
    pub model: Option<Model>,
    /// Threads.
    #[command(flatten, next_help_heading = "Execution")]
    pub threads: ThreadFlags,
}

impl EntropyArgs {
    /// The spec of these flags (only its transform is used).
    fn spec(&self) -> AlignerSpec {
        let mut spec = AlignerSpec {
            transform: self.kind.into(),
            ..AlignerSpec::default()
        };
        self.entropy.apply(&mut spec);
        if let Some(model) = self.model {
            spec.entropy_model = model.into();
        }
        spec
    }
}

/// Run `beenav entropy`.
///
/// # Errors
/// Unreadable input, unsupported output extension, invalid parameters for
/// this image, write failures.
pub fn run(args: &EntropyArgs) -> Result<(), CliError> {
    // Fail on the output name before doing any work.
    OutputFormat::from_path(&args.output)?;
    let transform = args.spec().transform().map_err(flags::spec_error)?;
    let par = crate::parallelism(args.threads.threads)?;
    let plane = load_luma(&args.input)?;
    let mapped = transform
        .apply(&plane, par)
        .map_err(|source| CliError::Entropy {
            kind: transform.name(),
            path: args.input.clone(),
            source,
        })?;
    save_plane(&mapped.plane, &args.output)
}
