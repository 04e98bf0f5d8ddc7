//! The particle-particle contact pass: fixed-size blocks of elements, forces scattered in list order and
//! cross-block forces applied in block order, so every sum runs in the same order for any thread count.

use crate::bodies::Elem;
use crate::broadphase::{Contact, NearEntry};
use crate::contact::{force_law, ContactForce, Kinematics, LAW_LAMMPS, LAW_MIXED, LAW_PFC};
use crate::error::DemError;
use crate::material::{MaterialTable, PairConstants};
use crate::pair_batch::{lammps_lanes, pfc_lanes, Batch, BatchOut, LANES};
use crate::team::{SyncPtr, Team};

use super::{merge, ChunkOut, World, BLOCK};

impl World {
    /// Particle-particle contacts. Elements are split in blocks of fixed size (independent of the thread count);
    /// each block scatters its forces into the accumulators of its own elements in list order, and forces on
    /// elements of later blocks go to a per-block buffer that is applied afterwards in block order. Every
    /// element therefore sums its forces in the same order whatever the number of threads.
    pub(super) fn particle_contacts<const ENERGY: bool>(
        &mut self,
        team: &Team,
        update: bool,
    ) -> ChunkOut {
        let n = self.bodies.n_elems();
        self.acc.resize(n, [0.0; 3]);
        let nblocks = n.div_ceil(BLOCK);
        self.cross.resize_with(nblocks, Vec::new);
        let mats = &self.materials;
        let pass = PairPass {
            elems: &self.bodies.elems,
            elem_start: &self.bodies.elem_start,
            near: SyncPtr(self.lists.near.as_mut_ptr()),
            near_start: &self.lists.near_start,
            owner: &self.lists.owner,
            contacts: SyncPtr(self.lists.contacts.as_mut_ptr()),
            acc: SyncPtr(self.acc.as_mut_ptr()),
            mats,
            // every particle of one material: no table look-up per contact
            single: self.particle_material.map(|m| *mats.pair(m, m)),
            dt: self.settings.dt,
            max_overlap: self.settings.max_overlap,
            overlap_screen: self.settings.max_overlap * self.guard_rmin,
            step: self.step,
            update,
        };
        let batched = update && pass.single.is_some();
        let law = match &pass.single {
            Some(p) if p.damping_critical => LAW_PFC,
            Some(_) => LAW_LAMMPS,
            None => mats.law,
        };
        let block = match law {
            LAW_LAMMPS if batched => PairPass::block_batched::<LAW_LAMMPS, ENERGY>,
            LAW_PFC if batched => PairPass::block_batched::<LAW_PFC, ENERGY>,
            LAW_PFC => PairPass::block::<LAW_PFC, ENERGY>,
            LAW_LAMMPS => PairPass::block::<LAW_LAMMPS, ENERGY>,
            _ => PairPass::block::<LAW_MIXED, ENERGY>,
        };
        let crosses = SyncPtr(self.cross.as_mut_ptr());
        // SAFETY: task blk is the only user of cross[blk]
        let outs = team.map(nblocks, |blk| block(&pass, blk, unsafe { crosses.at(blk) }));
        // Forces across blocks, applied in block order: the partial sum of every earlier block comes first.
        // Each target block is done in parallel; within it, source blocks in order, entries in list order.
        self.cross_stamp.resize(n, 0);
        self.cross_acc.resize(n, [0.0; 3]);
        self.cross_epoch += 1;
        let epoch = self.cross_epoch;
        let cross = &self.cross;
        let acc = SyncPtr(self.acc.as_mut_ptr());
        let cacc = SyncPtr(self.cross_acc.as_mut_ptr());
        let stamp = SyncPtr(self.cross_stamp.as_mut_ptr());
        team.map(nblocks.saturating_sub(1), |b| {
            let b = b + 1;
            let mut touched: Vec<u32> = Vec::new();
            for (src, lists) in cross[..b].iter().enumerate() {
                for &(j, f) in &lists[b - src - 1] {
                    let j = j as usize;
                    // SAFETY: j lies in target block b, which only this task touches
                    unsafe {
                        if *stamp.at(j) != epoch {
                            *stamp.at(j) = epoch;
                            *cacc.at(j) = [0.0; 3];
                            touched.push(j as u32);
                        }
                        let a = cacc.at(j);
                        a[0] += f[0];
                        a[1] += f[1];
                        a[2] += f[2];
                    }
                }
            }
            for &j in &touched {
                let (c, a) = unsafe { (*cacc.at(j as usize), acc.at(j as usize)) };
                *a = [c[0] + a[0], c[1] + a[1], c[2] + a[2]];
            }
        });
        merge(outs)
    }
}

