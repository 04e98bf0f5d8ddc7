//! Closed-polygon geometry of the shape indices: arc-length resampling, periodic Gaussian smoothing,
//! area moments, convex hull and the circumscribed and inscribed circles.
//!
//! A polygon is a slice of `[x, y]` vertices, closed implicitly (the first vertex is not repeated),
//! counter-clockwise for the functions that say so.

pub type Pt = [f64; 2];

#[inline]
fn next<T: Copy>(c: &[T], i: usize) -> T {
    c[if i + 1 == c.len() { 0 } else { i + 1 }]
}

/// `n` points at equal arc-length steps `P / n` from the first vertex, interpolated linearly along the
/// edges (as `pavedem.shape.geometry.resample`, with `np.interp`'s formula).
pub fn resample(c: &[Pt], n: usize) -> Vec<Pt> {
    let k = c.len();
    let mut s = Vec::with_capacity(k + 1);
    s.push(0.0);
    for i in 0..k {
        let (a, b) = (c[i], next(c, i));
        s.push(s[i] + (b[0] - a[0]).hypot(b[1] - a[1]));
    }
    let step = s[k] / n as f64;
    let mut j = 0;
    (0..n)
        .map(|i| {
            let t = i as f64 * step;
            while j + 1 < k && s[j + 1] <= t {
                j += 1;
            }
            let (a, b) = (c[j], next(c, j));
            let ds = s[j + 1] - s[j];
            let f = |u: f64, v: f64| {
                if ds > 0.0 {
                    (v - u) / ds * (t - s[j]) + u
                } else {
                    u
                }
            };
            [f(a[0], b[0]), f(a[1], b[1])]
        })
        .collect()
}

/// Periodic Gaussian smoothing of an equally spaced closed polygon (`sigma` in points), as
/// `scipy.ndimage.gaussian_filter1d(c, sigma, axis=0, mode="wrap")`: radius `int(4 sigma + 0.5)`,
/// normalised weights, the symmetric sum taken from the outermost pair inwards.
pub fn smooth(c: &[Pt], sigma: f64) -> Vec<Pt> {
    if sigma <= 0.0 {
        return c.to_vec();
    }
    let r = (4.0 * sigma + 0.5) as usize;
    let g = -0.5 / (sigma * sigma);
    let mut w: Vec<f64> = (0..=r).map(|j| (g * (j * j) as f64).exp()).collect();
    let total = w[0] + 2.0 * w[1..].iter().sum::<f64>();
    w.iter_mut().for_each(|v| *v /= total);
    let n = c.len() as isize;
    let at = |i: isize| c[i.rem_euclid(n) as usize];
    (0..n)
        .map(|i| {
            let mut s = [c[i as usize][0] * w[0], c[i as usize][1] * w[0]];
            for j in (1..=r).rev() {
                let (a, b) = (at(i - j as isize), at(i + j as isize));
                s[0] += (a[0] + b[0]) * w[j];
                s[1] += (a[1] + b[1]) * w[j];
            }
            s
        })
        .collect()
}

/// Length of the closed polygon.
pub fn perimeter(c: &[Pt]) -> f64 {
    (0..c.len())
        .map(|i| {
            let (a, b) = (c[i], next(c, i));
            (b[0] - a[0]).hypot(b[1] - a[1])
        })
        .sum()
}

