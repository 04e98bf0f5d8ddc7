//! Whole-image steps of the threshold segmentation (`segment` in `pavedem.imaging.segment`), with numpy's
//! float32 arithmetic so the labels do not change.

/// Mean over `f x f` blocks (a last partial row or column of blocks dropped): the block's samples added in
/// raster order, then scaled by `1 / f^2`, in float32 (what adding numpy's strided slices in that order gives).
pub fn bin_mean(a: &[f32], rows: usize, cols: usize, f: usize) -> (Vec<f32>, usize, usize) {
    assert!(f >= 1 && a.len() == rows * cols, "image size and factor");
    let (h, w) = (rows / f, cols / f);
    let scale = (1.0 / (f * f) as f64) as f32;
    let mut out = vec![0f32; h * w];
    for (r, o) in out.chunks_exact_mut(w.max(1)).take(h).enumerate() {
        let row = |dr: usize| &a[(r * f + dr) * cols..(r * f + dr) * cols + w * f];
        if f == 2 {
            // the common case, written so that it vectorises; the same sums in the same order
            for ((v, p), q) in o
                .iter_mut()
                .zip(row(0).chunks_exact(2))
                .zip(row(1).chunks_exact(2))
            {
                *v = (((p[0] + p[1]) + q[0]) + q[1]) * scale;
            }
            continue;
        }
        for (c, v) in o.iter_mut().enumerate() {
            let mut s = row(0)[c * f];
            for dr in 0..f {
                for &x in &row(dr)[c * f + (dr == 0) as usize..(c + 1) * f] {
                    s += x;
                }
            }
            *v = s * scale;
        }
    }
    (out, h, w)
}

/// A horizontal run of set pixels: row, first column, one past the last column.
#[derive(Clone, Copy)]
struct Run {
    row: usize,
    c0: usize,
    c1: usize,
}

/// The runs of `m` (raster order) and the 4-connected component of each, components numbered 0.. in the
/// raster order of their first pixel. Union-find over runs: a run joins the runs of the row above whose
/// columns overlap it.
fn run_components(m: &[bool], rows: usize, cols: usize) -> (Vec<Run>, Vec<u32>, usize) {
    let mut runs = Vec::new();
    let mut row_start = Vec::with_capacity(rows + 1); // index of each row's first run
    for r in 0..rows {
        row_start.push(runs.len());
        let row = &m[r * cols..(r + 1) * cols];
        let mut c = 0;
        while c < cols {
            if !row[c] {
                c += 1;
                continue;
            }
            let c0 = c;
            while c < cols && row[c] {
                c += 1;
            }
            runs.push(Run { row: r, c0, c1: c });
        }
    }
    row_start.push(runs.len());
    let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
    fn find(p: &mut [u32], mut x: u32) -> u32 {
        while p[x as usize] != x {
            p[x as usize] = p[p[x as usize] as usize];
            x = p[x as usize];
        }
        x
    }
    for r in 1..rows {
        let (above, here) = (
            row_start[r - 1]..row_start[r],
            row_start[r]..row_start[r + 1],
        );
        let mut a = above.start;
        for k in here {
            let run = runs[k];
            while a < above.end && runs[a].c1 <= run.c0 {
                a += 1;
            }
            let mut b = a;
            while b < above.end && runs[b].c0 < run.c1 {
                let (x, y) = (find(&mut parent, k as u32), find(&mut parent, b as u32));
                if x != y {
                    parent[x.max(y) as usize] = x.min(y); // the root is the component's first run
                }
                b += 1;
            }
        }
    }
    let mut comp = vec![u32::MAX; runs.len()];
    let mut n = 0usize;
    for k in 0..runs.len() {
        let root = find(&mut parent, k as u32) as usize;
        if comp[root] == u32::MAX {
            comp[root] = n as u32; // roots are first runs, met in raster order
            n += 1;
        }
        comp[k] = comp[root];
    }
    (runs, comp, n)
}

/// `fg` with its holes filled: background regions (4-connected) that do not reach the image border
/// become foreground, as `scipy.ndimage.binary_fill_holes` (tested).
pub fn fill_holes(fg: &[bool], rows: usize, cols: usize) -> Vec<bool> {
    let bg: Vec<bool> = fg.iter().map(|&v| !v).collect();
    let (runs, comp, n) = run_components(&bg, rows, cols);
    let mut outside = vec![false; n];
    for (run, &k) in runs.iter().zip(&comp) {
        if run.row == 0 || run.row + 1 == rows || run.c0 == 0 || run.c1 == cols {
            outside[k as usize] = true;
        }
    }
    let mut out = fg.to_vec();
    for (run, &k) in runs.iter().zip(&comp) {
        if !outside[k as usize] {
            out[run.row * cols + run.c0..run.row * cols + run.c1].fill(true);
        }
    }
    out
}

/// 4-connected components of `fg`, numbered 1.. in the raster order of their first pixel (as
/// `scipy.ndimage.label`), with each one's bounding box `(row0, row1, col0, col1)` (ends exclusive) and
/// pixel count.
pub fn label4(fg: &[bool], rows: usize, cols: usize) -> (Vec<i32>, Vec<[usize; 4]>, Vec<usize>) {
    let (runs, comp, n) = run_components(fg, rows, cols);
    let mut lab = vec![0i32; fg.len()];
    let mut boxes = vec![[usize::MAX, 0, usize::MAX, 0]; n];
    let mut areas = vec![0usize; n];
    for (run, &k) in runs.iter().zip(&comp) {
        let k = k as usize;
        lab[run.row * cols + run.c0..run.row * cols + run.c1].fill(k as i32 + 1);
        let b = &mut boxes[k];
        *b = [
            b[0].min(run.row),
            b[1].max(run.row + 1),
            b[2].min(run.c0),
            b[3].max(run.c1),
        ];
        areas[k] += run.c1 - run.c0;
    }
    (lab, boxes, areas)
}

