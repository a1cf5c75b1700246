//! `beenav navigate`: fly a navigation scenario (the paper preset, or a
//! TOML scenario file) and report how far from the plan the carrier ends.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use nav_scene::Map;
use nav_sim::{
    EntropyModelKind, EstimatorKind, Ground, ImageMeasure, MapSpec, RunResult, Scenario,
    StepStatus, TransformKind, navigate,
};

use crate::error::CliError;
use crate::io::{load_luma, write_atomically};

/// The plane transform of the measurement.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TransformArg {
    /// Raw intensities.
    Identity,
    /// Intensity entropy image.
    Iei,
    /// Contrast entropy image.
    Cei,
}

/// The estimator of the measurement.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EstimatorArg {
    /// The paper's single Lucas–Kanade step, then the affine fit.
    PaperLk,
    /// Pyramidal Lucas–Kanade, then the affine fit.
    PyramidLk,
    /// The direct six-parameter estimator (default of the paper preset).
    Direct,
    /// The direct estimator inside the re-transforming loop.
    Retransform,
}

/// The entropy probability model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EntropyModelArg {
    /// p = f / Σf (paper eq. 1–2).
    Proportional,
    /// Frequencies of quantised values.
    Histogram,
}

/// Where the filter's measurement noise R comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MeasurementNoiseArg {
    /// The scenario's fixed `measurement_sigma_m` (the paper preset).
    Fixed,
    /// Each estimate's covariance, inflated and floored as measured (the real preset).
    Estimate,
}

/// `beenav navigate` options. Flags override the preset or the scenario
/// file; everything else comes from it (see `nav_sim::Scenario::paper` for
/// every constant and why).
#[derive(Debug, Args)]
pub struct NavigateArgs {
    /// Start from a named preset (known: paper; real = the paper scenario with the default real-imagery aligner without its orientation fallback: gradient plane, ECC, global stage; tile = the paper's flight with a 48 px camera of 30 m around the middle of a 101 × 101 tile of 30 m, for small GeoTIFFs). Ignored with --config.
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// Start from a TOML scenario file instead of the preset (every field
    /// required; `crates/nav-sim/scenarios/paper.toml` is the paper preset).
    #[arg(long, value_name = "SCENARIO.toml")]
    pub config: Option<PathBuf>,
    /// Fly over this image instead of the procedural map: a GeoTIFF
    /// (.tif/.tiff, any band, 8–32-bit integer or float samples; its pixel
    /// size is the ground sampling and positions are also reported in its
    /// CRS), or any image the image crate reads (as luma; needs --map-gsd).
    /// Reference images come from it.
    #[arg(long, value_name = "IMG")]
    pub map: Option<PathBuf>,
    /// Band of a TIFF --map, from 1 [default: 1].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub band: Option<u16>,
    /// Metres per pixel of the --map image (a TIFF without
    /// georeferencing, or any other image; ignored for a GeoTIFF in a
    /// projected CRS).
    #[arg(long, value_name = "M")]
    pub map_gsd: Option<f64>,
    /// The imagery the live camera sees (default: the map itself): another
    /// sensor, band or date over the same ground, in the map's CRS and
    /// overlapping it (a GeoTIFF on another grid is resampled onto the
    /// map's); needs --map.
    #[arg(long, value_name = "IMG")]
    pub world: Option<PathBuf>,
    /// Band of a TIFF --world, from 1 [default: 1].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub world_band: Option<u16>,
    /// Camera image side, pixels [default: from the scenario; paper: 256].
    #[arg(long, value_name = "PX")]
    pub camera_size: Option<u32>,
    /// Camera ground sampling at the reference altitude (2000 m in the
    /// paper), metres per pixel [default: from the scenario; paper: 2.8].
    #[arg(long, value_name = "M")]
    pub camera_gsd: Option<f64>,
    /// The carrier's true start, metres in the map frame (x east from map
    /// pixel (0, 0)'s centre, y down the rows, z altitude) [default: from
    /// the scenario; paper: 448,448,1860].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_xyz, allow_hyphen_values = true)]
    pub start: Option<[f64; 3]>,
    /// The plan's first pose, metres in the map frame [default: from the
    /// scenario; paper: 392,504,2000].
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_xyz, allow_hyphen_values = true)]
    pub planned_start: Option<[f64; 3]>,
    /// The plane transform [default: from the scenario; the paper preset: cei].
    #[arg(long, value_enum)]
    pub transform: Option<TransformArg>,
    /// The estimator [default: from the scenario; the paper preset: direct].
    #[arg(long, value_enum)]
    pub estimator: Option<EstimatorArg>,
    /// The entropy model [default: from the scenario; the paper preset: proportional].
    #[arg(long, value_enum)]
    pub entropy_model: Option<EntropyModelArg>,
    /// CEI contrast floor, a fraction of the image's half-range (0 = the
    /// paper's CEI) [default: from the scenario; the paper preset: 0.15].
    #[arg(long)]
    pub contrast_floor: Option<f32>,
    /// Seed of the carrier's motion error and the sensor noise [default:
    /// from the scenario; the paper preset: 2015].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Seed of the procedural map [default: from the scenario; paper: 1].
    #[arg(long)]
    pub map_seed: Option<u64>,
    /// Steps to fly [default: from the scenario; the paper preset: 75].
    #[arg(long)]
    pub iterations: Option<usize>,
    /// The filter's measurement noise R [default: from the scenario; the
    /// paper preset: fixed, the real preset: estimate].
    #[arg(long, value_enum)]
    pub measurement_noise: Option<MeasurementNoiseArg>,
    /// Write one CSV row per step (true and planned pose, measurement,
    /// estimate, NIS, status) to this file.
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `X,Y,Z` as three numbers.
fn parse_xyz(text: &str) -> Result<[f64; 3], String> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|e| format!("{v:?}: {e}")))
        .collect::<Result<_, _>>()?;
    <[f64; 3]>::try_from(values).map_err(|v| format!("needs three numbers X,Y,Z, got {}", v.len()))
}

