//! Force laws: one code path for particle-particle and particle-wall contacts.
//!
//! Linear spring-dashpot normal force, a tangential spring kept per contact (incremented with the tangential
//! relative velocity and projected on the current tangent each step, as LAMMPS), a Coulomb cap, and PFC rrlinear
//! rolling resistance (k_r = k_s Rbar^2, |M| <= mu_r Rbar F_n^l).
//!
//! With critical damping ratios the law is PFC's linear model: the spring force alone is capped at mu F_n^l and
//! the dashpots act in parallel. With mass-proportional damping it is LAMMPS' gran/hooke/history: the total shear
//! force is capped at mu |F_n| (F_n including the normal dashpot) and the spring is rescaled as LAMMPS does.
//! A wall is a partner of infinite mass and radius: Rbar = R_i, k_n per the wall rule; the dashpots take the
//! effective mass of [`effective_mass`], where a body fixed in translation is a partner of infinite mass too.

use crate::material::PairConstants;

/// Energy dissipated by the contacts of a step [J].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dissipation {
    pub dashpot: f64,
    pub friction: f64,
    pub rolling: f64,
}

impl Dissipation {
    pub fn add(&mut self, o: &Dissipation) {
        self.dashpot += o.dashpot;
        self.friction += o.friction;
        self.rolling += o.rolling;
    }
}

/// Effective mass of a contact for its dashpots [kg], from the contact masses of its two sides: a body's mass, or
/// infinity for a wall or a body fixed in both x and y (`BodySet::contact_mass`).
///
/// The dashpots damp the relative motion of the masses on the contact spring (c = 2 beta sqrt(m_eff k) or
/// c = m_eff gamma), so:
/// * two free sides: the reduced mass m_i m_j / (m_i + m_j);
/// * one side of infinite mass (a wall, a fixed body): the free side's mass, the limit of the reduced mass,
///   as in LAMMPS (`meff = mj` for a frozen i) and Yade (the mass of the dynamic body);
/// * no free side (a fixed body against a wall or another fixed body): 0, so the contact carries its springs
///   (normal, shear with its Coulomb cap, rolling) and no dashpot. Both sides then move on prescribed paths, so
///   there is no oscillation for a dashpot to damp: the relative displacement is imposed, the contact force is
///   the spring's alone (F = k_n d), and a wall moving against a fixed body does work equal to the change of
///   the spring energy (LAMMPS would take one side's own mass; Yade has no contact between two non-dynamic
///   bodies at all). A body fixed in translation but free to spin is in this case too: its spin is resisted
///   by the shear and rolling springs, friction and local damping, not by a dashpot.
///
/// A body fixed in one direction only keeps its mass: its free direction is a mass on the spring.
#[inline]
pub fn effective_mass(mi: f64, mj: f64) -> f64 {
    match (mi.is_infinite(), mj.is_infinite()) {
        (false, false) => mi * mj / (mi + mj),
        (true, false) => mj,
        (false, true) => mi,
        (true, true) => 0.0,
    }
}

/// Geometry and kinematics of one touching contact. d = (dx, dy) points from the partner (its centre, or the
/// closest wall point) to the centre of element i.
pub(crate) struct Kinematics {
    pub dx: f64,
    pub dy: f64,
    pub rsq: f64,
    pub r: f64,
    pub rinv: f64,
    /// Contact reach: r_i + r_j (pair) or r_i (wall); the overlap is reach - r.
    pub reach: f64,
    /// Relative velocity of i with respect to the partner [m/s].
    pub vrx: f64,
    pub vry: f64,
    /// r_i w_i + r_j w_j (the partner term is 0 for a wall, whose spin enters vr at the contact point).
    pub wr: f64,
    /// Relative spin w_i - w_j [rad/s].
    pub dw: f64,
    /// Effective mass for the dashpots [kg] ([`effective_mass`]; 0: no dashpot).
    pub m_eff: f64,
    pub kn: f64,
    pub ks: f64,
    /// Radii of the two partners (infinite for a wall); Rbar = r1 r2 / (r1 + r2) is formed only when needed.
    pub r1: f64,
    pub r2: f64,
}

impl Kinematics {
    #[inline(always)]
    pub fn rbar(&self) -> f64 {
        if self.r2.is_infinite() {
            self.r1
        } else {
            self.r1 * self.r2 / (self.r1 + self.r2)
        }
    }
}

