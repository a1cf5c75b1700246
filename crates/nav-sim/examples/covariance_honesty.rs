//! Is the aligner's covariance honest? Flies a preset over several seeds
//! with `R` from the estimate's covariance (inflation and floor from the
//! command line) and prints
//!
//! - per measurement, `q = (z − x_true)ᵀ C⁻¹ (z − x_true)` against the
//!   reported (raw) covariance `C`: median `q` over the median of χ²_3
//!   (2.366) is the variance factor by which `C` is optimistic, robust to
//!   the few wild estimates;
//! - per axis, the RMS measurement error beside the RMS reported σ;
//! - the filter's pooled NEES and NIS means with their 95 % bands.
//!
//! ```text
//! cargo run --release -p nav-sim --example covariance_honesty -- real 8 25 0.03
//! ```
//!
//! Arguments: preset (`paper`, `real`), runs, inflation, X/Y floor σ in
//! metres (Z floor twice it), `fixed` as a fifth argument flies the fixed R
//! (`measurement_sigma_m`) instead.

use std::sync::Arc;

use entropy_image::Par;
use nav_sim::{
    ImageMeasure, MeasurementNoise, RunResult, Scenario, UnreliablePolicy, monte_carlo_consistency,
    navigate,
};

/// Median of χ²_3.
const CHI2_3_MEDIAN: f64 = 2.365_974;

fn quadratic(e: &[f64; 3], c: &[f64]) -> Option<f64> {
    // 3×3 Cholesky solve.
    let l00 = c[0].sqrt();
    let l10 = c[3] / l00;
    let l20 = c[6] / l00;
    let l11 = (c[4] - l10 * l10).sqrt();
    let l21 = (c[7] - l20 * l10) / l11;
    let l22 = (c[8] - l20 * l20 - l21 * l21).sqrt();
    let y0 = e[0] / l00;
    let y1 = (e[1] - l10 * y0) / l11;
    let y2 = (e[2] - l20 * y0 - l21 * y1) / l22;
    let q = y0 * y0 + y1 * y1 + y2 * y2;
    q.is_finite().then_some(q)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let preset = args.first().map_or("real", String::as_str);
    let runs: u64 = args.get(1).map_or(Ok(4), |s| s.parse())?;
    let inflation: f64 = args.get(2).map_or(Ok(1.0), |s| s.parse())?;
    let floor: f64 = args.get(3).map_or(Ok(0.5), |s| s.parse())?;
    let fixed = args.get(4).is_some_and(|s| s == "fixed");
    let mut results: Vec<RunResult> = Vec::new();
    let (mut q_ok, mut q_unreliable) = (Vec::new(), Vec::new());
    let (mut sq_err, mut sq_sigma, mut n_axis) = ([0.0; 3], [0.0; 3], 0usize);
    for r in 0..runs {
        let mut s = Scenario::preset(preset)?;
        s.seed += r;
        if let nav_sim::MapSpec::Procedural { seed, .. } = &mut s.map {
            *seed += r;
        }
        if fixed {
            s.tracker.measurement_noise = MeasurementNoise::Fixed;
        } else {
            s.tracker.measurement_noise = MeasurementNoise::FromEstimate {
                inflation,
                floor_sigma_m: [floor, floor, 2.0 * floor],
                floor_sigma_rad: 1e-3,
            };
        }
        s.tracker.unreliable = UnreliablePolicy::Predict;
        let map = Arc::new(s.procedural_map(Par::Seq)?.ok_or("no procedural map")?);
        let mut measure = ImageMeasure {
            scene: s.scene(map)?,
            aligner: s.aligner.build()?,
            sampling: s.sampling(),
            par: Par::Seq,
        };
        let result = navigate(&s.loop_config(), &s.plan()?, &mut measure)?;
        for rec in &result.records {
            let (Some(z), Some(c)) = (rec.measurement, rec.measurement_covariance.as_ref()) else {
                continue;
            };
            let t = rec.true_offset;
            let e = [z.dx_m - t.dx_m, z.dy_m - t.dy_m, z.dz_m - t.dz_m];
            let Some(q) = quadratic(&e, c) else { continue };
            if rec.status.name() == "unreliable" {
                q_unreliable.push(q);
            } else {
                q_ok.push(q);
                // RMS only over estimates within 20 m (the wild ones are the
                // gate's business, not the covariance's).
                if e.iter().all(|v| v.abs() < 20.0) {
                    for k in 0..3 {
                        sq_err[k] += e[k] * e[k];
                        sq_sigma[k] += c[k * 3 + k];
                    }
                    n_axis += 1;
                }
            }
        }
        eprintln!(
            "run {r}: {} · final error ({:+.2}, {:+.2}, {:+.2}) m · unreliable {} gated {} reset {} · NEES {:?} NIS {:?}",
            result.status.name(),
            result.final_error.dx_m,
            result.final_error.dy_m,
            result.final_error.dz_m,
            result.n_unreliable_steps,
            result.n_gated_steps,
            result.n_reset_steps,
            result.consistency.mean_nees,
            result.consistency.mean_nis
        );
        results.push(result);
    }
    let n_ok = q_ok.len();
    println!(
        "{preset}, {runs} runs, R = {}:",
        if fixed {
            "fixed".to_string()
        } else {
            format!(
                "{inflation}·C + floor ({floor}, {floor}, {}) m",
                2.0 * floor
            )
        }
    );
    println!(
        "  reliable measurements {n_ok}: median q / median χ²_3 = {:.2} (1 = honest covariance)",
        median(q_ok) / CHI2_3_MEDIAN
    );
    println!(
        "  unreliable measurements {}: median q / median χ²_3 = {:.2}",
        q_unreliable.len(),
        median(q_unreliable) / CHI2_3_MEDIAN
    );
    let n = n_axis.max(1) as f64;
    println!(
        "  RMS error / RMS reported σ over {n_axis} measurements within 20 m: X {:.3}/{:.3} m, Y {:.3}/{:.3} m, Z {:.3}/{:.3} m",
        (sq_err[0] / n).sqrt(),
        (sq_sigma[0] / n).sqrt(),
        (sq_err[1] / n).sqrt(),
        (sq_sigma[1] / n).sqrt(),
        (sq_err[2] / n).sqrt(),
        (sq_sigma[2] / n).sqrt()
    );
    let pooled = monte_carlo_consistency(results.iter().map(|r| &r.consistency))?;
    for (name, m) in [("NEES", pooled.nees), ("NIS", pooled.nis)] {
        if let Some(m) = m {
            println!(
                "  mean {name} {:.2} (dof {}, 95 % band {:.2} – {:.2}, {} samples)",
                m.mean, m.dof, m.band[0], m.band[1], m.n_samples
            );
        }
    }
    Ok(())
}
