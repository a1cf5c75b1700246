//! Buildings: rotated, anti-aliased rectangles (roofs and their shadows).

pub(super) struct Building {
    pub(super) centre: [f32; 2],
    pub(super) half: [f32; 2],
    pub(super) angle: f32,
    pub(super) tone: f32,
}

/// Paint a rotated rectangle (anti-aliased) with `tone` at opacity `alpha`.
pub(super) fn paint_rectangle(
    plane: &mut [f32],
    width: usize,
    height: usize,
    b: &Building,
    shift: [f32; 2],
    tone: f32,
    alpha: f32,
) {
    let (sin, cos) = b.angle.sin_cos();
    let c = [b.centre[0] + shift[0], b.centre[1] + shift[1]];
    let reach = (b.half[0] * b.half[0] + b.half[1] * b.half[1]).sqrt() + 1.0;
    let x0 = (c[0] - reach).floor().max(0.0) as usize;
    let y0 = (c[1] - reach).floor().max(0.0) as usize;
    let x1 = ((c[0] + reach).ceil().max(0.0) as usize).min(width);
    let y1 = ((c[1] + reach).ceil().max(0.0) as usize).min(height);
    for y in y0..y1 {
        for x in x0..x1 {
            let r = [x as f32 - c[0], y as f32 - c[1]];
            let u = cos * r[0] + sin * r[1];
            let v = -sin * r[0] + cos * r[1];
            let coverage = (b.half[0] + 0.5 - u.abs()).clamp(0.0, 1.0)
                * (b.half[1] + 0.5 - v.abs()).clamp(0.0, 1.0);
            if coverage > 0.0 {
                let value = &mut plane[y * width + x];
                *value += alpha * coverage * (tone - *value);
            }
        }
    }
}