/// Everything one block of the particle-contact loop reads, passed by value so the loop keeps it in registers.
struct PairPass<'a> {
    elems: &'a [Elem],
    elem_start: &'a [u32],
    /// The near list (see `broadphase`): the list entries the loop walks, in list order.
    near: SyncPtr<NearEntry>,
    near_start: &'a [u32],
    owner: &'a [u32],
    contacts: SyncPtr<Contact>,
    acc: SyncPtr<[f64; 3]>,
    mats: &'a MaterialTable,
    single: Option<PairConstants>,
    dt: f64,
    max_overlap: f64,
    overlap_screen: f64,
    step: u64,
    update: bool,
}

impl PairPass<'_> {
    /// The contacts of the elements of block `blk`: each scatters its forces into the accumulators of its own
    /// elements in list order; forces on elements of later blocks go to `cross`, applied afterwards in block order.
    #[inline(never)]
    fn block<const LAW: u8, const ENERGY: bool>(
        &self,
        blk: usize,
        cross: &mut CrossLists,
    ) -> ChunkOut {
        let PairPass {
            elems,
            elem_start,
            near,
            near_start,
            contacts,
            acc,
            mats,
            single,
            dt,
            max_overlap,
            overlap_screen,
            step,
            update,
            ..
        } = *self;
        let mut out = ChunkOut::default();
        let n = elems.len();
        let (i0, i1) = (blk * BLOCK, ((blk + 1) * BLOCK).min(n));
        reset_cross(cross, n.div_ceil(BLOCK) - blk - 1);
        // SAFETY: a block writes only the accumulators of its own elements and its own contacts.
        for e in i0..i1 {
            *unsafe { acc.at(e) } = [0.0; 3];
        }
        for i in i0..i1 {
            let ei = &elems[i];
            let mut fi = *unsafe { acc.at(i) };
            for n in near_start[i] as usize..near_start[i + 1] as usize {
                // SAFETY: a block's near entries are its own; they index existing list entries and elements
                let ne = unsafe { near.at(n) };
                let ej = unsafe { elems.get_unchecked(ne.j as usize) };
                let dx = ei.x - ej.x;
                let dy = ei.y - ej.y;
                let rsq = dx * dx + dy * dy;
                let radsum = ei.r + ej.r;
                if rsq >= radsum * radsum {
                    if update && ne.touching != 0 {
                        unsafe { contacts.at(ne.k as usize) }.reset();
                        ne.touching = 0;
                    }
                    continue;
                }
                let c = unsafe { contacts.at(ne.k as usize) };
                let r = rsq.sqrt();
                let delta = radsum - r;
                // cheap screen against the smallest guard radius first; the exact test only when it trips
                if delta > overlap_screen {
                    check_overlap(
                        &mut out,
                        step,
                        elems,
                        elem_start,
                        ei,
                        ej,
                        delta,
                        r,
                        max_overlap,
                    );
                }
                let p = match &single {
                    Some(p) => p,
                    None => mats.pair(ei.material as usize, ej.material as usize),
                };
                let kin = pair_kinematics(ei, ej, dx, dy, rsq, r, c.m_eff, p);
                let f = force_law::<LAW, ENERGY>(
                    &kin,
                    p,
                    &mut c.sx,
                    &mut c.sy,
                    &mut c.m,
                    dt,
                    update,
                    &mut out.diss,
                );
                c.touching = 1;
                ne.touching = 1;
                scatter(&mut fi, &f, ei.r, ej.r, c.j, i1, acc, cross);
            }
            *unsafe { acc.at(i) } = fi;
        }
        out
    }

    /// [`PairPass::block`] for one pair of either law, history updated: the law is evaluated on batches of the
    /// touching list entries (see `pair_batch`); bitwise the same result, dissipation included. Wider vector units
    /// where the CPU has them (the same operations in the same order: no fused multiply-add, so still bitwise the
    /// same).
    fn block_batched<const LAW: u8, const ENERGY: bool>(
        &self,
        blk: usize,
        cross: &mut CrossLists,
    ) -> ChunkOut {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU has the feature
                return unsafe { self.block_batched_avx512::<LAW, ENERGY>(blk, cross) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has the feature
                return unsafe { self.block_batched_avx2::<LAW, ENERGY>(blk, cross) };
            }
        }
        self.block_batched_impl::<LAW, ENERGY>(blk, cross)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn block_batched_avx2<const LAW: u8, const ENERGY: bool>(
        &self,
        blk: usize,
        cross: &mut CrossLists,
    ) -> ChunkOut {
        self.block_batched_impl::<LAW, ENERGY>(blk, cross)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn block_batched_avx512<const LAW: u8, const ENERGY: bool>(
        &self,
        blk: usize,
        cross: &mut CrossLists,
    ) -> ChunkOut {
        self.block_batched_impl::<LAW, ENERGY>(blk, cross)
    }

    #[inline(always)]
    fn block_batched_impl<const LAW: u8, const ENERGY: bool>(
        &self,
        blk: usize,
        cross: &mut CrossLists,
    ) -> ChunkOut {
        let PairPass {
            elems,
            elem_start,
            near,
            near_start,
            contacts,
            acc,
            single,
            dt,
            max_overlap,
            overlap_screen,
            step,
            ..
        } = *self;
        let p = single.expect("batched pass needs a single pair");
        let mut out = ChunkOut::default();
        let n = elems.len();
        let (i0, i1) = (blk * BLOCK, ((blk + 1) * BLOCK).min(n));
        reset_cross(cross, n.div_ceil(BLOCK) - blk - 1);
        // SAFETY: a block writes only the accumulators of its own elements and its own contacts.
        for e in i0..i1 {
            *unsafe { acc.at(e) } = [0.0; 3];
        }
        let (mut n, n1) = (near_start[i0] as usize, near_start[i1] as usize);
        let mut b = Batch::default();
        let mut o = BatchOut::default();
        let mut owner = [0usize; LANES];
        let mut entry = [0usize; LANES];
        while n < n1 {
            // gather the next LANES touching entries (list order); one that does not touch loses its history
            // here, as in the scalar loop, so no lane is spent on near misses
            let mut nb = 0;
            while nb < LANES && n < n1 {
                // SAFETY: a block's near entries are its own; they index existing list entries and elements
                let ne = unsafe { near.at(n) };
                n += 1;
                let k = ne.k as usize;
                let i = self.owner[k] as usize;
                let (ei, ej) =
                    unsafe { (elems.get_unchecked(i), elems.get_unchecked(ne.j as usize)) };
                let (dx, dy) = (ei.x - ej.x, ei.y - ej.y);
                let radsum = ei.r + ej.r;
                if dx * dx + dy * dy >= radsum * radsum {
                    if ne.touching != 0 {
                        unsafe { contacts.at(k) }.reset();
                        ne.touching = 0;
                    }
                } else {
                    ne.touching = 1;
                    b.set(nb, ei, ej, unsafe { contacts.at(k) });
                    owner[nb] = i;
                    entry[nb] = k;
                    nb += 1;
                }
            }
            if nb == 0 {
                continue;
            }
            for l in nb..LANES {
                b.pad(l);
            }
            if LAW == LAW_PFC {
                pfc_lanes::<ENERGY>(&mut b, &mut o, &p, dt);
            } else {
                lammps_lanes::<ENERGY>(&mut b, &mut o, &p, dt);
            }
            for l in 0..nb {
                let c = unsafe { contacts.at(entry[l]) };
                c.sx = b.sx[l];
                c.sy = b.sy[l];
                c.m = b.m[l];
                c.touching = 1;
                if ENERGY {
                    o.energy.add_lane(l, &mut out.diss);
                }
                let (ri, rj) = (b.ri[l], b.rj[l]);
                let (delta, r) = (o.delta[l], o.r[l]);
                if delta > overlap_screen {
                    check_overlap(
                        &mut out,
                        step,
                        elems,
                        elem_start,
                        &elems[owner[l]],
                        &elems[c.j as usize],
                        delta,
                        r,
                        max_overlap,
                    );
                }
                let f = ContactForce {
                    fx: o.fx[l],
                    fy: o.fy[l],
                    tor_shear: o.tor[l],
                    m_roll: o.m_roll[l],
                };
                scatter(unsafe { acc.at(owner[l]) }, &f, ri, rj, c.j, i1, acc, cross);
            }
        }
        out
    }
}