/// Whether `path` names a TIFF (read through geo-raster: any band, the
/// georeference).
fn is_tiff(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("tif") || e.eq_ignore_ascii_case("tiff"))
}

fn invalid(flag: &'static str, value: String, why: &'static str) -> CliError {
    CliError::InvalidArgument {
        flag,
        value,
        why: why.into(),
    }
}

/// A scenario error with the line it concerns: the TOML parser's span, or
/// for a value that parses but does not validate, the line that sets that
/// key (in its `[section]` when the field is dotted).
fn scenario_error(path: &Path, text: &str, source: nav_sim::NavError) -> CliError {
    let at = |line: usize, message: String| {
        let source_line = text.lines().nth(line - 1).unwrap_or("").trim().to_string();
        CliError::ScenarioAt {
            path: path.to_path_buf(),
            line,
            source_line,
            message,
        }
    };
    let key = match &source {
        nav_sim::NavError::Toml(error) => {
            if let Some(span) = error.span() {
                let before = &text.as_bytes()[..span.start.min(text.len())];
                let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
                return at(line, error.message().trim().to_string());
            }
            None
        }
        nav_sim::NavError::InvalidConfig { field, .. } => Some((*field).to_string()),
        nav_sim::NavError::Scene(nav_scene::SceneError::InvalidParameter { name, .. }) => {
            Some((*name).to_string())
        }
        nav_sim::NavError::InvalidPose { what, .. } => Some((*what).to_string()),
        nav_sim::NavError::Motion(motion_model::MotionError::InvalidSpec { field, .. }) => {
            Some(format!("aligner.{field}"))
        }
        _ => None,
    };
    match key.and_then(|key| key_line(text, &key)) {
        Some(line) => at(line, source.to_string()),
        None => CliError::Scenario {
            path: path.to_path_buf(),
            source: Box::new(source),
        },
    }
}

