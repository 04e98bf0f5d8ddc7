//! Outline measures of `pavedem.shape.indices` that loop over angles x points: polar radii (Masad's
//! radius method), caliper (Feret) dimensions and the 2D sieve square. The same float64 operations as
//! the numpy versions, without their temporaries; cosines and sines come from the caller, so the
//! angles are numpy's to the bit.

/// Centroid-to-boundary radius along each direction `(cos[m], sin[m])` from `p`: the farthest crossing
/// of the ray with an edge of the closed polygon `c` (x, y pairs). A direction with no crossing (a
/// centre outside a strongly concave outline) gets the largest point distance from `p`.
pub fn polar_radii(c: &[[f64; 2]], p: [f64; 2], cos: &[f64], sin: &[f64]) -> Vec<f64> {
    let k = c.len();
    let a: Vec<[f64; 2]> = c.iter().map(|q| [q[0] - p[0], q[1] - p[1]]).collect();
    let e: Vec<[f64; 2]> = (0..k).map(|i| { let n = c[(i + 1) % k]; [n[0] - c[i][0], n[1] - c[i][1]] }).collect();
    let t_num: Vec<f64> = (0..k).map(|i| a[i][0] * e[i][1] - a[i][1] * e[i][0]).collect();
    let mut r = vec![f64::NEG_INFINITY; cos.len()];
    for (m, (&u0, &u1)) in cos.iter().zip(sin).enumerate() {
        let mut best = f64::NEG_INFINITY;
        for i in 0..k {
            let den = u0 * e[i][1] - u1 * e[i][0];
            let s_num = a[i][0] * u1 - a[i][1] * u0;
            let (t, s) = (t_num[i] / den, s_num / den);
            if den.abs() > 1e-15 && (0.0..1.0).contains(&s) && t > 0.0 && t > best {
                best = t;
            }
        }
        r[m] = best;
    }
    if r.iter().any(|v| !v.is_finite()) {
        let far = a.iter().map(|q| q[0].hypot(q[1])).fold(f64::NEG_INFINITY, f64::max);
        r.iter_mut().filter(|v| !v.is_finite()).for_each(|v| *v = far);
    }
    r
}

/// Caliper dimensions of a convex polygon: (largest vertex distance, minimum width over the edge
/// directions, extent along the minimum-width edge).
pub fn feret(h: &[[f64; 2]]) -> (f64, f64, f64) {
    let n = h.len();
    let mut d2 = 0f64;
    for a in h {
        for b in h {
            let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
            d2 = d2.max(dx * dx + dy * dy);
        }
    }
    let (mut best_w, mut best_k) = (f64::INFINITY, 0usize);
    let dirs: Vec<[f64; 2]> = (0..n)
        .map(|i| { let (dx, dy) = (h[(i + 1) % n][0] - h[i][0], h[(i + 1) % n][1] - h[i][1]); let l = dx.hypot(dy); [dx / l, dy / l] })
        .collect();
    for (k, e) in dirs.iter().enumerate() {
        let (nx, ny) = (-e[1], e[0]);
        let (lo, hi) = extent(h, nx, ny);
        if hi - lo < best_w {
            (best_w, best_k) = (hi - lo, k);
        }
    }
    let (lo, hi) = extent(h, dirs[best_k][0], dirs[best_k][1]);
    (d2.sqrt(), best_w, hi - lo)
}

fn extent(h: &[[f64; 2]], ux: f64, uy: f64) -> (f64, f64) {
    h.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| { let v = q[0] * ux + q[1] * uy; (lo.min(v), hi.max(v)) })
}

/// Side of the smallest axis-aligned square holding the polygon `h` rotated by each angle
/// `(cos[m], sin[m])`: `max(width_x, width_y)` of the rotated points.
pub fn square_sides(h: &[[f64; 2]], cos: &[f64], sin: &[f64]) -> Vec<f64> {
    cos.iter()
        .zip(sin)
        .map(|(&cs, &sn)| {
            let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
            for q in h {
                let (px, py) = (q[0] * cs - q[1] * sn, q[0] * sn + q[1] * cs);
                (x0, x1, y0, y1) = (x0.min(px), x1.max(px), y0.min(py), y1.max(py));
            }
            (x1 - x0).max(y1 - y0)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<[f64; 2]> {
        vec![[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
    }

    #[test]
    fn a_square_s_radii_calipers_and_sieve_side() {
        let s = 0.5f64.sqrt();
        let r = polar_radii(&square(), [0.0, 0.0], &[1.0, s, 0.0], &[0.0, s, 1.0]);
        assert!((r[0] - 1.0).abs() < 1e-15 && (r[1] - 2f64.sqrt()).abs() < 1e-12 && (r[2] - 1.0).abs() < 1e-15);
        let (fmax, fmin, len) = feret(&square());
        assert!((fmax - 8f64.sqrt()).abs() < 1e-15 && fmin == 2.0 && len == 2.0);
        let sides = square_sides(&square(), &[1.0, s], &[0.0, s]);
        assert_eq!(sides[0], 2.0);
        assert!((sides[1] - 8f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn a_ray_that_misses_takes_the_farthest_point() {
        // a thin crescent-like polygon whose centre lies outside it
        let c = vec![[1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0]];
        let r = polar_radii(&c, [0.0, 0.0], &[-1.0], &[0.0]);
        assert!((r[0] - 5f64.sqrt()).abs() < 1e-15);
    }
}
