//! Analytic verification cases (closed forms in the docs of each test; docs/validation.md lists them).

mod common;
use common::*;
use dem2d::*;

const RHO: f64 = 2650.0;

/// Normal restitution of a disc on a wall and of two equal discs, for three damping ratios, with the dashpot
/// allowed to pull (e = exp(-pi z / sqrt(1 - z^2))) and with no tension (Schwager & Poeschel 2007).
#[test]
fn restitution_disc_wall_and_disc_disc() {
    for &no_tension in &[false, true] {
        for &zeta in &[0.05, 0.2, 0.5] {
            let expected = if no_tension {
                e_no_tension(zeta)
            } else {
                e_tension(zeta)
            };
            // disc on a wall
            let (kn, r, v0) = (1e6, 0.005, 0.5);
            let m = RHO * std::f64::consts::PI * r * r;
            let tc = std::f64::consts::PI / (kn / m).sqrt();
            let (mut w, mat) = world(
                tc / 2000.0,
                [0.0, 0.0],
                linear(kn, 0.5 * kn, zeta, 0.0, 0.0, 0.0, no_tension),
            );
            let b = w.add_disc(0.0, r + 1e-4, r, RHO, mat).unwrap();
            w.set_velocity(b, 0.0, -v0, 0.0).unwrap();
            w.add_wall(
                vec![[-1.0, 0.0], [1.0, 0.0]],
                false,
                None,
                mat,
                Motion::fixed(),
            )
            .unwrap();
            w.run((3.0 * tc / w.settings().dt) as u64 + 2000).unwrap();
            let e = w.body(b).vy / v0;
            eprintln!("wall zeta={zeta} no_tension={no_tension}: e={e:.5} expected {expected:.5}");
            assert!(
                (e / expected - 1.0).abs() < 0.01,
                "wall zeta={zeta} no_tension={no_tension}: e={e} expected {expected}"
            );

            // two equal discs head-on
            let meff = 0.5 * m;
            let tc = std::f64::consts::PI / (kn / meff).sqrt();
            let (mut w, mat) = world(
                tc / 2000.0,
                [0.0, 0.0],
                linear(kn, 0.5 * kn, zeta, 0.0, 0.0, 0.0, no_tension),
            );
            let a = w.add_disc(-r - 1e-4, 0.0, r, RHO, mat).unwrap();
            let c = w.add_disc(r + 1e-4, 0.0, r, RHO, mat).unwrap();
            w.set_velocity(a, v0, 0.0, 0.0).unwrap();
            w.set_velocity(c, -v0, 0.0, 0.0).unwrap();
            w.run((3.0 * tc / w.settings().dt) as u64 + 2000).unwrap();
            let e = (w.body(c).vx - w.body(a).vx) / (2.0 * v0);
            assert!(
                (e / expected - 1.0).abs() < 0.01,
                "pair zeta={zeta} no_tension={no_tension}: e={e} expected {expected}"
            );
        }
    }
}

/// Slope velocity after `t` on a floor with gravity tilted by theta (equivalent to an incline).
fn incline_run(theta: f64, mu: f64, mu_r: f64, block: bool, t_end: f64) -> (f64, f64, f64) {
    let g = 9.81;
    let kn = 1e7;
    let r = 0.005;
    let gravity = [g * theta.sin(), -g * theta.cos()];
    let dt = 2e-6;
    let (mut w, mat) = world(dt, gravity, linear(kn, 0.5 * kn, 0.5, 0.3, mu, mu_r, true));
    w.add_wall(
        vec![[-5.0, 0.0], [5.0, 0.0]],
        false,
        None,
        mat,
        Motion::fixed(),
    )
    .unwrap();
    let b = if block {
        // a flat-based block of 5 pebbles, rotation locked; mass of a 5r x 2r rectangle
        let pebbles: Vec<(f64, f64, f64)> =
            (0..5).map(|k| ((k as f64 - 2.0) * r, 0.0, r)).collect();
        let m = RHO * 10.0 * r * r;
        let b = w
            .add_clump(
                0.0,
                r,
                0.0,
                &pebbles,
                m,
                m * (25.0 + 4.0) * r * r / 12.0,
                mat,
            )
            .unwrap();
        w.set_fixity(b, FIX_ROT, 0.0, 0.0, 0.0).unwrap();
        b
    } else {
        w.add_disc(0.0, r, r, RHO, mat).unwrap()
    };
    // settle the normal contact first (gravity normal only), then release along the slope
    let mut s = w.settings().clone();
    s.gravity = [0.0, gravity[1]];
    w.set_settings(s.clone()).unwrap();
    w.run(20_000).unwrap();
    w.set_velocity(b, 0.0, 0.0, 0.0).unwrap();
    s.gravity = gravity;
    w.set_settings(s).unwrap();
    let x0 = w.body(b).x;
    w.run((0.05 / dt) as u64).unwrap();
    let (t1, v1) = (w.time, w.body(b).vx);
    w.run((t_end / dt) as u64).unwrap();
    let (t2, v2) = (w.time, w.body(b).vx);
    ((v2 - v1) / (t2 - t1), w.body(b).x - x0, v2)
}

