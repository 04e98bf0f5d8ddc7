//! Outline measures of `pavedem.shape.indices` that loop over angles x points: polar radii (Masad's
//! radius method), caliper (Feret) dimensions and the 2D sieve square. The caliper measures walk the
//! convex hull with rotating calipers (Shamos 1978; Toussaint 1983): the extreme vertex in a direction
//! moves monotonically round a convex polygon as the direction turns, so each scan is linear in the
//! number of vertices.

/// Centroid-to-boundary radius along each direction `(cos[m], sin[m])` from `p`: the farthest crossing
/// of the ray with an edge of the closed polygon `c` (x, y pairs). A direction with no crossing (a
/// centre outside a strongly concave outline) gets the largest point distance from `p`.
pub fn polar_radii(c: &[[f64; 2]], p: [f64; 2], cos: &[f64], sin: &[f64]) -> Vec<f64> {
    let k = c.len();
    let a: Vec<[f64; 2]> = c.iter().map(|q| [q[0] - p[0], q[1] - p[1]]).collect();
    let e: Vec<[f64; 2]> = (0..k)
        .map(|i| {
            let n = c[(i + 1) % k];
            [n[0] - c[i][0], n[1] - c[i][1]]
        })
        .collect();
    let t_num: Vec<f64> = (0..k)
        .map(|i| a[i][0] * e[i][1] - a[i][1] * e[i][0])
        .collect();
    let mut r = vec![f64::NEG_INFINITY; cos.len()];
    for (m, (&u0, &u1)) in cos.iter().zip(sin).enumerate() {
        let mut best = f64::NEG_INFINITY;
        for i in 0..k {
            // the ray p + t u meets edge i at its fraction s = s_num / den, t = t_num / den: test
            // 0 <= s < 1 and t > 0 without dividing, divide only for a crossing
            let den = u0 * e[i][1] - u1 * e[i][0];
            let s_num = a[i][0] * u1 - a[i][1] * u0;
            let hit = if den > 1e-15 {
                s_num >= 0.0 && s_num < den && t_num[i] > 0.0
            } else if den < -1e-15 {
                s_num <= 0.0 && s_num > den && t_num[i] < 0.0
            } else {
                false
            };
            if hit {
                best = best.max(t_num[i] / den);
            }
        }
        r[m] = best;
    }
    if r.iter().any(|v| !v.is_finite()) {
        let far = a
            .iter()
            .map(|q| q[0].hypot(q[1]))
            .fold(f64::NEG_INFINITY, f64::max);
        r.iter_mut()
            .filter(|v| !v.is_finite())
            .for_each(|v| *v = far);
    }
    r
}

#[inline]
fn dot(q: [f64; 2], ux: f64, uy: f64) -> f64 {
    q[0] * ux + q[1] * uy
}

/// From vertex `k`, step round the convex polygon by `dir` (1: counter-clockwise, n - 1: clockwise)
/// while the projection on `(ux, uy)` grows; for a direction turned a little from the one `k` was
/// extreme in (in the sense of `dir`), this is the new extreme vertex.
#[inline]
fn climb(h: &[[f64; 2]], mut k: usize, dir: usize, ux: f64, uy: f64) -> usize {
    let n = h.len();
    let mut v = dot(h[k], ux, uy);
    loop {
        let j = (k + dir) % n;
        let w = dot(h[j], ux, uy);
        if w <= v {
            return k;
        }
        (k, v) = (j, w);
    }
}

/// The vertex with the largest projection on `(ux, uy)`, by a full pass.
fn extreme(h: &[[f64; 2]], ux: f64, uy: f64) -> usize {
    (0..h.len()).fold(0, |b, i| {
        if dot(h[i], ux, uy) > dot(h[b], ux, uy) {
            i
        } else {
            b
        }
    })
}

