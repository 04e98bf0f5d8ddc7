//! The particle-contact loop in batches of list entries: gather LANES entries into small arrays, evaluate the
//! force law on all lanes without branches (so the compiler vectorises it), then scatter in list order.
//!
//! Every lane does exactly the floating-point operations of the scalar law in `contact.rs`, and the scatter adds
//! forces (and, when energy is tracked, the dissipated energies) in the same order as the scalar loop, so the
//! results are bitwise identical to it (a test checks this). Used when the run updates the history and every
//! particle pair shares one law.

use crate::bodies::Elem;
use crate::broadphase::Contact;
use crate::contact::Dissipation;
use crate::material::PairConstants;

/// Lanes per batch: two AVX-512 registers per quantity (16 measured faster than 8 and as fast as 32).
pub(crate) const LANES: usize = 16;

/// Gathered inputs of one batch (structure of arrays).
#[derive(Default)]
pub(crate) struct Batch {
    pub dx: [f64; LANES],
    pub dy: [f64; LANES],
    pub ri: [f64; LANES],
    pub rj: [f64; LANES],
    pub vrx: [f64; LANES],
    pub vry: [f64; LANES],
    pub wi: [f64; LANES],
    pub wj: [f64; LANES],
    pub sx: [f64; LANES],
    pub sy: [f64; LANES],
    pub m: [f64; LANES],
    pub m_eff: [f64; LANES],
}

/// Outputs of one batch: force on i, shear moment factor, rolling moment, whether the pair touches, overlap and
/// distance.
#[derive(Default)]
pub(crate) struct BatchOut {
    pub fx: [f64; LANES],
    pub fy: [f64; LANES],
    pub tor: [f64; LANES],
    pub m_roll: [f64; LANES],
    pub touch: [bool; LANES],
    pub delta: [f64; LANES],
    pub r: [f64; LANES],
    /// Energies dissipated on each lane this step (filled only when energy is tracked).
    pub energy: LaneEnergy,
}

/// The dissipation terms of each lane, in the order the scalar law adds them: a normal dashpot term, a friction
/// term (when the spring slips), a shear dashpot term (when the law has one then) and a rolling term (when the
/// rolling moment is capped). [`LaneEnergy::add_lane`] adds one lane's terms in that order.
#[derive(Default)]
pub(crate) struct LaneEnergy {
    pub dashpot_n: [f64; LANES],
    pub friction: [f64; LANES],
    pub friction_on: [bool; LANES],
    pub dashpot_s: [f64; LANES],
    pub dashpot_s_on: [bool; LANES],
    pub rolling: [f64; LANES],
    pub rolling_on: [bool; LANES],
}

impl LaneEnergy {
    /// Add lane l's terms to `diss` in the scalar law's order (so the sums are bitwise the scalar loop's).
    #[inline(always)]
    pub fn add_lane(&self, l: usize, diss: &mut Dissipation) {
        diss.dashpot += self.dashpot_n[l];
        if self.friction_on[l] {
            diss.friction += self.friction[l];
        }
        if self.dashpot_s_on[l] {
            diss.dashpot += self.dashpot_s[l];
        }
        if self.rolling_on[l] {
            diss.rolling += self.rolling[l];
        }
    }
}

impl Batch {
    /// Lane l from elements i and j and their list entry c.
    #[inline(always)]
    pub fn set(&mut self, l: usize, ei: &Elem, ej: &Elem, c: &Contact) {
        self.dx[l] = ei.x - ej.x;
        self.dy[l] = ei.y - ej.y;
        self.ri[l] = ei.r;
        self.rj[l] = ej.r;
        self.vrx[l] = ei.vx - ej.vx;
        self.vry[l] = ei.vy - ej.vy;
        self.wi[l] = ei.w;
        self.wj[l] = ej.w;
        self.sx[l] = c.sx;
        self.sy[l] = c.sy;
        self.m[l] = c.m;
        self.m_eff[l] = c.m_eff;
    }

    /// An unused lane: two unit discs far apart (never touching, all values finite).
    #[inline(always)]
    pub fn pad(&mut self, l: usize) {
        self.dx[l] = 4.0;
        self.dy[l] = 0.0;
        self.ri[l] = 1.0;
        self.rj[l] = 1.0;
        self.vrx[l] = 0.0;
        self.vry[l] = 0.0;
        self.wi[l] = 0.0;
        self.wj[l] = 0.0;
        self.sx[l] = 0.0;
        self.sy[l] = 0.0;
        self.m[l] = 0.0;
        self.m_eff[l] = 1.0;
    }
}

/// What both laws first derive for a lane: geometry, stiffnesses (`material::PairConstants::kn_pair` and `ks`)
/// and relative motion.
struct Lane {
    dx: f64,
    dy: f64,
    rsq: f64,
    reach: f64,
    touch: bool,
    r: f64,
    rinv: f64,
    kn: f64,
    ks: f64,
    m_eff: f64,
    vrx: f64,
    vry: f64,
    wr: f64,
}

