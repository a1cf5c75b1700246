//! Assembly: the layers in order, from one seeded generator.

use entropy_image::{Par, Plane};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::MapConfig;
use super::base::{BLOCK, Base, GRAIN_COLUMNS, GRAIN_ROWS};
use super::buildings::{Building, paint_rectangle};
use super::noise::Fbm;
use super::parcels::{Parcels, block_labels};
use super::strokes::{Strokes, crossing_path};

/// Octave cells of the large-scale noise (soil and vegetation variation), metres.
const MACRO_CELLS_M: [f32; 4] = [540.0, 270.0, 135.0, 67.0];
/// Octave cells of the small-scale noise (crop and canopy texture), metres.
const MICRO_CELLS_M: [f32; 4] = [34.0, 17.0, 8.4, 4.2];

/// How the base layer's rows are rendered: [`Base::rows`], or its reference.
type RenderRows = for<'b, 'c> fn(&'b Base<'c>, usize, &mut [f32]);

pub(super) fn generate(config: &MapConfig, seed: u64, par: Par) -> Plane {
    generate_with(config, seed, par, |base, y0, out| base.rows(y0, out))
}

fn generate_with(config: &MapConfig, seed: u64, par: Par, render_rows: RenderRows) -> Plane {
    let w = config.width_px as usize;
    let h = config.height_px as usize;
    let m = config.metres_per_px as f32;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);

    let to_px = |cells: &[f32]| -> Vec<f32> { cells.iter().map(|c| c / m).collect() };
    let macro_noise = Fbm::new(&to_px(&MACRO_CELLS_M), 0.8, w, h, &mut rng);
    let micro_noise = Fbm::new(&to_px(&MICRO_CELLS_M), 0.3, w, h, &mut rng);
    let landuse = Fbm::new(&to_px(&[900.0, 450.0]), 1.0, w, h, &mut rng);
    let parcels = Parcels::new(config.field_size_m as f32 / m, w, h, &landuse, &mut rng);
    let grain: Vec<f32> = (0..GRAIN_ROWS * GRAIN_COLUMNS)
        .map(|_| 2.0 * rng.random::<f32>() - 1.0)
        .collect();

    let blocks_x = w.div_ceil(BLOCK);
    let blocks_y = h.div_ceil(BLOCK);
    let block_label = block_labels(&parcels, blocks_x, blocks_y);

    let hedge_half_width = (2.2 / m).clamp(0.5, BLOCK as f32 - 1.5);
    let base = Base {
        width: w,
        macro_noise: &macro_noise,
        micro_noise: &micro_noise,
        parcels: &parcels,
        blocks_x,
        block_label,
        hedge_half_width,
        grain,
    };
    let mut data = vec![0.0_f32; w * h];
    match par {
        Par::Seq => render_rows(&base, 0, &mut data),
        Par::Rayon(_) => {
            let rows_per_task = h.div_ceil(par.tasks() * 4).max(BLOCK);
            data.par_chunks_mut(rows_per_task * w)
                .enumerate()
                .for_each(|(k, chunk)| render_rows(&base, k * rows_per_task, chunk));
        }
    }

    let (wf, hf) = (w as f32, h as f32);
    let mut strokes = Strokes::new(w, h);

    // Rivers: a dark band with darker, wider riparian vegetation.
    for _ in 0..config.rivers {
        let width_px = config.river_width_m as f32 / m;
        let path = crossing_path(
            wf,
            hf,
            (width_px * 0.5).max(3.0),
            0.15,
            Some((0.7, 60.0 * width_px)),
            &mut rng,
        );
        let phase: f32 = rng.random::<f32>() * std::f32::consts::TAU;
        let halves: Vec<f32> = (0..path.len())
            .map(|k| 0.5 * width_px * (1.0 + 0.25 * (k as f32 * 0.05 + phase).sin()))
            .collect();
        let banks: Vec<f32> = halves.iter().map(|hw| hw + 6.0 / m).collect();
        strokes.polyline(&path, &banks);
        strokes.blend(&mut data, |_, _, v| 0.6 * v + 0.4 * 0.14);
        strokes.polyline(&path, &halves);
        let noise = &macro_noise;
        strokes.blend(&mut data, |x, y, _| {
            0.10 + 0.03 * noise.sample(x as f32, y as f32)
        });
    }

    // Villages: centres, their roads, their buildings.
    let area_km2 =
        f64::from(config.width_px) * f64::from(config.height_px) * config.metres_per_px.powi(2)
            / 1e6;
    let mean_villages = config.villages_per_km2 * area_km2;
    let n_villages = (mean_villages + rng.random::<f64>() - 0.5).round().max(0.0) as usize;
    let villages: Vec<([f32; 2], f32)> = (0..n_villages)
        .map(|_| {
            (
                [rng.random::<f32>() * wf, rng.random::<f32>() * hf],
                rng.random::<f32>() * std::f32::consts::PI,
            )
        })
        .collect();

    // Main roads across the map, then village roads.
    let road_half = 0.5 * config.road_width_m as f32 / m;
    if config.road_spacing_m > 0.0 {
        let side_m =
            0.5 * (f64::from(config.width_px) + f64::from(config.height_px)) * config.metres_per_px;
        let n_roads = (side_m / config.road_spacing_m).round() as usize;
        for _ in 0..n_roads {
            let path = crossing_path(wf, hf, 30.0 / m, 0.12, None, &mut rng);
            strokes.polyline(&path, &[road_half]);
            strokes.blend(&mut data, |_, _, _| 0.58);
        }
    }
    for &(centre, angle) in &villages {
        let n = rng.random_range(2..=4);
        for k in 0..n {
            let heading = angle
                + k as f32 * std::f32::consts::TAU / n as f32
                + 0.3 * (rng.random::<f32>() - 0.5);
            let length = rng.random_range(250.0..800.0) / m;
            let steps = (length / (25.0 / m)).ceil() as usize;
            let mut p = centre;
            let mut h = heading;
            let mut path = vec![p];
            for _ in 0..steps {
                h += 0.15 * (rng.random::<f32>() - 0.5);
                p = [p[0] + 25.0 / m * h.cos(), p[1] + 25.0 / m * h.sin()];
                path.push(p);
            }
            strokes.polyline(&path, &[0.6 * road_half]);
            strokes.blend(&mut data, |_, _, _| 0.66);
        }
    }

    for &(centre, angle) in &villages {
        let lot = 18.0 / m;
        let spread = 3.5 * lot;
        let n = (config.buildings_per_village as f32 * rng.random_range(0.6..1.4)).round() as usize;
        let (sin, cos) = angle.sin_cos();
        let buildings: Vec<Building> = (0..n)
            .map(|_| {
                // lots on a grid aligned with the village, denser near its centre
                let gu = (gaussian(&mut rng) * spread / lot).round() * lot;
                let gv = (gaussian(&mut rng) * spread / lot).round() * lot;
                let bright = rng.random::<f32>() < 0.6;
                Building {
                    centre: [
                        centre[0] + cos * gu - sin * gv,
                        centre[1] + sin * gu + cos * gv,
                    ],
                    half: [
                        rng.random_range(4.0..10.0) / m,
                        rng.random_range(3.0..7.0) / m,
                    ],
                    angle: angle
                        + if rng.random::<f32>() < 0.3 {
                            std::f32::consts::FRAC_PI_2
                        } else {
                            0.0
                        },
                    tone: if bright {
                        rng.random_range(0.72..0.92)
                    } else {
                        rng.random_range(0.16..0.3)
                    },
                }
            })
            .collect();
        let shadow = 3.0 / m;
        for b in &buildings {
            paint_rectangle(&mut data, w, h, b, [shadow, shadow], 0.06, 0.7);
        }
        for b in &buildings {
            paint_rectangle(&mut data, w, h, b, [0.0, 0.0], b.tone, 1.0);
        }
    }

    for v in &mut data {
        *v = v.clamp(0.0, 1.0);
    }
    for patch in &config.flat_patches {
        let x0 = (patch.min_x_m / config.metres_per_px).ceil().max(0.0) as usize;
        let y0 = (patch.min_y_m / config.metres_per_px).ceil().max(0.0) as usize;
        let x1 =
            ((patch.max_x_m / config.metres_per_px).floor() + 1.0).clamp(0.0, w as f64) as usize;
        let y1 =
            ((patch.max_y_m / config.metres_per_px).floor() + 1.0).clamp(0.0, h as f64) as usize;
        for y in y0..y1.max(y0) {
            for x in x0..x1.max(x0) {
                data[y * w + x] = patch.value;
            }
        }
    }
    Plane::from_raw(config.width_px, config.height_px, data)
        .unwrap_or_else(|| Plane::new(config.width_px, config.height_px))
}