/// A disc stays at rest iff tan(theta) <= min(mu, mu_r), a rotation-locked block iff tan(theta) <= mu; otherwise
/// they accelerate at the analytic rate (rolling: 2/3 g (sin - mu_r cos); sliding: g (sin - mu cos)).
#[test]
fn incline_rest_and_acceleration() {
    let g = 9.81;
    let (mu, mu_r) = (0.5, 0.2);
    // disc, rolling regime (friction demand below mu)
    for &(tan, moves) in &[(0.9 * mu_r, false), (1.5 * mu_r, true), (3.0 * mu_r, true)] {
        let th: f64 = f64::atan(tan);
        let (a, dx, v) = incline_run(th, mu, mu_r, false, 0.2);
        eprintln!("disc tan={tan:.3}: a={a:.5} dx={dx:.3e} v={v:.3e}");
        if moves {
            let a_roll = 2.0 / 3.0 * g * (th.sin() - mu_r * th.cos());
            let demand = (g * th.sin() - a_roll) / (g * th.cos());
            let expected = if demand <= mu {
                a_roll
            } else {
                g * (th.sin() - mu * th.cos())
            };
            assert!(
                (a / expected - 1.0).abs() < 0.01,
                "disc tan={tan}: a={a} expected {expected}"
            );
        } else {
            assert!(
                v.abs() < 1e-4 && dx.abs() < 1e-4,
                "disc tan={tan} should rest: v={v} dx={dx}"
            );
        }
    }
    // block: rest below mu, slide above
    for &(tan, moves) in &[(0.9 * mu, false), (1.2 * mu, true), (2.0 * mu, true)] {
        let th: f64 = f64::atan(tan);
        let (a, dx, v) = incline_run(th, mu, mu_r, true, 0.2);
        eprintln!(
            "block tan={tan:.3}: a={a:.5} dx={dx:.3e} v={v:.3e} (slide {:.5})",
            g * (th.sin() - mu * th.cos())
        );
        if moves {
            let expected = g * (th.sin() - mu * th.cos());
            assert!(
                (a / expected - 1.0).abs() < 0.01,
                "block tan={tan}: a={a} expected {expected}"
            );
        } else {
            assert!(
                v.abs() < 1e-4 && dx.abs() < 1e-4,
                "block tan={tan} should rest: v={v} dx={dx}"
            );
        }
    }
}

/// PFC "single ball on a flat surface" (rrlinear): emod 1e7, kratio 1, dp_nratio 0.2, no tension, R = 5 mm,
/// rho 2500, mu 0.8, mu_r 0.1, v0 = 1 m/s: the ball stops after 0.3475 m (closed form, physics.md 4.3).
#[test]
fn single_ball_on_flat_surface_stop_distance() {
    let (r, mu, mu_r, v0, g) = (5e-3, 0.8, 0.1, 1.0, 9.81);
    let model = ContactModel {
        stiffness: Stiffness::Deformability {
            emod: 1e7,
            kratio: 1.0,
        },
        damping: Damping::Critical {
            beta_n: 0.2,
            beta_s: 0.0,
        },
        friction: mu,
        rolling_friction: mu_r,
        no_tension: true,
        slip_cut: true,
    };
    let mut w = World::new(Settings {
        dt: 5e-6,
        gravity: [0.0, -g],
        threads: 1,
        ..Default::default()
    })
    .unwrap();
    let mat = w.material("ball");
    w.set_contact("ball", "ball", model).unwrap();
    w.add_wall(
        vec![[-1.0, 0.0], [2.0, 0.0]],
        false,
        None,
        mat,
        Motion::fixed(),
    )
    .unwrap();
    let kn = 2.0 * 1e7;
    let m = 2500.0 * std::f64::consts::PI * r * r;
    let b = w.add_disc(0.0, r - m * g / kn, r, 2500.0, mat).unwrap();
    w.run(40_000).unwrap(); // rest the normal contact
    let x0 = w.body(b).x;
    w.set_velocity(b, v0, 0.0, 0.0).unwrap();
    w.run((1.5 / 5e-6) as u64).unwrap();
    let s = w.body(b).x - x0;
    eprintln!("stop distance {s:.5} m");
    let t1 = v0 / ((3.0 * mu - 2.0 * mu_r) * g);
    let v1 = v0 - mu * g * t1;
    let expected = v0 * t1 - 0.5 * mu * g * t1 * t1 + v1 * v1 * 1.5 / (2.0 * mu_r * g);
    assert!((expected - 0.3475).abs() < 5e-4, "closed form {expected}");
    assert!(
        (s / expected - 1.0).abs() < 0.02,
        "stop distance {s} vs {expected}"
    );
    assert!(
        w.body(b).vx.abs() < 0.01,
        "still moving at {}",
        w.body(b).vx
    );

    // without rolling resistance the ball keeps rolling at 2/3 v0
    let mut w2 = World::new(Settings {
        dt: 5e-6,
        gravity: [0.0, -g],
        threads: 1,
        ..Default::default()
    })
    .unwrap();
    let mat = w2.material("ball");
    w2.set_contact(
        "ball",
        "ball",
        ContactModel {
            rolling_friction: 0.0,
            ..model
        },
    )
    .unwrap();
    w2.add_wall(
        vec![[-1.0, 0.0], [2.0, 0.0]],
        false,
        None,
        mat,
        Motion::fixed(),
    )
    .unwrap();
    let b = w2.add_disc(0.0, r - m * g / kn, r, 2500.0, mat).unwrap();
    w2.run(40_000).unwrap();
    w2.set_velocity(b, v0, 0.0, 0.0).unwrap();
    w2.run((0.5 / 5e-6) as u64).unwrap();
    assert!(
        (w2.body(b).vx / (2.0 * v0 / 3.0) - 1.0).abs() < 0.01,
        "v = {}",
        w2.body(b).vx
    );
}

