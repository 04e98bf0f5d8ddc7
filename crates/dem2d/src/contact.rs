//! Force laws: one code path for particle-particle and particle-wall contacts.
//!
//! Linear spring-dashpot normal force, a tangential spring kept per contact (incremented with the tangential
//! relative velocity and projected on the current tangent each step, as LAMMPS), a Coulomb cap, and PFC rrlinear
//! rolling resistance (k_r = k_s Rbar^2, |M| <= mu_r Rbar F_n^l).
//!
//! With critical damping ratios the law is PFC's linear model: the spring force alone is capped at mu F_n^l and
//! the dashpots act in parallel. With mass-proportional damping it is LAMMPS' gran/hooke/history: the total shear
//! force is capped at mu |F_n| (F_n including the normal dashpot) and the spring is rescaled as LAMMPS does.
//! A wall is a partner of infinite mass and radius: m_eff = m_i, Rbar = R_i, k_n per the wall rule.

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

/// Geometry and kinematics of one touching contact, with n pointing from the partner to element i.
pub(crate) struct Kinematics {
    pub nx: f64,
    pub ny: f64,
    pub delta: f64,
    /// Relative velocity of i with respect to the partner (centres) [m/s].
    pub vrx: f64,
    pub vry: f64,
    /// r_i w_i + r_j w_j (the partner term is 0 for a wall, whose spin enters vr at the contact point).
    pub wr: f64,
    /// Relative spin w_i - w_j [rad/s].
    pub dw: f64,
    pub m_eff: f64,
    pub kn: f64,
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

/// Result of one contact evaluation: force on i, moment on i from the contact (shear + rolling), and the
/// partner's moment (shear lever arm of the partner + minus the rolling moment).
pub(crate) struct ContactForce {
    pub fx: f64,
    pub fy: f64,
    /// Shear force component along t (F_s x n)_z and the rolling moment, for the moment assembly.
    pub tor_shear: f64,
    pub m_roll: f64,
}

/// Evaluate the force law and update the history (sx, sy: tangential spring; m: rolling moment).
#[inline(always)]
pub(crate) fn force_law<const ENERGY: bool>(
    k: &Kinematics,
    p: &PairConstants,
    sx: &mut f64,
    sy: &mut f64,
    m: &mut f64,
    dt: f64,
    update: bool,
    diss: &mut Dissipation,
) -> ContactForce {
    let (nx, ny) = (k.nx, k.ny);
    let vn = k.vrx * nx + k.vry * ny;
    // tangential relative velocity at the contact, t = (-ny, nx)
    let vtx = k.vrx - vn * nx + k.wr * ny;
    let vty = k.vry - vn * ny - k.wr * nx;

    let ks = k.kn * p.ks_over_kn;
    let cn = p.dashpot(p.damp_n, k.m_eff, k.kn);
    let cs = p.dashpot(p.damp_s, k.m_eff, ks);
    let fn_el = k.kn * k.delta;
    let mut fn_tot = fn_el - cn * vn;
    if p.no_tension && fn_tot < 0.0 {
        fn_tot = 0.0;
    }
    if ENERGY {
        diss.dashpot += -(fn_tot - fn_el) * vn * dt;
    }

    // tangential spring, incremented with the relative velocity and projected on the current tangent
    if update {
        *sx += vtx * dt;
        *sy += vty * dt;
    }
    let shrmag_sq = *sx * *sx + *sy * *sy;
    let rsht = *sx * nx + *sy * ny;
    if update {
        *sx -= rsht * nx;
        *sy -= rsht * ny;
    }
    let (fsx, fsy) = if p.damping_critical {
        // PFC linear: the spring force alone is capped at mu F_n^l; the shear dashpot acts in parallel.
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
        let cs = if slipping && p.slip_cut { 0.0 } else { cs };
        if ENERGY {
            diss.dashpot += cs * (vtx * vtx + vty * vty) * dt;
        }
        (-(ks * *sx + cs * vtx), -(ks * *sy + cs * vty))
    } else {
        // LAMMPS gran/hooke/history: the total shear force (spring + dashpot) is capped at mu |F_n|.
        let mut fsx = -(ks * *sx + cs * vtx);
        let mut fsy = -(ks * *sy + cs * vty);
        let fs = (fsx * fsx + fsy * fsy).sqrt();
        let fmax = p.mu * fn_tot.abs();
        if fs > fmax {
            if shrmag_sq != 0.0 && ks > 0.0 {
                let ratio = fmax / fs;
                if ENERGY {
                    let f_spring = ks * (*sx * *sx + *sy * *sy).sqrt();
                    diss.friction += fmax * (f_spring - fmax).max(0.0) / ks;
                }
                let c_over_k = cs / ks;
                let dx = c_over_k * vtx;
                let dy = c_over_k * vty;
                *sx = ratio * (*sx + dx) - dx;
                *sy = ratio * (*sy + dy) - dy;
                fsx *= ratio;
                fsy *= ratio;
            } else {
                fsx = 0.0;
                fsy = 0.0;
            }
        } else if ENERGY {
            diss.dashpot += cs * (vtx * vtx + vty * vty) * dt;
        }
        (fsx, fsy)
    };

    // rolling resistance (rrlinear)
    let mut m_roll = 0.0;
    if p.mu_r > 0.0 {
        let rbar = k.rbar();
        let kr = ks * rbar * rbar;
        if update {
            *m -= kr * k.dw * dt;
        }
        let mmax = p.mu_r * rbar * fn_el.max(0.0);
        if m.abs() > mmax {
            let lim = mmax.copysign(*m);
            if ENERGY && kr > 0.0 {
                diss.rolling += mmax * (m.abs() - mmax) / kr;
            }
            *m = lim;
        }
        m_roll = *m;
    }

    ContactForce { fx: nx * fn_tot + fsx, fy: ny * fn_tot + fsy, tor_shear: nx * fsy - ny * fsx, m_roll }
}

/// Elastic energy stored in a touching contact [J].
#[inline]
pub(crate) fn elastic_energy(p: &PairConstants, kn: f64, delta: f64, rbar: f64, sx: f64, sy: f64, m: f64) -> f64 {
    let ks = kn * p.ks_over_kn;
    let mut e = 0.5 * kn * delta * delta + 0.5 * ks * (sx * sx + sy * sy);
    if p.mu_r > 0.0 && ks > 0.0 && rbar > 0.0 {
        e += 0.5 * m * m / (ks * rbar * rbar);
    }
    e
}
