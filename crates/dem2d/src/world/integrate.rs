//! The integrator: one parallel sweep over bodies that reduces element forces to body forces, adds gravity and
//! local damping, kicks (velocity Verlet halves), drifts and refreshes the elements, with the per-body checks
//! (finite state, domain, per-step displacement).

use crate::bodies::{BodySet, BodyState, Elem, FIX_ROT, FIX_X, FIX_Y};
use crate::broadphase::NeighborLists;
use crate::error::DemError;
use crate::team::{SyncPtr, Team};

use super::{merge, ChunkOut, World, BODY_CHUNK_ELEMS};

impl World {
    /// Reduce the element forces to body forces, add gravity and local damping, and give the second half kick.
    pub(super) fn finish_sweep(&mut self, team: &Team, kick: bool) -> ChunkOut {
        self.body_sweep(team, true, kick, false)
    }

    pub(super) fn start_sweep(&mut self, team: &Team) -> ChunkOut {
        self.body_sweep(team, false, false, true)
    }

    pub(super) fn finish_and_start(&mut self, team: &Team) -> ChunkOut {
        self.body_sweep(team, true, true, true)
    }

    /// One parallel sweep over bodies: optionally finish the previous step (reduce, kick), optionally start the
    /// next one (kick, drift, refresh elements).
    pub(super) fn body_sweep(
        &mut self,
        team: &Team,
        finish: bool,
        kick2: bool,
        start: bool,
    ) -> ChunkOut {
        let nb = self.bodies.n_bodies();
        let ctx = SweepCtx {
            dt: self.settings.dt,
            g: self.settings.gravity,
            // errors of the start part name the step being started
            step: self.step + 1,
            domain: self.settings.domain,
            max_step_sq: self.rmin * self.rmin,
            rmin: self.rmin,
            track: self.settings.track_energy,
            lists: &self.lists,
            acc: &self.acc,
            bodies: &self.bodies,
            state: SyncPtr(self.bodies.state.as_ptr() as *mut BodyState),
            elems: SyncPtr(self.bodies.elems.as_ptr() as *mut Elem),
        };
        let bs = &self.bodies;
        let discs_only = bs.n_clumps == 0
            && !bs.damped
            && self.lists.ref_x.len() == bs.n_elems()
            && self.lists.near_ref_x.len() == bs.n_elems();
        let chunk = match (finish, kick2, start) {
            (true, true, true) if discs_only => SweepCtx::disc_chunk,
            (true, true, true) => SweepCtx::chunk::<true, true, true>,
            (true, true, false) => SweepCtx::chunk::<true, true, false>,
            (true, false, false) => SweepCtx::chunk::<true, false, false>,
            (false, _, true) => SweepCtx::chunk::<false, false, true>,
            _ => SweepCtx::chunk::<true, false, true>,
        };
        // bodies per chunk from the mean element count per body (discs: BODY_CHUNK_ELEMS bodies)
        let per = (BODY_CHUNK_ELEMS * nb / bs.n_elems().max(1)).clamp(64, BODY_CHUNK_ELEMS);
        let outs = team.map(nb.div_ceil(per), |c| {
            chunk(&ctx, c * per, ((c + 1) * per).min(nb))
        });
        merge(outs)
    }
}

struct SweepCtx<'a> {
    dt: f64,
    g: [f64; 2],
    step: u64,
    domain: Option<[f64; 4]>,
    /// Square of the largest displacement allowed in one step (the smallest element radius): farther, contacts
    /// could be missed (tunnelling).
    max_step_sq: f64,
    rmin: f64,
    track: bool,
    lists: &'a NeighborLists,
    acc: &'a [[f64; 3]],
    bodies: &'a BodySet,
    state: SyncPtr<BodyState>,
    elems: SyncPtr<Elem>,
}

