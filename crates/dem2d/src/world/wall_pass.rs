//! The particle-wall contact pass and the wall totals (force, moment, power, work).

use crate::bodies::Elem;
use crate::broadphase::WallContact;
use crate::contact::{effective_mass, force_law, Kinematics, LAW_MIXED};
use crate::error::DemError;
use crate::team::{SyncPtr, Team};
use crate::walls::{seg_param, Segment, NONE};

use super::{merge, ChunkOut, World, WALL_CHUNK};

impl World {
    /// Particle-wall contacts, in parallel chunks of the list that never split one element's entries, so each
    /// element sums its wall forces in list order (element, segment) whatever the number of threads.
    pub(super) fn wall_contacts<const ENERGY: bool>(
        &mut self,
        team: &Team,
        update: bool,
    ) -> ChunkOut {
        let wcs = &mut self.lists.wall_contacts;
        let mut pieces: Vec<&mut [WallContact]> = Vec::new();
        let mut rest: &mut [WallContact] = wcs;
        while rest.len() > WALL_CHUNK {
            let mut cut = WALL_CHUNK;
            while cut < rest.len() && rest[cut].e == rest[cut - 1].e {
                cut += 1;
            }
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(cut);
            pieces.push(head);
            rest = tail;
        }
        pieces.push(rest);
        let acc = SyncPtr(self.acc.as_mut_ptr());
        let (elems, segs, walls, mats) = (
            &self.bodies.elems,
            &self.segments,
            &self.walls,
            &self.materials,
        );
        let (dt, step, max_overlap) = (self.settings.dt, self.step, self.settings.max_overlap);
        let npieces = pieces.len();
        let pieces = SyncPtr(pieces.as_mut_ptr());
        let outs = team.map(npieces, |k| {
            // SAFETY: task k is the only user of piece k
            let piece: &mut [WallContact] = unsafe { pieces.at(k) };
            let mut out = ChunkOut::default();
            for wc in piece.iter_mut() {
                let e = &elems[wc.e as usize];
                let s = &segs[wc.seg as usize];
                let touching = wall_geometry(e, s, wc.seg, segs);
                let Some((qx, qy, rsq)) = touching else {
                    reset_wall_contact(wc, update);
                    continue;
                };
                let r = rsq.sqrt();
                let delta = e.r - r;
                if (delta / e.r > max_overlap || r == 0.0) && out.error.is_none() {
                    out.error = Some(DemError::RunawayOverlap {
                        step,
                        body_a: e.body as usize,
                        body_b: None,
                        wall: Some(s.wall as usize),
                        overlap_ratio: delta / e.r,
                    });
                }
                let wall = &walls[s.wall as usize];
                let piv = wall.pivot();
                let vwx = wall.vel[0] - wall.omega * (qy - piv[1]);
                let vwy = wall.vel[1] + wall.omega * (qx - piv[0]);
                let p = mats.pair(e.material as usize, wall.material as usize);
                let kin = Kinematics {
                    dx: e.x - qx,
                    dy: e.y - qy,
                    rsq,
                    r,
                    rinv: 1.0 / r,
                    reach: e.r,
                    vrx: e.vx - vwx,
                    vry: e.vy - vwy,
                    wr: e.r * e.w,
                    dw: e.w - wall.omega,
                    m_eff: effective_mass(e.m, f64::INFINITY),
                    kn: p.kn_wall(),
                    ks: p.ks(p.kn_wall()),
                    r1: e.r,
                    r2: f64::INFINITY,
                };
                // the last evaluation of this contact (force, contact point, shear spring), for its dashpot energy
                let last = (ENERGY && wc.touching).then_some(LastEvaluation {
                    fx: wc.fx,
                    fy: wc.fy,
                    qx: wc.qx,
                    qy: wc.qy,
                    sx: wc.sx,
                    sy: wc.sy,
                });
                let f = force_law::<LAW_MIXED, ENERGY>(
                    &kin,
                    p,
                    &mut wc.sx,
                    &mut wc.sy,
                    &mut wc.m,
                    dt,
                    update,
                    &mut out.diss,
                );
                if ENERGY {
                    out.diss.dashpot += dashpot_mean_force_correction(
                        &kin,
                        e,
                        [f.fx, f.fy],
                        [wc.sx, wc.sy],
                        last.as_ref(),
                        dt,
                    );
                }
                wc.fx = f.fx;
                wc.fy = f.fy;
                wc.t = -e.r * f.tor_shear + f.m_roll;
                wc.qx = qx;
                wc.qy = qy;
                wc.touching = true;
                // after the particle contacts, in list order: a fixed summation order
                // SAFETY: the entries of one element all lie in this piece
                let a = unsafe { acc.at(wc.e as usize) };
                a[0] += wc.fx;
                a[1] += wc.fy;
                a[2] += wc.t;
            }
            out
        });
        merge(outs)
    }

