//! The figures `reproduce` draws (PNG and SVG each): Figure 1, the nadir
//! image at the planned start and its entropy images; Figures 2 and 3, the
//! trajectories and errors of the default-seed CEI and IEI runs; Figure 4,
//! the Monte-Carlo distribution of final errors per variant.

use std::collections::BTreeMap;

use entropy_image::{CeiConfig, IeiConfig, Par, PlaneTransform};
use nav_scene::Map;
use nav_sim::{RunResult, Scenario};
use plotters::style::RGBColor;

use super::runs::{CLAIM_M, RunRow, VariantSummary};
use crate::output::OutDir;
use crate::plot::{self, Chart, ChartRow, ImageRow, Panel, Series, SeriesStyle};

/// Figure 1: the reference image at the planned start, its IEI and its CEI.
fn figure1(map: &Map) -> Result<ImageRow, String> {
    let scenario = Scenario::paper();
    let camera = scenario.camera().map_err(|e| e.to_string())?;
    let image = camera
        .render(map, scenario.planned_start)
        .map_err(|e| e.to_string())?;
    let iei = IeiConfig::paper()
        .apply(&image, Par::Seq)
        .map_err(|e| e.to_string())?;
    let cei = CeiConfig::paper()
        .apply(&image, Par::Seq)
        .map_err(|e| e.to_string())?;
    let cei_histogram = CeiConfig {
        model: entropy_image::EntropyModel::Histogram {
            bins: entropy_image::DEFAULT_HISTOGRAM_BINS,
        },
        ..CeiConfig::paper()
    }
    .apply(&image, Par::Seq)
    .map_err(|e| e.to_string())?;
    let panel = |title: &str, plane: &entropy_image::Plane| {
        Panel {
            title: title.to_string(),
            width: plane.width() as usize,
            height: plane.height() as usize,
            values: plane.as_raw().clone(),
        }
        .downsampled(128)
    };
    Ok(ImageRow {
        caption: "Figure 1 — nadir image at the planned start (2000 m), its IEI and its CEI (proportional and histogram models)".into(),
        panels: vec![
            panel("image", &image),
            panel("IEI (9×9 blocks)", &iei.plane),
            panel("CEI (5×5 contrast, 9×9 entropy)", &cei.plane),
            panel("CEI, histogram model (32 bins)", &cei_histogram.plane),
        ],
        side: 256,
    })
}

const PLANNED: RGBColor = RGBColor(230, 170, 0);
const TRUE: RGBColor = RGBColor(210, 30, 30);

/// Figure 2: planned and true trajectories in map pixels of 2.8 m.
fn figure2(runs: &[(&str, &RunResult)]) -> ChartRow {
    let px = nav_sim::PAPER_METRES_PER_MAP_PX;
    ChartRow {
        charts: runs
            .iter()
            .map(|(name, result)| Chart {
                title: format!("Figure 2 — {name}: planned (*) and true (•) positions"),
                x_label: "X (map px of 2.8 m)".into(),
                y_label: "Y (map px of 2.8 m)".into(),
                series: vec![
                    Series {
                        label: "planned".into(),
                        points: result
                            .records
                            .iter()
                            .map(|r| (r.planned.x_m / px, r.planned.y_m / px))
                            .collect(),
                        color: PLANNED,
                        style: SeriesStyle::Crosses,
                    },
                    Series {
                        label: "true".into(),
                        points: result
                            .records
                            .iter()
                            .map(|r| (r.truth.x_m / px, r.truth.y_m / px))
                            .collect(),
                        color: TRUE,
                        style: SeriesStyle::Dots,
                    },
                ],
                log_y: false,
                x_categories: vec![],
            })
            .collect(),
        panel_size: (520, 460),
    }
}

/// Figure 3: error in X, Y, Z against iteration.
fn figure3(runs: &[(&str, &RunResult)]) -> ChartRow {
    let colours = [
        RGBColor(200, 30, 30),
        RGBColor(30, 120, 30),
        RGBColor(30, 60, 200),
    ];
    ChartRow {
        charts: runs
            .iter()
            .map(|(name, result)| Chart {
                title: format!("Figure 3 — {name}: true − planned"),
                x_label: "iteration".into(),
                y_label: "error (m)".into(),
                series: (0..3)
                    .map(|k| Series {
                        label: ["error in X", "error in Y", "error in Z"][k].into(),
                        points: result
                            .records
                            .iter()
                            .map(|r| {
                                let e =
                                    [r.true_offset.dx_m, r.true_offset.dy_m, r.true_offset.dz_m];
                                (r.step as f64, e[k])
                            })
                            .collect(),
                        color: colours[k],
                        style: SeriesStyle::Line,
                    })
                    .collect(),
                log_y: false,
                x_categories: vec![],
            })
            .collect(),
        panel_size: (520, 400),
    }
}

