//! Image input and output: any image the image crate reads becomes a luma
//! plane; planes are written as 8-bit PNG or exact f32 NPY, atomically.

use crate::error::CliError;
use entropy_image::Plane;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Load any image the image crate reads as a luma plane: colour converts to
/// luma; 8-bit samples map to [0, 1] by `v/255`, 16-bit by `v/65535`, float
/// samples are taken as they are.
///
/// # Errors
/// [`CliError::Open`] for a missing or unreadable file, [`CliError::Decode`]
/// for a file that is not a (complete) image.
pub fn load_luma(path: &Path) -> Result<Plane, CliError> {
    let reader = image::ImageReader::open(path)
        .map_err(|source| CliError::Open {
            path: path.to_path_buf(),
            source,
        })?
        .with_guessed_format()
        .map_err(|source| CliError::Open {
            path: path.to_path_buf(),
            source,
        })?;
    let image = reader.decode().map_err(|source| CliError::Decode {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(image.to_luma32f())
}

/// Output formats, chosen by the extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputFormat {
    /// 8-bit grey PNG of the values scaled from [0, 1] (clamped).
    Png,
    /// NumPy `.npy` of the exact f32 values, shape `(rows, columns)`.
    Npy,
}

impl OutputFormat {
    /// The format for `path`, by its (case-insensitive) extension.
    ///
    /// # Errors
    /// [`CliError::UnknownExtension`].
    pub fn from_path(path: &Path) -> Result<Self, CliError> {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match extension.as_deref() {
            Some("png") => Ok(Self::Png),
            Some("npy") => Ok(Self::Npy),
            _ => Err(CliError::UnknownExtension {
                path: path.to_path_buf(),
                expected: ".png or .npy",
            }),
        }
    }
}

/// Write `plane` to `path` in the format its extension names, atomically
/// (see [`write_atomically`]).
///
/// # Errors
/// [`CliError::UnknownExtension`], [`CliError::Write`], [`CliError::Encode`].
pub fn save_plane(plane: &Plane, path: &Path) -> Result<(), CliError> {
    let format = OutputFormat::from_path(path)?;
    write_atomically(path, |out| write_plane(plane, format, path, out))
}

/// Run `write` on a buffered temporary file in the same directory as `path`
/// and rename it over `path` only when `write` succeeded and the data are
/// synced, so a failure leaves no partial output (and no temporary file).
///
/// # Errors
/// [`CliError::Write`] for file-system failures, or whatever `write` returns.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> Result<(), CliError>,
) -> Result<(), CliError> {
    let temporary = temporary_path(path);
    let write_error = |source| CliError::Write {
        path: path.to_path_buf(),
        source,
    };
    let result = (|| {
        let file = File::create(&temporary).map_err(write_error)?;
        let mut out = BufWriter::new(file);
        write(&mut out)?;
        let file = out.into_inner().map_err(|e| write_error(e.into_error()))?;
        file.sync_all().map_err(write_error)?;
        drop(file);
        std::fs::rename(&temporary, path).map_err(write_error)
    })();
    if result.is_err() {
        // Best effort: the temporary file may not even exist.
        let _ = std::fs::remove_file(&temporary);
    }
    result
}

/// `dir/.name.PID.tmp` next to `path`.
fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let temporary = format!(".{name}.{}.tmp", std::process::id());
    match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent.join(temporary),
        _ => PathBuf::from(temporary),
    }
}

fn write_plane(
    plane: &Plane,
    format: OutputFormat,
    path: &Path,
    out: &mut BufWriter<File>,
) -> Result<(), CliError> {
    let write_error = |source| CliError::Write {
        path: path.to_path_buf(),
        source,
    };
    match format {
        OutputFormat::Png => {
            let grey = image::GrayImage::from_fn(plane.width(), plane.height(), |x, y| {
                let v = plane.get_pixel(x, y).0[0];
                // NaN never reaches here; clamp maps it to 0 anyway.
                image::Luma([(v.clamp(0.0, 1.0) * 255.0).round() as u8])
            });
            grey.write_to(out, image::ImageFormat::Png)
                .map_err(|source| CliError::Encode {
                    path: path.to_path_buf(),
                    source,
                })?;
        }
        OutputFormat::Npy => {
            use npyz::WriterBuilder;
            let shape = [u64::from(plane.height()), u64::from(plane.width())];
            let mut writer = npyz::WriteOptions::new()
                .default_dtype()
                .shape(&shape)
                .writer(out)
                .begin_nd()
                .map_err(write_error)?;
            writer
                .extend(plane.as_raw().iter().copied())
                .map_err(write_error)?;
            writer.finish().map_err(write_error)?;
        }
    }
    Ok(())
}

/// Load a reference and a live image for a pairwise command: both must
/// decode, have the same size, and neither may be constant.
///
/// # Errors
/// As [`load_luma`]; [`CliError::SizeMismatch`] naming both files and sizes;
/// [`CliError::ConstantImage`] naming the constant file.
pub fn load_pair(reference: &Path, live: &Path) -> Result<(Plane, Plane), CliError> {
    let r = load_luma(reference)?;
    let l = load_luma(live)?;
    if r.dimensions() != l.dimensions() {
        return Err(CliError::SizeMismatch {
            reference: reference.to_path_buf(),
            reference_w: r.width(),
            reference_h: r.height(),
            live: live.to_path_buf(),
            live_w: l.width(),
            live_h: l.height(),
        });
    }
    for (plane, path) in [(&r, reference), (&l, live)] {
        if let Some(value) = constant_value(plane) {
            return Err(CliError::ConstantImage {
                path: path.to_path_buf(),
                value,
            });
        }
    }
    Ok((r, l))
}

/// The one value of a non-empty plane whose samples are all equal, else
/// `None`. Non-finite samples are left to the transforms, which report them
/// with their position.
fn constant_value(plane: &Plane) -> Option<f32> {
    let samples = plane.as_raw();
    let first = *samples.first()?;
    (first.is_finite() && samples.iter().all(|&v| v == first)).then_some(first)
}