/// Result of one contact evaluation: force on i [N], the shear moment factor (d x F_s)_z / r (the moment on a
/// partner of radius R is -R tor) and the rolling moment on i [N m].
#[derive(Clone, Copy)]
pub(crate) struct ContactForce {
    pub fx: f64,
    pub fy: f64,
    pub tor_shear: f64,
    pub m_roll: f64,
}

/// Which damping law the pairs of a world use, known at compile time in the particle-contact loop so that it
/// carries no per-contact branch on it: every pair critical (PFC), every pair mass-proportional (LAMMPS), or mixed.
pub(crate) const LAW_MIXED: u8 = 0;
pub(crate) const LAW_PFC: u8 = 1;
pub(crate) const LAW_LAMMPS: u8 = 2;

/// Evaluate the force law and update the history (sx, sy: tangential spring; m: rolling moment), for pairs
/// known to follow `LAW` (`LAW_MIXED`: read it from the pair).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn force_law<const LAW: u8, const ENERGY: bool>(
    k: &Kinematics,
    p: &PairConstants,
    sx: &mut f64,
    sy: &mut f64,
    m: &mut f64,
    dt: f64,
    update: bool,
    diss: &mut Dissipation,
) -> ContactForce {
    let critical = match LAW {
        LAW_PFC => true,
        LAW_LAMMPS => false,
        _ => p.damping_critical,
    };
    let (fx, fy, tor_shear, fn_el) = if critical {
        pfc_linear::<ENERGY>(k, p, sx, sy, dt, update, diss)
    } else {
        lammps_hooke_history::<ENERGY>(k, p, sx, sy, dt, update, diss)
    };
    let m_roll = if p.mu_r > 0.0 {
        rolling::<ENERGY>(k, p, m, fn_el, dt, update, diss)
    } else {
        0.0
    };
    ContactForce {
        fx,
        fy,
        tor_shear,
        m_roll,
    }
}

/// PFC linear model: F = F^l + F^d; the linear shear spring alone is capped at mu F_n^l.
#[inline(always)]
fn pfc_linear<const ENERGY: bool>(
    k: &Kinematics,
    p: &PairConstants,
    sx: &mut f64,
    sy: &mut f64,
    dt: f64,
    update: bool,
    diss: &mut Dissipation,
) -> (f64, f64, f64, f64) {
    let nx = k.dx * k.rinv;
    let ny = k.dy * k.rinv;
    let vn = k.vrx * nx + k.vry * ny;
    // tangential relative velocity at the contact, t = (-ny, nx)
    let vtx = k.vrx - vn * nx + k.wr * ny;
    let vty = k.vry - vn * ny - k.wr * nx;
    let cn = p.damp_n * (k.m_eff * k.kn).sqrt();
    let fn_el = k.kn * (k.reach - k.r);
    let mut fn_tot = fn_el - cn * vn;
    if p.no_tension && fn_tot < 0.0 {
        fn_tot = 0.0;
    }
    if ENERGY {
        diss.dashpot += -(fn_tot - fn_el) * vn * dt;
    }
    if update {
        *sx += vtx * dt;
        *sy += vty * dt;
        let rsht = *sx * nx + *sy * ny;
        *sx -= rsht * nx;
        *sy -= rsht * ny;
    }
    let ks = k.ks;
    let fmax = p.mu * fn_el.max(0.0);
    let f_spring = ks * (*sx * *sx + *sy * *sy).sqrt();
    let slipping = f_spring > fmax;
    if slipping {
        let ratio = if f_spring > 0.0 { fmax / f_spring } else { 0.0 };
        if ENERGY && ks > 0.0 {
            diss.friction += fmax * (f_spring - fmax) / ks;
        }
        *sx *= ratio;
        *sy *= ratio;
    }
    // slip-cut (PFC dp_mode 2/3): no shear dashpot while sliding, so the sliding force is exactly mu F_n^l
    let cs = if slipping && p.slip_cut {
        0.0
    } else {
        p.damp_s * (k.m_eff * ks).sqrt()
    };
    if ENERGY {
        diss.dashpot += cs * (vtx * vtx + vty * vty) * dt;
    }
    let fsx = -(ks * *sx + cs * vtx);
    let fsy = -(ks * *sy + cs * vty);
    (
        nx * fn_tot + fsx,
        ny * fn_tot + fsy,
        nx * fsy - ny * fsx,
        fn_el,
    )
}

