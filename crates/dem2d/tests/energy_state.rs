//! Energy conservation and balance, snapshot round trip, thread-count invariance.

mod common;
use common::*;
use dem2d::*;

/// A box of discs released above the floor (lattice with a little jitter, mixed radii).
fn pile(model: ContactModel, threads: usize, track: bool, n: usize, walls_moving: bool) -> World {
    let mut w = World::new(Settings {
        dt: 2e-6,
        threads,
        track_energy: track,
        ..Default::default()
    })
    .unwrap();
    let mat = w.material("a");
    w.set_contact("a", "a", model).unwrap();
    let width = 0.06;
    let mut rng = dem2d::generate::Rng::new(42);
    let cols = 10;
    for k in 0..n {
        let (c, row) = (k % cols, k / cols);
        let r = 0.0015 + 0.001 * rng.uniform();
        let x =
            0.003 + (c as f64 + 0.5) * (width - 0.006) / cols as f64 + 2e-4 * (rng.uniform() - 0.5);
        let y = 0.006 + row as f64 * 0.0055;
        let b = w.add_disc(x, y, r, 2650.0, mat).unwrap();
        w.set_velocity(
            b,
            0.2 * (rng.uniform() - 0.5),
            -0.3 * rng.uniform(),
            50.0 * (rng.uniform() - 0.5),
        )
        .unwrap();
    }
    let motion = if walls_moving {
        Motion::Velocity {
            vx: TimeFn {
                terms: vec![Term::Sine {
                    amplitude: 0.05,
                    freq_hz: 20.0,
                    phase: 0.0,
                }],
            },
            vy: TimeFn::zero(),
            omega: TimeFn::zero(),
        }
    } else {
        Motion::fixed()
    };
    w.add_wall(
        vec![[0.0, 0.2], [0.0, 0.0], [width, 0.0], [width, 0.2]],
        false,
        None,
        mat,
        motion,
    )
    .unwrap();
    w
}

fn total(w: &World) -> f64 {
    let (t, r) = w.kinetic_energy();
    t + r + w.potential_energy() + w.elastic_energy()
}

#[test]
fn energy_conserved_without_dissipation() {
    let mut w = pile(
        linear(1e5, 5e4, 0.0, 0.0, 0.0, 0.0, false),
        1,
        true,
        60,
        false,
    );
    w.prepare().unwrap();
    let e0 = total(&w);
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        w.run(1000).unwrap();
        worst = worst.max((total(&w) / e0 - 1.0).abs());
    }
    let (pp, _) = w.contact_counts();
    eprintln!("elastic pile: worst relative energy error {worst:.2e} over {} steps, {pp} contacts at the end", w.step);
    assert!(w.neighbor_builds() > 1);
    assert!(worst < 1e-3, "energy drift {worst}");
}

#[test]
fn energy_balance_closes_with_dissipation() {
    for &(bn, bs, mu, mu_r, moving) in &[
        (0.3, 0.0, 0.0, 0.0, false),
        (0.0, 0.0, 0.5, 0.0, false),
        (0.3, 0.2, 0.5, 0.0, false),
        (0.3, 0.2, 0.5, 0.3, false),
        (0.3, 0.2, 0.5, 0.3, true),
    ] {
        let mut w = pile(
            linear(1e5, 5e4, bn, bs, mu, mu_r, false),
            1,
            true,
            60,
            moving,
        );
        if !moving {
            w.set_local_damping(3, 0.2).unwrap();
        }
        w.prepare().unwrap();
        let e0 = total(&w);
        w.run(100_000).unwrap();
        let e1 = total(&w);
        let d = w.energy;
        let dissipated = d.dashpot + d.friction + d.rolling + d.local_damping;
        let lost = e0 - e1 + w.wall_work();
        eprintln!(
            "bn={bn} bs={bs} mu={mu} mu_r={mu_r} moving={moving}: lost {lost:.4e} J, dissipated {dissipated:.4e} (dashpot {:.3e}, friction {:.3e}, rolling {:.3e}, local {:.3e}), wall work {:.3e}",
            d.dashpot, d.friction, d.rolling, d.local_damping, w.wall_work()
        );
        assert!(d.friction > 0.0 || mu == 0.0);
        if mu_r > 0.0 {
            assert!(d.rolling > 0.0);
        }
        assert!(
            (dissipated / lost - 1.0).abs() < 0.01,
            "balance: lost {lost} vs dissipated {dissipated}"
        );
    }
}

fn state_bits(w: &World) -> Vec<u64> {
    (0..w.n_bodies())
        .map(|id| w.body(id))
        .flat_map(|s| [s.x, s.y, s.theta, s.vx, s.vy, s.w, s.fx, s.fy, s.torque])
        .map(f64::to_bits)
        .collect()
}