/// Shoelace area, positive for a counter-clockwise polygon.
pub fn signed_area(c: &[Pt]) -> f64 {
    0.5 * (0..c.len())
        .map(|i| {
            let (a, b) = (c[i], next(c, i));
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
}

/// Area and area centroid of a counter-clockwise polygon.
pub fn centroid(c: &[Pt]) -> (f64, Pt) {
    let a = signed_area(c);
    let (mut gx, mut gy) = (0.0, 0.0);
    for i in 0..c.len() {
        let (p, q) = (c[i], next(c, i));
        let cr = p[0] * q[1] - q[0] * p[1];
        gx += (p[0] + q[0]) * cr;
        gy += (p[1] + q[1]) * cr;
    }
    (a, [gx / (6.0 * a), gy / (6.0 * a)])
}

/// Area, centroid and the central second moments of area per unit area `[ixx, iyy, ixy]`
/// (`ixx = mean of x^2` over the area, x from the centroid) of a counter-clockwise polygon.
pub fn moments(c: &[Pt]) -> (f64, Pt, [f64; 3]) {
    let (a, g) = centroid(c);
    let (mut ixx, mut iyy, mut ixy) = (0.0, 0.0, 0.0);
    for i in 0..c.len() {
        let (p, q) = (c[i], next(c, i));
        let (x, y, xn, yn) = (p[0] - g[0], p[1] - g[1], q[0] - g[0], q[1] - g[1]);
        let cr = x * yn - xn * y;
        ixx += cr * (x * x + x * xn + xn * xn);
        iyy += cr * (y * y + y * yn + yn * yn);
        ixy += cr * (x * yn + 2.0 * x * y + 2.0 * xn * yn + xn * y);
    }
    (a, g, [ixx / 12.0 / a, iyy / 12.0 / a, ixy / 24.0 / a])
}

#[inline]
fn cross(o: Pt, a: Pt, b: Pt) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Convex hull, counter-clockwise, without collinear vertices (Andrew's monotone chain).
pub fn convex_hull(c: &[Pt]) -> Vec<Pt> {
    let mut p = c.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    // lower chain left to right, then upper chain right to left; each chain's last point starts the next
    let mut h: Vec<Pt> = Vec::with_capacity(2 * p.len());
    let push = |h: &mut Vec<Pt>, q: Pt, floor: usize| {
        while h.len() >= floor + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
            h.pop();
        }
        h.push(q);
    };
    p.iter().for_each(|&q| push(&mut h, q, 0));
    h.pop();
    let floor = h.len();
    p.iter().rev().for_each(|&q| push(&mut h, q, floor));
    h.pop();
    h
}

/// Radius of the smallest circle holding all points (Welzl's incremental algorithm; exact up to
/// rounding). The points are taken in a fixed pseudo-random order, which keeps the expected work
/// linear (hull vertices in order are its worst case). Points on the circle within a relative `1e-12`
/// count as inside.
pub fn enclosing_radius(p: &[Pt]) -> f64 {
    if p.is_empty() {
        return 0.0;
    }
    let mut p = p.to_vec();
    let mut state = 0x9e37_79b9_7f4a_7c15u64; // fixed seed: the same order, hence the same result, every run
    for i in (1..p.len()).rev() {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        p.swap(i, ((state >> 33) % (i as u64 + 1)) as usize);
    }
    let inside = |c: (Pt, f64), q: Pt| (q[0] - c.0[0]).hypot(q[1] - c.0[1]) <= c.1 * (1.0 + 1e-12);
    let two = |a: Pt, b: Pt| {
        (
            [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0],
            (a[0] - b[0]).hypot(a[1] - b[1]) / 2.0,
        )
    };
    let three = |a: Pt, b: Pt, q: Pt| {
        let (bx, by, cx, cy) = (b[0] - a[0], b[1] - a[1], q[0] - a[0], q[1] - a[1]);
        let d = 2.0 * (bx * cy - by * cx);
        if d.abs() <= 1e-14 * (bx * bx + by * by + cx * cx + cy * cy) {
            // collinear: the circle on the two points farthest apart
            return [two(a, b), two(a, q), two(b, q)]
                .into_iter()
                .max_by(|u, v| u.1.total_cmp(&v.1))
                .unwrap();
        }
        let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
        let (ux, uy) = ((cy * b2 - by * c2) / d, (bx * c2 - cx * b2) / d);
        ([a[0] + ux, a[1] + uy], ux.hypot(uy))
    };
    let mut c = (p[0], 0.0);
    for i in 1..p.len() {
        if inside(c, p[i]) {
            continue;
        }
        c = (p[i], 0.0);
        for j in 0..i {
            if inside(c, p[j]) {
                continue;
            }
            c = two(p[i], p[j]);
            for k in 0..j {
                if !inside(c, p[k]) {
                    c = three(p[i], p[j], p[k]);
                }
            }
        }
    }
    c.1
}

/// Edges of a closed polygon laid out for the distance and inside tests of [`inscribed_radius`]: start
/// point, edge vector and inverse squared length, padded to a multiple of [`LANES`] with zero-length
/// edges at the first vertex (they add its distance, never a crossing).
struct Edges {
    ax: Vec<f64>,
    ay: Vec<f64>,
    ex: Vec<f64>,
    ey: Vec<f64>,
    inv: Vec<f64>,
}

const LANES: usize = 4;

impl Edges {
    fn new(c: &[Pt]) -> Self {
        let k = c.len().div_ceil(LANES) * LANES;
        let mut e = Edges {
            ax: Vec::with_capacity(k),
            ay: Vec::with_capacity(k),
            ex: Vec::with_capacity(k),
            ey: Vec::with_capacity(k),
            inv: Vec::with_capacity(k),
        };
        for i in 0..k {
            let (a, b) = if i < c.len() {
                (c[i], next(c, i))
            } else {
                (c[0], c[0])
            };
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l2 = dx * dx + dy * dy;
            e.ax.push(a[0]);
            e.ay.push(a[1]);
            e.ex.push(dx);
            e.ey.push(dy);
            e.inv.push(if l2 > 0.0 { 1.0 / l2 } else { 0.0 });
        }
        e
    }

    /// Distance from `(x, y)` to the outline, positive inside (even-odd rule), negative outside.
    /// Branch-free, `LANES` edges at a time, so it vectorises.
    #[inline(always)]
    fn signed_distance(&self, x: f64, y: f64) -> f64 {
        let mut d2 = [f64::INFINITY; LANES];
        let mut crossings = [0u32; LANES];
        let lanes = |v: &[f64], b: usize| -> [f64; LANES] { v[b..b + LANES].try_into().unwrap() };
        for b in (0..self.ax.len()).step_by(LANES) {
            let (ax, ay, ex, ey, inv) = (
                lanes(&self.ax, b),
                lanes(&self.ay, b),
                lanes(&self.ex, b),
                lanes(&self.ey, b),
                lanes(&self.inv, b),
            );
            for l in 0..LANES {
                let (px, py) = (x - ax[l], y - ay[l]);
                let t = ((px * ex[l] + py * ey[l]) * inv[l]).clamp(0.0, 1.0);
                let (dx, dy) = (px - t * ex[l], py - t * ey[l]);
                let v = dx * dx + dy * dy;
                d2[l] = if v < d2[l] { v } else { d2[l] };
                // the ray to +x crosses the edge: its ends straddle y and the crossing lies right of x
                // (px < ex py / ey, multiplied by ey^2 > 0)
                let straddles = (py < 0.0) != (py - ey[l] < 0.0);
                crossings[l] += (straddles & ((px * ey[l] - ex[l] * py) * ey[l] < 0.0)) as u32;
            }
        }
        let d = d2.iter().fold(f64::INFINITY, |m, &v| m.min(v)).sqrt();
        if crossings.iter().sum::<u32>() % 2 == 1 {
            d
        } else {
            -d
        }
    }
}

/// Radius of the largest circle inside the polygon, within `tol` of the true value (the
/// pole-of-inaccessibility search of Mapbox's polylabel, as GEOS's `MaximumInscribedCircle`): square
/// cells, best first by the largest distance a cell could hold, split until none can beat the best
/// found by more than `tol`.
pub fn inscribed_radius(c: &[Pt], tol: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above)
        return unsafe { inscribed_radius_avx2(c, tol) };
    }
    inscribed_radius_body(c, tol)
}

