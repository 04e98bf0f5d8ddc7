//! `skimage.feature.canny(image, sigma, mask=mask)` for float32 images, with its default thresholds.
//!
//! The same steps and arithmetic as scikit-image 0.2x: a Gaussian of the masked image divided by the
//! Gaussian of the mask (so the mask's edge does not read as an edge), Sobel gradients, bilinear
//! non-maximum suppression on the mask eroded by a 3 x 3 square, then hysteresis: 8-connected groups of
//! pixels above 0.1 that hold a pixel above 0.2.

use crate::filters::{gaussian, sobel, Border};

/// Binary erosion by a 3 x 3 square, outside the image counted as background.
pub fn erode8(m: &[bool], rows: usize, cols: usize) -> Vec<bool> {
    let mut out = vec![false; m.len()];
    if rows < 3 || cols < 3 {
        return out;
    }
    // runs of three along each row, then three such rows
    let mut run = vec![false; m.len()];
    for (rr, row) in run.chunks_exact_mut(cols).zip(m.chunks_exact(cols)) {
        for c in 1..cols - 1 {
            rr[c] = row[c - 1] & row[c] & row[c + 1];
        }
    }
    for r in 1..rows - 1 {
        let (up, mid, down) = (
            &run[(r - 1) * cols..r * cols],
            &run[r * cols..(r + 1) * cols],
            &run[(r + 1) * cols..(r + 2) * cols],
        );
        for (c, o) in out[r * cols..(r + 1) * cols].iter_mut().enumerate() {
            *o = up[c] & mid[c] & down[c];
        }
    }
    out
}

/// Canny edges of `image` within `mask`; `gauss_w` are the weights of the Gaussian of width sigma.
///
/// `image` must already be 0 outside `mask` (as skimage sets it).
pub fn canny_masked(
    image: &[f32],
    mask: &[bool],
    rows: usize,
    cols: usize,
    gauss_w: &[f64],
) -> Vec<bool> {
    let n = rows * cols;
    assert!(image.len() == n && mask.len() == n, "image and mask sizes");
    let mf: Vec<f32> = mask.iter().map(|&b| b as u8 as f32).collect();
    let bleed = gaussian(&mf, rows, cols, gauss_w, Border::Zero);
    let mut sm = gaussian(image, rows, cols, gauss_w, Border::Zero);
    for (s, b) in sm.iter_mut().zip(&bleed) {
        *s /= *b + f32::EPSILON;
    }
    let js = sobel(&sm, rows, cols, 1);
    let is = sobel(&sm, rows, cols, 0);
    let mag: Vec<f32> = is
        .iter()
        .zip(&js)
        .map(|(a, b)| (a * a + b * b).sqrt())
        .collect();
    let eroded = erode8(mask, rows, cols);
    let low = nonmax_bilinear(&is, &js, &mag, &eroded, rows, cols, 0.1);
    hysteresis(&low, rows, cols, 0.2)
}

/// skimage's `_nonmaximum_suppression_bilinear` (float32 variant): the magnitude where it is at least
/// `low` and not below either neighbour along the gradient (interpolated), else 0.
fn nonmax_bilinear(
    is: &[f32],
    js: &[f32],
    mag: &[f32],
    mask: &[bool],
    rows: usize,
    cols: usize,
    low: f32,
) -> Vec<f32> {
    let mut out = vec![0f32; mag.len()];
    let at = |r: usize, c: usize| mag[r * cols + c];
    // the eroded mask is false on the image border, so every neighbour read below is inside
    for x in 0..rows {
        for y in 0..cols {
            let i = x * cols + y;
            let m = mag[i];
            if !(mask[i] && m >= low) {
                continue;
            }
            let down = is[i] <= 0.0;
            let left = js[i] <= 0.0;
            let (ai, aj) = (is[i].abs(), js[i].abs());
            let (w, n11, n12, n21, n22) = if down == left {
                // both gradients of one sign
                if ai > aj {
                    (
                        aj / ai,
                        at(x + 1, y),
                        at(x + 1, y + 1),
                        at(x - 1, y),
                        at(x - 1, y - 1),
                    )
                } else {
                    (
                        ai / aj,
                        at(x, y + 1),
                        at(x + 1, y + 1),
                        at(x, y - 1),
                        at(x - 1, y - 1),
                    )
                }
            } else if ai < aj {
                (
                    ai / aj,
                    at(x, y + 1),
                    at(x - 1, y + 1),
                    at(x, y - 1),
                    at(x + 1, y - 1),
                )
            } else {
                (
                    aj / ai,
                    at(x - 1, y),
                    at(x - 1, y + 1),
                    at(x + 1, y),
                    at(x + 1, y - 1),
                )
            };
            // skimage's C arithmetic: the first product in float32, (1.0 - w) and the sum in double
            let interp = |a: f32, b: f32| (b * w) as f64 + a as f64 * (1.0 - w as f64);
            if interp(n11, n12) <= m as f64 && interp(n21, n22) <= m as f64 {
                out[i] = m;
            }
        }
    }
    out
}

/// Pixels of 8-connected groups of `v > 0` that hold a value `>= high`.
fn hysteresis(v: &[f32], rows: usize, cols: usize, high: f32) -> Vec<bool> {
    let mut out = vec![false; v.len()];
    let mut stack = Vec::new();
    for s in 0..v.len() {
        if out[s] || v[s] < high {
            continue;
        }
        out[s] = true;
        stack.push(s);
        while let Some(i) = stack.pop() {
            let (r, c) = (i / cols, i % cols);
            for rr in r.saturating_sub(1)..(r + 2).min(rows) {
                for cc in c.saturating_sub(1)..(c + 2).min(cols) {
                    let j = rr * cols + cc;
                    if !out[j] && v[j] > 0.0 {
                        out[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bright_square_gives_a_closed_ring_of_edges() {
        let (rows, cols) = (24, 24);
        let img: Vec<f32> = (0..rows * cols)
            .map(|i| {
                if (8..16).contains(&(i / cols)) && (8..16).contains(&(i % cols)) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let mask = vec![true; rows * cols];
        let w = [
            0.05448868454964294,
            0.24420134200323332,
            0.40261994689424746,
            0.24420134200323332,
            0.05448868454964294,
        ];
        let e = canny_masked(&img, &mask, rows, cols, &w);
        let on = |r: usize, c: usize| e[r * cols + c];
        assert!(e.iter().filter(|&&b| b).count() >= 28);
        assert!(!on(12, 12) && !on(2, 2));
        // every edge pixel is within a pixel of the square's outline
        for r in 0..rows {
            for c in 0..cols {
                if on(r, c) {
                    assert!(
                        (6..18).contains(&r)
                            && (6..18).contains(&c)
                            && !((10..14).contains(&r) && (10..14).contains(&c))
                    );
                }
            }
        }
    }

    #[test]
    fn hysteresis_keeps_only_groups_with_a_strong_pixel() {
        let v = [0.15, 0.15, 0.0, 0.15, 0.0, 0.0, 0.0, 0.0, 0.3];
        let e = hysteresis(&v, 3, 3, 0.2);
        assert_eq!(
            e,
            vec![false, false, false, false, false, false, false, false, true]
        );
        let v = [0.15, 0.15, 0.0, 0.0, 0.25, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(hysteresis(&v, 3, 3, 0.2).iter().filter(|&&b| b).count(), 3);
    }
}
