//! One particle's sub-pixel contour from a threshold segmentation (`particle_contours` in
//! `pavedem.imaging.segment`, whose docstring gives the method).
//!
//! Per particle: its label crop with a margin; the neighbourhood `near` (within `8 / factor` taxicab
//! steps, not in another particle) and the boundary band (within `4 / factor`); Canny inside `near` on the
//! detection field; the grey level as the median of the field at the edge pixels of the band that are
//! not deep inside the particle; the full-resolution field flattened to the background level outside
//! `near`; its largest iso-line at that level.

use crate::canny::canny_masked;
use crate::filters::{gaussian, Border};
use crate::iso::{largest_iso_loop, Iso};

/// A segmentation as `pavedem.imaging.segment.SegmentResult` holds it.
pub struct Detection<'a> {
    /// Labels at detection resolution (`rows x cols`), 0 = background.
    pub labels: &'a [i32],
    /// Smoothed image at detection resolution, particles bright.
    pub field: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    /// Unsmoothed full-resolution image (`full_rows x full_cols`); read only when `factor > 1`.
    pub image: &'a [f32],
    pub full_rows: usize,
    pub full_cols: usize,
    /// Binning of the detection resolution.
    pub factor: usize,
    /// -1 for dark particles (the image is negated to make them bright), +1 for light ones.
    pub sign: f32,
    /// Otsu level of `field`, the fallback grey level.
    pub otsu: f64,
    /// Gaussian weights of the Canny detector (sigma `canny_sigma`, truncate 4).
    pub canny_w: &'a [f64],
    /// Gaussian weights of the full-resolution field (sigma `sigma`, truncate 3); used when `factor > 1`.
    pub field_w: &'a [f64],
}

/// Outcome for one particle.
#[derive(Debug, Clone, PartialEq)]
pub enum Contour {
    /// (x, y) points in the full-resolution image frame (x = column, y = row).
    Loop(Vec<[f64; 2]>),
    /// The outline does not close.
    NoLoop,
    /// Hand `field` (`rows x cols`, padded by 1, crop origin `(row0, col0)` at full resolution) at `level`
    /// to skimage's `find_contours` (see [`Iso::Fallback`]).
    Fallback {
        field: Vec<f32>,
        rows: usize,
        cols: usize,
        level: f64,
        row0: usize,
        col0: usize,
    },
}

/// One step of 4-neighbour dilation inside the array (whole rows at a time, so it vectorises).
fn dilate4(a: &[bool], rows: usize, cols: usize) -> Vec<bool> {
    let mut out = a.to_vec();
    for r in 0..rows {
        let o = &mut out[r * cols..(r + 1) * cols];
        let row = &a[r * cols..(r + 1) * cols];
        for (x, (&p, &q)) in o[1..].iter_mut().zip(row.iter().zip(&row[1..])) {
            *x |= p | q; // left neighbour (and the pixel itself, already set)
        }
        for (x, &q) in o[..cols - 1].iter_mut().zip(&row[1..]) {
            *x |= q;
        }
        for nb in [r.wrapping_sub(1), r + 1] {
            if nb < rows {
                for (x, &q) in o.iter_mut().zip(&a[nb * cols..(nb + 1) * cols]) {
                    *x |= q;
                }
            }
        }
    }
    out
}

/// One step of 4-neighbour erosion, outside the array counted as background.
fn erode4(a: &[bool], rows: usize, cols: usize) -> Vec<bool> {
    let mut out = vec![false; a.len()];
    for r in 1..rows.saturating_sub(1) {
        let (up, row, down) = (
            &a[(r - 1) * cols..r * cols],
            &a[r * cols..(r + 1) * cols],
            &a[(r + 1) * cols..(r + 2) * cols],
        );
        let o = &mut out[r * cols..(r + 1) * cols];
        for c in 1..cols.saturating_sub(1) {
            o[c] = row[c] & up[c] & down[c] & row[c - 1] & row[c + 1];
        }
    }
    out
}