/// A standard normal deviate (Box–Muller; the generator's own stream).
pub(super) fn gaussian(rng: &mut ChaCha8Rng) -> f32 {
    let u: f32 = rng.random::<f32>().max(1e-7);
    let v: f32 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn bits(plane: &Plane) -> Vec<u32> {
        plane.as_raw().iter().map(|v| v.to_bits()).collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// The dispatched base layer (runs of field pixels in lanes, the
        /// fused noise rows) gives the bytes of the former per-pixel loop,
        /// on maps of any size, resolution and parcel size.
        #[test]
        fn base_rows_equal_the_reference(
            seed in any::<u64>(),
            width in 1_u32..300,
            height in 1_u32..120,
            metres_per_px in 0.3_f64..6.0,
            field_size_m in 20.0_f64..400.0,
        ) {
            let config = MapConfig {
                metres_per_px,
                field_size_m,
                ..MapConfig::with_size(width, height)
            };
            let fast = generate(&config, seed, Par::Seq);
            let reference = generate_with(&config, seed, Par::Seq, |base, y0, out| {
                base.rows_reference(y0, out)
            });
            prop_assert_eq!(bits(&fast), bits(&reference));
        }
    }

    /// The same on the paper's full map (seed 1 and 2), in parallel tasks.
    #[test]
    fn paper_map_equals_the_reference() {
        for seed in [1, 2] {
            let config = MapConfig::paper();
            let fast = generate(&config, seed, Par::Rayon(2));
            let reference = generate_with(&config, seed, Par::Seq, |base, y0, out| {
                base.rows_reference(y0, out)
            });
            assert!(bits(&fast) == bits(&reference), "seed {seed}");
        }
    }
}