/// The same code compiled for AVX2 (wider vectors for the distance loop; no fused multiply-add, so the
/// same results).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn inscribed_radius_avx2(c: &[Pt], tol: f64) -> f64 {
    inscribed_radius_body(c, tol)
}

#[inline(always)]
fn inscribed_radius_body(c: &[Pt], tol: f64) -> f64 {
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for q in c {
        (x0, y0, x1, y1) = (x0.min(q[0]), y0.min(q[1]), x1.max(q[0]), y1.max(q[1]));
    }
    let size = (x1 - x0).min(y1 - y0);
    if size.is_nan() || size <= 0.0 {
        return 0.0;
    }
    let edges = Edges::new(c);
    // a cell: (potential = d + h sqrt 2, d, x, y, h)
    let cell = |x: f64, y: f64, h: f64| {
        let d = edges.signed_distance(x, y);
        Cell((d + h * std::f64::consts::SQRT_2, d, x, y, h))
    };
    let mut heap = std::collections::BinaryHeap::new();
    let h = size / 2.0;
    let mut y = y0;
    while y < y1 {
        let mut x = x0;
        while x < x1 {
            heap.push(cell(x + h, y + h, h));
            x += size;
        }
        y += size;
    }
    let (_, g) = centroid(c);
    let mut best = edges
        .signed_distance(g[0], g[1])
        .max(edges.signed_distance((x0 + x1) / 2.0, (y0 + y1) / 2.0));
    while let Some(Cell((pot, d, x, y, h))) = heap.pop() {
        best = best.max(d);
        if pot - best <= tol {
            break; // the heap is ordered by potential: no other cell can do better
        }
        let h2 = h / 2.0;
        for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
            heap.push(cell(x + sx * h2, y + sy * h2, h2));
        }
    }
    best.max(0.0)
}