    /// Sum the forces on each wall (fixed order), then power and work.
    pub(super) fn wall_totals(&mut self, update: bool) {
        if self.walls.is_empty() {
            return;
        }
        let mut f = vec![[0.0f64; 3]; self.walls.len()];
        for wc in &self.lists.wall_contacts {
            if !wc.touching {
                continue;
            }
            let w = self.segments[wc.seg as usize].wall as usize;
            let piv = self.walls[w].pivot();
            let fx = -wc.fx;
            let fy = -wc.fy;
            f[w][0] += fx;
            f[w][1] += fy;
            f[w][2] += (wc.qx - piv[0]) * fy - (wc.qy - piv[1]) * fx - wc.m;
        }
        let dt = self.settings.dt;
        for (wall, fw) in self.walls.iter_mut().zip(f) {
            let (old_f, old_m) = (wall.force, wall.moment);
            wall.force = [fw[0], fw[1]];
            wall.moment = fw[2];
            // power delivered to the particles: minus the particles' force on the wall times the wall velocity
            wall.power = -(fw[0] * wall.vel[0] + fw[1] * wall.vel[1] + fw[2] * wall.omega);
            if update {
                let fx = 0.5 * (old_f[0] + fw[0]);
                let fy = 0.5 * (old_f[1] + fw[1]);
                let m = 0.5 * (old_m + fw[2]);
                wall.work -= (fx * wall.vel[0] + fy * wall.vel[1] + m * wall.omega) * dt;
            }
        }
    }
}

/// What a wall contact kept from its last evaluation: the force on the element [N], the contact point on the
/// wall [m] and the shear spring [m] after that evaluation.
struct LastEvaluation {
    fx: f64,
    fy: f64,
    qx: f64,
    qy: f64,
    sx: f64,
    sy: f64,
}

/// The dashpot energy of a wall contact over one step, booked with the mean of the dashpot forces at the two
/// ends of the step, as the wall work (and the integrator's kinetic energy) take the contact force: returns
/// what to add to the force law's booking, which takes the dashpot force at the end of the step over the whole
/// step (c v^2 dt).
///
/// The two agree while the relative velocity changes smoothly; they part when it alternates from one step to
/// the next, as under a stiff servo wall, whose velocity answers the dashpot force of the step before. The
/// dashpot force is the part of the contact force that is not the springs': at the start of the step, the
/// force of the last evaluation minus the spring forces of that evaluation (normal spring from the contact
/// point then and the element one step back, x - v dt; shear spring as kept then); none if the contact did not
/// touch then. Only energy bookkeeping: no force or state changes.
#[inline]
fn dashpot_mean_force_correction(
    kin: &Kinematics,
    e: &Elem,
    f: [f64; 2],
    s: [f64; 2],
    last: Option<&LastEvaluation>,
    dt: f64,
) -> f64 {
    if kin.m_eff == 0.0 {
        // no dashpot (a body fixed in translation: `contact::effective_mass`), only rounding to book
        return 0.0;
    }
    let (nx, ny) = (kin.dx * kin.rinv, kin.dy * kin.rinv);
    let fn_el = kin.kn * (kin.reach - kin.r);
    let dash_end = [
        f[0] - (fn_el * nx - kin.ks * s[0]),
        f[1] - (fn_el * ny - kin.ks * s[1]),
    ];
    let dash_start = match last {
        Some(l) => {
            let (ax, ay) = (e.x - e.vx * dt - l.qx, e.y - e.vy * dt - l.qy);
            let r0 = (ax * ax + ay * ay).sqrt();
            if r0 > 0.0 {
                let fn0 = kin.kn * (kin.reach - r0) / r0;
                [
                    l.fx - (fn0 * ax - kin.ks * l.sx),
                    l.fy - (fn0 * ay - kin.ks * l.sy),
                ]
            } else {
                [0.0; 2]
            }
        }
        None => [0.0; 2],
    };
    // relative velocity of the element at the contact point (its spin included)
    let vcx = kin.vrx + kin.wr * ny;
    let vcy = kin.vry - kin.wr * nx;
    -0.5 * ((dash_start[0] - dash_end[0]) * vcx + (dash_start[1] - dash_end[1]) * vcy) * dt
}

fn reset_wall_contact(wc: &mut WallContact, update: bool) {
    if update {
        wc.sx = 0.0;
        wc.sy = 0.0;
        wc.m = 0.0;
        wc.touching = false;
    }
    wc.fx = 0.0;
    wc.fy = 0.0;
    wc.t = 0.0;
}

/// Closest point of segment s to element e if they touch (distance <= r), honouring the rule that a vertex
/// shared by two segments of a polyline belongs to one of them only. Returns (qx, qy, distance^2).
#[inline]
pub(super) fn wall_geometry(
    e: &Elem,
    s: &Segment,
    si: u32,
    segs: &[Segment],
) -> Option<(f64, f64, f64)> {
    let t = seg_param(s, e.x, e.y);
    if t <= 0.0 && s.prev != NONE {
        let tp = seg_param(&segs[s.prev as usize], e.x, e.y);
        if (tp > 0.0 && tp < 1.0) || (tp >= 1.0 && s.prev < si) {
            return None;
        }
    }
    if t >= 1.0 && s.next != NONE {
        let tn = seg_param(&segs[s.next as usize], e.x, e.y);
        if (tn > 0.0 && tn < 1.0) || (tn <= 0.0 && s.next < si) {
            return None;
        }
    }
    let tc = t.clamp(0.0, 1.0);
    // exact closest points on axis-aligned segments (floors and side walls): no rounding in the normal
    let (qx, qy) = if s.ay == s.by && tc > 0.0 && tc < 1.0 {
        (e.x, s.ay)
    } else if s.ax == s.bx && tc > 0.0 && tc < 1.0 {
        (s.ax, e.y)
    } else {
        (s.ax + tc * (s.bx - s.ax), s.ay + tc * (s.by - s.ay))
    };
    let dx = e.x - qx;
    let dy = e.y - qy;
    let rsq = dx * dx + dy * dy;
    if rsq > e.r * e.r {
        return None;
    }
    Some((qx, qy, rsq))
}
