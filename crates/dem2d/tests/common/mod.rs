#![allow(dead_code)]
use dem2d::*;

pub fn linear(
    kn: f64,
    ks: f64,
    beta_n: f64,
    beta_s: f64,
    mu: f64,
    mu_r: f64,
    no_tension: bool,
) -> ContactModel {
    ContactModel {
        stiffness: Stiffness::Direct { kn, ks },
        damping: Damping::Critical { beta_n, beta_s },
        friction: mu,
        rolling_friction: mu_r,
        no_tension,
        slip_cut: true,
    }
}

pub fn world(dt: f64, gravity: [f64; 2], model: ContactModel) -> (World, usize) {
    let mut w = World::new(Settings {
        dt,
        gravity,
        threads: 1,
        ..Default::default()
    })
    .unwrap();
    let m = w.material("a");
    w.set_contact("a", "a", model).unwrap();
    (w, m)
}

/// Schwager & Poeschel restitution of the no-tension linear dashpot (zeta < 1/sqrt 2 branch and above).
pub fn e_no_tension(zeta: f64) -> f64 {
    let w0 = 1.0f64;
    let b = zeta * w0;
    let w = w0 * (1.0 - zeta * zeta).sqrt();
    if zeta < 1.0 / 2f64.sqrt() {
        (-(b / w) * (std::f64::consts::PI - (2.0 * b * w / (w * w - b * b)).atan())).exp()
    } else {
        (-(b / w) * (2.0 * b * w / (b * b - w * w)).atan()).exp()
    }
}

pub fn e_tension(zeta: f64) -> f64 {
    (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp()
}
