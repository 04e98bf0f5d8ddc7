//! Bodies fixed in translation in contact with walls, with each other and with free bodies: the contact law sees
//! a partner of infinite mass, so the dashpots take the free side's mass, and a contact with no free side carries
//! its springs only. Nothing becomes NaN or infinite, and the wall work closes the energy books.

mod common;
use common::*;
use dem2d::*;

const RHO: f64 = 2650.0;
const KN: f64 = 1e6;

fn critical(beta: f64) -> ContactModel {
    linear(KN, 0.5 * KN, beta, beta, 0.5, 0.0, false)
}

fn lammps(gamma: f64) -> ContactModel {
    ContactModel {
        stiffness: Stiffness::Direct {
            kn: KN,
            ks: 0.5 * KN,
        },
        damping: Damping::MassProportional {
            gamma_n: gamma,
            gamma_t: gamma,
        },
        friction: 0.5,
        rolling_friction: 0.0,
        no_tension: false,
        slip_cut: false,
    }
}

fn energy_world(dt: f64, gravity: [f64; 2], model: ContactModel) -> (World, usize) {
    let mut w = World::new(Settings {
        dt,
        gravity,
        threads: 1,
        track_energy: true,
        ..Default::default()
    })
    .unwrap();
    let m = w.material("a");
    w.set_contact("a", "a", model).unwrap();
    (w, m)
}

fn floor(w: &mut World, m: usize, vy: f64) -> usize {
    w.add_wall(
        vec![[-1.0, 0.0], [1.0, 0.0]],
        false,
        None,
        m,
        Motion::Velocity {
            vx: TimeFn::zero(),
            vy: TimeFn::constant(vy),
            omega: TimeFn::zero(),
        },
    )
    .unwrap()
}

fn all_finite(w: &World) -> bool {
    let bodies = (0..w.n_bodies()).all(|b| {
        let s = w.body(b);
        [s.x, s.y, s.vx, s.vy, s.w, s.fx, s.fy, s.torque]
            .iter()
            .all(|v| v.is_finite())
    });
    let walls = w.walls().iter().all(|x| {
        [x.force[0], x.force[1], x.moment, x.power, x.work]
            .iter()
            .all(|v| v.is_finite())
    });
    let e = w.energy;
    bodies
        && walls
        && [
            e.dashpot,
            e.friction,
            e.rolling,
            e.local_damping,
            w.elastic_energy(),
        ]
        .iter()
        .all(|v| v.is_finite())
}

/// A disc fixed in all three degrees of freedom, pressed by a floor rising at constant speed v: the contact force
/// is the spring's alone, F = k_n d with d = d0 + v t (no dashpot: neither side has a mass to damp), and the wall's
/// work equals the change of the spring energy 0.5 k_n (d^2 - d0^2). The same with the rotation free (nothing
/// turns it: the floor does not slide) and with the mass-proportional law.
#[test]
fn a_fixed_disc_pressed_by_a_moving_wall_takes_the_spring_force_and_the_wall_work() {
    let (r, d0, v) = (0.01, 1e-4, 0.01);
    for (model, flags) in [
        (critical(0.3), FIX_X | FIX_Y | FIX_ROT),
        (critical(0.3), FIX_X | FIX_Y),
        (lammps(500.0), FIX_X | FIX_Y | FIX_ROT),
        (lammps(500.0), FIX_X | FIX_Y),
    ] {
        let (mut w, m) = energy_world(1e-6, [0.0, -9.81], model);
        let b = w.add_disc(0.0, r - d0, r, RHO, m).unwrap();
        w.set_fixity(b, flags, 0.0, 0.0, 0.0).unwrap();
        let wall = floor(&mut w, m, v);
        w.prepare().unwrap();
        let e0 = w.elastic_energy();
        w.run(2000).unwrap();
        assert!(all_finite(&w), "flags {flags}: a non-finite value");
        let d = r - (w.body(b).y - w.walls()[wall].disp[1]);
        assert!((d - (d0 + v * w.time)).abs() < 1e-12, "overlap {d}");
        let f = w.walls()[wall].force;
        assert!(
            (-f[1] / (KN * d) - 1.0).abs() < 1e-9 && f[0].abs() < 1e-9,
            "flags {flags}: wall force {f:?}, expected k d = {}",
            KN * d
        );
        // the disc does not move: its spin stays at rest and it does no work
        let s = w.body(b);
        assert_eq!((s.x, s.y, s.vx, s.vy, s.w), (0.0, r - d0, 0.0, 0.0, 0.0));
        let de = w.elastic_energy() - e0;
        assert!(
            (de - 0.5 * KN * (d * d - d0 * d0)).abs() < 1e-9 * de,
            "elastic change {de}"
        );
        assert!(
            (w.wall_work() / de - 1.0).abs() < 1e-6,
            "flags {flags}: wall work {} vs spring energy change {de}",
            w.wall_work()
        );
        assert_eq!(w.energy.dashpot, 0.0);
    }
}