/// LAMMPS gran/hooke/history in its own order of operations (so trajectories agree to rounding): the total
/// shear force (spring + dashpot) is capped at mu |F_n|, F_n including the normal dashpot.
#[inline(always)]
fn lammps_hooke_history<const ENERGY: bool>(
    k: &Kinematics,
    p: &PairConstants,
    sx: &mut f64,
    sy: &mut f64,
    dt: f64,
    update: bool,
    diss: &mut Dissipation,
) -> (f64, f64, f64, f64) {
    let (dx, dy) = (k.dx, k.dy);
    let rsqinv = 1.0 / k.rsq;
    let vnnr = k.vrx * dx + k.vry * dy;
    let vt1 = k.vrx - dx * vnnr * rsqinv;
    let vt2 = k.vry - dy * vnnr * rsqinv;
    let wr3 = k.wr * k.rinv;
    let meff_gn = k.m_eff * p.damp_n;
    let damp = meff_gn * vnnr * rsqinv;
    let el = k.kn * (k.reach - k.r) * k.rinv;
    let mut ccel = el - damp;
    if p.no_tension && ccel < 0.0 {
        ccel = 0.0;
    }
    if ENERGY {
        diss.dashpot += -(ccel - el) * vnnr * dt;
    }
    let vtr1 = vt1 + dy * wr3;
    let vtr2 = vt2 - dx * wr3;
    if update {
        *sx += vtr1 * dt;
        *sy += vtr2 * dt;
    }
    // LAMMPS tests |shear| != 0 and |F_s| > F_n with square roots; the squares decide the same way
    let shrmag_sq = *sx * *sx + *sy * *sy;
    let rsht = (*sx * dx + *sy * dy) * rsqinv;
    if update {
        *sx -= rsht * dx;
        *sy -= rsht * dy;
    }
    let kt = k.ks;
    let cs = k.m_eff * p.damp_s;
    let mut fs1 = -(kt * *sx + cs * vtr1);
    let mut fs2 = -(kt * *sy + cs * vtr2);
    let fs_sq = fs1 * fs1 + fs2 * fs2;
    let fnmax = p.mu * (ccel * k.r).abs();
    if fs_sq > fnmax * fnmax {
        let fs = fs_sq.sqrt();
        if shrmag_sq != 0.0 && kt > 0.0 {
            if ENERGY {
                let f_spring = kt * (*sx * *sx + *sy * *sy).sqrt();
                diss.friction += fnmax * (f_spring - fnmax).max(0.0) / kt;
            }
            let ratio = fnmax / fs;
            let d1 = cs * vtr1 / kt;
            let d2 = cs * vtr2 / kt;
            *sx = ratio * (*sx + d1) - d1;
            *sy = ratio * (*sy + d2) - d2;
            fs1 *= ratio;
            fs2 *= ratio;
        } else {
            fs1 = 0.0;
            fs2 = 0.0;
        }
    } else if ENERGY {
        diss.dashpot += cs * (vtr1 * vtr1 + vtr2 * vtr2) * dt;
    }
    (
        dx * ccel + fs1,
        dy * ccel + fs2,
        k.rinv * (dx * fs2 - dy * fs1),
        el * k.r,
    )
}

/// PFC rrlinear rolling resistance: M <- M - k_r dtheta, |M| <= mu_r Rbar F_n^l, k_r = k_s Rbar^2.
#[inline(always)]
fn rolling<const ENERGY: bool>(
    k: &Kinematics,
    p: &PairConstants,
    m: &mut f64,
    fn_el: f64,
    dt: f64,
    update: bool,
    diss: &mut Dissipation,
) -> f64 {
    let rbar = k.rbar();
    let kr = k.ks * rbar * rbar;
    if update {
        *m -= kr * k.dw * dt;
    }
    let mmax = p.mu_r * rbar * fn_el.max(0.0);
    if m.abs() > mmax {
        if ENERGY && kr > 0.0 {
            diss.rolling += mmax * (m.abs() - mmax) / kr;
        }
        *m = mmax.copysign(*m);
    }
    *m
}

/// Elastic energy stored in a touching contact [J].
#[inline]
pub(crate) fn elastic_energy(
    p: &PairConstants,
    kn: f64,
    delta: f64,
    rbar: f64,
    sx: f64,
    sy: f64,
    m: f64,
) -> f64 {
    let ks = p.ks(kn);
    let mut e = 0.5 * kn * delta * delta + 0.5 * ks * (sx * sx + sy * sy);
    if p.mu_r > 0.0 && ks > 0.0 && rbar > 0.0 {
        e += 0.5 * m * m / (ks * rbar * rbar);
    }
    e
}
