//! Scene building helpers: a small seeded PRNG and random non-overlapping placement of discs in a box.

use crate::error::{invalid, DemError, Result};

/// xoshiro256** (Blackman & Vigna), seeded through splitmix64: fast, reproducible across platforms.
#[derive(Clone, Debug)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        let mut z = seed;
        let mut next = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^ (x >> 31)
        };
        Self {
            s: [next(), next(), next(), next()],
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Place discs of the given radii (in the order given; pass them largest first for dense fills) at random,
/// without overlap with each other or with `obstacles` (x, y, r), fully inside [x0, x1] x [y0, y1].
pub fn place_discs(
    radii: &[f64],
    region: [f64; 4],
    obstacles: &[(f64, f64, f64)],
    seed: u64,
    max_attempts: usize,
) -> Result<Vec<(f64, f64)>> {
    let [x0, x1, y0, y1] = region;
    if !(region.iter().all(|v| v.is_finite()) && x0 < x1 && y0 < y1) {
        return Err(invalid(
            "region",
            format!("{region:?}"),
            "[xmin, xmax, ymin, ymax] with xmin < xmax, ymin < ymax",
        ));
    }
    if let Some(r) = radii.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        return Err(invalid("radius", r, "finite radii > 0 m"));
    }
    let rmax = radii
        .iter()
        .chain(obstacles.iter().map(|o| &o.2))
        .fold(0.0f64, |a, &b| a.max(b));
    if radii.iter().any(|&r| 2.0 * r > (x1 - x0).min(y1 - y0)) {
        return Err(invalid("radius", rmax, "discs that fit in the region"));
    }
    let cell = 2.0 * rmax.max(1e-300);
    let nx = (((x1 - x0) / cell).ceil() as usize).clamp(1, 1 << 12);
    let ny = (((y1 - y0) / cell).ceil() as usize).clamp(1, 1 << 12);
    let cell_x = (x1 - x0) / nx as f64;
    let cell_y = (y1 - y0) / ny as f64;
    let mut grid: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); nx * ny];
    let coords = |x: f64, y: f64| {
        let cx = (((x - x0) / cell_x).floor().max(0.0) as usize).min(nx - 1);
        let cy = (((y - y0) / cell_y).floor().max(0.0) as usize).min(ny - 1);
        (cx, cy)
    };
    for &(ox, oy, or) in obstacles {
        let (cx, cy) = coords(ox, oy);
        grid[cy * nx + cx].push((ox, oy, or));
    }
    // Cells are at least 2 rmax wide in both directions only when the region is; search enough cells.
    let reach_x = ((2.0 * rmax) / cell_x).ceil() as usize;
    let reach_y = ((2.0 * rmax) / cell_y).ceil() as usize;
    let mut rng = Rng::new(seed);
    let mut out = Vec::with_capacity(radii.len());
    for (k, &r) in radii.iter().enumerate() {
        let mut placed = false;
        for _ in 0..max_attempts {
            let x = x0 + r + rng.uniform() * (x1 - x0 - 2.0 * r);
            let y = y0 + r + rng.uniform() * (y1 - y0 - 2.0 * r);
            let (cx, cy) = coords(x, y);
            let mut free = true;
            'search: for gy in cy.saturating_sub(reach_y)..=(cy + reach_y).min(ny - 1) {
                for gx in cx.saturating_sub(reach_x)..=(cx + reach_x).min(nx - 1) {
                    for &(px, py, pr) in &grid[gy * nx + gx] {
                        let d = r + pr;
                        if (x - px).powi(2) + (y - py).powi(2) < d * d {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
            if free {
                grid[cy * nx + cx].push((x, y, r));
                out.push((x, y));
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(DemError::PlacementFailed {
                placed: k,
                requested: radii.len(),
                radius: r,
                attempts: max_attempts,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placement_is_reproducible_and_non_overlapping() {
        let radii: Vec<f64> = (0..300)
            .map(|k| 0.001 + 0.001 * (k % 5) as f64 / 4.0)
            .collect();
        let a = place_discs(&radii, [0.0, 0.2, 0.0, 0.2], &[], 7, 10_000).unwrap();
        let b = place_discs(&radii, [0.0, 0.2, 0.0, 0.2], &[], 7, 10_000).unwrap();
        assert_eq!(a, b);
        for i in 0..a.len() {
            assert!(a[i].0 - radii[i] >= 0.0 && a[i].0 + radii[i] <= 0.2);
            for j in 0..i {
                let d = ((a[i].0 - a[j].0).powi(2) + (a[i].1 - a[j].1).powi(2)).sqrt();
                assert!(d >= radii[i] + radii[j]);
            }
        }
        assert!(place_discs(&vec![0.05; 100], [0.0, 0.2, 0.0, 0.2], &[], 1, 100).is_err());
    }
}