/// A fixed clump of two pebbles on a floor: each pebble's contact carries k_n d_i, the clump's force and the
/// wall's are their sum, finite.
#[test]
fn a_fixed_clump_on_a_wall_is_finite() {
    let (mut w, m) = energy_world(1e-6, [0.0, -9.81], critical(0.2));
    let r = 0.005;
    let c = w
        .add_clump(
            0.0,
            r - 1e-4,
            0.1,
            &[(-0.004, 0.0, r), (0.004, 0.0, r)],
            0.3,
            1e-5,
            m,
        )
        .unwrap();
    w.set_fixity(c, FIX_X | FIX_Y | FIX_ROT, 0.0, 0.0, 0.0)
        .unwrap();
    let wall = floor(&mut w, m, 0.0);
    w.run(500).unwrap();
    assert!(all_finite(&w));
    let expected: f64 = w.elements(c).map(|(_, y, pr)| KN * (pr - y).max(0.0)).sum();
    let f = w.walls()[wall].force;
    assert!((-f[1] / expected - 1.0).abs() < 1e-9, "{f:?} vs {expected}");
    // the clump's own force: the contact force and its weight
    let s = w.body(c);
    assert!(
        (s.fy - (expected - 0.3 * 9.81)).abs() < 1e-9 * expected,
        "{}",
        s.fy
    );
    assert_eq!(w.energy.dashpot, 0.0);
    // the same clump free to spin (translation fixed): its moment is finite and it turns
    w.set_fixity(c, FIX_X | FIX_Y, 0.0, 0.0, 0.0).unwrap();
    w.run(500).unwrap();
    assert!(all_finite(&w) && w.body(c).w != 0.0);
}

/// Two overlapping fixed discs: the spring force k_n d on each, opposite, finite; no dashpot.
#[test]
fn two_fixed_bodies_in_contact_carry_the_spring_force() {
    for model in [critical(0.4), lammps(300.0)] {
        let (mut w, m) = energy_world(1e-6, [0.0, 0.0], model);
        let r = 0.01;
        let d = 2e-4;
        let a = w.add_disc(0.0, 0.0, r, RHO, m).unwrap();
        let b = w.add_disc(2.0 * r - d, 0.0, r, RHO, m).unwrap();
        w.set_fixity(a, FIX_X | FIX_Y | FIX_ROT, 0.0, 0.0, 0.0)
            .unwrap();
        w.set_fixity(b, FIX_X | FIX_Y, 0.0, 0.0, 0.0).unwrap();
        w.run(300).unwrap();
        assert!(all_finite(&w));
        let (fa, fb) = (w.body(a).fx, w.body(b).fx);
        assert!((fb / (KN * d) - 1.0).abs() < 1e-9 && fa == -fb, "{fa} {fb}");
        assert_eq!(w.energy.dashpot, 0.0);
        assert!((w.elastic_energy() / (0.5 * KN * d * d) - 1.0).abs() < 1e-9);
    }
}