/// Heap entry ordered by potential.
struct Cell((f64, f64, f64, f64, f64));

impl PartialEq for Cell {
    fn eq(&self, o: &Self) -> bool {
        self.0 .0 == o.0 .0
    }
}
impl Eq for Cell {}
impl PartialOrd for Cell {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Cell {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0 .0.total_cmp(&o.0 .0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(n: usize, r: f64) -> Vec<Pt> {
        (0..n)
            .map(|i| {
                let t = i as f64 * std::f64::consts::TAU / n as f64;
                [r * t.cos(), r * t.sin()]
            })
            .collect()
    }

    #[test]
    fn a_rectangle_s_moments_hull_and_circles() {
        let c = vec![[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, 2.0], [0.0, 2.0]];
        let (a, g, m) = moments(&c);
        assert_eq!((a, g), (8.0, [2.0, 1.0]));
        assert!(
            (m[0] - 16.0 / 12.0).abs() < 1e-14
                && (m[1] - 4.0 / 12.0).abs() < 1e-14
                && m[2].abs() < 1e-14
        );
        assert_eq!(
            convex_hull(&c),
            vec![[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]]
        ); // collinear [2, 2] dropped
        assert!((enclosing_radius(&c) - 5f64.sqrt()).abs() < 1e-14);
        assert!((inscribed_radius(&c, 1e-6) - 1.0).abs() <= 1e-6);
        assert!((perimeter(&c) - 12.0).abs() < 1e-14);
    }

    #[test]
    fn resampling_and_smoothing_a_circle() {
        let c = resample(&circle(400, 1.0), 100);
        assert_eq!(c.len(), 100);
        assert_eq!(c[0], [1.0, 0.0]);
        assert!(c.iter().all(|p| (p[0].hypot(p[1]) - 1.0).abs() < 1e-3));
        // smoothing shrinks a circle (by exp(-(2 pi sigma / n)^2 / 2) in radius) and keeps it centred; the weights sum to one
        let s = smooth(&c, 3.0);
        let (a, g, _) = moments(&s);
        assert!(
            g[0].abs() < 1e-12
                && g[1].abs() < 1e-12
                && a < signed_area(&c)
                && a > 0.9 * signed_area(&c)
        );
        let line = vec![[2.0, 3.0]; 7];
        assert!(smooth(&line, 10.0)
            .iter()
            .all(|p| (p[0] - 2.0).abs() < 1e-14 && (p[1] - 3.0).abs() < 1e-14));
    }

    #[test]
    fn an_l_shape_s_inscribed_circle() {
        // L of two 1 x 3 arms: the circle in the corner touches both outer edges and the inner corner
        // (1, 1), radius r with sqrt 2 (1 - r) = r, i.e. 2 - sqrt 2
        let c = vec![
            [0.0, 0.0],
            [3.0, 0.0],
            [3.0, 1.0],
            [1.0, 1.0],
            [1.0, 3.0],
            [0.0, 3.0],
        ];
        let r = inscribed_radius(&c, 1e-9);
        assert!((r - (2.0 - 2f64.sqrt())).abs() <= 1e-9, "{r}");
        assert!((inscribed_radius(&circle(720, 2.0), 1e-6) - 2.0).abs() < 1e-4);
    }
}
