//! Image input and output: any image the image crate reads becomes a luma
//! plane; planes are written as 8-bit PNG or exact f32 NPY, atomically.

use crate::error::CliError;
use entropy_image::Plane;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// How much a decoder may allocate: the image crate's default budget for
/// files named on the command line, a small one for the fuzzer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DecodeLimits {
    /// Largest width or height accepted, pixels.
    pub max_side: u32,
    /// Largest allocation of the decoder, bytes.
    pub max_alloc_bytes: u64,
}

/// Command-line inputs: any side, 512 MiB of decoder memory (the image
/// crate's default).
pub const FILE_LIMITS: DecodeLimits = DecodeLimits {
    max_side: u32::MAX,
    max_alloc_bytes: 512 << 20,
};

/// The fuzzer's inputs: at most 1024 pixels a side, 16 MiB.
pub const FUZZ_LIMITS: DecodeLimits = DecodeLimits {
    max_side: 1024,
    max_alloc_bytes: 16 << 20,
};

/// The first bytes of every `.npy` file.
const NPY_MAGIC: &[u8] = b"\x93NUMPY";

/// Load an image or a `.npy` array as a luma plane (see [`decode_luma`]).
///
/// # Errors
/// [`CliError::Open`] for a missing or unreadable file,
/// [`CliError::NotAFile`] for a directory, [`CliError::EmptyFile`] for a
/// file of zero bytes, and the errors of [`decode_luma`].
pub fn load_luma(path: &Path) -> Result<Plane, CliError> {
    let open_error = |source| CliError::Open {
        path: path.to_path_buf(),
        source,
    };
    if std::fs::metadata(path).map_err(open_error)?.is_dir() {
        return Err(CliError::NotAFile {
            path: path.to_path_buf(),
        });
    }
    let bytes = std::fs::read(path).map_err(open_error)?;
    decode_luma(&bytes, path, FILE_LIMITS)
}

/// Decode `bytes` as a luma plane, `path` naming them in errors. A NumPy
/// `.npy` array (recognised by its magic bytes) must be 2-D (rows ×
/// columns) of float32 or float64, every value finite; its values are taken
/// as they are. Anything else goes to the image crate (format guessed from
/// the content): colour converts to luma; 8-bit samples map to [0, 1] by
/// `v/255`, 16-bit by `v/65535`, float samples are taken as they are.
///
/// # Errors
/// [`CliError::EmptyFile`], [`CliError::Decode`] for bytes that are not a
/// (complete) image, [`CliError::Npy`] for a malformed or unsupported array,
/// [`CliError::NonFiniteInput`] for a NaN or infinite array value.
pub fn decode_luma(bytes: &[u8], path: &Path, limits: DecodeLimits) -> Result<Plane, CliError> {
    if bytes.is_empty() {
        return Err(CliError::EmptyFile {
            path: path.to_path_buf(),
        });
    }
    if bytes.starts_with(NPY_MAGIC) {
        return decode_npy(bytes, path, limits);
    }
    let decode_error = |source| CliError::Decode {
        path: path.to_path_buf(),
        source,
    };
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|source| decode_error(image::ImageError::IoError(source)))?;
    let mut image_limits = image::Limits::default();
    image_limits.max_image_width = Some(limits.max_side);
    image_limits.max_image_height = Some(limits.max_side);
    image_limits.max_alloc = Some(limits.max_alloc_bytes);
    reader.limits(image_limits);
    let jpeg = reader.format() == Some(image::ImageFormat::Jpeg);
    let image = reader.decode().map_err(decode_error)?;
    // The JPEG decoder fills a truncated scan with grey instead of failing.
    if jpeg && !has_jpeg_end(bytes) {
        return Err(decode_error(image::ImageError::Decoding(
            image::error::DecodingError::new(
                image::ImageFormat::Jpeg.into(),
                "truncated: no end-of-image marker (FF D9) after the scan",
            ),
        )));
    }
    Ok(image.to_luma32f())
}

/// Whether a JPEG's bytes hold an end-of-image marker after the first
/// start-of-scan marker (inside entropy-coded data `FF` is always followed
/// by `00` or a restart marker, so `FF D9` there is the real end).
fn has_jpeg_end(bytes: &[u8]) -> bool {
    let find = |from: usize, marker: [u8; 2]| {
        bytes
            .get(from..)
            .and_then(|tail| tail.windows(2).position(|w| w == marker))
            .map(|p| from + p)
    };
    find(0, [0xFF, 0xDA]).is_some_and(|scan| find(scan + 2, [0xFF, 0xD9]).is_some())
}

