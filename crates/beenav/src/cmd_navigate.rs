//! `beenav navigate`: fly a navigation scenario (the paper preset, or a
//! TOML scenario file) and report how far from the plan the carrier ends.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use nav_scene::Map;
use nav_sim::{
    EntropyModelKind, EstimatorKind, ImageMeasure, MapSpec, RunResult, Scenario, StepStatus,
    TransformKind, navigate,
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
    /// Start from a named preset (known: paper; real = the paper scenario with the default real-imagery aligner: gradient plane, ECC, global stage). Ignored with --config.
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// Start from a TOML scenario file instead of the preset (every field
    /// required; `crates/nav-sim/scenarios/paper.toml` is the paper preset).
    #[arg(long, value_name = "SCENARIO.toml")]
    pub config: Option<PathBuf>,
    /// Fly over this image (any format the image crate reads, as luma)
    /// instead of the procedural map; needs --map-gsd.
    #[arg(long, value_name = "IMG")]
    pub map: Option<PathBuf>,
    /// Metres per pixel of the --map image.
    #[arg(long, value_name = "M")]
    pub map_gsd: Option<f64>,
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
                "unknown preset (known: paper, real)",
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
    match (&args.map, args.map_gsd) {
        (Some(path), Some(gsd)) => {
            if !(gsd.is_finite() && gsd > 0.0) {
                return Err(invalid(
                    "--map-gsd",
                    gsd.to_string(),
                    "must be a positive number of metres",
                ));
            }
            scenario.map = MapSpec::Image {
                path: path.display().to_string(),
                metres_per_px: gsd,
            };
        }
        (Some(_), None) => {
            return Err(CliError::Incompatible {
                what: "--map needs --map-gsd (metres per pixel of the image)",
            });
        }
        (None, Some(_)) => {
            return Err(CliError::Incompatible {
                what: "--map-gsd needs --map",
            });
        }
        (None, None) => {}
    }
    if let Some(seed) = args.map_seed {
        match &mut scenario.map {
            MapSpec::Procedural { seed: s, .. } => *s = seed,
            MapSpec::Image { .. } => {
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

/// The ground of `scenario`: procedural, or the image file it names.
fn load_map(scenario: &Scenario) -> Result<Map, CliError> {
    match &scenario.map {
        MapSpec::Image {
            path,
            metres_per_px,
        } => {
            let path = PathBuf::from(path);
            let plane = load_luma(&path)?;
            Map::from_plane(plane, *metres_per_px).map_err(|source| CliError::Map {
                path,
                source: Box::new(source),
            })
        }
        MapSpec::Procedural { .. } => scenario
            .procedural_map(entropy_image::Par::Rayon(0))
            .map_err(|source| CliError::Nav {
                what: "procedural map",
                source: Box::new(source),
            })?
            .ok_or(CliError::Incompatible {
                what: "the scenario names no map",
            }),
    }
}

fn write_csv(result: &RunResult, path: &Path) -> Result<(), CliError> {
    write_atomically(path, |out| {
        out.write_all(result.records_csv().as_bytes())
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
    let map = load_map(&scenario)?;
    let plan = scenario.plan().map_err(nav("plan"))?;
    let mut measure = ImageMeasure {
        scene: scenario.scene(map).map_err(nav("scene"))?,
        aligner: scenario.aligner.build().map_err(crate::flags::spec_error)?,
        sampling: scenario.sampling(),
        par: entropy_image::Par::Seq,
    };
    let started = std::time::Instant::now();
    let result =
        navigate(&scenario.loop_config(), &plan, &mut measure).map_err(nav("navigation"))?;
    let seconds = started.elapsed().as_secs_f64();
    if let Some(path) = &args.csv {
        write_csv(&result, path)?;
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
        });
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
