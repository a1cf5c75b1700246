//! [`MapConfig`] and [`FlatPatch`]: what the terrain is made of, in metres,
//! and the checks on it.

use crate::SceneError;

/// A rectangle of constant value painted over the terrain: a textureless
/// region (calm water, snow, a fresh tarmac apron) for degenerate-scene tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatPatch {
    /// West edge, metres (map coordinates, see [`Map`](crate::Map)).
    pub min_x_m: f64,
    /// Top edge, metres.
    pub min_y_m: f64,
    /// East edge, metres.
    pub max_x_m: f64,
    /// Bottom edge, metres.
    pub max_y_m: f64,
    /// The constant value, in `[0, 1]`.
    pub value: f32,
}

/// Parameters of the procedural terrain. Lengths are in metres and converted
/// with `metres_per_px`, so the same config at another resolution gives the
/// same landscape, only sampled differently.
#[derive(Clone, Debug, PartialEq)]
pub struct MapConfig {
    /// Map width, pixels.
    pub width_px: u32,
    /// Map height, pixels.
    pub height_px: u32,
    /// Ground size of a map pixel, metres.
    pub metres_per_px: f64,
    /// Mean spacing of the field parcels' centres (Voronoi sites on a
    /// jittered grid), metres.
    pub field_size_m: f64,
    /// Mean spacing of the main roads across the map, metres (0 = none).
    pub road_spacing_m: f64,
    /// Width of a main road, metres (village roads are 0.6 of it).
    pub road_width_m: f64,
    /// Number of meandering rivers.
    pub rivers: u32,
    /// Mean width of a river, metres.
    pub river_width_m: f64,
    /// Villages (building clusters) per square kilometre.
    pub villages_per_km2: f64,
    /// Mean number of buildings per village.
    pub buildings_per_village: u32,
    /// Textureless rectangles painted last.
    pub flat_patches: Vec<FlatPatch>,
}

impl MapConfig {
    /// The paper-scale map: 2400 × 2400 pixels at 1.4 m per pixel, i.e.
    /// 3.36 km × 3.36 km, twice as fine as the paper's camera samples the
    /// ground at 2000 m (2.8 m), so that the camera's area averaging always
    /// covers about 2 × 2 map pixels over the rig's 1850–2150 m. Fields of
    /// about 180 m, main roads every 900 m (8 m wide), one river (30 m),
    /// 0.8 villages per km² of about 30 buildings; no flat patch.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            width_px: 2400,
            height_px: 2400,
            metres_per_px: 1.4,
            field_size_m: 180.0,
            road_spacing_m: 900.0,
            road_width_m: 8.0,
            rivers: 1,
            river_width_m: 30.0,
            villages_per_km2: 0.8,
            buildings_per_village: 30,
            flat_patches: Vec::new(),
        }
    }

    /// [`MapConfig::paper`] at another size in pixels (same metres per pixel
    /// and feature sizes): handy for small, fast test maps.
    #[must_use]
    pub fn with_size(width_px: u32, height_px: u32) -> Self {
        Self {
            width_px,
            height_px,
            ..Self::paper()
        }
    }

    pub(super) fn validate(&self) -> Result<(), SceneError> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(SceneError::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite and > 0",
                })
            }
        };
        let non_negative = |name: &'static str, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(SceneError::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite and >= 0",
                })
            }
        };
        if self.width_px == 0 || self.height_px == 0 {
            return Err(SceneError::EmptyMap {
                width: self.width_px,
                height: self.height_px,
            });
        }
        if u64::from(self.width_px) * u64::from(self.height_px) > MAX_PIXELS {
            return Err(SceneError::InvalidParameter {
                name: "width_px * height_px",
                value: f64::from(self.width_px) * f64::from(self.height_px),
                reason: "must be at most 2^28 pixels",
            });
        }
        positive("metres_per_px", self.metres_per_px)?;
        positive("field_size_m", self.field_size_m)?;
        non_negative("road_spacing_m", self.road_spacing_m)?;
        positive("road_width_m", self.road_width_m)?;
        positive("river_width_m", self.river_width_m)?;
        non_negative("villages_per_km2", self.villages_per_km2)?;
        if self.rivers > 64 {
            return Err(SceneError::InvalidParameter {
                name: "rivers",
                value: f64::from(self.rivers),
                reason: "must be at most 64",
            });
        }
        for patch in &self.flat_patches {
            for (name, v) in [
                ("flat_patches.min_x_m", patch.min_x_m),
                ("flat_patches.min_y_m", patch.min_y_m),
                ("flat_patches.max_x_m", patch.max_x_m),
                ("flat_patches.max_y_m", patch.max_y_m),
            ] {
                if !v.is_finite() {
                    return Err(SceneError::InvalidParameter {
                        name,
                        value: v,
                        reason: "must be finite",
                    });
                }
            }
            if !(0.0..=1.0).contains(&patch.value) {
                return Err(SceneError::InvalidParameter {
                    name: "flat_patches.value",
                    value: f64::from(patch.value),
                    reason: "must be in [0, 1]",
                });
            }
        }
        Ok(())
    }
}

impl Default for MapConfig {
    /// [`MapConfig::paper`].
    fn default() -> Self {
        Self::paper()
    }
}

const MAX_PIXELS: u64 = 1 << 28;