/// Caliper dimensions of a convex counter-clockwise polygon without collinear vertices: (largest
/// vertex distance, minimum width over the edge directions, extent along the minimum-width edge).
pub fn feret(h: &[[f64; 2]]) -> (f64, f64, f64) {
    let n = h.len();
    if n < 3 {
        let d = if n == 2 {
            (h[0][0] - h[1][0]).hypot(h[0][1] - h[1][1])
        } else {
            0.0
        };
        return (d, 0.0, d);
    }
    let dist2 = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let (mut d2, mut best_w, mut best_e) = (0f64, f64::INFINITY, (1.0, 0.0));
    let mut j = 0;
    for i in 0..n {
        let (a, b) = (h[i], h[(i + 1) % n]);
        let l = (b[0] - a[0]).hypot(b[1] - a[1]);
        let (ex, ey) = ((b[0] - a[0]) / l, (b[1] - a[1]) / l);
        // the vertex farthest from edge i, along its inward normal (-ey, ex); it moves counter-clockwise
        j = if i == 0 {
            extreme(h, -ey, ex)
        } else {
            climb(h, j, 1, -ey, ex)
        };
        let w = dot(h[j], -ey, ex) - dot(a, -ey, ex);
        if w < best_w {
            (best_w, best_e) = (w, (ex, ey));
        }
        // every diameter is an antipodal pair: the edge's ends with its farthest vertex
        d2 = d2.max(dist2(a, h[j])).max(dist2(b, h[j]));
    }
    let hi = extreme(h, best_e.0, best_e.1);
    let lo = extreme(h, -best_e.0, -best_e.1);
    (
        d2.sqrt(),
        best_w,
        dot(h[hi], best_e.0, best_e.1) - dot(h[lo], best_e.0, best_e.1),
    )
}

/// Side of the smallest axis-aligned square holding the convex counter-clockwise polygon `h` rotated
/// by each angle of an increasing sequence: `max(width_x, width_y)` of the rotated points.
fn square_sides(h: &[[f64; 2]], angles: impl Iterator<Item = f64>) -> Vec<f64> {
    // rotated by phi, x = p . (cos, -sin) and y = p . (sin, cos): both directions turn clockwise as phi
    // grows, so their four extreme vertices move clockwise
    let cw = h.len() - 1;
    let mut k: Option<[usize; 4]> = None;
    angles
        .map(|phi| {
            let (sn, cs) = phi.sin_cos();
            let dirs = [(cs, -sn), (-cs, sn), (sn, cs), (-sn, -cs)];
            let idx = match k {
                None => dirs.map(|(ux, uy)| extreme(h, ux, uy)),
                Some(prev) => [0, 1, 2, 3].map(|m| climb(h, prev[m], cw, dirs[m].0, dirs[m].1)),
            };
            k = Some(idx);
            let ext = |m: usize| dot(h[idx[m]], dirs[m].0, dirs[m].1);
            (ext(0) + ext(1)).max(ext(2) + ext(3))
        })
        .collect()
}

