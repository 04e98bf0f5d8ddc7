//! The largest closed iso-line of a field, point for point as `skimage.measure.find_contours`.
//!
//! Marching squares with skimage's cases (`fully_connected="low"`) and edge interpolation; the loop with
//! the largest enclosed area is returned from the point where skimage's assembly closes it (the end of the
//! loop's last segment in raster order), in skimage's direction. Two situations are left to skimage
//! ([`Iso::Fallback`]): a line reaching the array border (skimage then returns open lines) and a sample
//! exactly at the level on a crossed edge (skimage then joins segments by coordinates).

/// Outcome of [`largest_iso_loop`].
#[derive(Debug, Clone, PartialEq)]
pub enum Iso {
    /// (row, col) points, the first not repeated at the end.
    Loop(Vec<[f64; 2]>),
    /// No closed loop of at least 4 points.
    NoLoop,
    /// A case the caller must hand to skimage (see the module docs).
    Fallback,
}

/// Segments of each marching-squares case (bit 1 upper-left, 2 upper-right, 4 lower-left, 8 lower-right
/// corner above the level) as (from, to) cell edges: 0 top, 1 bottom, 2 left, 3 right; saddles have two.
const CASES: [&[(u8, u8)]; 16] = [
    &[],
    &[(0, 2)],
    &[(3, 0)],
    &[(3, 2)],
    &[(2, 1)],
    &[(0, 1)],
    &[(3, 0), (2, 1)],
    &[(3, 1)],
    &[(1, 3)],
    &[(0, 2), (1, 3)],
    &[(1, 0)],
    &[(1, 2)],
    &[(2, 3)],
    &[(0, 3)],
    &[(2, 0)],
    &[],
];

const NONE: u32 = u32::MAX;