impl Lane {
    #[inline(always)]
    fn new(b: &Batch, l: usize, p: &PairConstants) -> Self {
        let (dx, dy, ri, rj) = (b.dx[l], b.dy[l], b.ri[l], b.rj[l]);
        let rsq = dx * dx + dy * dy;
        let reach = ri + rj;
        let r = rsq.sqrt();
        let kn = if p.kn_geometric {
            p.kn_base * ri.min(rj) / (ri + rj)
        } else {
            p.kn_base
        };
        Lane {
            dx,
            dy,
            rsq,
            reach,
            touch: rsq < reach * reach,
            r,
            rinv: 1.0 / r,
            kn,
            ks: if p.kn_geometric {
                kn * p.ks_over_kn
            } else {
                p.ks_direct
            },
            m_eff: b.m_eff[l],
            vrx: b.vrx[l],
            vry: b.vry[l],
            wr: ri * b.wi[l] + rj * b.wj[l],
        }
    }
}

/// LAMMPS gran/hooke/history on every lane, history updated (see `contact::lammps_hooke_history`, whose order of
/// operations this repeats exactly), plus PFC rrlinear rolling resistance when the pair has it. Written with
/// selects only (`&` not `&&`, no early exits) so that the lane loops vectorise.
#[inline(always)]
pub(crate) fn lammps_lanes<const ENERGY: bool>(
    b: &mut Batch,
    o: &mut BatchOut,
    p: &PairConstants,
    dt: f64,
) {
    let (damp_n, damp_s, mu, no_tension) = (p.damp_n, p.damp_s, p.mu, p.no_tension);
    let mut kts = [0.0; LANES];
    let mut el_r = [0.0; LANES];
    for l in 0..LANES {
        let Lane {
            dx,
            dy,
            rsq,
            reach,
            touch,
            r,
            rinv,
            kn,
            ks: kt,
            m_eff,
            vrx,
            vry,
            wr,
        } = Lane::new(b, l, p);

        let rsqinv = 1.0 / rsq;
        let vnnr = vrx * dx + vry * dy;
        let vt1 = vrx - dx * vnnr * rsqinv;
        let vt2 = vry - dy * vnnr * rsqinv;
        let wr3 = wr * rinv;
        let meff_gn = m_eff * damp_n;
        let damp = meff_gn * vnnr * rsqinv;
        let el = kn * (reach - r) * rinv;
        let c0 = el - damp;
        let ccel = if no_tension & (c0 < 0.0) { 0.0 } else { c0 };
        let vtr1 = vt1 + dy * wr3;
        let vtr2 = vt2 - dx * wr3;
        let sx0 = b.sx[l] + vtr1 * dt;
        let sy0 = b.sy[l] + vtr2 * dt;
        let shrmag_sq = sx0 * sx0 + sy0 * sy0;
        let rsht = (sx0 * dx + sy0 * dy) * rsqinv;
        let sx1 = sx0 - rsht * dx;
        let sy1 = sy0 - rsht * dy;
        let cs = m_eff * damp_s;
        let fs1 = -(kt * sx1 + cs * vtr1);
        let fs2 = -(kt * sy1 + cs * vtr2);
        let fs_sq = fs1 * fs1 + fs2 * fs2;
        let fnmax = mu * (ccel * r).abs();
        let slip = fs_sq > fnmax * fnmax;
        let scale = slip & (shrmag_sq != 0.0) & (kt > 0.0);
        let ratio = fnmax / fs_sq.sqrt();
        let d1 = cs * vtr1 / kt;
        let d2 = cs * vtr2 / kt;
        let sx = if scale { ratio * (sx1 + d1) - d1 } else { sx1 };
        let sy = if scale { ratio * (sy1 + d2) - d2 } else { sy1 };
        let f1 = if scale {
            fs1 * ratio
        } else if slip {
            0.0
        } else {
            fs1
        };
        let f2 = if scale {
            fs2 * ratio
        } else if slip {
            0.0
        } else {
            fs2
        };
        if ENERGY {
            // contact::lammps_hooke_history's terms: the normal dashpot, then friction while sliding with a
            // spring or the shear dashpot while sticking
            let e = &mut o.energy;
            e.dashpot_n[l] = -(ccel - el) * vnnr * dt;
            let f_spring = kt * (sx1 * sx1 + sy1 * sy1).sqrt();
            e.friction[l] = fnmax * (f_spring - fnmax).max(0.0) / kt;
            e.friction_on[l] = scale;
            e.dashpot_s[l] = cs * (vtr1 * vtr1 + vtr2 * vtr2) * dt;
            e.dashpot_s_on[l] = !slip;
        }
        kts[l] = kt;
        el_r[l] = el * r;
        // a pair that does not touch loses its history
        o.touch[l] = touch;
        o.delta[l] = reach - r;
        o.r[l] = r;
        b.sx[l] = if touch { sx } else { 0.0 };
        b.sy[l] = if touch { sy } else { 0.0 };
        o.fx[l] = dx * ccel + f1;
        o.fy[l] = dy * ccel + f2;
        o.tor[l] = rinv * (dx * f2 - dy * f1);
    }
    rolling_lanes::<ENERGY>(b, o, p, &kts, &el_r, dt);
}