/// 2D sieve size: side of the smallest square holding the convex polygon `h` in some orientation. The
/// orientations `0, step, ..., 90 - step` degrees (`step = 90 / n_angles`) are scanned, then 41 around the
/// best one, from one step before to one step after it.
pub fn sieve_size(h: &[[f64; 2]], n_angles: usize) -> f64 {
    if h.len() < 3 {
        return feret(h).0;
    }
    let step = std::f64::consts::FRAC_PI_2 / n_angles as f64;
    let coarse = square_sides(h, (0..n_angles).map(|i| i as f64 * step));
    let k = coarse
        .iter()
        .enumerate()
        .fold(0, |b, (i, &v)| if v < coarse[b] { i } else { b });
    let centre = k as f64 * step;
    square_sides(
        h,
        (0..41).map(|i| centre + (i as f64 * (step / 20.0) - step)),
    )
    .into_iter()
    .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<[f64; 2]> {
        vec![[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
    }

    /// A convex polygon of `n` vertices on an ellipse, rotated by `rot`.
    fn ellipse(n: usize, a: f64, b: f64, rot: f64) -> Vec<[f64; 2]> {
        (0..n)
            .map(|i| {
                let t = i as f64 * std::f64::consts::TAU / n as f64;
                let (x, y) = (a * t.cos(), b * t.sin());
                [x * rot.cos() - y * rot.sin(), x * rot.sin() + y * rot.cos()]
            })
            .collect()
    }

    /// The caliper measures by brute force over all pairs, edges and angles.
    fn brute(h: &[[f64; 2]], angles: &[f64]) -> (f64, f64, Vec<f64>) {
        let n = h.len();
        let mut d2 = 0f64;
        for a in h {
            for b in h {
                d2 = d2.max((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2));
            }
        }
        let width = |ux: f64, uy: f64| {
            let v: Vec<f64> = h.iter().map(|q| dot(*q, ux, uy)).collect();
            v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                - v.iter().cloned().fold(f64::INFINITY, f64::min)
        };
        let w = (0..n)
            .map(|i| {
                let (a, b) = (h[i], h[(i + 1) % n]);
                let l = (b[0] - a[0]).hypot(b[1] - a[1]);
                width(-(b[1] - a[1]) / l, (b[0] - a[0]) / l)
            })
            .fold(f64::INFINITY, f64::min);
        let sides = angles
            .iter()
            .map(|&p| width(p.cos(), -p.sin()).max(width(p.sin(), p.cos())))
            .collect();
        (d2.sqrt(), w, sides)
    }

    #[test]
    fn a_square_s_radii_calipers_and_sieve_side() {
        let s = 0.5f64.sqrt();
        let r = polar_radii(&square(), [0.0, 0.0], &[1.0, s, 0.0], &[0.0, s, 1.0]);
        assert!(
            (r[0] - 1.0).abs() < 1e-15
                && (r[1] - 2f64.sqrt()).abs() < 1e-12
                && (r[2] - 1.0).abs() < 1e-15
        );
        let (fmax, fmin, len) = feret(&square());
        assert!((fmax - 8f64.sqrt()).abs() < 1e-15 && fmin == 2.0 && len == 2.0);
        let sides = square_sides(&square(), [0.0, std::f64::consts::FRAC_PI_4].into_iter());
        assert_eq!(sides[0], 2.0);
        assert!((sides[1] - 8f64.sqrt()).abs() < 1e-12);
        assert_eq!(sieve_size(&square(), 360), 2.0);
    }

    #[test]
    fn rotating_calipers_agree_with_brute_force() {
        let angles: Vec<f64> = (0..400).map(|i| i as f64 * 0.004).collect();
        for (n, a, b, rot) in [
            (7, 3.0, 1.0, 0.3),
            (40, 2.0, 1.5, 1.1),
            (9, 1.0, 1.0, 2.0),
            (180, 4.0, 1.0, -0.7),
        ] {
            let h = ellipse(n, a, b, rot);
            let (fmax, fmin, _) = feret(&h);
            let (bmax, bmin, bsides) = brute(&h, &angles);
            assert!(
                (fmax - bmax).abs() < 1e-12 && (fmin - bmin).abs() < 1e-12,
                "{n}: {fmax} {bmax} {fmin} {bmin}"
            );
            let sides = square_sides(&h, angles.iter().cloned());
            assert!(
                sides
                    .iter()
                    .zip(&bsides)
                    .all(|(s, t)| (s - t).abs() < 1e-12),
                "{n}"
            );
        }
    }

    #[test]
    fn a_ray_that_misses_takes_the_farthest_point() {
        // a thin crescent-like polygon whose centre lies outside it
        let c = vec![[1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0]];
        let r = polar_radii(&c, [0.0, 0.0], &[-1.0], &[0.0]);
        assert!((r[0] - 5f64.sqrt()).abs() < 1e-15);
    }
}