#[test]
fn snapshot_round_trip_is_bitwise() {
    let model = linear(1e5, 5e4, 0.2, 0.1, 0.5, 0.1, false);
    let mut a = pile(model, 1, true, 60, true);
    a.run(3000).unwrap();
    let snap = a.snapshot();
    a.run(3000).unwrap();
    let mut b = World::from_snapshot(&snap).unwrap();
    b.run(3000).unwrap();
    assert_eq!(state_bits(&a), state_bits(&b));
    assert_eq!(a.energy, b.energy);
    assert_eq!(a.walls()[0].work.to_bits(), b.walls()[0].work.to_bits());
    // a damaged snapshot gives a clear error
    let mut bad = snap.clone();
    let k = bad.len() / 2;
    bad[k] ^= 0xff;
    let err = World::from_snapshot(&bad).err().unwrap().to_string();
    assert!(err.contains("checksum"), "{err}");
    assert!(World::from_snapshot(&snap[..snap.len() / 3]).is_err());
    assert!(World::from_snapshot(b"not a snapshot at all")
        .err()
        .unwrap()
        .to_string()
        .contains("magic"));
}

#[test]
fn thread_count_does_not_change_results() {
    let model = linear(1e5, 5e4, 0.2, 0.1, 0.5, 0.1, false);
    // enough discs for several contact blocks
    let mut reference = None;
    for threads in [1, 2, 3] {
        let mut w = pile(model, threads, true, 5000, true);
        w.run(1500).unwrap();
        let bits = state_bits(&w);
        match &reference {
            None => reference = Some(bits),
            Some(r) => assert!(r == &bits, "threads={threads} differs"),
        }
    }
}

#[test]
fn unsafe_dt_and_missing_contact_model_are_refused() {
    let mut w = World::new(Settings {
        dt: 1e-3,
        ..Default::default()
    })
    .unwrap();
    let m = w.material("a");
    w.add_disc(0.0, 0.0, 0.001, 2650.0, m).unwrap();
    let e = w.run(1).err().unwrap().to_string();
    assert!(
        e.contains("no contact properties") && e.contains("(a, a)"),
        "{e}"
    );
    w.set_contact("a", "a", linear(1e6, 5e5, 0.1, 0.1, 0.5, 0.0, false))
        .unwrap();
    let e = w.run(1).err().unwrap().to_string();
    assert!(e.contains("exceeds the critical estimate"), "{e}");
    assert!(matches!(
        w.set_contact("a", "a", linear(-1.0, 5e5, 0.1, 0.1, 0.5, 0.0, false)),
        Err(DemError::InvalidParameter { .. })
    ));
    assert!(World::new(Settings {
        dt: f64::NAN,
        ..Default::default()
    })
    .is_err());
}

