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
            }),
        }
    }
}

/// Write `plane` to `path` in the format its extension names. The data go to
/// a temporary file in the same directory that is renamed over `path` only
/// when complete, so a failure leaves no partial output.
///
/// # Errors
/// [`CliError::UnknownExtension`], [`CliError::Write`], [`CliError::Encode`].
pub fn save_plane(plane: &Plane, path: &Path) -> Result<(), CliError> {
    let format = OutputFormat::from_path(path)?;
    let temporary = temporary_path(path);
    let result = write_to(plane, format, path, &temporary).and_then(|()| {
        std::fs::rename(&temporary, path).map_err(|source| CliError::Write {
            path: path.to_path_buf(),
            source,
        })
    });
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

fn write_to(
    plane: &Plane,
    format: OutputFormat,
    path: &Path,
    temporary: &Path,
) -> Result<(), CliError> {
    let write_error = |source| CliError::Write {
        path: path.to_path_buf(),
        source,
    };
    let file = File::create(temporary).map_err(write_error)?;
    let mut out = BufWriter::new(file);
    match format {
        OutputFormat::Png => {
            let grey = image::GrayImage::from_fn(plane.width(), plane.height(), |x, y| {
                let v = plane.get_pixel(x, y).0[0];
                // NaN never reaches here; clamp maps it to 0 anyway.
                image::Luma([(v.clamp(0.0, 1.0) * 255.0).round() as u8])
            });
            grey.write_to(&mut out, image::ImageFormat::Png)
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
                .writer(&mut out)
                .begin_nd()
                .map_err(write_error)?;
            writer
                .extend(plane.as_raw().iter().copied())
                .map_err(write_error)?;
            writer.finish().map_err(write_error)?;
        }
    }
    let file = out.into_inner().map_err(|e| write_error(e.into_error()))?;
    file.sync_all().map_err(write_error)?;
    drop(file);
    Ok(())
}
