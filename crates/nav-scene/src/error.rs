//! The crate's one error type.

/// Everything that can go wrong when building a map, rendering a camera image
/// or perturbing its appearance.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// A map plane with a zero dimension.
    #[error("map plane is empty ({width}x{height})")]
    EmptyMap {
        /// Width of the plane, in pixels.
        width: u32,
        /// Height of the plane, in pixels.
        height: u32,
    },
    /// A plane (map or image) with a NaN or infinite sample.
    #[error("{what} has a non-finite sample at pixel ({x}, {y})")]
    NonFinite {
        /// Which plane: "map" or "image".
        what: &'static str,
        /// Column of the first offending pixel.
        x: u32,
        /// Row of the first offending pixel.
        y: u32,
    },
    /// A configuration parameter outside its valid range.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter's name, as in the config struct.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What the value must be.
        reason: &'static str,
    },
    /// A pose with a non-finite coordinate or a non-positive altitude.
    #[error(
        "invalid pose (x {x_m} m, y {y_m} m, z {z_m} m, yaw {yaw_rad} rad): coordinates must be finite and z > 0"
    )]
    InvalidPose {
        /// East coordinate, metres.
        x_m: f64,
        /// South (image-row) coordinate, metres.
        y_m: f64,
        /// Altitude, metres.
        z_m: f64,
        /// Heading, radians.
        yaw_rad: f64,
    },
    /// The camera's ground footprint leaves the map.
    #[error(
        "footprint of the camera at (x {x_m} m, y {y_m} m, z {z_m} m) spans x [{min_x_m}, {max_x_m}] m, y [{min_y_m}, {max_y_m}] m, outside the map's [{map_min_x_m}, {map_max_x_m}] x [{map_min_y_m}, {map_max_y_m}] m"
    )]
    OutOfMap {
        /// East coordinate of the pose, metres.
        x_m: f64,
        /// Row coordinate of the pose, metres.
        y_m: f64,
        /// Altitude of the pose, metres.
        z_m: f64,
        /// Footprint's west edge, metres.
        min_x_m: f64,
        /// Footprint's east edge, metres.
        max_x_m: f64,
        /// Footprint's top edge, metres.
        min_y_m: f64,
        /// Footprint's bottom edge, metres.
        max_y_m: f64,
        /// Map's west edge, metres.
        map_min_x_m: f64,
        /// Map's east edge, metres.
        map_max_x_m: f64,
        /// Map's top edge, metres.
        map_min_y_m: f64,
        /// Map's bottom edge, metres.
        map_max_y_m: f64,
    },
    /// An output buffer of the wrong size was passed to a `*_into` function.
    #[error("output buffer is {width}x{height}, expected {expected}x{expected}")]
    BufferSize {
        /// Width of the buffer given.
        width: u32,
        /// Height of the buffer given.
        height: u32,
        /// Side the camera renders.
        expected: u32,
    },
    /// A georeferenced raster whose pixels are not square: one metres per
    /// pixel cannot describe it.
    #[error("pixels are {width} x {height} map units, not square")]
    NonSquarePixels {
        /// Pixel width, map units.
        width: f64,
        /// Pixel height, map units.
        height: f64,
    },
    /// A raster whose ground sampling is unknown: no georeference (or one
    /// in degrees) and no metres per pixel given.
    #[error("{}", match epsg { Some(code) => format!("the raster is in a geographic CRS (EPSG:{code}, degrees): give its metres per pixel"), None => "the raster has no georeferencing: give its metres per pixel".to_string() })]
    NoGroundSampling {
        /// The geographic CRS, if that is why.
        epsg: Option<u16>,
    },
}