#[test]
fn runaway_overlap_and_escape_stop_the_run() {
    // a very soft contact under a huge gravity: the disc sinks into the floor
    let (mut w, m) = world(
        1e-4,
        [0.0, -1e4],
        linear(1.0, 0.5, 0.1, 0.0, 0.0, 0.0, false),
    );
    w.add_disc(0.0, 0.01, 0.01, 2650.0, m).unwrap();
    w.add_wall(
        vec![[-1.0, 0.0], [1.0, 0.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    let e = w.run(100_000).err().unwrap();
    assert!(
        matches!(
            e,
            DemError::RunawayOverlap {
                body_a: 0,
                wall: Some(0),
                ..
            }
        ),
        "{e}"
    );
    // no walls: the disc falls out of the domain
    let mut w = World::new(Settings {
        dt: 1e-5,
        domain: Some([-1.0, 1.0, -0.1, 1.0]),
        ..Default::default()
    })
    .unwrap();
    let m = w.material("a");
    w.set_contact("a", "a", linear(1e6, 5e5, 0.1, 0.1, 0.5, 0.0, false))
        .unwrap();
    w.add_disc(0.0, 0.0, 0.01, 2650.0, m).unwrap();
    let e = w.run(100_000).err().unwrap();
    assert!(matches!(e, DemError::EscapedDomain { body: 0, .. }), "{e}");
    assert!(e.to_string().contains("left the domain"));
}

/// The particle-particle runaway guard is relative to the smaller body's largest element: a small corner pebble
/// of a clump indented past 50 % of its own radius is a shallow indentation of the clump and the run goes on;
/// the same depth into a disc of that radius, or an indentation comparable to the clump, stops it.
#[test]
fn runaway_guard_is_relative_to_the_body() {
    let indent = |corner: bool, depth: f64| {
        let (mut w, m) = world(
            1e-6,
            [0.0, 0.0],
            linear(1e3, 5e2, 0.1, 0.0, 0.0, 0.0, false),
        );
        // a clump with a 5 mm core and a 0.5 mm corner pebble at +x, or a lone 0.5 mm disc at the same place
        let (rc, rs, off) = (0.005, 0.0005, 0.0054);
        if corner {
            w.add_clump(
                0.0,
                0.0,
                0.0,
                &[(0.0, 0.0, rc), (off, 0.0, rs)],
                0.2,
                2e-6,
                m,
            )
            .unwrap();
        } else {
            w.add_disc(off, 0.0, rs, 2650.0, m).unwrap();
        }
        // a 5 mm disc to the right, overlapping the small pebble by `depth` x its radius
        let x = off + rs + 0.005 - depth * rs;
        w.add_disc(x, 0.0, 0.005, 2650.0, m).unwrap();
        w.run(1)
    };
    assert!(
        indent(true, 0.7).is_ok(),
        "a corner pebble 70 % indented stopped the run"
    );
    let e = indent(false, 0.7).expect_err("a disc 70 % indented ran on");
    assert!(
        matches!(
            e,
            DemError::RunawayOverlap {
                body_b: Some(_),
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("of the smaller body's radius"),
        "{e}"
    );
    // 3.5 mm into the clump's side: more than half its 5 mm core
    let e = indent(true, 7.0).expect_err("a deep indentation ran on");
    assert!(matches!(e, DemError::RunawayOverlap { .. }), "{e}");
}

/// A rotation-locked disc sliding to rest on a floor dissipates exactly its kinetic energy in friction.
#[test]
fn sliding_friction_dissipates_the_kinetic_energy() {
    let mut w = World::new(Settings {
        dt: 2e-6,
        track_energy: true,
        threads: 1,
        ..Default::default()
    })
    .unwrap();
    let m = w.material("a");
    w.set_contact("a", "a", linear(1e6, 5e5, 0.3, 0.0, 0.4, 0.0, false))
        .unwrap();
    w.add_wall(
        vec![[-1.0, 0.0], [1.0, 0.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    let r = 0.005;
    let mass = 2650.0 * std::f64::consts::PI * r * r;
    let b = w
        .add_disc(0.0, r - mass * 9.81 / 1e6, r, 2650.0, m)
        .unwrap();
    w.set_fixity(b, FIX_ROT, 0.0, 0.0, 0.0).unwrap();
    w.run(20_000).unwrap();
    let f0 = w.energy.friction;
    let d0 = w.energy.dashpot;
    w.set_velocity(b, 0.5, 0.0, 0.0).unwrap();
    let ke = 0.5 * mass * 0.25;
    w.run(200_000).unwrap();
    let fr = w.energy.friction - f0;
    eprintln!(
        "friction {fr:.6e} dashpot {:.3e} vs ke {ke:.6e}, v = {}",
        w.energy.dashpot - d0,
        w.body(b).vx
    );
    assert!(w.body(b).vx.abs() < 0.01);
    assert!((fr / ke - 1.0).abs() < 0.01, "friction {fr} vs {ke}");
}

/// Regression: evaluating the forces twice in one step (prepare, then prepare again) must not add the
/// cross-block contributions of the first evaluation to the second.
#[test]
fn regression_cross_block_forces_not_reused_within_a_step() {
    // a slightly compressed lattice: every neighbour touches, across block boundaries too
    let (mut w, m) = world(
        1e-6,
        [0.0, 0.0],
        linear(1e5, 5e4, 0.2, 0.1, 0.5, 0.0, false),
    );
    for k in 0..5000 {
        let b = w
            .add_disc(
                (k % 100) as f64 * 0.00199,
                (k / 100) as f64 * 0.00199,
                0.001,
                2650.0,
                m,
            )
            .unwrap();
        w.set_velocity(
            b,
            1e-3 * (k % 7) as f64,
            -1e-3 * (k % 5) as f64,
            0.1 * (k % 3) as f64,
        )
        .unwrap();
    }
    w.run(10).unwrap();
    w.prepare().unwrap();
    let first: Vec<u64> = (0..w.n_bodies())
        .map(|id| w.body(id))
        .flat_map(|s| [s.fx, s.fy, s.torque])
        .map(f64::to_bits)
        .collect();
    w.prepare().unwrap();
    let second: Vec<u64> = (0..w.n_bodies())
        .map(|id| w.body(id))
        .flat_map(|s| [s.fx, s.fy, s.torque])
        .map(f64::to_bits)
        .collect();
    assert!(w.contact_counts().0 > 9000);
    assert_eq!(first, second);
}
