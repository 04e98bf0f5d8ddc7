//! Whole-image steps of the threshold segmentation (`segment` in `pavedem.imaging.segment`), with numpy's
//! float32 arithmetic so the labels do not change.

/// Mean over `f x f` blocks (a last partial row or column of blocks dropped), summed block position by
/// block position in raster order and scaled by `1 / f^2` in float32, as `_bin` does with numpy.
pub fn bin_mean(a: &[f32], rows: usize, cols: usize, f: usize) -> (Vec<f32>, usize, usize) {
    assert!(f >= 1 && a.len() == rows * cols, "image size and factor");
    let (h, w) = (rows / f, cols / f);
    let scale = (1.0 / (f * f) as f64) as f32;
    let mut out = vec![0f32; h * w];
    for r in 0..h {
        let o = &mut out[r * w..(r + 1) * w];
        for dr in 0..f {
            let src = &a[(r * f + dr) * cols..];
            for dc in 0..f {
                if dr == 0 && dc == 0 {
                    for (c, v) in o.iter_mut().enumerate() {
                        *v = src[c * f];
                    }
                } else {
                    for (c, v) in o.iter_mut().enumerate() {
                        *v += src[c * f + dc];
                    }
                }
            }
        }
        for v in o.iter_mut() {
            *v *= scale;
        }
    }
    (out, h, w)
}

/// Counts of `((v - lo) * k) as integer` in `bins` bins (float32 arithmetic, truncation), as
/// `np.bincount(((img - lo) * k).astype(np.intp))` for values in `[lo, lo + (bins - 1) / k]`.
pub fn histogram(a: &[f32], lo: f32, k: f32, bins: usize) -> Vec<u64> {
    let mut counts = vec![0u64; bins];
    for &v in a {
        let i = ((v - lo) * k) as usize; // float -> int `as` truncates toward 0, as astype does
        counts[i.min(bins - 1)] += 1;
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binning_averages_blocks_and_drops_the_partial_edge() {
        let a: Vec<f32> = (0..20).map(|i| i as f32).collect(); // 4 x 5
        let (b, h, w) = bin_mean(&a, 4, 5, 2);
        assert_eq!((h, w), (2, 2));
        assert_eq!(b, vec![3.0, 5.0, 13.0, 15.0]);
    }

    #[test]
    fn histogram_counts_each_value_once() {
        let a = [0.0f32, 0.5, 1.0, 0.25];
        assert_eq!(histogram(&a, 0.0, 3.0, 4), vec![2, 1, 0, 1]); // 0, 1.5, 3, 0.75 truncated
    }
}