/// PFC linear model on every lane, history updated (see `contact::pfc_linear`, whose operations this repeats
/// exactly): the spring alone capped at mu F_n^l, dashpots in parallel, optional slip-cut and no-tension.
#[inline(always)]
pub(crate) fn pfc_lanes<const ENERGY: bool>(
    b: &mut Batch,
    o: &mut BatchOut,
    p: &PairConstants,
    dt: f64,
) {
    let (damp_n, damp_s, mu, no_tension, slip_cut) =
        (p.damp_n, p.damp_s, p.mu, p.no_tension, p.slip_cut);
    let mut kss = [0.0; LANES];
    let mut fn_el = [0.0; LANES];
    for l in 0..LANES {
        let Lane {
            dx,
            dy,
            rsq: _,
            reach,
            touch,
            r,
            rinv,
            kn,
            ks,
            m_eff,
            vrx,
            vry,
            wr,
        } = Lane::new(b, l, p);

        let nx = dx * rinv;
        let ny = dy * rinv;
        let vn = vrx * nx + vry * ny;
        let vtx = vrx - vn * nx + wr * ny;
        let vty = vry - vn * ny - wr * nx;
        let cn = damp_n * (m_eff * kn).sqrt();
        let fel = kn * (reach - r);
        let f0 = fel - cn * vn;
        let fn_tot = if no_tension & (f0 < 0.0) { 0.0 } else { f0 };
        let sx0 = b.sx[l] + vtx * dt;
        let sy0 = b.sy[l] + vty * dt;
        let rsht = sx0 * nx + sy0 * ny;
        let sx1 = sx0 - rsht * nx;
        let sy1 = sy0 - rsht * ny;
        let fmax = mu * fel.max(0.0);
        let f_spring = ks * (sx1 * sx1 + sy1 * sy1).sqrt();
        let slipping = f_spring > fmax;
        let ratio = if f_spring > 0.0 { fmax / f_spring } else { 0.0 };
        let sx = if slipping { sx1 * ratio } else { sx1 };
        let sy = if slipping { sy1 * ratio } else { sy1 };
        let cs = if slipping & slip_cut {
            0.0
        } else {
            damp_s * (m_eff * ks).sqrt()
        };
        let fsx = -(ks * sx + cs * vtx);
        let fsy = -(ks * sy + cs * vty);
        if ENERGY {
            // contact::pfc_linear's terms: the normal dashpot, friction while slipping, the shear dashpot
            let e = &mut o.energy;
            e.dashpot_n[l] = -(fn_tot - fel) * vn * dt;
            e.friction[l] = fmax * (f_spring - fmax) / ks;
            e.friction_on[l] = slipping & (ks > 0.0);
            e.dashpot_s[l] = cs * (vtx * vtx + vty * vty) * dt;
            e.dashpot_s_on[l] = true;
        }
        kss[l] = ks;
        fn_el[l] = fel;
        o.touch[l] = touch;
        o.delta[l] = reach - r;
        o.r[l] = r;
        b.sx[l] = if touch { sx } else { 0.0 };
        b.sy[l] = if touch { sy } else { 0.0 };
        o.fx[l] = nx * fn_tot + fsx;
        o.fy[l] = ny * fn_tot + fsy;
        o.tor[l] = nx * fsy - ny * fsx;
    }
    rolling_lanes::<ENERGY>(b, o, p, &kss, &fn_el, dt);
}

/// PFC rrlinear rolling resistance on every lane (see `contact::rolling`), given k_s and F_n^l per lane; its
/// division only when the pair has rolling resistance.
#[inline(always)]
fn rolling_lanes<const ENERGY: bool>(
    b: &mut Batch,
    o: &mut BatchOut,
    p: &PairConstants,
    ks: &[f64; LANES],
    fn_el: &[f64; LANES],
    dt: f64,
) {
    if p.mu_r > 0.0 {
        // contact::rolling (its division only when the pair has rolling resistance)
        for l in 0..LANES {
            let (ri, rj) = (b.ri[l], b.rj[l]);
            let rbar = ri * rj / (ri + rj);
            let kr = ks[l] * rbar * rbar;
            let m0 = b.m[l] - kr * (b.wi[l] - b.wj[l]) * dt;
            let mmax = p.mu_r * rbar * fn_el[l].max(0.0);
            let capped = m0.abs() > mmax;
            let m = if capped { mmax.copysign(m0) } else { m0 };
            if ENERGY {
                o.energy.rolling[l] = mmax * (m0.abs() - mmax) / kr;
                o.energy.rolling_on[l] = capped & (kr > 0.0);
            }
            o.m_roll[l] = m;
            b.m[l] = if o.touch[l] { m } else { 0.0 };
        }
    } else {
        o.m_roll = [0.0; LANES];
        b.m = [0.0; LANES];
        if ENERGY {
            o.energy.rolling_on = [false; LANES];
        }
    }
}
