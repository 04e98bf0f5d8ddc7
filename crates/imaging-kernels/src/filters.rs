//! Separable filters with the arithmetic of `scipy.ndimage.correlate1d` on float32 images.
//!
//! scipy copies each line into a float64 buffer extended at both ends, correlates it there and rounds the
//! result to the output type. Odd kernels that are symmetric (or antisymmetric) within `f64::EPSILON` take
//! a folded path: `x[0] w[0]` plus `(x[-j] +- x[j]) w[-j]` for j from the kernel's radius down to 1. Doing
//! the same sums in the same order gives the same float32 values, so Canny's thresholds see exactly what
//! they saw before.

/// How a line is extended past its ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Border {
    /// scipy's `"reflect"`: `d c b a | a b c d | d c b a` (half-sample symmetric).
    Reflect,
    /// scipy's `"constant"` with `cval = 0`.
    Zero,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Symmetry {
    Even,
    Odd,
    None,
}

fn symmetry(w: &[f64]) -> Symmetry {
    let n = w.len();
    if n % 2 == 0 {
        return Symmetry::None;
    }
    let c = n / 2;
    if (1..=c).all(|i| (w[c + i] - w[c - i]).abs() <= f64::EPSILON) {
        Symmetry::Even
    } else if (1..=c).all(|i| (w[c + i] + w[c - i]).abs() <= f64::EPSILON) {
        Symmetry::Odd
    } else {
        Symmetry::None
    }
}

/// Index into a line of length `n` for a position `i` (may be outside), or None for a zero border.
#[inline]
fn extend(i: isize, n: usize, border: Border) -> Option<usize> {
    let n_i = n as isize;
    if (0..n_i).contains(&i) {
        return Some(i as usize);
    }
    match border {
        Border::Zero => None,
        Border::Reflect => {
            let p = i.rem_euclid(2 * n_i);
            Some(if p < n_i { p } else { 2 * n_i - 1 - p } as usize)
        }
    }
}

/// Outputs `t[l]` for `l < n` from the extended float32 samples (exact in float64): `x(l, k)` is sample `k` (0 = the kernel's left
/// end) of output `l`'s window. The loop over `l` is innermost, so it vectorises; each output still gets
/// scipy's sum in scipy's order.
#[inline(always)]
fn correlate_into<'a>(t: &mut [f64], w: &[f64], sym: Symmetry, x: impl Fn(usize) -> &'a [f32]) {
    let n = t.len();
    let size1 = w.len() / 2;
    let size2 = w.len() - size1 - 1;
    match sym {
        Symmetry::Even | Symmetry::Odd => {
            let c = x(size1);
            for (tl, &cl) in t.iter_mut().zip(&c[..n]) {
                *tl = cl as f64 * w[size1];
            }
            for j in (1..=size1).rev() {
                let (a, b, wj) = (x(size1 - j), x(size1 + j), w[size1 - j]);
                if sym == Symmetry::Even {
                    for ((tl, &al), &bl) in t.iter_mut().zip(&a[..n]).zip(&b[..n]) {
                        *tl += (al as f64 + bl as f64) * wj;
                    }
                } else {
                    for ((tl, &al), &bl) in t.iter_mut().zip(&a[..n]).zip(&b[..n]) {
                        *tl += (al as f64 - bl as f64) * wj;
                    }
                }
            }
        }
        Symmetry::None => {
            let last = x(size1 + size2);
            for (tl, &v) in t.iter_mut().zip(&last[..n]) {
                *tl = v as f64 * w[size1 + size2];
            }
            for (k, &wk) in w[..size1 + size2].iter().enumerate() {
                for (tl, &v) in t.iter_mut().zip(&x(k)[..n]) {
                    *tl += v as f64 * wk;
                }
            }
        }
    }
}

/// `scipy.ndimage.correlate1d(a, w, axis, output=float32, mode=border)` of a `(rows, cols)` image.
pub fn correlate1d(
    a: &[f32],
    rows: usize,
    cols: usize,
    w: &[f64],
    axis: usize,
    border: Border,
) -> Vec<f32> {
    assert_eq!(a.len(), rows * cols, "image size");
    assert!(!w.is_empty(), "empty kernel");
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above)
        return unsafe { correlate1d_avx2(a, rows, cols, w, axis, border) };
    }
    correlate1d_body(a, rows, cols, w, axis, border)
}