/// Kinematics of the touching pair (i, j) at distance r, d = (dx, dy) from j to i.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn pair_kinematics(
    ei: &Elem,
    ej: &Elem,
    dx: f64,
    dy: f64,
    rsq: f64,
    r: f64,
    m_eff: f64,
    p: &PairConstants,
) -> Kinematics {
    let kn = p.kn_pair(ei.r, ej.r);
    Kinematics {
        dx,
        dy,
        rsq,
        r,
        rinv: 1.0 / r,
        reach: ei.r + ej.r,
        vrx: ei.vx - ej.vx,
        vry: ei.vy - ej.vy,
        wr: ei.r * ei.w + ej.r * ej.w,
        dw: ei.w - ej.w,
        m_eff,
        kn,
        ks: p.ks(kn),
        r1: ei.r,
        r2: ej.r,
    }
}

/// The exact runaway test of a pair that tripped the cheap screen: the overlap against the smaller guard radius
/// of the two bodies (see [`guard_radius`]); the first runaway of a chunk is kept.
#[cold]
#[allow(clippy::too_many_arguments)]
fn check_overlap(
    out: &mut ChunkOut,
    step: u64,
    elems: &[Elem],
    elem_start: &[u32],
    ei: &Elem,
    ej: &Elem,
    delta: f64,
    r: f64,
    max_overlap: f64,
) {
    let rg = guard_radius(elems, elem_start, ei.body as usize).min(guard_radius(
        elems,
        elem_start,
        ej.body as usize,
    ));
    if (delta > max_overlap * rg || r == 0.0) && out.error.is_none() {
        out.error = Some(DemError::RunawayOverlap {
            step,
            body_a: ei.body as usize,
            body_b: Some(ej.body as usize),
            wall: None,
            overlap_ratio: delta / rg,
        });
    }
}