/// Figure 4 (procedural-map variants) and figure 5 (real-imagery
/// variants): the distribution of final errors per variant (largest axis).
fn figure4(
    title: &str,
    summaries: &[&VariantSummary],
    rows: &BTreeMap<String, Vec<RunRow>>,
) -> ChartRow {
    let names: Vec<String> = summaries.iter().map(|s| s.variant.name.clone()).collect();
    // real variants: "<pair label> <method>" (their full names are long)
    let labels: Vec<String> = summaries
        .iter()
        .map(|s| match &s.variant.real {
            Some(pair) => {
                let method = s.variant.name.rsplit('-').next().unwrap_or_default();
                format!("{} {method}", pair.label)
            }
            None => s.variant.name.clone(),
        })
        .collect();
    let mut points = Vec::new();
    let mut medians = Vec::new();
    for (k, name) in names.iter().enumerate() {
        let Some(runs) = rows.get(name) else { continue };
        let mut worst_axis: Vec<f64> = Vec::new();
        for (j, r) in runs.iter().enumerate() {
            let e = r
                .final_abs_error_m
                .iter()
                .copied()
                .fold(0.0, f64::max)
                .max(1e-3);
            // deterministic jitter within the category
            let jitter = ((j * 37) % 21) as f64 / 21.0 * 0.5 - 0.25;
            points.push((k as f64 + jitter, e));
            worst_axis.push(e);
        }
        if let Some(m) = crate::stats::quantile(&worst_axis, 0.5) {
            medians.push((k as f64, m));
        }
    }
    ChartRow {
        charts: vec![Chart {
            title: title.into(),
            x_label: "variant".into(),
            y_label: "final error (m, log)".into(),
            series: vec![
                Series {
                    label: "one run".into(),
                    points,
                    color: RGBColor(60, 90, 200),
                    style: SeriesStyle::Dots,
                },
                Series {
                    label: "median".into(),
                    points: medians,
                    color: RGBColor(220, 40, 40),
                    style: SeriesStyle::Crosses,
                },
                Series {
                    label: "10 m".into(),
                    points: vec![(-0.5, CLAIM_M), (names.len() as f64 - 0.5, CLAIM_M)],
                    color: RGBColor(0, 0, 0),
                    style: SeriesStyle::Line,
                },
            ],
            log_y: true,
            x_categories: labels,
        }],
        panel_size: (1300.max(95 * names.len() as u32), 520),
    }
}

fn write_figure<F: plot::Figure>(out: &OutDir, stem: &str, figure: &F) -> Result<(), String> {
    let (png, svg) = plot::render(figure)?;
    out.write(&format!("{stem}.png"), &png)?;
    out.write(&format!("{stem}.svg"), svg.as_bytes())?;
    Ok(())
}

/// Draw every figure into `out`.
pub(super) fn write_figures(
    out: &OutDir,
    run0: &BTreeMap<String, RunResult>,
    summaries: &[VariantSummary],
    rows: &BTreeMap<String, Vec<RunRow>>,
) -> Result<(), String> {
    let map0 = Scenario::paper()
        .procedural_map(Par::Rayon(0))
        .map_err(|e| e.to_string())?
        .ok_or("the paper scenario has no procedural map")?;
    write_figure(out, "figure1-entropy-images", &figure1(&map0)?)?;
    let pair: Vec<(&str, &RunResult)> = ["cei", "iei"]
        .iter()
        .filter_map(|n| run0.get(*n).map(|r| (*n, r)))
        .collect();
    write_figure(out, "figure2-trajectories", &figure2(&pair))?;
    write_figure(out, "figure3-errors", &figure3(&pair))?;
    let (real, procedural): (Vec<&VariantSummary>, Vec<&VariantSummary>) =
        summaries.iter().partition(|s| s.variant.real.is_some());
    write_figure(
        out,
        "figure4-monte-carlo",
        &figure4(
            "Monte-Carlo — final error, largest of |X|, |Y|, |Z| per run (m)",
            &procedural,
            rows,
        ),
    )?;
    if !real.is_empty() {
        write_figure(
            out,
            "figure5-real-imagery",
            &figure4(
                "Real imagery (map one tile, world another) — final error, largest of |X|, |Y|, |Z| per run (m)",
                &real,
                rows,
            ),
        )?;
    }
    Ok(())
}
