//! Energy bookkeeping of walls whose velocity changes fast: a plate squeezing a row of discs onto a floor under
//! force control (a stiff servo) or at a prescribed velocity. The plate's work must equal the energy the discs
//! and their contacts take (kinetic + elastic + dissipated) whatever the plate's motion, also when the servo's
//! velocity alternates from one step to the next.

mod common;
use common::*;
use dem2d::*;

const R: f64 = 0.004;

struct Squeeze {
    /// Work of the plate on the discs [J].
    work: f64,
    /// Change of kinetic + potential + elastic energy plus the dissipation [J].
    taken: f64,
    /// Fraction of the steps (second half of the run) in which the plate's vertical velocity changed sign.
    sign_changes: f64,
    /// Mean force of the discs on the plate over the second half [N].
    mean_fy: f64,
}

impl Squeeze {
    fn error(&self) -> f64 {
        (self.work - self.taken) / self.work
    }
}

/// `n` discs of radius R resting on a fixed floor without gravity, spaced so they do not touch each other, and
/// a plate across them just touching their tops with the given motion; `steps` steps of 0.2 critical dt.
fn squeeze(n: usize, motion: Motion, steps: usize) -> Squeeze {
    let mut w = World::new(Settings {
        dt: 1e-6,
        gravity: [0.0, 0.0],
        track_energy: true,
        threads: 1,
        ..Default::default()
    })
    .unwrap();
    let m = w.material("a");
    w.set_contact("a", "a", linear(1.1e7, 5.5e6, 0.2, 0.2, 0.5, 0.0, false))
        .unwrap();
    let length = (2.0 * R + 0.001) * n as f64;
    w.add_wall(
        vec![[-0.01, 0.0], [length + 0.01, 0.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    for k in 0..n {
        w.add_disc(R + (2.0 * R + 0.001) * k as f64, R, R, 2650.0, m)
            .unwrap();
    }
    let plate = w
        .add_wall(
            vec![[-0.01, 2.0 * R], [length + 0.01, 2.0 * R]],
            false,
            None,
            m,
            motion,
        )
        .unwrap();
    let (crit, _) = w.critical_dt().unwrap();
    let mut s = w.settings().clone();
    s.dt = 0.2 * crit;
    w.set_settings(s).unwrap();
    w.prepare().unwrap();
    let held = |w: &World| {
        let (kt, kr) = w.kinetic_energy();
        let d = w.energy;
        kt + kr + w.potential_energy() + w.elastic_energy() + d.dashpot + d.friction + d.rolling
    };
    let e0 = held(&w);
    let (mut flips, mut last_vy, mut fy_sum) = (0usize, 0.0f64, 0.0f64);
    for k in 0..steps {
        w.run(1).unwrap();
        let p = &w.walls()[plate];
        if k >= steps / 2 {
            flips += usize::from(p.vel[1] * last_vy < 0.0);
            fy_sum += p.force[1];
        }
        last_vy = p.vel[1];
    }
    let half = (steps - steps / 2) as f64;
    Squeeze {
        work: w.walls()[plate].work,
        taken: held(&w) - e0,
        sign_changes: flips as f64 / half,
        mean_fy: fy_sum / half,
    }
}

fn servo(gain: f64) -> Motion {
    Motion::Servo {
        axis: [0.0, -1.0],
        target: 300.0,
        gain,
        max_speed: 0.02,
        base_vx: TimeFn::zero(),
        base_vy: TimeFn::zero(),
    }
}

/// The balance closes for a plate at a prescribed velocity and for a servo plate that settles smoothly on its
/// target (gain 1e-4 m/(s N)), to rounding, and for a stiff servo plate (gain 1e-3) caught in a step-to-step
/// oscillation (its velocity changes sign almost every step while the discs carry the target force on
/// average): there the dashpot forces change every step, and booking their energy with the force at one end
/// of the step instead of the mean of both ends (as the work is booked) would miss by many times the work.
#[test]
fn servo_wall_work_matches_the_energy_the_discs_take() {
    let pressed = squeeze(
        3,
        Motion::Velocity {
            vx: TimeFn::zero(),
            vy: TimeFn::constant(-0.001),
            omega: TimeFn::zero(),
        },
        20_000,
    );
    let smooth = squeeze(3, servo(1e-4), 20_000);
    let alternating = squeeze(3, servo(1e-3), 20_000);
    for (name, s) in [
        ("velocity", &pressed),
        ("servo, smooth", &smooth),
        ("servo, alternating", &alternating),
    ] {
        eprintln!(
            "{name}: work {:.4e} J, energy taken {:.4e} J, balance error {:+.2e}, sign changes {:.2}, mean fy {:.1} N",
            s.work,
            s.taken,
            s.error(),
            s.sign_changes,
            s.mean_fy
        );
        assert!(s.work > 0.0, "{name}: the plate did no work");
    }
    // the velocity plate and the smooth servo close to rounding, the alternating servo to 5e-4
    assert!(
        pressed.error().abs() < 1e-9,
        "velocity: {}",
        pressed.error()
    );
    assert!(
        smooth.error().abs() < 1e-9,
        "servo, smooth: {}",
        smooth.error()
    );
    assert!(
        alternating.error().abs() < 5e-4,
        "servo, alternating: {}",
        alternating.error()
    );
    // the cases are what they claim: a smooth servo holds its target; the stiff one alternates every step
    assert!(smooth.sign_changes < 0.01 && (smooth.mean_fy / 300.0 - 1.0).abs() < 0.01);
    assert!(
        alternating.sign_changes > 0.9,
        "{}",
        alternating.sign_changes
    );
    assert!(
        (alternating.mean_fy / 300.0 - 1.0).abs() < 0.2,
        "{}",
        alternating.mean_fy
    );
}