/// Mass, centroid (x, y) and polar inertia about the centroid of non-overlapping rectangles `(width, height,
/// centre x, centre y)` of areal density `rho`: `J = sum m (w^2 + h^2) / 12 + m d^2` (parallel axes).
fn rectangles_mass_properties(rects: &[(f64, f64, f64, f64)], rho: f64) -> (f64, f64, f64, f64) {
    let m: f64 = rects.iter().map(|r| rho * r.0 * r.1).sum();
    let cx = rects.iter().map(|r| rho * r.0 * r.1 * r.2).sum::<f64>() / m;
    let cy = rects.iter().map(|r| rho * r.0 * r.1 * r.3).sum::<f64>() / m;
    let j = rects
        .iter()
        .map(|&(w, h, x, y)| {
            let mi = rho * w * h;
            mi * (w * w + h * h) / 12.0 + mi * ((x - cx).powi(2) + (y - cy).powi(2))
        })
        .sum();
    (m, cx, cy, j)
}

/// A clump given the outline's mass properties rotates and translates as one rigid body: with no gravity and
/// one wall impact, momentum normal to the wall reverses and the energy is conserved (no damping, no friction).
#[test]
fn clump_rigid_body_energy_conserved_in_wall_impact() {
    let (mut w, mat) = world(
        2e-6,
        [0.0, 0.0],
        linear(1e6, 5e5, 0.0, 0.0, 0.0, 0.0, false),
    );
    w.add_wall(
        vec![[-1.0, 0.0], [1.0, 0.0]],
        false,
        None,
        mat,
        Motion::fixed(),
    )
    .unwrap();
    let r = 0.004;
    let pebbles = [
        (-0.006, 0.0, r),
        (0.0, 0.0, r),
        (0.006, 0.0, r),
        (0.0, 0.006, r),
    ];
    // the outline: a 0.02 x 0.008 bar centred at 0 with a 0.008 x 0.006 block on top
    let (m, cx, cy, j) =
        rectangles_mass_properties(&[(0.02, 0.008, 0.0, 0.0), (0.008, 0.006, 0.0, 0.007)], RHO);
    let peb: Vec<(f64, f64, f64)> = pebbles.iter().map(|p| (p.0 - cx, p.1 - cy, p.2)).collect();
    let b = w.add_clump(0.0, 0.02, 0.3, &peb, m, j, mat).unwrap();
    w.set_velocity(b, 0.1, -0.5, 2.0).unwrap();
    let e0 = {
        let (t, r) = w.kinetic_energy();
        t + r
    };
    w.run(30_000).unwrap();
    let (t, r) = w.kinetic_energy();
    assert!(w.body(b).vy > 0.0, "the clump should have bounced");
    assert!(
        ((t + r + w.elastic_energy()) / e0 - 1.0).abs() < 1e-3,
        "energy {} vs {}",
        t + r,
        e0
    );
}