/// The 1-based line of `text` that sets `field` (`key` or `section.key`;
/// a bare section name finds its `[section]` header).
fn key_line(text: &str, field: &str) -> Option<usize> {
    let (section, key) = match field.rsplit_once('.') {
        Some((section, key)) => (Some(section), key),
        None => (None, field),
    };
    let mut current = "";
    for (index, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(header) = line.strip_prefix('[') {
            current = header.trim_end_matches(']').trim();
            if section.is_none() && current == key {
                return Some(index + 1);
            }
            continue;
        }
        let sets_key = line
            .strip_prefix(key)
            .is_some_and(|rest| rest.trim_start().starts_with('='));
        let in_section =
            section.is_none_or(|s| current == s || current.starts_with(&format!("{s}.")));
        if sets_key && in_section {
            return Some(index + 1);
        }
    }
    None
}

/// The scenario the flags describe.
fn scenario(args: &NavigateArgs) -> Result<Scenario, CliError> {
    let mut scenario = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| CliError::Open {
                path: path.clone(),
                source,
            })?;
            Scenario::from_toml_str(&text).map_err(|source| scenario_error(path, &text, source))?
        }
        None => Scenario::preset(&args.preset).map_err(|_| {
            invalid(
                "--preset",
                args.preset.clone(),
                "unknown preset (known: paper, real, tile)",
            )
        })?,
    };
    if let Some(t) = args.transform {
        scenario.aligner.transform = match t {
            TransformArg::Identity => TransformKind::Identity,
            TransformArg::Iei => TransformKind::Iei,
            TransformArg::Cei => TransformKind::Cei,
        };
    }
    if let Some(e) = args.estimator {
        scenario.aligner.estimator = match e {
            EstimatorArg::PaperLk => EstimatorKind::PaperLk,
            EstimatorArg::PyramidLk => EstimatorKind::PyramidLk,
            EstimatorArg::Direct => EstimatorKind::Direct,
            EstimatorArg::Retransform => EstimatorKind::Retransform,
        };
    }
    if let Some(m) = args.entropy_model {
        scenario.aligner.entropy_model = match m {
            EntropyModelArg::Proportional => EntropyModelKind::Proportional,
            EntropyModelArg::Histogram => EntropyModelKind::Histogram,
        };
    }
    if let Some(floor) = args.contrast_floor {
        scenario.aligner.contrast_floor = floor;
    }
    // The scenario itself was valid: a bad aligner now comes from a flag.
    crate::flags::validate(&scenario.aligner)?;
    if let Some(seed) = args.seed {
        scenario.seed = seed;
    }
    if let Some(noise) = args.measurement_noise {
        scenario.tracker.measurement_noise = match noise {
            MeasurementNoiseArg::Fixed => nav_sim::MeasurementNoise::Fixed,
            MeasurementNoiseArg::Estimate => nav_sim::MeasurementNoise::real(),
        };
    }
    if let Some(n) = args.iterations {
        if n == 0 {
            return Err(invalid("--iterations", "0".into(), "must be at least 1"));
        }
        scenario.iterations = n;
    }
    if let Some(gsd) = args.map_gsd
        && !(gsd.is_finite() && gsd > 0.0)
    {
        return Err(invalid(
            "--map-gsd",
            gsd.to_string(),
            "must be a positive number of metres",
        ));
    }
    match (&args.map, args.map_gsd) {
        (Some(path), gsd) if is_tiff(path) => {
            scenario.map = MapSpec::GeoTiff {
                path: path.display().to_string(),
                band: args.band.unwrap_or(1),
                metres_per_px: gsd,
            };
        }
        (Some(path), Some(gsd)) => {
            if args.band.is_some() {
                return Err(CliError::Incompatible {
                    what: "--band applies to a TIFF --map",
                });
            }
            scenario.map = MapSpec::Image {
                path: path.display().to_string(),
                metres_per_px: gsd,
            };
        }
        (Some(_), None) => {
            return Err(CliError::Incompatible {
                what: "--map needs --map-gsd (metres per pixel of the image; a GeoTIFF brings its own)",
            });
        }
        (None, Some(_)) => {
            return Err(CliError::Incompatible {
                what: "--map-gsd needs --map",
            });
        }
        (None, None) => {}
    }
    if args.map.is_none() && args.band.is_some() {
        return Err(CliError::Incompatible {
            what: "--band needs --map",
        });
    }
    match &args.world {
        Some(_) if args.map.is_none() && args.config.is_none() => {
            return Err(CliError::Incompatible {
                what: "--world needs --map (the map the references come from)",
            });
        }
        Some(path) if is_tiff(path) => {
            scenario.world = Some(MapSpec::GeoTiff {
                path: path.display().to_string(),
                band: args.world_band.unwrap_or(1),
                metres_per_px: None,
            });
        }
        Some(path) => {
            if args.world_band.is_some() {
                return Err(CliError::Incompatible {
                    what: "--world-band applies to a TIFF --world",
                });
            }
            let Some(gsd) = args.map_gsd else {
                return Err(CliError::Incompatible {
                    what: "a non-TIFF --world needs --map-gsd (map and world then share it)",
                });
            };
            scenario.world = Some(MapSpec::Image {
                path: path.display().to_string(),
                metres_per_px: gsd,
            });
        }
        None if args.world_band.is_some() => {
            return Err(CliError::Incompatible {
                what: "--world-band needs --world",
            });
        }
        None => {}
    }
    if let Some(size) = args.camera_size {
        if size == 0 {
            return Err(invalid(
                "--camera-size",
                "0".into(),
                "must be at least 1 pixel",
            ));
        }
        scenario.camera.image_size_px = size;
    }
    if let Some(gsd) = args.camera_gsd {
        if !(gsd.is_finite() && gsd > 0.0) {
            return Err(invalid(
                "--camera-gsd",
                gsd.to_string(),
                "must be a positive number of metres",
            ));
        }
        scenario.camera.metres_per_px_at = gsd;
    }
    if let Some([x, y, z]) = args.start {
        scenario.start = nav_sim::Pose::new(x, y, z);
    }
    if let Some([x, y, z]) = args.planned_start {
        scenario.planned_start = nav_sim::Pose::new(x, y, z);
    }
    if let Some(seed) = args.map_seed {
        match &mut scenario.map {
            MapSpec::Procedural { seed: s, .. } => *s = seed,
            MapSpec::Image { .. } | MapSpec::GeoTiff { .. } => {
                return Err(CliError::Incompatible {
                    what: "--map-seed applies to the procedural map, not to --map",
                });
            }
        }
    }
    scenario.validate().map_err(|source| CliError::Nav {
        what: "scenario",
        source: Box::new(source),
    })?;
    Ok(scenario)
}

