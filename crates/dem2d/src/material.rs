//! Contact properties per material pair (PFC linear / rrlinear, LAMMPS gran/hooke/history damping).

use crate::contact::{LAW_LAMMPS, LAW_MIXED, LAW_PFC};
use crate::error::{invalid, DemError, Result};

/// How the spring stiffnesses of a contact are obtained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stiffness {
    /// k_n and k_s given directly [N/m].
    Direct { kn: f64, ks: f64 },
    /// PFC "deformability method": k_n = A E*/L with A = 2 min(R1,R2) t, L = R1 + R2 (particle-particle)
    /// or A = 2 R1 t, L = R1 (particle-wall); k_s = k_n / kratio.
    Deformability { emod: f64, kratio: f64 },
}

/// The dashpots in parallel with the springs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Damping {
    /// Critical damping ratios: c = 2 beta sqrt(m_eff k) (PFC dp_nratio, dp_sratio).
    Critical { beta_n: f64, beta_s: f64 },
    /// Mass-proportional: c = m_eff gamma (LAMMPS gran/hooke/history gamma_n, gamma_t) [1/s].
    MassProportional { gamma_n: f64, gamma_t: f64 },
}

/// Contact law of one material pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactModel {
    pub stiffness: Stiffness,
    pub damping: Damping,
    /// Coulomb friction coefficient mu.
    pub friction: f64,
    /// Rolling-resistance coefficient mu_r (PFC rrlinear rr_fric); 0 switches rolling resistance off.
    pub rolling_friction: f64,
    /// If true the total normal force is clipped at zero (PFC dp_mode 1, LAMMPS limit_damping).
    pub no_tension: bool,
    /// If true the shear dashpot is off while the contact slides (PFC dp_mode 2; with no_tension dp_mode 3).
    /// Only for critical damping ratios (the LAMMPS law caps the total shear force instead).
    pub slip_cut: bool,
}

impl ContactModel {
    /// Check every coefficient; the message names the bad value.
    pub fn validate(&self) -> Result<()> {
        match self.stiffness {
            Stiffness::Direct { kn, ks } => {
                if !(kn.is_finite() && kn > 0.0) {
                    return Err(invalid("kn", kn, "a finite normal stiffness > 0 N/m"));
                }
                if !(ks.is_finite() && ks >= 0.0) {
                    return Err(invalid("ks", ks, "a finite shear stiffness >= 0 N/m"));
                }
            }
            Stiffness::Deformability { emod, kratio } => {
                if !(emod.is_finite() && emod > 0.0) {
                    return Err(invalid("emod", emod, "a finite effective modulus > 0 Pa"));
                }
                if !(kratio.is_finite() && kratio > 0.0) {
                    return Err(invalid(
                        "kratio",
                        kratio,
                        "a finite stiffness ratio kn/ks > 0",
                    ));
                }
            }
        }
        match self.damping {
            Damping::Critical { beta_n, beta_s } => {
                for (name, b) in [
                    ("beta_n (dp_nratio)", beta_n),
                    ("beta_s (dp_sratio)", beta_s),
                ] {
                    if !(b.is_finite() && (0.0..1.0).contains(&b)) {
                        return Err(invalid(name, b, "a critical damping ratio in [0, 1)"));
                    }
                }
            }
            Damping::MassProportional { gamma_n, gamma_t } => {
                for (name, g) in [("gamma_n", gamma_n), ("gamma_t", gamma_t)] {
                    if !(g.is_finite() && g >= 0.0) {
                        return Err(invalid(name, g, "a finite damping rate >= 0 1/s"));
                    }
                }
            }
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(invalid(
                "friction",
                self.friction,
                "a finite coefficient >= 0",
            ));
        }
        if !(self.rolling_friction.is_finite() && self.rolling_friction >= 0.0) {
            return Err(invalid(
                "rolling_friction",
                self.rolling_friction,
                "a finite coefficient >= 0",
            ));
        }
        Ok(())
    }
}

/// Constants of a pair derived once, read by the contact kernels.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PairConstants {
    /// Direct stiffness: kn; deformability: 2 E* t (multiplied by the geometric factor per contact).
    pub kn_base: f64,
    /// true for the deformability method.
    pub kn_geometric: bool,
    /// ks = kn * ks_over_kn (deformability) or ks_direct.
    pub ks_over_kn: f64,
    pub ks_direct: f64,
    /// Critical: 2 beta; mass-proportional: gamma.
    pub damp_n: f64,
    pub damp_s: f64,
    pub damping_critical: bool,
    pub mu: f64,
    pub mu_r: f64,
    pub no_tension: bool,
    pub slip_cut: bool,
    pub defined: bool,
}

