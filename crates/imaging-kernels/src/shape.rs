//! The shape indices of `pavedem.shape.indices` on one outline: gradient angularity, Masad's radius
//! method, Wadell roundness, elliptic Fourier amplitudes and, in [`measures`], everything the particle
//! table needs in one call. Formulas, sources and conventions are documented in the Python module.

use crate::outline::{feret, polar_radii, sieve_size};
use crate::polygon::{
    convex_hull, enclosing_radius, inscribed_radius, moments, perimeter, signed_area, smooth, Pt,
};

/// Parameters of [`measures`] (`pavedem.shape.indices.ShapeConfig`).
#[derive(Clone, Copy, Debug)]
pub struct Config {
    pub ga_sigma: f64,
    pub form_step_deg: f64,
    pub efd_order: usize,
    pub roundness_sigma: f64,
    /// Tolerance of the inscribed circle as a fraction of `sqrt(area)`.
    pub inscribed_tol: f64,
    /// Orientations of the sieve-square scan over 90 degrees.
    pub sieve_angles: usize,
}

/// Ray directions `0, step, ..., 360 - step` degrees: (angle in radians, cos, sin).
pub fn directions(step_deg: f64) -> Vec<(f64, f64, f64)> {
    let n = (360.0 / step_deg).ceil() as usize;
    (0..n)
        .map(|i| {
            let a = (i as f64 * step_deg).to_radians();
            (a, a.cos(), a.sin())
        })
        .collect()
}

fn polar(c: &[Pt], g: Pt, dirs: &[(f64, f64, f64)]) -> Vec<f64> {
    let (cos, sin): (Vec<f64>, Vec<f64>) = dirs.iter().map(|d| (d.1, d.2)).unzip();
    polar_radii(c, g, &cos, &sin)
}

/// Form 2D from the polar radii: `sum |R_(i+1) - R_i| / R_i` (cyclic).
pub fn form2d(r: &[f64]) -> f64 {
    (0..r.len())
        .map(|i| (r[(i + 1) % r.len()] - r[i]).abs() / r[i])
        .sum()
}

/// Masad's radius angularity: `sum |R - R_EE| / R_EE` against the equivalent ellipse (same area,
/// orientation and axis ratio as the second moments `m = [ixx, iyy, ixy]`).
pub fn radius_angularity(dirs: &[(f64, f64, f64)], r: &[f64], area: f64, m: [f64; 3]) -> f64 {
    let (mean, half) = ((m[0] + m[1]) / 2.0, ((m[0] - m[1]) / 2.0).hypot(m[2]));
    let (mut a, mut b) = (
        2.0 * (mean + half).sqrt(),
        2.0 * (mean - half).max(0.0).sqrt(),
    );
    let k = (area / (std::f64::consts::PI * a * b)).sqrt();
    (a, b) = (a * k, b * k);
    let phi = 0.5 * (2.0 * m[2]).atan2(m[0] - m[1]); // direction of the major axis
    dirs.iter()
        .zip(r)
        .map(|(d, &ri)| {
            let ree = a * b / (b * (d.0 - phi).cos()).hypot(a * (d.0 - phi).sin());
            (ri - ree).abs() / ree
        })
        .sum()
}