/// Median of float32 values as numpy computes it (the mean of the two middle values in float32).
fn median_f32(v: &mut [f32]) -> f32 {
    v.sort_unstable_by(f32::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Contour of particle `label` whose bounding box at detection resolution is rows `r0..r1`, cols `c0..c1`.
pub fn particle_contour(
    d: &Detection,
    label: i32,
    (r0, r1, c0, c1): (usize, usize, usize, usize),
) -> Contour {
    let f = d.factor;
    let margin = 10usize.div_ceil(f);
    let (rs0, rs1) = (r0.saturating_sub(margin), (r1 + margin).min(d.rows));
    let (cs0, cs1) = (c0.saturating_sub(margin), (c1 + margin).min(d.cols));
    let (h, w) = (rs1 - rs0, cs1 - cs0);
    let mut own = vec![false; h * w];
    let mut free = vec![false; h * w]; // background or this particle
    let mut fs = vec![0f32; h * w];
    for r in 0..h {
        let (src, dst) = ((rs0 + r) * d.cols + cs0, r * w);
        fs[dst..dst + w].copy_from_slice(&d.field[src..src + w]);
        for (c, &l) in d.labels[src..src + w].iter().enumerate() {
            own[dst + c] = l == label;
            free[dst + c] = l == 0 || l == label;
        }
    }
    // neighbourhood and band: k-fold 4-neighbour dilations (taxicab distance <= k)
    let (k_near, k_band) = (8 / f, 4 / f);
    let (mut grow, mut band) = (own.clone(), own.clone());
    for k in 1..=k_near {
        grow = dilate4(&grow, h, w);
        if k == k_band {
            band = grow.clone();
        }
    }
    let near: Vec<bool> = grow.iter().zip(&free).map(|(&g, &fr)| g && fr).collect();
    // background level: the darkest field value of the neighbourhood outside the particle
    let fmax = fs.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut low = f32::INFINITY;
    for i in 0..h * w {
        if near[i] && !own[i] {
            low = low.min(fs[i]);
        }
    }
    if low == f32::INFINITY {
        low = fs.iter().copied().fold(f32::INFINITY, f32::min);
    }
    // grey level of the steepest gradient: the median of the field at the band's Canny edges
    let masked: Vec<f32> = fs
        .iter()
        .zip(&near)
        .map(|(&v, &n)| if n { v } else { 0.0 })
        .collect();
    let edges = canny_masked(&masked, &near, h, w, d.canny_w);
    let mut inner = own.clone();
    for _ in 0..(3 / f).max(1) {
        inner = erode4(&inner, h, w);
    }
    let mut vals: Vec<f32> = (0..h * w)
        .filter(|&i| edges[i] && band[i] && !inner[i])
        .map(|i| fs[i])
        .collect();
    let mut level = if vals.len() >= 8 {
        median_f32(&mut vals) as f64
    } else {
        d.otsu
    };
    if !((low as f64) < level && level < fmax as f64) {
        level = d.otsu;
    }
    // contour field at full resolution, flattened to `low` outside `near`, padded by 1
    let (fr0, fr1) = (rs0 * f, (rs1 * f).min(d.full_rows));
    let (fc0, fc1) = (cs0 * f, (cs1 * f).min(d.full_cols));
    let (fh, fw) = (fr1 - fr0, fc1 - fc0);
    let (ph, pw) = (fh + 2, fw + 2);
    let mut field = vec![low; ph * pw];
    if f == 1 {
        for r in 0..h {
            for c in 0..w {
                if near[r * w + c] {
                    field[(r + 1) * pw + c + 1] = fs[r * w + c];
                }
            }
        }
    } else {
        let mut crop = Vec::with_capacity(fh * fw);
        for r in fr0..fr1 {
            crop.extend_from_slice(&d.image[r * d.full_cols + fc0..r * d.full_cols + fc1]);
        }
        let sm = gaussian(&crop, fh, fw, d.field_w, Border::Reflect);
        for r in 0..fh {
            let near_row = &near[(r / f) * w..(r / f + 1) * w];
            let (dst, src) = (
                &mut field[(r + 1) * pw + 1..(r + 1) * pw + 1 + fw],
                &sm[r * fw..(r + 1) * fw],
            );
            // one detection pixel = f full-resolution columns
            for ((dd, ss), &n) in dst.chunks_mut(f).zip(src.chunks(f)).zip(near_row) {
                if n {
                    for (x, &v) in dd.iter_mut().zip(ss) {
                        *x = v * d.sign;
                    }
                }
            }
        }
    }
    match largest_iso_loop(&field, ph, pw, level) {
        Iso::Loop(p) => Contour::Loop(
            p.into_iter()
                .map(|[y, x]| [x + fc0 as f64 - 1.0, y + fr0 as f64 - 1.0])
                .collect(),
        ),
        Iso::NoLoop => Contour::NoLoop,
        Iso::Fallback => Contour::Fallback {
            field,
            rows: ph,
            cols: pw,
            level,
            row0: fr0,
            col0: fc0,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dilation_and_erosion_follow_the_taxicab_distance() {
        let (rows, cols) = (9, 11);
        let mut a = vec![false; rows * cols];
        a[4 * cols + 5] = true;
        a[0] = true; // a corner pixel: the dilation stays inside the array
        let mut g = a.clone();
        for _ in 0..3 {
            g = dilate4(&g, rows, cols);
        }
        for r in 0..rows {
            for c in 0..cols {
                let d = (r.abs_diff(4) + c.abs_diff(5)).min(r + c);
                assert_eq!(g[r * cols + c], d <= 3, "({r}, {c})");
            }
        }
        let e = erode4(&g, rows, cols);
        for r in 0..rows {
            for c in 0..cols {
                let d = r.abs_diff(4) + c.abs_diff(5);
                let corner = r > 0 && c > 0 && r + c <= 2; // the corner blob, its border pixels removed
                assert_eq!(e[r * cols + c], d <= 2 || corner, "({r}, {c})");
            }
        }
    }

    #[test]
    fn a_dark_disc_on_a_light_ground_is_traced_at_its_edge() {
        // full resolution 80 x 80, detection binned 2 x 2 (the contour is traced on the full image)
        let (n, rad, cen) = (80usize, 20.0f64, 39.5);
        let img: Vec<f32> = (0..n * n)
            .map(|i| {
                (0.5 + 0.3
                    * ((((i / n) as f64 - cen).hypot((i % n) as f64 - cen) - rad) / 1.5).tanh())
                    as f32
            })
            .collect();
        let m = n / 2;
        let binned: Vec<f32> = (0..m * m)
            .map(|i| {
                let (r, c) = (2 * (i / m), 2 * (i % m));
                -(img[r * n + c]
                    + img[r * n + c + 1]
                    + img[(r + 1) * n + c]
                    + img[(r + 1) * n + c + 1])
                    / 4.0
            })
            .collect();
        let labels: Vec<i32> = binned.iter().map(|&v| (v > -0.5) as i32).collect();
        let w = [
            0.05448868454964294,
            0.24420134200323332,
            0.40261994689424746,
            0.24420134200323332,
            0.05448868454964294,
        ];
        let d = Detection {
            labels: &labels,
            field: &binned,
            rows: m,
            cols: m,
            image: &img,
            full_rows: n,
            full_cols: n,
            factor: 2,
            sign: -1.0,
            otsu: -0.5,
            canny_w: &w,
            field_w: &w,
        };
        let got = particle_contour(&d, 1, (9, 31, 9, 31));
        let Contour::Loop(p) = got else {
            panic!("no contour: {got:?}")
        };
        let rm = p
            .iter()
            .map(|q| (q[0] - cen).hypot(q[1] - cen))
            .sum::<f64>()
            / p.len() as f64;
        assert!((rm - rad).abs() < 0.6, "mean radius {rm}"); // a quarter of a detection pixel
    }
}
