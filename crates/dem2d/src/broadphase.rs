//! Broad phase: a uniform cell grid and Verlet lists with a skin.
//!
//! The particle list is a half list in CSR form: the contacts of element i are those with j > i, sorted by j,
//! in `contacts[start[i]..start[i+1]]`. Contact history sits beside the list entry and is carried over at
//! each rebuild by merging the old and the new sorted lists. A rebuild happens when any element or wall moved
//! more than half the skin since the last build.
//!
//! Within it, the *near list* holds the entries within a quarter of the skin (`NEAR_SKIN`) and those that touched
//! at the last evaluation, as indices into the list in list order, rebuilt from the list whenever an element
//! moved more than half of that since. The contact
//! loop walks the near list only: a poly-disperse layer's list is mostly the skin's near misses (in a settled
//! paving layer of 2-16 mm clumps, 1 790 of 99 330 entries touch; the near list holds 22 554), and every pair
//! that can touch is in it, in the same order, so the forces and the results are exactly those of the whole list.

use rayon::prelude::*;

use crate::bodies::Elem;
use crate::contact::effective_mass;
use crate::walls::{seg_param, Segment};

/// A particle-particle list entry with its history and the force of the last evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct Contact {
    /// Tangential spring displacement (vector, LAMMPS style: projected on the tangent each step) [m].
    pub sx: f64,
    pub sy: f64,
    /// Rolling-resistance moment on i [N m].
    pub m: f64,
    /// Effective mass of the dashpots [kg] (`contact::effective_mass`: m_i m_j / (m_i + m_j) for two free
    /// bodies), set at each list build.
    pub m_eff: f64,
    pub j: u32,
    pub touching: u32,
}

impl Contact {
    /// Forget the history of a pair that no longer touches.
    #[inline(always)]
    pub fn reset(&mut self) {
        self.sx = 0.0;
        self.sy = 0.0;
        self.m = 0.0;
        self.touching = 0;
    }
}

/// A near-list entry: the index of its list entry, the partner j (so that a near miss reads no list entry) and
/// whether the pair touched at the last evaluation (the list entry's `touching`, mirrored).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NearEntry {
    pub k: u32,
    pub j: u32,
    pub touching: u32,
}

/// An element-segment list entry with its history and last force.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallContact {
    pub e: u32,
    pub seg: u32,
    pub sx: f64,
    pub sy: f64,
    pub m: f64,
    /// Force and moment on the element [N, N m]; contact point on the wall [m].
    pub fx: f64,
    pub fy: f64,
    pub t: f64,
    pub qx: f64,
    pub qy: f64,
    pub touching: bool,
}

/// The Verlet lists and the data needed to decide when to rebuild them.
#[derive(Clone, Debug, Default)]
pub struct NeighborLists {
    pub start: Vec<u32>,
    pub contacts: Vec<Contact>,
    /// Element i of each entry (derived from `start`).
    pub owner: Vec<u32>,
    pub wall_contacts: Vec<WallContact>,
    /// Element positions at the last build.
    pub ref_x: Vec<f64>,
    pub ref_y: Vec<f64>,
    pub builds: u64,
    /// The near list: entries of `contacts`, element i's in `near[near_start[i]..near_start[i+1]]`.
    pub near: Vec<NearEntry>,
    pub near_start: Vec<u32>,
    /// Element positions at the last near-list build, and the near skin then [m].
    pub near_ref_x: Vec<f64>,
    pub near_ref_y: Vec<f64>,
    pub near_skin: f64,
}

/// The near list's skin as a fraction of the list's skin.
pub const NEAR_SKIN: f64 = 0.25;

const CHUNK: usize = 512;

/// Elements binned by cell (row-major), with copies of their positions, radii and bodies in the same order: the
/// three cells of one stencil row are one contiguous run, scanned without touching the element array.
struct Grid {
    x0: f64,
    y0: f64,
    inv: f64,
    nx: usize,
    ny: usize,
    cell_start: Vec<u32>,
    items: Vec<u32>,
    x: Vec<f64>,
    y: Vec<f64>,
    r: Vec<f64>,
    body: Vec<u32>,
}