/// A 2-D float `.npy` array as a plane (C or Fortran order).
fn decode_npy(bytes: &[u8], path: &Path, limits: DecodeLimits) -> Result<Plane, CliError> {
    let npy_error = |why: String| CliError::Npy {
        path: path.to_path_buf(),
        why,
    };
    let npy = npyz::NpyFile::new(bytes).map_err(|e| npy_error(format!("bad header: {e}")))?;
    let (rows, columns) = match *npy.shape() {
        [rows, columns] => (rows, columns),
        ref shape => {
            return Err(npy_error(format!(
                "shape {shape:?} is not 2-D (rows, columns)"
            )));
        }
    };
    let side_ok = |n: u64| n >= 1 && n <= u64::from(limits.max_side);
    if !(side_ok(rows) && side_ok(columns)) {
        return Err(npy_error(format!(
            "shape ({rows}, {columns}) must have sides in 1..={}",
            limits.max_side
        )));
    }
    let n = usize::try_from(rows * columns).map_err(|_| npy_error("too large".into()))?;
    let item_bytes = npy.dtype().num_bytes().unwrap_or(0) as u64;
    if rows * columns * item_bytes > limits.max_alloc_bytes {
        return Err(npy_error(format!(
            "shape ({rows}, {columns}) needs more than {} bytes",
            limits.max_alloc_bytes
        )));
    }
    let fortran = npy.order() == npyz::Order::Fortran;
    let dtype = npy.dtype().descr();
    // Read at most n values: memory grows only with the data actually there.
    let values: Vec<f64> = match npy.try_data::<f32>() {
        Ok(reader) => reader
            .take(n)
            .map(|v| v.map(f64::from))
            .collect::<std::io::Result<_>>(),
        Err(npy) => match npy.try_data::<f64>() {
            Ok(reader) => reader.take(n).collect::<std::io::Result<_>>(),
            Err(_) => {
                return Err(npy_error(format!(
                    "dtype {dtype} is not supported: use float32 or float64"
                )));
            }
        },
    }
    .map_err(|e| npy_error(format!("bad data: {e}")))?;
    if values.len() != n {
        return Err(npy_error(format!(
            "holds {} values, the shape ({rows}, {columns}) needs {n}",
            values.len()
        )));
    }
    let (width, height) = (columns as u32, rows as u32);
    let (w, h) = (columns as usize, rows as usize);
    let mut data = vec![0.0_f32; n];
    for (index, &value) in values.iter().enumerate() {
        // C order: index = row·w + column; Fortran: column·h + row.
        let (x, y) = if fortran {
            (index / h, index % h)
        } else {
            (index % w, index / w)
        };
        let sample = value as f32;
        if !sample.is_finite() {
            return Err(CliError::NonFiniteInput {
                path: path.to_path_buf(),
                x: x as u32,
                y: y as u32,
                value,
            });
        }
        data[y * w + x] = sample;
    }
    Plane::from_raw(width, height, data)
        .ok_or_else(|| npy_error(format!("cannot hold {width}x{height} values")))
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("beenav-io-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_failing_writer_leaves_the_old_file_and_no_temporary() {
        let dir = temp_dir("failing");
        let path = dir.join("table.csv");
        std::fs::write(&path, "old complete table\n").unwrap();
        let result = write_atomically(&path, |out| {
            // half a table, then the computation fails
            writeln!(out, "x,y").unwrap();
            out.write_all(&[b'1'; 100_000]).unwrap();
            Err(CliError::Incompatible { what: "stopped" })
        });
        assert!(matches!(result, Err(CliError::Incompatible { .. })));
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "old complete table\n"
        );
        assert_eq!(names(&dir), ["table.csv"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_directory_that_disappears_mid_write_gives_a_write_error() {
        let dir = temp_dir("vanishing");
        let out_dir = dir.join("out");
        std::fs::create_dir(&out_dir).unwrap();
        let path = out_dir.join("plane.npy");
        let result = write_atomically(&path, |out| {
            out.write_all(&[7; 1000]).unwrap();
            std::fs::remove_dir_all(&out_dir).unwrap();
            Ok(())
        });
        match result {
            Err(CliError::Write { path: p, .. }) => assert_eq!(p, path),
            other => panic!("expected a write error, got {other:?}"),
        }
        assert!(!path.exists());
        assert!(names(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_successful_write_replaces_the_file_whole() {
        let dir = temp_dir("success");
        let path = dir.join("plane.png");
        std::fs::write(&path, "old").unwrap();
        let plane = Plane::from_fn(5, 3, |x, y| image::Luma([(x + y) as f32 / 6.0]));
        save_plane(&plane, &path).unwrap();
        assert_eq!(image::open(&path).unwrap().width(), 5);
        assert_eq!(names(&dir), ["plane.png"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn npy_in_fortran_order_is_transposed_back() {
        use npyz::WriterBuilder;
        let mut bytes = Vec::new();
        // a 2 × 3 array [[1, 2, 3], [4, 5, 6]] stored column by column
        let mut writer = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&[2, 3])
            .order(npyz::Order::Fortran)
            .writer(&mut bytes)
            .begin_nd()
            .unwrap();
        writer.extend([1.0_f32, 4.0, 2.0, 5.0, 3.0, 6.0]).unwrap();
        writer.finish().unwrap();
        let plane = decode_luma(&bytes, Path::new("f.npy"), FILE_LIMITS).unwrap();
        assert_eq!(plane.dimensions(), (3, 2));
        assert_eq!(plane.as_raw(), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }
}
