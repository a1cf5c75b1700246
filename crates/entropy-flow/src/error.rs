//! The crate's one error type.

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FlowError {
    /// Reference and live planes differ in size.
    #[error("planes differ in size: reference {reference_w}x{reference_h}, live {live_w}x{live_h}")]
    SizeMismatch {
        /// Reference width.
        reference_w: u32,
        /// Reference height.
        reference_h: u32,
        /// Live width.
        live_w: u32,
        /// Live height.
        live_h: u32,
    },
    /// Reference and live planes map back to their sources differently (they
    /// come from different transforms or different source sizes).
    #[error(
        "planes map back differently: reference origin {reference_origin:?} step {reference_step:?} source {reference_source:?}, live origin {live_origin:?} step {live_step:?} source {live_source:?}"
    )]
    MapMismatch {
        /// Reference map origin.
        reference_origin: [f64; 2],
        /// Reference map step.
        reference_step: [f64; 2],
        /// Reference source size.
        reference_source: [u32; 2],
        /// Live map origin.
        live_origin: [f64; 2],
        /// Live map step.
        live_step: [f64; 2],
        /// Live source size.
        live_source: [u32; 2],
    },
    /// The plane is smaller than one Lucas–Kanade window.
    #[error(
        "plane {width}x{height} is smaller than the {window}x{window} window (radius {radius})"
    )]
    PlaneTooSmall {
        /// Plane width.
        width: u32,
        /// Plane height.
        height: u32,
        /// Window side, `2·radius + 1`.
        window: usize,
        /// Window radius.
        radius: usize,
    },
    /// The coarsest pyramid level would be smaller than one window.
    #[error(
        "{levels} pyramid levels are too many for a {width}x{height} plane with window radius {radius} (at most {max_levels})"
    )]
    PyramidTooDeep {
        /// Levels asked for.
        levels: usize,
        /// Plane width.
        width: u32,
        /// Plane height.
        height: u32,
        /// Window radius.
        radius: usize,
        /// The most levels this plane allows.
        max_levels: usize,
    },
    /// A NaN or infinite sample in one of the planes.
    #[error("non-finite sample in the {plane} plane at pixel ({x}, {y})")]
    NonFinite {
        /// `"reference"` or `"live"`.
        plane: &'static str,
        /// Column.
        x: u32,
        /// Row.
        y: u32,
    },
    /// A configuration parameter outside its domain.
    #[error("invalid Lucas–Kanade parameter {name} = {value}: {expected}")]
    InvalidParameter {
        /// Field name in [`LkConfig`](crate::LkConfig).
        name: &'static str,
        /// The value given.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
}
