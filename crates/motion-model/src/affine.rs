//! The six-parameter affine motion (paper eq. 8).

/// `u(x, y) = a1·x + a2·y + a3`, `v(x, y) = a4·x + a5·y + a6`: the flow from
/// reference to live, with `x`, `y` in source pixels relative to the image
/// centre `((w − 1)/2, (h − 1)/2)`. Stored as `a = [a1, …, a6]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Affine {
    /// `[a1, a2, a3, a4, a5, a6]`.
    pub a: [f64; 6],
}

impl Affine {
    /// No motion.
    #[must_use]
    pub fn identity() -> Self {
        Self::default()
    }

    /// The flow `(u, v)` at centred coordinates `(x, y)`.
    #[must_use]
    pub fn flow_at(&self, x: f64, y: f64) -> (f64, f64) {
        let a = &self.a;
        (a[0] * x + a[1] * y + a[2], a[3] * x + a[4] * y + a[5])
    }

    /// Where the reference point `(x, y)` (centred) lands in the live image.
    #[must_use]
    pub fn map_point(&self, x: f64, y: f64) -> (f64, f64) {
        let (u, v) = self.flow_at(x, y);
        (x + u, y + v)
    }

    /// Isotropic scale `s = 1 + (a1 + a5)/2` (live size / reference size).
    #[must_use]
    pub fn scale(&self) -> f64 {
        1.0 + (self.a[0] + self.a[4]) / 2.0
    }

    /// Rotation of the live image against the reference, radians
    /// (`atan2(a4 − a2, 2 + a1 + a5)`, positive from +x toward +y).
    #[must_use]
    pub fn rotation_rad(&self) -> f64 {
        (self.a[3] - self.a[1]).atan2(2.0 + self.a[0] + self.a[4])
    }

    /// Translation `(a3, a6)` in source pixels: the flow at the image centre.
    #[must_use]
    pub fn translation(&self) -> (f64, f64) {
        (self.a[2], self.a[5])
    }
}