/// Gradient angularity (degrees) of a resampled counter-clockwise outline: the outward normal's
/// direction after smoothing by `sigma` points, unwrapped, then `3 x mean |theta_i - theta_(i+3)|`
/// taken cyclically (theta continues one full turn past the last point).
pub fn gradient_angularity(c: &[Pt], sigma: f64) -> f64 {
    let s = smooth(c, sigma);
    let n = s.len();
    let mut theta = Vec::with_capacity(n + 3);
    let mut prev = 0.0;
    let mut shift = 0.0;
    for i in 0..n {
        let (a, b) = (s[(i + n - 1) % n], s[(i + 1) % n]);
        let t = (-(b[0] - a[0])).atan2(b[1] - a[1]);
        if i > 0 {
            // numpy.unwrap: add the multiple of 2 pi that brings the step into [-pi, pi)
            let d = t - prev;
            let dm =
                (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            let dm = if dm == -std::f64::consts::PI && d > 0.0 {
                std::f64::consts::PI
            } else {
                dm
            };
            if d.abs() >= std::f64::consts::PI {
                shift += dm - d;
            }
        }
        prev = t;
        theta.push((t + shift).to_degrees());
    }
    for i in 0..3 {
        theta.push(theta[i] + 360.0);
    }
    3.0 * (0..n).map(|i| (theta[i + 3] - theta[i]).abs()).sum::<f64>() / n as f64
}

/// Kasa (algebraic least-squares) circle radius through the points, centred first for conditioning;
/// infinite for collinear points.
fn kasa_radius(p: &[Pt]) -> f64 {
    let n = p.len() as f64;
    let cx = p.iter().map(|q| q[0]).sum::<f64>() / n;
    let cy = p.iter().map(|q| q[1]).sum::<f64>() / n;
    // normal equations of [x y 1] s = x^2 + y^2
    let mut m = [[0.0; 3]; 3];
    let mut v = [0.0; 3];
    for q in p {
        let (x, y) = (q[0] - cx, q[1] - cy);
        let (row, b) = ([x, y, 1.0], x * x + y * y);
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += row[i] * row[j];
            }
            v[i] += row[i] * b;
        }
    }
    let det3 = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let det = det3(m);
    if det.abs() <= 1e-12 * (m[0][0] * m[1][1] * m[2][2]).abs() {
        return f64::INFINITY;
    }
    let solve = |k: usize| {
        let mut a = m;
        (0..3).for_each(|i| a[i][k] = v[i]);
        det3(a) / det
    };
    let (sx, sy, s0) = (solve(0), solve(1), solve(2));
    let r2 = s0 + (sx / 2.0).powi(2) + (sy / 2.0).powi(2);
    if r2 > 0.0 {
        r2.sqrt()
    } else {
        f64::INFINITY
    }
}

/// Wadell roundness of a resampled counter-clockwise outline (Zheng and Hryciw corners, simplified to
/// curvature; see `pavedem.shape.indices.wadell_roundness`).
pub fn wadell_roundness(c: &[Pt], r_ins: f64, sigma_frac: f64) -> f64 {
    let n = c.len();
    let ds = perimeter(c) / n as f64;
    let s = smooth(c, sigma_frac * r_ins / ds);
    let kappa: Vec<f64> = (0..n)
        .map(|i| {
            let (p, q, o) = (s[(i + n - 1) % n], s[(i + 1) % n], s[i]);
            let d1 = [(q[0] - p[0]) / 2.0, (q[1] - p[1]) / 2.0];
            let d2 = [q[0] - 2.0 * o[0] + p[0], q[1] - 2.0 * o[1] + p[1]];
            (d1[0] * d2[1] - d1[1] * d2[0]) / d1[0].hypot(d1[1]).powi(3)
        })
        .collect();
    let corner: Vec<bool> = kappa.iter().map(|&k| k * r_ins > 1.0).collect();
    let Some(start) = corner.iter().position(|&b| !b) else {
        return (kasa_radius(&s) / r_ins).min(1.0);
    };
    // runs of corner points, read from a point outside every corner so that none wraps
    let (mut radii, mut run) = (Vec::new(), Vec::new());
    for j in 0..=n {
        let i = (start + j) % n;
        if j < n && corner[i] {
            run.push(i);
        } else if !run.is_empty() {
            let r = if run.len() < 3 {
                1.0 / run
                    .iter()
                    .map(|&i| kappa[i])
                    .fold(f64::NEG_INFINITY, f64::max)
            } else {
                kasa_radius(&run.iter().map(|&i| s[i]).collect::<Vec<_>>())
            };
            radii.push(r.min(r_ins));
            run.clear();
        }
    }
    if radii.is_empty() {
        return 1.0;
    }
    radii.iter().sum::<f64>() / radii.len() as f64 / r_ins
}