impl SweepCtx<'_> {
    /// A body outside the domain stops the run (the first of a chunk is reported).
    #[inline(always)]
    fn check_domain(&self, out: &mut ChunkOut, b: usize, st: &BodyState) {
        if let Some(d) = self.domain {
            if (st.x < d[0] || st.x > d[1] || st.y < d[2] || st.y > d[3]) && out.error.is_none() {
                out.error = Some(DemError::EscapedDomain {
                    step: self.step,
                    body: b,
                    x: st.x,
                    y: st.y,
                });
            }
        }
    }

    #[cold]
    fn tunnelling(&self, b: usize, displacement_sq: f64) -> DemError {
        DemError::Tunnelling {
            step: self.step,
            body: Some(b),
            wall: None,
            displacement: displacement_sq.sqrt(),
            radius: self.rmin,
        }
    }

    /// `chunk::<true, true, true>` for a world of discs without local damping (body b is element b): the same
    /// operations without the per-body branches and look-ups that clumps and damping need.
    #[inline(never)]
    fn disc_chunk(&self, b0: usize, b1: usize) -> ChunkOut {
        let mut out = ChunkOut::default();
        let bs = self.bodies;
        let (dt, g) = (self.dt, self.g);
        let (acc, mass) = (&self.acc[b0..b1], &bs.mass[b0..b1]);
        let (rx, ry) = (&self.lists.ref_x[b0..b1], &self.lists.ref_y[b0..b1]);
        let (nx, ny) = (
            &self.lists.near_ref_x[b0..b1],
            &self.lists.near_ref_y[b0..b1],
        );
        let mut finite = true;
        let mut fast = false;
        for (k, b) in (b0..b1).enumerate() {
            // SAFETY: each body and its element are touched by exactly one chunk
            let st = unsafe { self.state.at(b) };
            let [fx, fy, t] = acc[k];
            st.fx = fx + mass[k] * g[0];
            st.fy = fy + mass[k] * g[1];
            st.torque = t;
            kick(st, bs, b);
            kick(st, bs, b);
            let (ux, uy) = (dt * st.vx, dt * st.vy);
            st.x += ux;
            st.y += uy;
            st.theta += dt * st.w;
            finite &= (st.x + st.y + st.vx + st.vy + st.w + st.fx + st.fy + st.torque).is_finite();
            fast |= ux * ux + uy * uy > self.max_step_sq;
            self.check_domain(&mut out, b, st);
            let el = unsafe { self.elems.at(b) };
            el.follow_disc(st);
            out.max_disp_sq = out
                .max_disp_sq
                .max((el.x - rx[k]).powi(2) + (el.y - ry[k]).powi(2));
            out.max_near_sq = out
                .max_near_sq
                .max((el.x - nx[k]).powi(2) + (el.y - ny[k]).powi(2));
        }
        if !finite {
            // a NaN or infinity is the root cause: report it before any escape it led to
            let st = unsafe { std::slice::from_raw_parts(self.state.0.add(b0), b1 - b0) };
            let (k, what) = st
                .iter()
                .enumerate()
                .find_map(|(k, s)| non_finite(s).map(|what| (k, what)))
                .unwrap_or((0, STATE));
            // a force belongs to the step that evaluated it, the state to the step being started
            let step = if what == FORCE {
                self.step - 1
            } else {
                self.step
            };
            out.error = Some(DemError::NonFinite {
                step,
                body: b0 + k,
                what,
            });
        } else if fast && out.error.is_none() {
            let st = unsafe { std::slice::from_raw_parts(self.state.0.add(b0), b1 - b0) };
            let d2 = |s: &BodyState| (dt * s.vx).powi(2) + (dt * s.vy).powi(2);
            let k = st
                .iter()
                .position(|s| d2(s) > self.max_step_sq)
                .unwrap_or(0);
            out.error = Some(self.tunnelling(b0 + k, d2(&st[k])));
        }
        out
    }

    #[inline(never)]
    fn chunk<const FINISH: bool, const KICK2: bool, const START: bool>(
        &self,
        b0: usize,
        b1: usize,
    ) -> ChunkOut {
        let mut out = ChunkOut::default();
        let bs = self.bodies;
        let (dt, g) = (self.dt, self.g);
        for b in b0..b1 {
            // SAFETY: each body and its elements are touched by exactly one chunk; `bodies` is only read
            // in fields other than `state` and `elems`.
            let st = unsafe { self.state.at(b) };
            let (e0, e1) = (bs.elem_start[b] as usize, bs.elem_start[b + 1] as usize);
            if FINISH {
                let (mut fx, mut fy, mut t);
                if st.disc {
                    [fx, fy, t] = self.acc[e0];
                } else {
                    (fx, fy, t) = (0.0, 0.0, 0.0);
                    for e in e0..e1 {
                        let el = unsafe { self.elems.at(e) };
                        let [fex, fey, te] = self.acc[e];
                        fx += fex;
                        fy += fey;
                        t += te + (el.x - st.x) * fey - (el.y - st.y) * fex;
                    }
                }
                let m = bs.mass[b];
                fx += m * g[0];
                fy += m * g[1];
                let alpha = bs.local_damping[b];
                if alpha > 0.0 {
                    // Cundall local damping with the on-step velocity estimate (as Yade)
                    let ex = st.vx + st.dtfm * fx;
                    let ey = st.vy + st.dtfm * fy;
                    let ew = st.w + st.dtfi * t;
                    let (dfx, dfy, dtq) = (
                        -alpha * fx.abs() * sgn(ex),
                        -alpha * fy.abs() * sgn(ey),
                        -alpha * t.abs() * sgn(ew),
                    );
                    if self.track {
                        out.local -= (dfx * ex + dfy * ey + dtq * ew) * dt;
                    }
                    fx += dfx;
                    fy += dfy;
                    t += dtq;
                }
                st.fx = fx;
                st.fy = fy;
                st.torque = t;
                if KICK2 {
                    kick(st, bs, b);
                }
                // a fixed degree of freedom ignores its force, so a non-finite force on it would go unseen by
                // the state check of the drift; a run's last half kick has no drift after it
                let unchecked = if START {
                    st.fx + st.fy + st.torque
                } else {
                    st.fx + st.fy + st.torque + st.vx + st.vy + st.w
                };
                if !unchecked.is_finite() && out.error.is_none() {
                    out.error = Some(DemError::NonFinite {
                        step: self.step - 1,
                        body: b,
                        what: non_finite(st).unwrap_or(FORCE),
                    });
                }
            }
            if START {
                kick(st, bs, b);
                let (ux, uy) = (dt * st.vx, dt * st.vy);
                st.x += ux;
                st.y += uy;
                st.theta += dt * st.w;
                // one test for all five: a NaN or an infinity anywhere makes the sum non-finite
                if !(st.x + st.y + st.vx + st.vy + st.w).is_finite() {
                    if out.error.is_none() {
                        out.error = Some(DemError::NonFinite {
                            step: self.step,
                            body: b,
                            what: STATE,
                        });
                    }
                    continue;
                }
                self.check_domain(&mut out, b, st);
                let lists = self.lists;
                if st.disc {
                    let d2 = ux * ux + uy * uy;
                    if d2 > self.max_step_sq && out.error.is_none() {
                        out.error = Some(self.tunnelling(b, d2));
                    }
                    let el = unsafe { self.elems.at(e0) };
                    el.follow_disc(st);
                    track_displacement(&mut out, lists, e0, el);
                } else {
                    let (s, c) = st.theta.sin_cos();
                    for e in e0..e1 {
                        let el = unsafe { self.elems.at(e) };
                        let ox = c * bs.local_x[e] - s * bs.local_y[e];
                        let oy = s * bs.local_x[e] + c * bs.local_y[e];
                        let (x, y) = (st.x + ox, st.y + oy);
                        let d2 = (x - el.x) * (x - el.x) + (y - el.y) * (y - el.y);
                        if d2 > self.max_step_sq && out.error.is_none() {
                            out.error = Some(self.tunnelling(b, d2));
                        }
                        el.x = x;
                        el.y = y;
                        el.vx = st.vx - st.w * oy;
                        el.vy = st.vy + st.w * ox;
                        el.w = st.w;
                        track_displacement(&mut out, lists, e, el);
                    }
                }
            }
        }
        out
    }
}