/// Largest closed iso-line of `f` (`rows x cols`, row-major) at `level`; samples compare as float64.
pub fn largest_iso_loop<T: Copy + Into<f64>>(f: &[T], rows: usize, cols: usize, level: f64) -> Iso {
    assert_eq!(f.len(), rows * cols, "field size");
    if rows < 3 || cols < 3 {
        return Iso::Fallback;
    }
    let above: Vec<bool> = f.iter().map(|&v| v.into() > level).collect();
    let border_above = (0..cols).any(|c| above[c] || above[(rows - 1) * cols + c])
        || (0..rows).any(|r| above[r * cols] || above[r * cols + cols - 1]);
    if border_above {
        return Iso::Fallback;
    }
    // edge ids: horizontal (r, c)-(r, c+1) -> r cols + c; vertical (r, c)-(r+1, c) -> rows cols + r cols + c
    let hw = rows * cols;
    let mut segs: Vec<(usize, usize)> = Vec::new(); // (from edge, to edge) in processing order
    for r in 0..rows - 1 {
        for c in 0..cols - 1 {
            let i = r * cols + c;
            let a = above[i];
            if a == above[i + 1] && a == above[i + cols] && a == above[i + cols + 1] {
                continue; // all four corners on one side: no segment (most cells)
            }
            let k = above[i] as usize
                | (above[i + 1] as usize) << 1
                | (above[i + cols] as usize) << 2
                | (above[i + cols + 1] as usize) << 3;
            let edge = [i, i + cols, hw + i, hw + i + 1];
            segs.extend(
                CASES[k]
                    .iter()
                    .map(|&(a, b)| (edge[a as usize], edge[b as usize])),
            );
        }
    }
    // nodes = crossed edges in increasing id; node j: its segment leads to node next[j], processed key[j]-th
    let mut order: Vec<u32> = (0..segs.len() as u32).collect();
    order.sort_unstable_by_key(|&s| segs[s as usize].0);
    let ids: Vec<usize> = order.iter().map(|&s| segs[s as usize].0).collect();
    if ids.windows(2).any(|p| p[0] == p[1]) {
        return Iso::Fallback; // two segments leave one edge: not a set of closed loops
    }
    let n = ids.len();
    let mut next = vec![0u32; n];
    let key: Vec<u32> = order.clone();
    for (j, &s) in order.iter().enumerate() {
        match ids.binary_search(&segs[s as usize].1) {
            Ok(t) => next[j] = t as u32,
            Err(_) => return Iso::Fallback, // a line that does not close
        }
    }
    // crossing points, interpolated from the top/left sample of each edge as skimage does
    let mut pos = Vec::with_capacity(n);
    for &e in &ids {
        let (h, p) = (e < hw, e % hw);
        let (r, c) = (p / cols, p % cols);
        let fa: f64 = f[p].into();
        let fb: f64 = f[if h { p + 1 } else { p + cols }].into();
        if fa == level || fb == level {
            return Iso::Fallback;
        }
        let frac = (level - fa) / (fb - fa);
        pos.push(if h {
            [r as f64, c as f64 + frac]
        } else {
            [r as f64 + frac, c as f64]
        });
    }
    // loops: label every node with its loop (traversal), then shoelace sums in increasing edge id
    let mut loop_of = vec![NONE; n];
    let mut loops: Vec<(usize, u32, usize)> = Vec::new(); // (points, first key, node of the last key)
    for e in 0..n {
        if loop_of[e] != NONE {
            continue;
        }
        let id = loops.len() as u32;
        let (mut count, mut first, mut last, mut last_key) = (0usize, u32::MAX, e, 0u32);
        let mut j = e;
        while loop_of[j] == NONE {
            loop_of[j] = id;
            count += 1;
            first = first.min(key[j]);
            if key[j] >= last_key {
                last_key = key[j];
                last = j;
            }
            j = next[j] as usize;
        }
        loops.push((count, first, last));
    }
    let mut area = vec![0f64; loops.len()];
    for e in 0..n {
        let (a, b) = (pos[e], pos[next[e] as usize]);
        area[loop_of[e] as usize] += a[1] * b[0] - b[1] * a[0];
    }
    let mut best: Option<(f64, u32, usize)> = None; // (area, first key, loop)
    for (l, &(count, first, _)) in loops.iter().enumerate() {
        let a = if count < 4 {
            -1.0
        } else {
            (0.5 * area[l]).abs()
        };
        let better = match best {
            None => true,
            Some((ba, bf, _)) => a > ba || (a == ba && first < bf),
        };
        if better {
            best = Some((a, first, l));
        }
    }
    let Some((a, _, l)) = best else {
        return Iso::NoLoop;
    };
    if a <= 0.0 {
        return Iso::NoLoop;
    }
    let (count, _, last) = loops[l];
    let mut out = Vec::with_capacity(count);
    let mut j = next[last] as usize;
    for _ in 0..count {
        out.push(pos[j]);
        j = next[j] as usize;
    }
    Iso::Loop(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc(n: usize, r: f64) -> Vec<f64> {
        let c = (n as f64 - 1.0) / 2.0;
        (0..n * n)
            .map(|i| r - (((i / n) as f64 - c).powi(2) + ((i % n) as f64 - c).powi(2)).sqrt())
            .collect()
    }

    #[test]
    fn a_disc_gives_one_loop_of_its_area() {
        let f = disc(41, 15.3);
        let Iso::Loop(p) = largest_iso_loop(&f, 41, 41, 0.0) else {
            panic!("no loop")
        };
        let a: f64 = (0..p.len())
            .map(|i| {
                let (u, v) = (p[i], p[(i + 1) % p.len()]);
                u[1] * v[0] - v[1] * u[0]
            })
            .sum::<f64>()
            * 0.5;
        assert!(
            (a.abs() / (std::f64::consts::PI * 15.3 * 15.3) - 1.0).abs() < 0.01,
            "area {a}"
        );
        assert!(p
            .iter()
            .all(|q| ((q[0] - 20.0).hypot(q[1] - 20.0) - 15.3).abs() < 0.05));
    }

    #[test]
    fn the_larger_of_two_blobs_is_chosen_and_border_contact_falls_back() {
        let n = 30;
        let mut f = vec![0f32; n * n];
        for r in 3..6 {
            for c in 3..6 {
                f[r * n + c] = 1.0;
            }
        }
        for r in 10..20 {
            for c in 10..22 {
                f[r * n + c] = 1.0;
            }
        }
        let Iso::Loop(p) = largest_iso_loop(&f, n, n, 0.5) else {
            panic!()
        };
        assert!(p.iter().all(|q| q[0] > 9.0 && q[1] > 9.0));
        f[0] = 1.0;
        assert_eq!(largest_iso_loop(&f, n, n, 0.5), Iso::Fallback);
        assert_eq!(largest_iso_loop(&vec![0f32; n * n], n, n, 0.5), Iso::NoLoop);
    }
}
