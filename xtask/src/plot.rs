//! Figures, drawn with plotters into a PNG (bitmap backend, encoded by the
//! image crate) and an SVG from the same drawing code.

use plotters::coord::Shift;
use plotters::prelude::*;

/// Something drawable on any plotters backend.
pub trait Figure {
    /// Pixel size of the figure.
    fn size(&self) -> (u32, u32);
    /// Draw onto `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Register the embedded font once (plotters' ab_glyph text needs it).
pub fn register_font() -> Result<(), String> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| "cannot load the embedded DejaVu font".to_string())
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Render `figure` as PNG bytes and SVG text.
pub fn render<F: Figure>(figure: &F) -> Result<(Vec<u8>, String), String> {
    let (w, h) = figure.size();
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        figure.draw(&root)?;
        root.present().map_err(err)?;
    }
    let image = image::RgbImage::from_raw(w, h, rgb).ok_or("figure buffer has the wrong size")?;
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(err)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        figure.draw(&root)?;
        root.present().map_err(err)?;
    }
    Ok((png, svg))
}

/// A grey-level image panel: row-major values in [0, 1].
pub struct Panel {
    pub title: String,
    pub width: usize,
    pub height: usize,
    pub values: Vec<f32>,
}

impl Panel {
    /// Box-downsample to at most `max_side` pixels on the longer side.
    pub fn downsampled(&self, max_side: usize) -> Panel {
        let factor = self.width.max(self.height).div_ceil(max_side).max(1);
        let width = self.width / factor;
        let height = self.height / factor;
        let mut values = vec![0.0f32; width * height];
        for (i, row) in values.chunks_exact_mut(width.max(1)).enumerate() {
            for (j, out) in row.iter_mut().enumerate() {
                let mut sum = 0.0f32;
                for di in 0..factor {
                    let start = (i * factor + di) * self.width + j * factor;
                    sum += self.values[start..start + factor].iter().sum::<f32>();
                }
                *out = sum / (factor * factor) as f32;
            }
        }
        Panel {
            title: self.title.clone(),
            width,
            height,
            values,
        }
    }
}

/// Figure 1: images side by side (a map image, its IEI and its CEI).
pub struct ImageRow {
    pub caption: String,
    pub panels: Vec<Panel>,
    /// Pixel side of each panel.
    pub side: u32,
}

impl Figure for ImageRow {
    fn size(&self) -> (u32, u32) {
        (
            self.side * self.panels.len() as u32 + 20 * (self.panels.len() as u32 + 1),
            self.side + 80,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.titled(&self.caption, ("sans-serif", 20))
            .map_err(err)?;
        for (k, panel) in self.panels.iter().enumerate() {
            let x0 = 20 + k as i32 * (self.side as i32 + 20);
            let y0 = 50;
            let cell = self.side as f64 / panel.width.max(panel.height) as f64;
            root.draw(&Text::new(
                panel.title.clone(),
                (x0, y0 - 18),
                ("sans-serif", 15),
            ))
            .map_err(err)?;
            for i in 0..panel.height {
                for j in 0..panel.width {
                    let v = panel.values[i * panel.width + j].clamp(0.0, 1.0);
                    let g = (v * 255.0).round() as u8;
                    let a = (x0 + (j as f64 * cell) as i32, y0 + (i as f64 * cell) as i32);
                    let b = (
                        x0 + ((j + 1) as f64 * cell) as i32,
                        y0 + ((i + 1) as f64 * cell) as i32,
                    );
                    root.draw(&Rectangle::new([a, b], RGBColor(g, g, g).filled()))
                        .map_err(err)?;
                }
            }
        }
        Ok(())
    }
}

/// One series of an x–y chart.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub style: SeriesStyle,
}

/// How a series is drawn.
#[derive(Clone, Copy)]
pub enum SeriesStyle {
    Line,
    Dots,
    Crosses,
}

/// One chart panel.
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Log-scaled y axis (values ≤ 0 are clipped to the axis minimum).
    pub log_y: bool,
    /// Category names under integer x positions (for strip plots).
    pub x_categories: Vec<String>,
}

/// Charts side by side.
pub struct ChartRow {
    pub charts: Vec<Chart>,
    pub panel_size: (u32, u32),
}

