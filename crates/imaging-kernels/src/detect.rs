//! Whole-image steps of the threshold segmentation (`segment` in `pavedem.imaging.segment`), with numpy's
//! float32 arithmetic so the labels do not change.

/// Mean over `f x f` blocks (a last partial row or column of blocks dropped), summed block position by
/// block position in raster order and scaled by `1 / f^2` in float32, as `_bin` does with numpy.
pub fn bin_mean(a: &[f32], rows: usize, cols: usize, f: usize) -> (Vec<f32>, usize, usize) {
    assert!(f >= 1 && a.len() == rows * cols, "image size and factor");
    let (h, w) = (rows / f, cols / f);
    let scale = (1.0 / (f * f) as f64) as f32;
    let mut out = vec![0f32; h * w];
    for (r, o) in out.chunks_exact_mut(w.max(1)).take(h).enumerate() {
        let block_rows: Vec<&[f32]> = (0..f).map(|dr| &a[(r * f + dr) * cols..(r * f + dr) * cols + w * f]).collect();
        for (c, v) in o.iter_mut().enumerate() {
            let mut s = block_rows[0][c * f];
            for (dr, row) in block_rows.iter().enumerate() {
                for &x in &row[c * f + (dr == 0) as usize..(c + 1) * f] {
                    s += x;
                }
            }
            *v = s * scale;
        }
    }
    (out, h, w)
}

/// `fg` with its holes filled: background regions (4-connected) that do not reach the image border
/// become foreground, as `_fill_holes` does with `ndi.label`.
pub fn fill_holes(fg: &[bool], rows: usize, cols: usize) -> Vec<bool> {
    let mut outside = vec![false; fg.len()]; // background reached from the border
    let mut stack: Vec<usize> = Vec::new();
    let seed = |i: usize, outside: &mut Vec<bool>, stack: &mut Vec<usize>| {
        if !fg[i] && !outside[i] {
            outside[i] = true;
            stack.push(i);
        }
    };
    for c in 0..cols {
        seed(c, &mut outside, &mut stack);
        seed((rows - 1) * cols + c, &mut outside, &mut stack);
    }
    for r in 0..rows {
        seed(r * cols, &mut outside, &mut stack);
        seed(r * cols + cols - 1, &mut outside, &mut stack);
    }
    while let Some(i) = stack.pop() {
        let (r, c) = (i / cols, i % cols);
        if r > 0 { seed(i - cols, &mut outside, &mut stack); }
        if r + 1 < rows { seed(i + cols, &mut outside, &mut stack); }
        if c > 0 { seed(i - 1, &mut outside, &mut stack); }
        if c + 1 < cols { seed(i + 1, &mut outside, &mut stack); }
    }
    outside.iter().map(|&o| !o).collect()
}

/// 4-connected components of `fg`, numbered 1.. in the raster order of their first pixel (as
/// `scipy.ndimage.label`), with each one's bounding box `(row0, row1, col0, col1)` (ends exclusive) and
/// pixel count.
pub fn label4(fg: &[bool], rows: usize, cols: usize) -> (Vec<i32>, Vec<[usize; 4]>, Vec<usize>) {
    let mut lab = vec![0i32; fg.len()];
    let (mut boxes, mut areas) = (Vec::new(), Vec::new());
    let mut stack = Vec::new();
    for s in 0..fg.len() {
        if !fg[s] || lab[s] != 0 {
            continue;
        }
        let id = boxes.len() as i32 + 1;
        let (mut bx, mut n) = ([s / cols, s / cols + 1, s % cols, s % cols + 1], 0usize);
        lab[s] = id;
        stack.push(s);
        while let Some(i) = stack.pop() {
            let (r, c) = (i / cols, i % cols);
            n += 1;
            bx = [bx[0].min(r), bx[1].max(r + 1), bx[2].min(c), bx[3].max(c + 1)];
            let mut visit = |j: usize| {
                if fg[j] && lab[j] == 0 {
                    lab[j] = id;
                    stack.push(j);
                }
            };
            if r > 0 { visit(i - cols); }
            if r + 1 < rows { visit(i + cols); }
            if c > 0 { visit(i - 1); }
            if c + 1 < cols { visit(i + 1); }
        }
        boxes.push(bx);
        areas.push(n);
    }
    (lab, boxes, areas)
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
    fn holes_are_filled_and_components_numbered_in_raster_order() {
        // a ring with a hole, a bar touching the border, a dot touching the bottom
        let img = [
            "..........",
            ".###....#.",
            ".#.#....#.",
            ".###..#.##",
            "......#...",
        ];
        let (rows, cols) = (img.len(), img[0].len());
        let fg: Vec<bool> = img.iter().flat_map(|r| r.bytes().map(|b| b == b'#')).collect();
        let filled = fill_holes(&fg, rows, cols);
        assert!(filled[2 * cols + 2] && !filled[2 * cols + 7]);
        let (lab, boxes, areas) = label4(&filled, rows, cols);
        assert_eq!((lab[cols + 1], lab[cols + 8], lab[3 * cols + 6]), (1, 2, 3));
        assert_eq!(boxes, vec![[1, 4, 1, 4], [1, 4, 8, 10], [3, 5, 6, 7]]);
        assert_eq!(areas, vec![9, 4, 2]);
    }

    #[test]
    fn histogram_counts_each_value_once() {
        let a = [0.0f32, 0.5, 1.0, 0.25];
        assert_eq!(histogram(&a, 0.0, 3.0, 4), vec![2, 1, 0, 1]); // 0, 1.5, 3, 0.75 truncated
    }
}
