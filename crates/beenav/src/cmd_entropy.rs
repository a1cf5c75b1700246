//! `beenav entropy`: an image's IEI, CEI or identity plane, to PNG or NPY.

use crate::error::CliError;
use crate::io::{OutputFormat, load_luma, save_plane};
use clap::{Args, ValueEnum};
use entropy_image::{
    Block, CeiConfig, DEFAULT_CONTRAST_BLOCK, DEFAULT_ENTROPY_BLOCK, DEFAULT_THRESHOLD,
    EntropyModel, Identity, IeiConfig, PlaneTransform,
};
use std::path::PathBuf;

/// Which plane to compute.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Kind {
    /// Intensity entropy image: block entropy of the intensity.
    Iei,
    /// Contrast entropy image: block entropy of the contrast image.
    Cei,
    /// The luma plane itself (the baseline).
    Identity,
}

/// Probability model of the block entropy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Model {
    /// p = f / Σf over the block (the paper's equations 1–2).
    Proportional,
    /// p = frequencies of the values in --bins equal bins over the plane's range.
    Histogram,
}

/// Default number of histogram bins.
pub const DEFAULT_BINS: usize = 16;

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
    /// Entropy block side in pixels (for iei and cei).
    #[arg(long, default_value_t = DEFAULT_ENTROPY_BLOCK)]
    pub block: usize,
    /// Entropy block stride in pixels, 1..=block (1 is dense).
    #[arg(long, default_value_t = 1)]
    pub stride: usize,
    /// Contrast block side in pixels (cei only).
    #[arg(long, default_value_t = DEFAULT_CONTRAST_BLOCK)]
    pub contrast_block: usize,
    /// Contrast block stride in pixels, 1..=contrast-block (cei only).
    #[arg(long, default_value_t = 1)]
    pub contrast_stride: usize,
    /// Normalised values below this become 0; in [0, 1].
    #[arg(long, default_value_t = DEFAULT_THRESHOLD)]
    pub threshold: f32,
    /// Probability model of the block entropy.
    #[arg(long, value_enum, default_value_t = Model::Proportional)]
    pub model: Model,
    /// Number of histogram bins (histogram model only), 2..=1024.
    #[arg(long, default_value_t = DEFAULT_BINS)]
    pub bins: usize,
    /// Worker threads (1 = sequential; results are identical for any count).
    /// Default: all available cores.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
}

impl EntropyArgs {
    /// The transform these arguments describe.
    pub fn transform(&self) -> Box<dyn PlaneTransform> {
        let model = match self.model {
            Model::Proportional => EntropyModel::Proportional,
            Model::Histogram => EntropyModel::Histogram { bins: self.bins },
        };
        let entropy = Block::square_strided(self.block, self.stride);
        match self.kind {
            Kind::Identity => Box::new(Identity),
            Kind::Iei => Box::new(IeiConfig {
                block: entropy,
                model,
                threshold: self.threshold,
            }),
            Kind::Cei => Box::new(CeiConfig {
                contrast: Block::square_strided(self.contrast_block, self.contrast_stride),
                entropy,
                model,
                threshold: self.threshold,
            }),
        }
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
    let transform = args.transform();
    let par = crate::parallelism(args.threads)?;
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