fn bounds(chart: &Chart) -> (f64, f64, f64, f64) {
    let mut xs = (f64::INFINITY, f64::NEG_INFINITY);
    let mut ys = (f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in chart.series.iter().flat_map(|s| s.points.iter()) {
        if x.is_finite() && y.is_finite() && (!chart.log_y || *y > 0.0) {
            xs = (xs.0.min(*x), xs.1.max(*x));
            ys = (ys.0.min(*y), ys.1.max(*y));
        }
    }
    if !xs.0.is_finite() {
        xs = (0.0, 1.0);
    }
    if !ys.0.is_finite() {
        ys = if chart.log_y { (0.1, 1.0) } else { (0.0, 1.0) };
    }
    let pad_x = ((xs.1 - xs.0) * 0.05).max(0.5);
    let (y_lo, y_hi) = if chart.log_y {
        (ys.0 / 2.0, ys.1 * 2.0)
    } else {
        let pad = ((ys.1 - ys.0) * 0.08).max(1e-6);
        (ys.0 - pad, ys.1 + pad)
    };
    (xs.0 - pad_x, xs.1 + pad_x, y_lo, y_hi)
}

macro_rules! draw_series_on {
    ($ctx:expr, $chart:expr, $y_floor:expr) => {{
        for s in &$chart.series {
            let color = s.color;
            let points: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(|&(x, y)| (x, y.max($y_floor)))
                .collect();
            let anno = match s.style {
                SeriesStyle::Line => $ctx
                    .draw_series(LineSeries::new(points, color.stroke_width(2)))
                    .map_err(err)?,
                SeriesStyle::Dots => $ctx
                    .draw_series(
                        points
                            .into_iter()
                            .map(|p| Circle::new(p, 3, color.filled())),
                    )
                    .map_err(err)?,
                SeriesStyle::Crosses => $ctx
                    .draw_series(
                        points
                            .into_iter()
                            .map(|p| Cross::new(p, 4, color.stroke_width(2))),
                    )
                    .map_err(err)?,
            };
            anno.label(s.label.clone()).legend(move |(x, y)| {
                Rectangle::new([(x, y - 4), (x + 14, y + 4)], color.filled())
            });
        }
        $ctx.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(err)?;
    }};
}

impl Figure for ChartRow {
    fn size(&self) -> (u32, u32) {
        (
            self.panel_size.0 * self.charts.len() as u32,
            self.panel_size.1,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let areas = root.split_evenly((1, self.charts.len().max(1)));
        for (area, chart) in areas.iter().zip(&self.charts) {
            let (x0, x1, y0, y1) = bounds(chart);
            let mut builder = ChartBuilder::on(area);
            builder
                .caption(&chart.title, ("sans-serif", 17))
                .margin(12)
                .x_label_area_size(if chart.x_categories.is_empty() {
                    40
                } else {
                    70
                })
                .y_label_area_size(60);
            let categories = chart.x_categories.clone();
            if chart.log_y {
                let mut ctx = builder
                    .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                    .map_err(err)?;
                let mut mesh = ctx.configure_mesh();
                mesh.x_desc(&chart.x_label)
                    .y_desc(&chart.y_label)
                    .label_style(("sans-serif", 12));
                let formatter = move |x: &f64| category_label(&categories, *x);
                if !chart.x_categories.is_empty() {
                    mesh.x_labels(chart.x_categories.len() * 2 + 1)
                        .x_label_formatter(&formatter);
                }
                mesh.draw().map_err(err)?;
                draw_series_on!(ctx, chart, y0);
            } else {
                let mut ctx = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?;
                let mut mesh = ctx.configure_mesh();
                mesh.x_desc(&chart.x_label)
                    .y_desc(&chart.y_label)
                    .label_style(("sans-serif", 12));
                let formatter = move |x: &f64| category_label(&categories, *x);
                if !chart.x_categories.is_empty() {
                    mesh.x_labels(chart.x_categories.len() * 2 + 1)
                        .x_label_formatter(&formatter);
                }
                mesh.draw().map_err(err)?;
                draw_series_on!(ctx, chart, f64::NEG_INFINITY);
            }
        }
        Ok(())
    }
}

fn category_label(categories: &[String], x: f64) -> String {
    let k = x.round();
    if (x - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < categories.len() {
        categories[k as usize].clone()
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charts_and_images_render_to_png_and_svg() {
        register_font().unwrap();
        let chart = |log_y: bool| Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                Series {
                    label: "line".into(),
                    points: (0..20)
                        .map(|i| (f64::from(i), f64::from(i * i) + 1.0))
                        .collect(),
                    color: RED,
                    style: SeriesStyle::Line,
                },
                Series {
                    label: "dots".into(),
                    points: vec![(0.0, 3.0), (1.0, 30.0), (2.0, 0.0)],
                    color: BLUE,
                    style: SeriesStyle::Dots,
                },
            ],
            log_y,
            x_categories: if log_y {
                vec!["a".into(), "b".into(), "c".into()]
            } else {
                vec![]
            },
        };
        let row = ChartRow {
            charts: vec![chart(false), chart(true)],
            panel_size: (300, 240),
        };
        let (png, svg) = render(&row).unwrap();
        let decoded = image::load_from_memory(&png).unwrap();
        assert_eq!((decoded.width(), decoded.height()), (600, 240));
        assert!(svg.contains("<svg") && svg.contains("dots"));

        let panel = Panel {
            title: "p".into(),
            width: 8,
            height: 8,
            values: (0..64).map(|v| v as f32 / 63.0).collect(),
        };
        let half = panel.downsampled(4);
        assert_eq!((half.width, half.height), (4, 4));
        assert!((half.values[0] - (0.0 + 1.0 + 8.0 + 9.0) / 4.0 / 63.0).abs() < 1e-6);
        let images = ImageRow {
            caption: "c".into(),
            panels: vec![panel, half],
            side: 64,
        };
        let (png, _) = render(&images).unwrap();
        assert!(image::load_from_memory(&png).is_ok());
        if std::env::var_os("BEENAV_PLOT_DUMP").is_some() {
            std::fs::write("/tmp/plot_test.png", render(&row).unwrap().0).unwrap();
        }
    }
}