impl Grid {
    fn new(elems: &[Elem], cell: f64) -> Self {
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for e in elems {
            x0 = x0.min(e.x);
            x1 = x1.max(e.x);
            y0 = y0.min(e.y);
            y1 = y1.max(e.y);
        }
        let mut inv = 1.0 / cell;
        // Cap the grid size: far-flung elements share border cells (still correct, only slower: an element
        // outside the grid is binned in the nearest border cell, and clamping keeps neighbours in neighbouring
        // cells). The lists are sorted and filtered by exact distance, so the grid never changes the results.
        let cells = |lo: f64, hi: f64, inv: f64| {
            ((((hi - lo) * inv).floor().min(1e9) as usize).saturating_add(1)).min(1 << 14)
        };
        let (mut nx, mut ny) = (cells(x0, x1, inv), cells(y0, y1, inv));
        let budget = (16 * elems.len()).max(1 << 20);
        if nx * ny > budget {
            // a few bodies far from the rest: fit the grid to the bulk (from the 1st to the 99th percentile)
            let bulk = |v: Vec<f64>| -> (f64, f64) {
                let mut v: Vec<f64> = v.into_iter().filter(|c| c.is_finite()).collect();
                if v.is_empty() {
                    return (0.0, 0.0);
                }
                let k = v.len() / 100;
                let n = v.len();
                let lo = *v.select_nth_unstable_by(k, f64::total_cmp).1;
                let hi = *v.select_nth_unstable_by(n - 1 - k, f64::total_cmp).1;
                (lo, hi)
            };
            (x0, x1) = bulk(elems.iter().map(|e| e.x).collect());
            (y0, y1) = bulk(elems.iter().map(|e| e.y).collect());
            (nx, ny) = (cells(x0, x1, inv), cells(y0, y1, inv));
            while nx * ny > budget {
                // the bulk itself is sparse: larger cells
                inv *= 0.5;
                (nx, ny) = (cells(x0, x1, inv), cells(y0, y1, inv));
            }
        }
        let mut g = Grid {
            x0,
            y0,
            inv,
            nx,
            ny,
            cell_start: vec![0; nx * ny + 1],
            items: vec![0; elems.len()],
            x: vec![],
            y: vec![],
            r: vec![],
            body: vec![],
        };
        let cells: Vec<u32> = elems.iter().map(|e| g.cell_of(e.x, e.y) as u32).collect();
        for &c in &cells {
            g.cell_start[c as usize + 1] += 1;
        }
        for k in 0..nx * ny {
            g.cell_start[k + 1] += g.cell_start[k];
        }
        let mut fill = g.cell_start.clone();
        for (i, &c) in cells.iter().enumerate() {
            g.items[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        g.x = g.items.iter().map(|&i| elems[i as usize].x).collect();
        g.y = g.items.iter().map(|&i| elems[i as usize].y).collect();
        g.r = g.items.iter().map(|&i| elems[i as usize].r).collect();
        g.body = g.items.iter().map(|&i| elems[i as usize].body).collect();
        g
    }

    /// Item range of cells (cx0..=cx1, cy).
    #[inline(always)]
    fn row(&self, cx0: usize, cx1: usize, cy: usize) -> std::ops::Range<usize> {
        let k = cy * self.nx;
        self.cell_start[k + cx0] as usize..self.cell_start[k + cx1 + 1] as usize
    }

    #[inline(always)]
    fn coords(&self, x: f64, y: f64) -> (usize, usize) {
        let cx = (((x - self.x0) * self.inv).max(0.0) as usize).min(self.nx - 1);
        let cy = (((y - self.y0) * self.inv).max(0.0) as usize).min(self.ny - 1);
        (cx, cy)
    }

    #[inline(always)]
    fn cell_of(&self, x: f64, y: f64) -> usize {
        let (cx, cy) = self.coords(x, y);
        cy * self.nx + cx
    }

    #[inline(always)]
    fn cell(&self, cx: usize, cy: usize) -> &[u32] {
        let k = cy * self.nx + cx;
        &self.items[self.cell_start[k] as usize..self.cell_start[k + 1] as usize]
    }
}

impl NeighborLists {
    /// True if an element moved more than half the skin since the last build, or `wall_moved` does.
    pub fn needs_rebuild(&self, max_disp_sq: f64, skin: f64) -> bool {
        self.builds == 0 || max_disp_sq > 0.25 * skin * skin
    }

    /// True if an element moved more than half the near skin since the last near-list build.
    pub fn needs_near_rebuild(&self, max_near_disp_sq: f64) -> bool {
        max_near_disp_sq > 0.25 * self.near_skin * self.near_skin
    }

    /// Rebuild the near list from the list at the current positions: the entries whose elements are closer than
    /// r_i + r_j + `near_skin`, in list order, and those that touched at the last evaluation (the contact loop
    /// then resets their history if they no longer touch, as it always did). A pair left out cannot touch before
    /// one of its elements moves half the near skin. The list itself is not changed.
    pub fn rebuild_near(&mut self, elems: &[Elem], near_skin: f64) {
        let n = elems.len();
        self.near.clear();
        self.near_start.clear();
        self.near_start.push(0);
        if self.start.len() == n + 1 {
            for (i, ei) in elems.iter().enumerate() {
                let (k0, k1) = (self.start[i] as usize, self.start[i + 1] as usize);
                for (k, c) in self.contacts[k0..k1].iter().enumerate() {
                    let ej = &elems[c.j as usize];
                    let (dx, dy) = (ei.x - ej.x, ei.y - ej.y);
                    let cut = ei.r + ej.r + near_skin;
                    if c.touching != 0 || dx * dx + dy * dy < cut * cut {
                        self.near.push(NearEntry {
                            k: (k0 + k) as u32,
                            j: c.j,
                            touching: c.touching,
                        });
                    }
                }
                self.near_start.push(self.near.len() as u32);
            }
        } else {
            self.near_start.resize(n + 1, 0);
        }
        self.near_ref_x = elems.iter().map(|e| e.x).collect();
        self.near_ref_y = elems.iter().map(|e| e.y).collect();
        self.near_skin = near_skin;
    }

    /// Renumber the elements (element e becomes map[e]), keeping every pair's history; the lists must be
    /// rebuilt before use. A pair whose order flips takes the partner's view of the history (negated).
    pub fn renumber(&mut self, map: &[u32]) {
        let n = map.len();
        if self.start.len() == n + 1 {
            let mut entries: Vec<(u32, Contact)> = Vec::with_capacity(self.contacts.len());
            for i in 0..n {
                for c in &self.contacts[self.start[i] as usize..self.start[i + 1] as usize] {
                    let (a, b) = (map[i], map[c.j as usize]);
                    entries.push(if a < b {
                        (a, Contact { j: b, ..*c })
                    } else {
                        (
                            b,
                            Contact {
                                j: a,
                                sx: -c.sx,
                                sy: -c.sy,
                                m: -c.m,
                                ..*c
                            },
                        )
                    });
                }
            }
            // pairs are unique, so the unstable parallel sort is deterministic
            entries.par_sort_unstable_by_key(|e| (e.0, e.1.j));
            let mut start = vec![0u32; n + 1];
            for e in &entries {
                start[e.0 as usize + 1] += 1;
            }
            for i in 0..n {
                start[i + 1] += start[i];
            }
            self.start = start;
            self.contacts = entries.into_iter().map(|e| e.1).collect();
        }
        for wc in self.wall_contacts.iter_mut() {
            wc.e = map[wc.e as usize];
        }
        self.wall_contacts.sort_unstable_by_key(|c| (c.e, c.seg));
    }

    /// Fill `owner` from `start`.
    pub fn derive_owner(&mut self) {
        self.owner.clear();
        self.owner.reserve(self.contacts.len());
        for i in 0..self.start.len().saturating_sub(1) {
            let count = (self.start[i + 1] - self.start[i]) as usize;
            self.owner.extend(std::iter::repeat(i as u32).take(count));
        }
    }

    /// Rebuild both lists for the current positions, keeping the history of pairs present in both.
    pub fn rebuild(&mut self, elems: &[Elem], segments: &[Segment], skin: f64) {
        let n = elems.len();
        let rmax = elems.iter().map(|e| e.r).fold(0.0, f64::max);
        let grid = Grid::new(elems, (2.0 * rmax + skin).max(1e-300));

        // Candidate partners per element, built in parallel chunks and concatenated in order.
        let chunks: Vec<(Vec<u32>, Vec<Contact>)> = (0..n)
            .into_par_iter()
            .step_by(CHUNK)
            .map(|i0| {
                let i1 = (i0 + CHUNK).min(n);
                let mut counts = Vec::with_capacity(i1 - i0);
                let mut js: Vec<u32> = Vec::with_capacity((i1 - i0) * 4);
                let mut out: Vec<Contact> = Vec::with_capacity((i1 - i0) * 4);
                for i in i0..i1 {
                    let ei = &elems[i];
                    let (cx, cy) = grid.coords(ei.x, ei.y);
                    let before = js.len();
                    let (cx0, cx1) = (cx.saturating_sub(1), (cx + 1).min(grid.nx - 1));
                    for ny in cy.saturating_sub(1)..=(cy + 1).min(grid.ny - 1) {
                        for k in grid.row(cx0, cx1, ny) {
                            let j = grid.items[k];
                            let dx = ei.x - grid.x[k];
                            let dy = ei.y - grid.y[k];
                            let cut = ei.r + grid.r[k] + skin;
                            if dx * dx + dy * dy < cut * cut
                                && j as usize > i
                                && grid.body[k] != ei.body
                            {
                                js.push(j);
                            }
                        }
                    }
                    js[before..].sort_unstable();
                    counts.push((js.len() - before) as u32);
                    let mi = ei.m;
                    out.extend(js[before..].iter().map(|&j| {
                        let mj = elems[j as usize].m;
                        Contact {
                            j,
                            m_eff: effective_mass(mi, mj),
                            ..Default::default()
                        }
                    }));
                }
                (counts, out)
            })
            .collect();

        let mut start = Vec::with_capacity(n + 1);
        start.push(0u32);
        let mut new = Vec::with_capacity(chunks.iter().map(|c| c.1.len()).sum());
        for (counts, js) in &chunks {
            for &c in counts {
                start.push(start.last().unwrap() + c);
            }
            new.extend_from_slice(js);
        }

        // Carry the history over: both lists are sorted by (i, j).
        if self.builds > 0 && self.start.len() == n + 1 {
            let old = &self.contacts;
            let old_start = &self.start;
            let new_start = &start;
            new.par_chunks_mut(CHUNK * 4)
                .enumerate()
                .for_each(|(ci, chunk)| {
                    let k0 = ci * CHUNK * 4;
                    let k1 = k0 + chunk.len();
                    // first element whose range intersects [k0, k1)
                    let mut i = new_start
                        .partition_point(|&s| (s as usize) <= k0)
                        .saturating_sub(1);
                    while i < n && (new_start[i] as usize) < k1 {
                        let (a0, a1) = (old_start[i] as usize, old_start[i + 1] as usize);
                        let (b0, b1) = (
                            (new_start[i] as usize).max(k0),
                            (new_start[i + 1] as usize).min(k1),
                        );
                        let mut a = a0;
                        for b in b0..b1 {
                            let j = chunk[b - k0].j;
                            while a < a1 && old[a].j < j {
                                a += 1;
                            }
                            if a < a1 && old[a].j == j {
                                let o = &old[a];
                                let c = &mut chunk[b - k0];
                                c.sx = o.sx;
                                c.sy = o.sy;
                                c.m = o.m;
                                c.touching = o.touching;
                            }
                        }
                        i += 1;
                    }
                });
        }

        // Wall list: elements within r + skin of each segment, sorted by (element, segment).
        let mut wall_new: Vec<WallContact> = Vec::new();
        let reach = rmax + skin;
        for (si, s) in segments.iter().enumerate() {
            let (c0x, c0y) = grid.coords(s.ax.min(s.bx) - reach, s.ay.min(s.by) - reach);
            let (c1x, c1y) = grid.coords(s.ax.max(s.bx) + reach, s.ay.max(s.by) + reach);
            for cy in c0y..=c1y {
                for cx in c0x..=c1x {
                    for &e in grid.cell(cx, cy) {
                        let el = &elems[e as usize];
                        let t = seg_param(s, el.x, el.y).clamp(0.0, 1.0);
                        let qx = s.ax + t * (s.bx - s.ax);
                        let qy = s.ay + t * (s.by - s.ay);
                        let cut = el.r + skin;
                        if (el.x - qx).powi(2) + (el.y - qy).powi(2) < cut * cut {
                            wall_new.push(WallContact {
                                e,
                                seg: si as u32,
                                ..Default::default()
                            });
                        }
                    }
                }
            }
        }
        wall_new.sort_unstable_by_key(|c| (c.e, c.seg));
        {
            let mut a = 0;
            let old = &self.wall_contacts;
            for c in wall_new.iter_mut() {
                while a < old.len() && (old[a].e, old[a].seg) < (c.e, c.seg) {
                    a += 1;
                }
                if a < old.len() && (old[a].e, old[a].seg) == (c.e, c.seg) {
                    c.sx = old[a].sx;
                    c.sy = old[a].sy;
                    c.m = old[a].m;
                    c.touching = old[a].touching;
                    // the last force and contact point: the wall pass books the dashpot energy from them
                    c.fx = old[a].fx;
                    c.fy = old[a].fy;
                    c.t = old[a].t;
                    c.qx = old[a].qx;
                    c.qy = old[a].qy;
                }
            }
        }
        self.start = start;
        self.contacts = new;
        self.derive_owner();
        self.wall_contacts = wall_new;
        self.ref_x = elems.iter().map(|e| e.x).collect();
        self.ref_y = elems.iter().map(|e| e.y).collect();
        self.builds += 1;
        self.rebuild_near(elems, NEAR_SKIN * skin);
    }
}