/// Pixel count over convex-hull area of the pixels labelled `label` in the box `(row0, row1, col0, col1)`
/// (the hull of the pixel corners, so a square gives 1). Only the first and last pixel of each row can
/// be hull vertices; the corners are kept in doubled integer coordinates, so the hull area is exact.
pub fn solidity(
    labels: &[i32],
    cols: usize,
    label: i32,
    (r0, r1, c0, c1): (usize, usize, usize, usize),
) -> f64 {
    let mut pts: Vec<(i64, i64)> = Vec::new();
    let mut count = 0usize;
    for r in r0..r1 {
        let row = &labels[r * cols + c0..r * cols + c1];
        let Some(lo) = row.iter().position(|&l| l == label) else {
            continue;
        };
        let hi = row.iter().rposition(|&l| l == label).unwrap_or(lo);
        count += row[lo..=hi].iter().filter(|&&l| l == label).count();
        let (y, xl, xh) = (2 * r as i64, 2 * (c0 + lo) as i64, 2 * (c0 + hi) as i64);
        pts.extend([
            (y - 1, xl - 1),
            (y + 1, xl - 1),
            (y - 1, xh + 1),
            (y + 1, xh + 1),
        ]);
    }
    let twice_area = convex_hull_twice_area(&mut pts);
    if twice_area <= 0 {
        return 1.0;
    }
    count as f64 / (twice_area as f64 / 8.0) // doubled coordinates: 4 x the area, shoelace gives 2 x
}

/// Twice the area of the convex hull of `pts` (Andrew's monotone chain, integer arithmetic).
fn convex_hull_twice_area(pts: &mut Vec<(i64, i64)>) -> i64 {
    pts.sort_unstable();
    pts.dedup();
    if pts.len() < 3 {
        return 0;
    }
    fn cross(o: (i64, i64), a: (i64, i64), b: (i64, i64)) -> i64 {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    }
    fn half_hull<'a>(pts: impl Iterator<Item = &'a (i64, i64)>) -> Vec<(i64, i64)> {
        let mut h: Vec<(i64, i64)> = Vec::new();
        for &p in pts {
            while h.len() >= 2 && cross(h[h.len() - 2], h[h.len() - 1], p) <= 0 {
                h.pop();
            }
            h.push(p);
        }
        h.pop(); // the last point starts the other half
        h
    }
    let mut hull = half_hull(pts.iter());
    hull.extend(half_hull(pts.iter().rev()));
    (0..hull.len())
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum::<i64>()
        .abs()
}

/// Counts of `((v - lo) * k) as integer` in `bins` bins (float32 arithmetic, truncation), as
/// `np.bincount(((img - lo) * k).astype(np.intp))` for values in `[lo, lo + (bins - 1) / k]`; None when a
/// value is below `lo` or NaN.
pub fn histogram(a: &[f32], lo: f32, k: f32, bins: usize) -> Option<Vec<u64>> {
    let mut counts = vec![0u64; bins];
    for &v in a {
        if v.is_nan() || v < lo {
            return None;
        }
        let i = ((v - lo) * k) as usize; // float -> int `as` truncates toward 0, as astype does
        counts[i.min(bins - 1)] += 1;
    }
    Some(counts)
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
        let fg: Vec<bool> = img
            .iter()
            .flat_map(|r| r.bytes().map(|b| b == b'#'))
            .collect();
        let filled = fill_holes(&fg, rows, cols);
        assert!(filled[2 * cols + 2] && !filled[2 * cols + 7]);
        let (lab, boxes, areas) = label4(&filled, rows, cols);
        assert_eq!((lab[cols + 1], lab[cols + 8], lab[3 * cols + 6]), (1, 2, 3));
        assert_eq!(boxes, vec![[1, 4, 1, 4], [1, 4, 8, 10], [3, 5, 6, 7]]);
        assert_eq!(areas, vec![9, 4, 2]);
    }

    #[test]
    fn solidity_of_a_square_is_one_and_of_an_l_shape_three_quarters_of_its_hull() {
        let cols = 6;
        let mut lab = vec![0i32; 6 * cols];
        for r in 1..4 {
            for c in 1..4 {
                lab[r * cols + c] = 2;
            }
        }
        assert_eq!(solidity(&lab, cols, 2, (1, 4, 1, 4)), 1.0);
        // an L of 3 pixels in a 2 x 2 box: hull area 3.5 (one corner cut), 3 pixels
        let mut l = vec![0i32; 4 * 4];
        l[4 + 1] = 1;
        l[2 * 4 + 1] = 1;
        l[2 * 4 + 2] = 1;
        assert!((solidity(&l, 4, 1, (1, 3, 1, 3)) - 3.0 / 3.5).abs() < 1e-12);
    }

    #[test]
    fn histogram_counts_each_value_once() {
        let a = [0.0f32, 0.5, 1.0, 0.25];
        assert_eq!(histogram(&a, 0.0, 3.0, 4), Some(vec![2, 1, 0, 1])); // 0, 1.5, 3, 0.75 truncated
        assert_eq!(histogram(&a, 0.1, 3.0, 4), None);
    }
}