/// A free disc dropped onto a fixed disc bounces with the restitution of its own mass on the spring,
/// e = exp(-pi zeta / sqrt(1 - zeta^2)) (the fixed disc is a partner of infinite mass, as a wall), and the
/// moving one dissipates what it loses.
#[test]
fn a_free_disc_bounces_off_a_fixed_disc_with_the_predicted_restitution() {
    for zeta in [0.05, 0.2, 0.5] {
        let (r, v0) = (0.005, 0.5);
        let m = RHO * std::f64::consts::PI * r * r;
        let tc = std::f64::consts::PI / (KN / m).sqrt();
        let (mut w, mat) = energy_world(tc / 2000.0, [0.0, 0.0], critical(zeta));
        let fixed = w.add_disc(0.0, 0.0, r, RHO, mat).unwrap();
        w.set_fixity(fixed, FIX_X | FIX_Y | FIX_ROT, 0.0, 0.0, 0.0)
            .unwrap();
        let b = w.add_disc(0.0, 2.0 * r + 1e-4, r, RHO, mat).unwrap();
        w.set_velocity(b, 0.0, -v0, 0.0).unwrap();
        w.run((3.0 * tc / w.settings().dt) as u64 + 2000).unwrap();
        assert!(all_finite(&w));
        let e = w.body(b).vy / v0;
        let expected = e_tension(zeta);
        assert!(
            (e / expected - 1.0).abs() < 0.01,
            "zeta={zeta}: e={e} expected {expected}"
        );
        let lost = 0.5 * m * v0 * v0 * (1.0 - e * e);
        assert!(
            (w.energy.dashpot / lost - 1.0).abs() < 1e-3,
            "{} vs {lost}",
            w.energy.dashpot
        );
    }
}

/// A disc fixed in x only keeps its own mass on the free axis: dropped on a floor it bounces with the
/// restitution of a free disc, and it never moves sideways.
#[test]
fn a_disc_fixed_in_one_direction_bounces_with_its_own_mass() {
    let zeta = 0.2;
    let (r, v0) = (0.005, 0.5);
    let m = RHO * std::f64::consts::PI * r * r;
    let tc = std::f64::consts::PI / (KN / m).sqrt();
    let (mut w, mat) = energy_world(tc / 2000.0, [0.0, 0.0], critical(zeta));
    let b = w.add_disc(0.0, r + 1e-4, r, RHO, mat).unwrap();
    w.set_fixity(b, FIX_X, 0.0, 0.0, 0.0).unwrap();
    w.set_velocity(b, 0.0, -v0, 0.0).unwrap();
    floor(&mut w, mat, 0.0);
    w.run((3.0 * tc / w.settings().dt) as u64 + 2000).unwrap();
    assert!(all_finite(&w));
    let e = w.body(b).vy / v0;
    assert!((e / e_tension(zeta) - 1.0).abs() < 0.01, "e={e}");
    assert_eq!((w.body(b).x, w.body(b).vx), (0.0, 0.0));
}

/// A disc fixed in translation and moved at a prescribed velocity into a free disc pushes it: the contact's
/// dashpot uses the free disc's mass, everything stays finite.
#[test]
fn a_fixed_body_moving_at_a_prescribed_velocity_pushes_a_free_one() {
    let (mut w, m) = energy_world(1e-6, [0.0, 0.0], critical(0.3));
    let r = 0.005;
    let pusher = w.add_disc(0.0, 0.0, r, RHO, m).unwrap();
    w.set_fixity(pusher, FIX_X | FIX_Y | FIX_ROT, 0.2, 0.0, 0.0)
        .unwrap();
    let b = w.add_disc(2.0 * r + 1e-5, 0.0, r, RHO, m).unwrap();
    w.run(20_000).unwrap();
    assert!(all_finite(&w));
    assert_eq!(w.body(pusher).vx, 0.2);
    assert!(w.body(b).vx > 0.2, "{}", w.body(b).vx);
}