/// A navigation error, with the CLI's wording for map files.
fn ground_error(source: nav_sim::NavError) -> CliError {
    match source {
        nav_sim::NavError::MapFile { path, reason } => CliError::Raster {
            path: PathBuf::from(path),
            reason,
        },
        nav_sim::NavError::MapData { path, source } => {
            if matches!(source, nav_scene::SceneError::NoGroundSampling { .. }) {
                CliError::Raster {
                    path: PathBuf::from(path),
                    reason: format!("{source} (--map-gsd)"),
                }
            } else {
                CliError::Map {
                    path: PathBuf::from(path),
                    source: Box::new(source),
                }
            }
        }
        source => CliError::Nav {
            what: "map and world",
            source: Box::new(source),
        },
    }
}

/// The file checks every input gets (exists, not a directory, not empty).
fn check_input(path: &Path) -> Result<(), CliError> {
    let metadata = std::fs::metadata(path).map_err(|source| CliError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    if metadata.is_dir() {
        return Err(CliError::NotAFile {
            path: path.to_path_buf(),
        });
    }
    if metadata.len() == 0 {
        return Err(CliError::EmptyFile {
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// The ground of `scenario`: procedural, or the files it names (an image
/// map without a world through the CLI's own image loader, as before).
fn load_ground(scenario: &Scenario) -> Result<Ground, CliError> {
    let files = [
        scenario.map.path(),
        scenario.world.as_ref().and_then(MapSpec::path),
    ];
    for path in files.into_iter().flatten() {
        check_input(Path::new(path))?;
    }
    match (&scenario.map, &scenario.world) {
        (
            MapSpec::Image {
                path,
                metres_per_px,
            },
            None,
        ) => {
            let path = PathBuf::from(path);
            let plane = load_luma(&path)?;
            let map = Map::from_plane(plane, *metres_per_px).map_err(|source| CliError::Map {
                path,
                source: Box::new(source),
            })?;
            Ok(map.into())
        }
        _ => scenario
            .ground(entropy_image::Par::Rayon(0))
            .map_err(ground_error),
    }
}

/// Extra CSV columns of a georeferenced map: true and planned positions in
/// its CRS, and the EPSG code (empty when unknown).
const GEO_CSV_COLUMNS: &str = "true_easting,true_northing,planned_easting,planned_northing,epsg";

/// The per-step CSV; with a georeferenced map each row gains
/// [`GEO_CSV_COLUMNS`].
fn records_csv(result: &RunResult, map: &Map) -> String {
    let text = result.records_csv();
    let Some(georef) = map.georeference() else {
        return text;
    };
    let epsg = georef.epsg().map_or(String::new(), |c| c.to_string());
    let mut out = String::with_capacity(text.len() * 3 / 2);
    let mut lines = text.lines();
    if let Some(header) = lines.next() {
        out.push_str(header);
        out.push(',');
        out.push_str(GEO_CSV_COLUMNS);
        out.push('\n');
    }
    for (line, record) in lines.zip(&result.records) {
        let (te, tn) = map
            .to_map_coordinates(record.truth.x_m, record.truth.y_m)
            .unwrap_or((f64::NAN, f64::NAN));
        let (pe, pn) = map
            .to_map_coordinates(record.planned.x_m, record.planned.y_m)
            .unwrap_or((f64::NAN, f64::NAN));
        out.push_str(&format!("{line},{te:.3},{tn:.3},{pe:.3},{pn:.3},{epsg}\n"));
    }
    out
}

/// A pose for the JSON: metres in the map frame and, with a georeferenced
/// map, easting/northing in its CRS.
fn pose_json(pose: &nav_sim::Pose, map: &Map) -> serde_json::Value {
    let mut object = serde_json::json!({"x_m": pose.x_m, "y_m": pose.y_m, "z_m": pose.z_m});
    if let Some((easting, northing)) = map.to_map_coordinates(pose.x_m, pose.y_m) {
        object["easting"] = serde_json::json!(easting);
        object["northing"] = serde_json::json!(northing);
    }
    object
}

fn write_csv(result: &RunResult, map: &Map, path: &Path) -> Result<(), CliError> {
    write_atomically(path, |out| {
        out.write_all(records_csv(result, map).as_bytes())
            .map_err(|source| CliError::Write {
                path: path.to_path_buf(),
                source,
            })
    })
}

/// Run the subcommand.
///
/// # Errors
/// Invalid flags or scenario, an unreadable map, a run that cannot start.
pub fn run(args: &NavigateArgs) -> Result<(), CliError> {
    let scenario = scenario(args)?;
    let nav = |what| {
        move |source| CliError::Nav {
            what,
            source: Box::new(source),
        }
    };
    let ground = load_ground(&scenario)?;
    let map = ground.map.clone();
    let plan = scenario.plan().map_err(nav("plan"))?;
    let mut measure = ImageMeasure {
        scene: scenario.scene_over(ground).map_err(nav("scene"))?,
        aligner: scenario.aligner.build().map_err(crate::flags::spec_error)?,
        sampling: scenario.sampling(),
        par: entropy_image::Par::Seq,
    };
    let started = std::time::Instant::now();
    let result =
        navigate(&scenario.loop_config(), &plan, &mut measure).map_err(nav("navigation"))?;
    let seconds = started.elapsed().as_secs_f64();
    if let Some(path) = &args.csv {
        write_csv(&result, &map, path)?;
    }
    let e = result.final_error;
    let error = [e.dx_m, e.dy_m, e.dz_m];
    if let Some((k, v)) = error.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(CliError::NonFiniteNavigation {
            what: ["final X error", "final Y error", "final Z error"][k],
            value: *v,
        });
    }
    let failures: Vec<serde_json::Value> = result
        .records
        .iter()
        .filter_map(|r| match &r.status {
            StepStatus::EstimateFailed { reason } => {
                Some(serde_json::json!({"step": r.step, "reason": reason}))
            }
            _ => None,
        })
        .collect();
    if args.json {
        let object = serde_json::json!({
            "final_error_m": error,
            "status": result.status.name(),
            "n_failed_steps": result.n_failed_steps,
            "n_gated_steps": result.n_gated_steps,
            "n_reset_steps": result.n_reset_steps,
            "n_unreliable_steps": result.n_unreliable_steps,
            "consistency": result.consistency,
            "measurement_noise": if scenario.tracker.measurement_noise.is_fixed() { "fixed" } else { "from_estimate" },
            "iterations": result.iterations_flown,
            "iterations_planned": scenario.iterations,
            "transform": format!("{:?}", scenario.aligner.transform).to_lowercase(),
            "estimator": format!("{:?}", scenario.aligner.estimator),
            "seed": scenario.seed,
            "failed_steps": failures,
            "seconds": seconds,
            "final_truth": pose_json(&result.final_truth, &map),
            "final_planned": pose_json(&result.final_planned, &map),
        });
        let mut object = object;
        if let Some(georef) = map.georeference() {
            object["map_crs"] = serde_json::json!({
                "epsg": georef.epsg(),
                "origin_easting": georef.transform.origin_easting,
                "origin_northing": georef.transform.origin_northing,
                "pixel_size": georef.transform.pixel_width,
            });
        }
        println!("{object}");
    } else {
        println!(
            "{}: {} after {} of {} steps ({:.1} ms per step)",
            scenario.name,
            result.status.name(),
            result.iterations_flown,
            scenario.iterations,
            seconds * 1e3 / result.iterations_flown.max(1) as f64
        );
        println!(
            "final error (true − planned): X {:+.3} m, Y {:+.3} m, Z {:+.3} m ({:+.4} km)",
            error[0],
            error[1],
            error[2],
            error[2] / 1000.0
        );
        println!(
            "steps: {} failed, {} gated out, {} filter resets, {} unreliable",
            result.n_failed_steps,
            result.n_gated_steps,
            result.n_reset_steps,
            result.n_unreliable_steps
        );
        let c = result.consistency;
        let mean = |m: Option<f64>| m.map_or_else(|| "—".to_string(), |v| format!("{v:.2}"));
        println!(
            "filter consistency: mean NEES {} over {} steps, mean NIS {} over {} updates (χ² expectation {})",
            mean(c.mean_nees),
            c.n_nees,
            mean(c.mean_nis),
            c.n_nis,
            c.dof
        );
        for f in failures.iter().take(5) {
            println!(
                "  failed step {}: {}",
                f["step"],
                f["reason"].as_str().unwrap_or("")
            );
        }
    }
    Ok(())
}
