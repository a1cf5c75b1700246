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

impl Affine {
    /// The affine of a similarity `x' = s·R(θ)·x + t` (centred coordinates):
    /// `a1 = a5 = s·cos θ − 1`, `a4 = −a2 = s·sin θ`, `(a3, a6) = t`.
    #[must_use]
    pub fn from_similarity(scale: f64, rotation_rad: f64, tx: f64, ty: f64) -> Self {
        let (sin, cos) = rotation_rad.sin_cos();
        Self {
            a: [
                scale * cos - 1.0,
                -scale * sin,
                tx,
                scale * sin,
                scale * cos - 1.0,
                ty,
            ],
        }
    }

    /// The map `x' = M·x + t` as `(M, t)`, with `M = I + [[a1, a2], [a4, a5]]`.
    #[must_use]
    pub fn matrix(&self) -> ([[f64; 2]; 2], [f64; 2]) {
        let a = &self.a;
        ([[1.0 + a[0], a[1]], [a[3], 1.0 + a[4]]], [a[2], a[5]])
    }

    /// The affine whose map is `x' = M·x + t`.
    #[must_use]
    pub fn from_matrix(m: [[f64; 2]; 2], t: [f64; 2]) -> Self {
        Self {
            a: [m[0][0] - 1.0, m[0][1], t[0], m[1][0], m[1][1] - 1.0, t[1]],
        }
    }

    /// `self ∘ inner`: the map that applies `inner` first, then `self`.
    #[must_use]
    pub fn compose(&self, inner: &Affine) -> Self {
        let (ma, ta) = self.matrix();
        let (mb, tb) = inner.matrix();
        let mut m = [[0.0; 2]; 2];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, value) in row.iter_mut().enumerate() {
                *value = ma[i][0] * mb[0][j] + ma[i][1] * mb[1][j];
            }
        }
        let t = [
            ma[0][0] * tb[0] + ma[0][1] * tb[1] + ta[0],
            ma[1][0] * tb[0] + ma[1][1] * tb[1] + ta[1],
        ];
        Self::from_matrix(m, t)
    }

    /// The inverse map, or `None` when `M` is singular (|det M| ≤ 1e-12) or
    /// not finite. Closed form for the 2×2 block.
    #[must_use]
    pub fn inverse(&self) -> Option<Self> {
        let (m, t) = self.matrix();
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        if !det.is_finite() || det.abs() <= 1e-12 {
            return None;
        }
        let mi = [
            [m[1][1] / det, -m[0][1] / det],
            [-m[1][0] / det, m[0][0] / det],
        ];
        let ti = [
            -(mi[0][0] * t[0] + mi[0][1] * t[1]),
            -(mi[1][0] * t[0] + mi[1][1] * t[1]),
        ];
        Some(Self::from_matrix(mi, ti))
    }

    /// Scale of the similarity part, `|((2 + a1 + a5)/2, (a4 − a2)/2)|`; equals
    /// [`Affine::scale`] when the rotation is zero, and the true scale of a
    /// rotated similarity otherwise.
    #[must_use]
    pub fn similarity_scale(&self) -> f64 {
        let c = (2.0 + self.a[0] + self.a[4]) / 2.0;
        let s = (self.a[3] - self.a[1]) / 2.0;
        c.hypot(s)
    }

    /// Largest displacement `|flow|` over the four corners of a box of
    /// half-sizes `(half_w, half_h)` around the centre (a flow is affine, so
    /// its magnitude over the box peaks at a corner).
    #[must_use]
    pub fn max_corner_flow(&self, half_w: f64, half_h: f64) -> f64 {
        let mut max = 0.0_f64;
        for (x, y) in [
            (-half_w, -half_h),
            (half_w, -half_h),
            (-half_w, half_h),
            (half_w, half_h),
        ] {
            let (u, v) = self.flow_at(x, y);
            max = max.max(u.hypot(v));
        }
        max
    }

    /// Whether all six parameters are finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.a.iter().all(|v| v.is_finite())
    }
}
