//! Wall kinematics: rotation about a pivot, sums of time functions, work done on the particles.

mod common;
use common::*;
use dem2d::*;

/// A wall rotating about a pivot at constant omega keeps its vertices on circles about the pivot and has
/// turned by omega t; a translating, oscillating wall moves by the exact integral of its velocity.
#[test]
fn rotation_about_a_pivot_and_summed_velocity_functions() {
    let (mut w, m) = world(
        1e-4,
        [0.0, 0.0],
        linear(1e6, 5e5, 0.1, 0.1, 0.5, 0.0, false),
    );
    w.add_disc(5.0, 5.0, 0.01, 2650.0, m).unwrap(); // far away: the walls move freely
    let omega = 2.0;
    let rot = w
        .add_wall(
            vec![[1.0, 0.0], [2.0, 0.0]],
            false,
            Some([0.0, 0.0]),
            m,
            Motion::Velocity {
                vx: TimeFn::zero(),
                vy: TimeFn::zero(),
                omega: TimeFn::constant(omega),
            },
        )
        .unwrap();
    let (v0, a, f) = (0.05, 0.004, 20.0);
    let tamper = w
        .add_wall(
            vec![[-1.0, -1.0], [-0.5, -1.0]],
            false,
            None,
            m,
            Motion::Velocity {
                vx: TimeFn::constant(v0),
                vy: TimeFn {
                    terms: vec![Term::Sine {
                        amplitude: a * std::f64::consts::TAU * f,
                        freq_hz: f,
                        phase: 0.0,
                    }],
                },
                omega: TimeFn::zero(),
            },
        )
        .unwrap();
    w.run(12_345).unwrap();
    let t = w.time;
    let v = w.walls()[rot].vertex(1);
    assert!(
        (v[0] - 2.0 * (omega * t).cos()).abs() < 1e-9
            && (v[1] - 2.0 * (omega * t).sin()).abs() < 1e-9,
        "{v:?}"
    );
    assert!((w.walls()[rot].angle - omega * t).abs() < 1e-9);
    // y(t) = a (1 - cos(2 pi f t)): the integral of the sine velocity
    let d = w.walls()[tamper].disp;
    assert!((d[0] - v0 * t).abs() < 1e-12);
    assert!(
        (d[1] - a * (1.0 - (std::f64::consts::TAU * f * t).cos())).abs() < 1e-9,
        "{d:?}"
    );
}

/// A wall pushed at constant speed into a disc resting on a fixed floor does work equal to the energy the
/// disc system gains plus what the contacts dissipate.
#[test]
fn pushing_wall_work_matches_the_energy_it_puts_in() {
    let mut w = World::new(Settings {
        dt: 2e-6,
        track_energy: true,
        threads: 1,
        ..Default::default()
    })
    .unwrap();
    let m = w.material("a");
    w.set_contact("a", "a", linear(1e6, 5e5, 0.2, 0.2, 0.5, 0.1, false))
        .unwrap();
    let r = 0.005;
    w.add_wall(
        vec![[-1.0, 0.0], [1.0, 0.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    for k in 0..3 {
        w.add_disc(0.02 + 2.0 * r * k as f64, r, r, 2650.0, m)
            .unwrap();
    }
    let pusher = w
        .add_wall(
            vec![[0.0, 0.05], [0.0, 0.0]],
            false,
            None,
            m,
            Motion::Velocity {
                vx: TimeFn::constant(0.2),
                vy: TimeFn::zero(),
                omega: TimeFn::zero(),
            },
        )
        .unwrap();
    w.prepare().unwrap();
    let e0 = {
        let (a, b) = w.kinetic_energy();
        a + b + w.potential_energy() + w.elastic_energy()
    };
    w.run(150_000).unwrap();
    let e1 = {
        let (a, b) = w.kinetic_energy();
        a + b + w.potential_energy() + w.elastic_energy()
    };
    let d = w.energy;
    let work = w.walls()[pusher].work;
    assert!(work > 0.0);
    let balance = e1 - e0 + d.dashpot + d.friction + d.rolling;
    assert!(
        (balance / work - 1.0).abs() < 0.01,
        "work {work} vs energy in {balance}"
    );
}
