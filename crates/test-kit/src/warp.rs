//! Known warps about the image centre `c = ((w − 1)/2, (h − 1)/2)`.

/// A known motion: the feature at reference point `p` appears in the live
/// image at `c + m·(p − c) + t`, `c` the centre of a square image.
#[derive(Clone, Copy, Debug)]
pub struct Motion {
    /// The linear part `m`.
    pub m: [[f64; 2]; 2],
    /// The translation `t`, pixels.
    pub t: [f64; 2],
    /// The centre `c`, pixels.
    pub centre: [f64; 2],
}

impl Motion {
    /// A shift by `(tx, ty)` pixels of a `size × size` image.
    pub fn translation(tx: f64, ty: f64, size: u32) -> Self {
        Self::similarity(1.0, 0.0, tx, ty, size)
    }

    /// Zoom `scale` and rotation `degrees` about the centre of a
    /// `size × size` image, then a shift by `(tx, ty)`.
    pub fn similarity(scale: f64, degrees: f64, tx: f64, ty: f64, size: u32) -> Self {
        let (s, c) = degrees.to_radians().sin_cos();
        let centre = (f64::from(size) - 1.0) / 2.0;
        Self {
            m: [[scale * c, -scale * s], [scale * s, scale * c]],
            t: [tx, ty],
            centre: [centre, centre],
        }
    }

    /// Where reference point `(x, y)` goes.
    pub fn forward(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        (
            self.centre[0] + self.m[0][0] * dx + self.m[0][1] * dy + self.t[0],
            self.centre[1] + self.m[1][0] * dx + self.m[1][1] * dy + self.t[1],
        )
    }

    /// Which reference point lands on live pixel `(x, y)`.
    pub fn inverse(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (
            x - self.centre[0] - self.t[0],
            y - self.centre[1] - self.t[1],
        );
        let det = self.m[0][0] * self.m[1][1] - self.m[0][1] * self.m[1][0];
        (
            self.centre[0] + (self.m[1][1] * dx - self.m[0][1] * dy) / det,
            self.centre[1] + (-self.m[1][0] * dx + self.m[0][0] * dy) / det,
        )
    }

    /// The true displacement of reference point `(x, y)`.
    pub fn displacement(&self, x: f64, y: f64) -> (f64, f64) {
        let (fx, fy) = self.forward(x, y);
        (fx - x, fy - y)
    }
}

/// The pixel-coordinate warp of a map given in coordinates centred on an
/// `n × n` image: pixel `(x, y)` → `centred(x − c, y − c) + c`, `c = (n − 1)/2`.
/// With `centred` the inverse of a centred affine (motion-model's
/// convention), [`crate::Texture::render`] gives the live image of that
/// affine.
pub fn about_centre(
    n: u32,
    centred: impl Fn(f64, f64) -> (f64, f64),
) -> impl Fn(f64, f64) -> (f64, f64) {
    let c = (f64::from(n) - 1.0) / 2.0;
    move |x, y| {
        let (u, v) = centred(x - c, y - c);
        (u + c, v + c)
    }
}

#[cfg(test)]
mod tests {
    use super::{Motion, about_centre};

    #[test]
    fn inverse_undoes_forward() {
        let motion = Motion::similarity(1.04, 3.0, 2.5, -1.5, 128);
        let (x, y) = motion.forward(17.0, 90.0);
        let (u, v) = motion.inverse(x, y);
        assert!((u - 17.0).abs() < 1e-9 && (v - 90.0).abs() < 1e-9);
    }

    #[test]
    fn about_centre_keeps_the_centre() {
        let warp = about_centre(65, |x, y| (2.0 * x, 2.0 * y));
        assert_eq!(warp(32.0, 32.0), (32.0, 32.0));
        assert_eq!(warp(33.0, 32.0), (34.0, 32.0));
    }
}