const FORCE: &str = "force or moment";
const STATE: &str = "position or velocity";

/// What is not finite in a body's state: its force or moment (evaluated first, so the cause), else its position
/// or velocity.
#[cold]
fn non_finite(st: &BodyState) -> Option<&'static str> {
    if !(st.fx + st.fy + st.torque).is_finite() {
        Some(FORCE)
    } else if !(st.x + st.y + st.vx + st.vy + st.w).is_finite() {
        Some(STATE)
    } else {
        None
    }
}

#[inline(always)]
fn sgn(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Half kick of a body; fixed degrees of freedom take their prescribed velocity.
#[inline(always)]
fn kick(st: &mut BodyState, bs: &BodySet, b: usize) {
    if st.fix == 0 {
        st.vx += st.dtfm * st.fx;
        st.vy += st.dtfm * st.fy;
        st.w += st.dtfi * st.torque;
        return;
    }
    if st.fix & FIX_X == 0 {
        st.vx += st.dtfm * st.fx;
    } else {
        st.vx = bs.fix_vx[b];
    }
    if st.fix & FIX_Y == 0 {
        st.vy += st.dtfm * st.fy;
    } else {
        st.vy = bs.fix_vy[b];
    }
    if st.fix & FIX_ROT == 0 {
        st.w += st.dtfi * st.torque;
    } else {
        st.w = bs.fix_w[b];
    }
}

/// Element e's displacement since the last list build and since the last near-list build, into the chunk's
/// largest (a list not built yet has no reference positions).
#[inline(always)]
fn track_displacement(out: &mut ChunkOut, lists: &NeighborLists, e: usize, el: &Elem) {
    if let (Some(rx), Some(ry)) = (lists.ref_x.get(e), lists.ref_y.get(e)) {
        out.max_disp_sq = out
            .max_disp_sq
            .max((el.x - rx).powi(2) + (el.y - ry).powi(2));
    }
    if let (Some(nx), Some(ny)) = (lists.near_ref_x.get(e), lists.near_ref_y.get(e)) {
        out.max_near_sq = out
            .max_near_sq
            .max((el.x - nx).powi(2) + (el.y - ny).powi(2));
    }
}