/// Elliptic Fourier coefficients `[a_n, b_n, c_n, d_n]`, n = 1..order, of the closed polygon (Kuhl and
/// Giardina 1982, unnormalised). The harmonics' cosines and sines come from the first one by rotation.
pub fn efd_coefficients(c: &[Pt], order: usize) -> Vec<[f64; 4]> {
    let k = c.len();
    let mut t = vec![0.0; k + 1];
    let mut d = Vec::with_capacity(k);
    for i in 0..k {
        let (a, b) = (c[i], c[(i + 1) % k]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let dt = dx.hypot(dy);
        t[i + 1] = t[i] + dt;
        d.push([dx / dt, dy / dt]);
    }
    let total = t[k];
    // cos and sin of 2 pi n t_i / T for every harmonic n, point by point
    let mut cs = vec![[0.0; 2]; order * (k + 1)];
    for (i, &ti) in t.iter().enumerate() {
        let (s1, c1) = (std::f64::consts::TAU * ti / total).sin_cos();
        let (mut cn, mut sn) = (c1, s1);
        for n in 0..order {
            cs[n * (k + 1) + i] = [cn, sn];
            (cn, sn) = (cn * c1 - sn * s1, sn * c1 + cn * s1);
        }
    }
    (0..order)
        .map(|n| {
            let row = &cs[n * (k + 1)..(n + 1) * (k + 1)];
            let mut acc = [0.0; 4];
            for i in 0..k {
                let (dc, ds) = (row[i + 1][0] - row[i][0], row[i + 1][1] - row[i][1]);
                acc[0] += dc * d[i][0];
                acc[1] += ds * d[i][0];
                acc[2] += dc * d[i][1];
                acc[3] += ds * d[i][1];
            }
            let f = total / (2.0 * ((n + 1) * (n + 1)) as f64 * std::f64::consts::PI.powi(2));
            acc.map(|v| v * f)
        })
        .collect()
}

/// Amplitudes `sqrt(a^2 + b^2 + c^2 + d^2)` of the harmonics normalised by the first harmonic ellipse's
/// semi-major axis (the start-point and rotation normalisations leave amplitudes unchanged).
pub fn efd_amplitudes(c: &[Pt], order: usize) -> Vec<f64> {
    let e = efd_coefficients(c, order);
    let [a1, b1, c1, d1] = e[0];
    let th = 0.5 * (2.0 * (a1 * b1 + c1 * d1)).atan2(a1 * a1 - b1 * b1 + c1 * c1 - d1 * d1);
    let scale = (a1 * th.cos() + b1 * th.sin()).hypot(c1 * th.cos() + d1 * th.sin());
    e.iter()
        .map(|h| h.iter().map(|v| v * v).sum::<f64>().sqrt() / scale)
        .collect()
}

/// The measured quantities of one particle outline; the table's ratios are formed from them.
#[derive(Clone, Debug)]
pub struct Measures {
    pub area: f64,
    pub perimeter: f64,
    pub hull_area: f64,
    pub hull_perimeter: f64,
    pub feret_max: f64,
    pub feret_min: f64,
    pub length: f64,
    pub sieve_size: f64,
    pub r_inscribed: f64,
    pub r_circumscribed: f64,
    pub ga: f64,
    pub form2d: f64,
    pub radius_angularity: f64,
    pub roundness: f64,
    /// Normalised elliptic Fourier amplitudes of harmonics 1..=order (the first is 1).
    pub efd: Vec<f64>,
}

/// Every index of a counter-clockwise outline already resampled at equal arc length ([`resample`]).
pub fn measures(c: &[Pt], cfg: &Config) -> Measures {
    let (area, g, m) = moments(c);
    let hull = convex_hull(c);
    let (feret_max, feret_min, length) = feret(&hull);
    let dirs = directions(cfg.form_step_deg);
    let r = polar(c, g, &dirs);
    let r_ins = inscribed_radius(c, cfg.inscribed_tol * area.sqrt());
    Measures {
        area,
        perimeter: perimeter(c),
        hull_area: signed_area(&hull),
        hull_perimeter: perimeter(&hull),
        feret_max,
        feret_min,
        length,
        sieve_size: sieve_size(&hull, cfg.sieve_angles),
        r_inscribed: r_ins,
        r_circumscribed: enclosing_radius(&hull),
        ga: gradient_angularity(c, cfg.ga_sigma),
        form2d: form2d(&r),
        radius_angularity: radius_angularity(&dirs, &r, area, m),
        roundness: wadell_roundness(c, r_ins, cfg.roundness_sigma),
        efd: efd_amplitudes(c, cfg.efd_order),
    }
}

/// Masad's radius method from the centroid: (Form 2D, radius angularity).
pub fn radius_method(c: &[Pt], step_deg: f64) -> (f64, f64) {
    let (area, g, m) = moments(c);
    let dirs = directions(step_deg);
    let r = polar(c, g, &dirs);
    (form2d(&r), radius_angularity(&dirs, &r, area, m))
}

/// Polar radii from `centre` along [`directions`]: (angles in radians, radii).
pub fn polar_radii_at(c: &[Pt], centre: Pt, step_deg: f64) -> (Vec<f64>, Vec<f64>) {
    let dirs = directions(step_deg);
    (dirs.iter().map(|d| d.0).collect(), polar(c, centre, &dirs))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ellipse(n: usize, a: f64, b: f64) -> Vec<Pt> {
        (0..n)
            .map(|i| {
                let t = i as f64 * std::f64::consts::TAU / n as f64;
                [a * t.cos(), b * t.sin()]
            })
            .collect()
    }

    #[test]
    fn smooth_convex_outlines_sit_on_the_ga_floor() {
        for c in [ellipse(180, 1.0, 1.0), ellipse(180, 3.0, 1.0)] {
            assert!((gradient_angularity(&c, 2.0) - 3240.0 / 180.0).abs() < 1e-9);
        }
    }

    #[test]
    fn ellipse_and_circle_indices_match_their_closed_forms() {
        let c = ellipse(720, 2.0, 1.0);
        let (f2, ra) = radius_method(&c, 5.0);
        assert!(
            ra < 1e-3 && (f2 - 4.0 * 2f64.ln()).abs() < 0.05,
            "{f2} {ra}"
        );
        let (ang, r) = polar_radii_at(&c, [0.0, 0.0], 5.0);
        assert!(ang.len() == 72 && (r[0] - 2.0).abs() < 1e-12 && (r[18] - 1.0).abs() < 1e-4);
        // even harmonics of a centrally symmetric outline vanish
        assert!(efd_coefficients(&c, 4)[1]
            .iter()
            .chain(&efd_coefficients(&c, 4)[3])
            .all(|v| v.abs() < 1e-9));
        let circle = ellipse(720, 1.0, 1.0);
        let e = efd_coefficients(&circle, 3);
        assert!(
            (e[0][0] - 1.0).abs() < 1e-4
                && (e[0][3] - 1.0).abs() < 1e-4
                && e[0][1].abs() < 1e-4
                && e[2].iter().all(|v| v.abs() < 1e-6)
        );
        assert!((efd_amplitudes(&circle, 3)[0] - 2f64.sqrt()).abs() < 1e-4);
        let w = wadell_roundness(&crate::polygon::resample(&circle, 180), 1.0, 0.1);
        assert!(w > 0.99 && w <= 1.0, "{w}");
    }

    #[test]
    fn kasa_fits_an_arc_and_refuses_a_line() {
        let arc: Vec<Pt> = (0..5)
            .map(|i| {
                let t = 0.1 * i as f64;
                [3.0 + 2.0 * t.cos(), -1.0 + 2.0 * t.sin()]
            })
            .collect();
        assert!((kasa_radius(&arc) - 2.0).abs() < 1e-9);
        assert!(kasa_radius(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]).is_infinite());
    }
}