/// The same code compiled for AVX2: wider vectors, the same operations (no fused multiply-add), so the
/// same results.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn correlate1d_avx2(
    a: &[f32],
    rows: usize,
    cols: usize,
    w: &[f64],
    axis: usize,
    border: Border,
) -> Vec<f32> {
    correlate1d_body(a, rows, cols, w, axis, border)
}

#[inline(always)]
fn correlate1d_body(
    a: &[f32],
    rows: usize,
    cols: usize,
    w: &[f64],
    axis: usize,
    border: Border,
) -> Vec<f32> {
    let sym = symmetry(w);
    let size1 = w.len() / 2;
    let size2 = w.len() - size1 - 1;
    let mut out = vec![0f32; a.len()];
    if axis == 1 {
        // along each row: the row extended at both ends; window sample k of output l is ext[l + k]
        let mut ext = vec![0f32; cols + size1 + size2];
        let mut t = vec![0f64; cols];
        for r in 0..rows {
            let row = &a[r * cols..(r + 1) * cols];
            ext[size1..size1 + cols].copy_from_slice(row);
            for i in (0..size1).chain(size1 + cols..ext.len()) {
                ext[i] = extend(i as isize - size1 as isize, cols, border).map_or(0.0, |j| row[j]);
            }
            correlate_into(&mut t, w, sym, |k| &ext[k..k + cols]);
            for (o, v) in out[r * cols..(r + 1) * cols].iter_mut().zip(&t) {
                *o = *v as f32;
            }
        }
    } else {
        // along each column: whole rows at a time; window sample k of row r is row extend(r + k - size1)
        let zero = vec![0f32; cols];
        let mut t = vec![0f64; cols];
        for r in 0..rows {
            let src =
                |k: usize| match extend(r as isize + k as isize - size1 as isize, rows, border) {
                    Some(j) => &a[j * cols..(j + 1) * cols],
                    None => &zero[..],
                };
            correlate_into(&mut t, w, sym, src);
            for (o, v) in out[r * cols..(r + 1) * cols].iter_mut().zip(&t) {
                *o = *v as f32;
            }
        }
    }
    out
}

/// `scipy.ndimage.gaussian_filter(a, sigma, mode=border)` given its 1-D weights (axis 0, then axis 1).
///
/// The weights come from the caller (scipy's `_gaussian_kernel1d`), so the kernel is scipy's to the bit.
pub fn gaussian(a: &[f32], rows: usize, cols: usize, w: &[f64], border: Border) -> Vec<f32> {
    let t = correlate1d(a, rows, cols, w, 0, border);
    correlate1d(&t, rows, cols, w, 1, border)
}

/// `scipy.ndimage.sobel(a, axis)` (reflect): the derivative `[-1, 0, 1]` along `axis`, `[1, 2, 1]` across.
pub fn sobel(a: &[f32], rows: usize, cols: usize, axis: usize) -> Vec<f32> {
    let t = correlate1d(a, rows, cols, &[-1.0, 0.0, 1.0], axis, Border::Reflect);
    correlate1d(&t, rows, cols, &[1.0, 2.0, 1.0], 1 - axis, Border::Reflect)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect_extension_is_half_sample_symmetric() {
        let got: Vec<usize> = (-4..7)
            .map(|i| extend(i, 3, Border::Reflect).unwrap())
            .collect();
        assert_eq!(got, vec![2, 2, 1, 0, 0, 1, 2, 2, 1, 0, 0]);
        assert_eq!(extend(-1, 3, Border::Zero), None);
    }

    #[test]
    fn box_kernel_keeps_a_constant_and_zero_border_darkens_edges() {
        let a = vec![1f32; 12];
        let w = [0.25, 0.5, 0.25];
        assert!(gaussian(&a, 3, 4, &w, Border::Reflect)
            .iter()
            .all(|&v| v == 1.0));
        let z = gaussian(&a, 3, 4, &w, Border::Zero);
        assert_eq!(z[0], 0.75 * 0.75);
        assert_eq!(z[5], 1.0);
    }

    #[test]
    fn sobel_of_a_ramp_is_eight_times_its_slope() {
        let a: Vec<f32> = (0..25).map(|i| (i % 5) as f32).collect();
        let s = sobel(&a, 5, 5, 1);
        assert_eq!(s[7], 8.0);
        assert!(sobel(&a, 5, 5, 0).iter().all(|&v| v == 0.0));
    }
}