/// The length a particle-particle overlap is measured against: a body's largest element radius (a disc's
/// radius; a bubble-packed clump's inscribed circle). A pebble-pebble contact keeps its normal along the line of
/// centres at any depth, so a small corner pebble indented past its own radius is still a clump indented by a
/// fraction of its size; only an indentation comparable to the body itself is a runaway.
pub(super) fn guard_radius(elems: &[Elem], elem_start: &[u32], body: usize) -> f64 {
    let (a, b) = (elem_start[body] as usize, elem_start[body + 1] as usize);
    elems[a..b].iter().map(|e| e.r).fold(0.0, f64::max)
}

/// Forces a block sends to elements of later blocks: one list per target block (index target - source - 1),
/// each in list order, so applying them needs no sort.
pub(super) type CrossLists = Vec<Vec<(u32, [f64; 3])>>;

fn reset_cross(cross: &mut CrossLists, later_blocks: usize) {
    cross.resize_with(later_blocks, Vec::new);
    for list in cross.iter_mut() {
        list.clear();
    }
}

/// Add a contact's force to element i (a register) and to j (its accumulator if j is in this block, else the
/// block's cross list, applied later in block order).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn scatter(
    fi: &mut [f64; 3],
    f: &ContactForce,
    ri: f64,
    rj: f64,
    j: u32,
    block_end: usize,
    acc: SyncPtr<[f64; 3]>,
    cross: &mut CrossLists,
) {
    fi[0] += f.fx;
    fi[1] += f.fy;
    fi[2] += -ri * f.tor_shear + f.m_roll;
    let fj = [-f.fx, -f.fy, -rj * f.tor_shear - f.m_roll];
    if (j as usize) < block_end {
        // SAFETY: j belongs to the calling block
        let a = unsafe { acc.at(j as usize) };
        a[0] += fj[0];
        a[1] += fj[1];
        a[2] += fj[2];
    } else {
        // j > i, so j lies in a later block
        cross[j as usize / BLOCK - block_end.div_ceil(BLOCK)].push((j, fj));
    }
}