impl PairConstants {
    pub fn new(m: &ContactModel, thickness: f64) -> Self {
        let (kn_base, kn_geometric, ks_over_kn, ks_direct) = match m.stiffness {
            Stiffness::Direct { kn, ks } => (kn, false, ks / kn, ks),
            Stiffness::Deformability { emod, kratio } => {
                (2.0 * emod * thickness, true, 1.0 / kratio, 0.0)
            }
        };
        let (damp_n, damp_s, damping_critical) = match m.damping {
            Damping::Critical { beta_n, beta_s } => (2.0 * beta_n, 2.0 * beta_s, true),
            Damping::MassProportional { gamma_n, gamma_t } => (gamma_n, gamma_t, false),
        };
        Self {
            kn_base,
            kn_geometric,
            ks_over_kn,
            ks_direct,
            damp_n,
            damp_s,
            damping_critical,
            mu: m.friction,
            mu_r: m.rolling_friction,
            no_tension: m.no_tension,
            slip_cut: m.slip_cut,
            defined: true,
        }
    }

    /// Normal stiffness of a particle-particle contact.
    #[inline(always)]
    pub fn kn_pair(&self, ri: f64, rj: f64) -> f64 {
        if self.kn_geometric {
            self.kn_base * ri.min(rj) / (ri + rj)
        } else {
            self.kn_base
        }
    }

    /// Shear stiffness for a normal stiffness kn of this pair.
    #[inline(always)]
    pub fn ks(&self, kn: f64) -> f64 {
        if self.kn_geometric {
            kn * self.ks_over_kn
        } else {
            self.ks_direct
        }
    }

    /// Normal stiffness of a particle-wall contact (A/L = 2 t).
    #[inline(always)]
    pub fn kn_wall(&self) -> f64 {
        self.kn_base
    }

    /// Largest normal stiffness this pair can produce (for the time-step estimate).
    pub fn kn_max(&self) -> f64 {
        self.kn_base
    }

    /// Largest damping ratio this pair implies for the mass m (for the time-step correction).
    pub fn beta_max(&self, m: f64) -> f64 {
        if self.damping_critical {
            0.5 * self.damp_n.max(self.damp_s)
        } else {
            let k = self.kn_max();
            0.5 * self.damp_n.max(self.damp_s) * (m / k).sqrt()
        }
    }
}

/// Symmetric table of contact models over named materials.
#[derive(Clone, Debug, Default)]
pub struct MaterialTable {
    pub names: Vec<String>,
    models: Vec<Option<ContactModel>>,
    pub(crate) constants: Vec<PairConstants>,
    /// The damping law shared by every defined pair (`contact::LAW_*`), set by `derive`.
    pub(crate) law: u8,
}

impl MaterialTable {
    pub fn n(&self) -> usize {
        self.names.len()
    }

    /// Index of a material, adding it if new.
    pub fn material(&mut self, name: &str) -> usize {
        if let Some(i) = self.names.iter().position(|n| n == name) {
            return i;
        }
        let old = self.n();
        let mut models = vec![None; (old + 1) * (old + 1)];
        for a in 0..old {
            for b in 0..old {
                models[a * (old + 1) + b] = self.models[a * old + b];
            }
        }
        self.models = models;
        self.names.push(name.to_string());
        self.constants = vec![PairConstants::default(); (old + 1) * (old + 1)];
        self.index_of(name).unwrap()
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    pub fn set(&mut self, a: usize, b: usize, model: ContactModel) -> Result<()> {
        model.validate()?;
        let n = self.n();
        self.models[a * n + b] = Some(model);
        self.models[b * n + a] = Some(model);
        Ok(())
    }

    pub fn get(&self, a: usize, b: usize) -> Option<ContactModel> {
        self.models[a * self.n() + b]
    }

    /// Derive the constants of every defined pair.
    pub(crate) fn derive(&mut self, thickness: f64) {
        let n = self.n();
        self.constants = (0..n * n)
            .map(|k| {
                self.models[k]
                    .map(|m| PairConstants::new(&m, thickness))
                    .unwrap_or_default()
            })
            .collect();
        let defined = || self.constants.iter().filter(|c| c.defined);
        self.law = if defined().all(|c| c.damping_critical) {
            LAW_PFC
        } else if defined().all(|c| !c.damping_critical) {
            LAW_LAMMPS
        } else {
            LAW_MIXED
        };
    }

    #[inline(always)]
    pub(crate) fn pair(&self, a: usize, b: usize) -> &PairConstants {
        &self.constants[a * self.n() + b]
    }

    pub(crate) fn require(&self, a: usize, b: usize) -> Result<()> {
        if self.models[a * self.n() + b].is_none() {
            return Err(DemError::MissingContactModel {
                a: self.names[a].clone(),
                b: self.names[b].clone(),
            });
        }
        Ok(())
    }

    pub(crate) fn models(&self) -> &[Option<ContactModel>] {
        &self.models
    }

    pub(crate) fn from_parts(names: Vec<String>, models: Vec<Option<ContactModel>>) -> Self {
        Self {
            names,
            models,
            constants: vec![],
            law: LAW_MIXED,
        }
    }
}
