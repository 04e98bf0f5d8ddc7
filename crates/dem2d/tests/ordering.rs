//! The engine stores bodies in its own spatial order and evaluates contacts in vector batches: neither may change
//! what a user sees (ids, physics) beyond the order of force sums.
mod common;
use common::*;
use dem2d::generate::Rng;
use dem2d::*;

/// Discs of distinct radii on a loose lattice, added in a shuffled order, in a box with a floor.
fn shuffled_box(model: ContactModel, sort_every: u64, track_energy: bool) -> World {
    shuffled_box_walls(model, None, sort_every, track_energy, false)
}

/// The same, with the walls of their own material when `wall_model` is given, and every other disc of a second
/// particle material with the same law when `two_materials` (which runs the scalar, per-pair-law contact loop).
fn shuffled_box_walls(
    model: ContactModel,
    wall_model: Option<ContactModel>,
    sort_every: u64,
    track_energy: bool,
    two_materials: bool,
) -> World {
    let mut w = World::new(Settings {
        dt: 2e-6,
        threads: 1,
        sort_every,
        track_energy,
        skin: Some(5e-4),
        ..Default::default()
    })
    .unwrap();
    let m = w.material("a");
    w.set_contact("a", "a", model).unwrap();
    let mb = if two_materials {
        let mb = w.material("b");
        w.set_contact("a", "b", model).unwrap();
        w.set_contact("b", "b", model).unwrap();
        mb
    } else {
        m
    };
    let (cols, rows, s) = (30usize, 20usize, 0.0042);
    let mut sites: Vec<usize> = (0..cols * rows).collect();
    let mut rng = Rng::new(7);
    for k in (1..sites.len()).rev() {
        let j = (rng.uniform() * (k + 1) as f64) as usize;
        sites.swap(k, j.min(k));
    }
    for (n, &k) in sites.iter().enumerate() {
        let r = 0.0018 + 0.00025 * (n as f64 / sites.len() as f64);
        let x = ((k % cols) as f64 + 0.5) * s + 1e-4 * (rng.uniform() - 0.5);
        let y = ((k / cols) as f64 + 0.5) * s;
        let mat = if n % 2 == 1 { mb } else { m };
        w.add_disc(x, y, r, 2650.0, mat).unwrap();
        w.set_velocity(
            n,
            rng.uniform() - 0.5,
            rng.uniform() - 1.0,
            20.0 * (rng.uniform() - 0.5),
        )
        .unwrap();
    }
    let width = cols as f64 * s;
    let m = match wall_model {
        Some(wm) => {
            let mw = w.material("wall");
            w.set_contact("a", "wall", wm).unwrap();
            if two_materials {
                w.set_contact("b", "wall", wm).unwrap();
            }
            mw
        }
        None => m,
    };
    w.add_wall(
        vec![[0.0, 1.0], [0.0, -1.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    w.add_wall(
        vec![[width, -1.0], [width, 1.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    w.add_wall(
        vec![[-1.0, 0.0], [width + 1.0, 0.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    w
}

fn hooke(stiffness: Stiffness, gamma_t: f64, mu_r: f64) -> ContactModel {
    ContactModel {
        stiffness,
        damping: Damping::MassProportional {
            gamma_n: 4450.0,
            gamma_t,
        },
        friction: 0.3,
        rolling_friction: mu_r,
        no_tension: false,
        slip_cut: false,
    }
}

fn user_state(w: &World) -> Vec<[f64; 6]> {
    (0..w.n_bodies())
        .map(|b| w.body(b))
        .map(|s| [s.x, s.y, s.theta, s.vx, s.vy, s.w])
        .collect()
}

#[test]
fn sorting_keeps_ids_and_physics() {
    let model = linear(1e6, 5e5, 0.2, 0.1, 0.5, 0.1, false);
    let mut plain = shuffled_box(model, 0, false);
    let mut sorted = shuffled_box(model, 50, false);
    plain.run(1000).unwrap();
    sorted.run(1000).unwrap();
    let n = plain.n_bodies();
    // the sort did reorder storage, and every id still names the same disc (each has its own mass)
    assert!((0..n).any(|b| sorted.stored_index(b) != b));
    for b in 0..n {
        assert_eq!(plain.mass(b), sorted.mass(b));
    }
    // only the order of force sums differs: the trajectories agree to rounding growth
    let (a, s) = (user_state(&plain), user_state(&sorted));
    let worst = a
        .iter()
        .zip(&s)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "largest position difference {worst:e} m");
    assert!(
        plain.contact_counts().0 > 100,
        "the test needs touching pairs"
    );
    // contact lists name the same bodies
    let pairs = |w: &World| {
        let mut v: Vec<(usize, usize)> = w
            .contact_list()
            .iter()
            .map(|c| (c.0.min(c.1), c.0.max(c.1)))
            .collect();
        v.sort();
        v
    };
    assert_eq!(pairs(&plain), pairs(&sorted));
}

#[test]
fn resuming_across_a_sort_is_bitwise() {
    let model = hooke(Stiffness::Direct { kn: 1e6, ks: 5e5 }, 0.0, 0.0);
    let mut a = shuffled_box(model, 70, false);
    a.run(100).unwrap();
    let snap = a.snapshot();
    a.run(200).unwrap();
    let mut b = World::from_snapshot(&snap).unwrap();
    b.run(200).unwrap();
    let bits = |w: &World| {
        user_state(w)
            .iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn vector_batches_match_the_scalar_law_bitwise() {
    // one particle material runs the law in vector batches, with or without energy tracking; two materials (the
    // same law) run the scalar loop with its per-pair look-up
    let pfc = |stiffness, no_tension, slip_cut, mu_r| ContactModel {
        stiffness,
        damping: Damping::Critical {
            beta_n: 0.3,
            beta_s: 0.2,
        },
        friction: 0.3,
        rolling_friction: mu_r,
        no_tension,
        slip_cut,
    };
    let direct = Stiffness::Direct { kn: 1e6, ks: 5e5 };
    let deformable = Stiffness::Deformability {
        emod: 2e6,
        kratio: 2.5,
    };
    for model in [
        hooke(direct, 0.0, 0.0),
        hooke(direct, 2000.0, 0.1),
        hooke(deformable, 1000.0, 0.05),
        pfc(direct, false, false, 0.0),
        pfc(direct, true, true, 0.1),
        pfc(deformable, false, true, 0.05),
    ] {
        // walls of their own material (another law) leave the particle pairs batched
        let wall = Some(hooke(Stiffness::Direct { kn: 2e6, ks: 1e6 }, 0.0, 0.0));
        let mut scalar = shuffled_box_walls(model, wall, 100, true, true);
        let mut batched = shuffled_box_walls(model, wall, 100, true, false);
        let mut untracked = shuffled_box_walls(model, wall, 100, false, false);
        scalar.run(1000).unwrap();
        batched.run(1000).unwrap();
        untracked.run(1000).unwrap();
        assert!(scalar.contact_counts().0 > 100);
        let e = |w: &World| {
            let e = w.energy;
            [e.dashpot, e.friction, e.rolling].map(f64::to_bits)
        };
        assert!(scalar.energy.dashpot > 0.0 && scalar.energy.friction > 0.0);
        assert_eq!(
            e(&scalar),
            e(&batched),
            "{model:?}: batched dissipation differs"
        );
        let bits = |w: &World| {
            user_state(w)
                .iter()
                .flatten()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert!(
            bits(&scalar) == bits(&batched) && bits(&batched) == bits(&untracked),
            "{model:?}: batched differs"
        );
    }
}

#[test]
fn errors_name_the_ids_users_know() {
    let model = hooke(Stiffness::Direct { kn: 1e6, ks: 5e5 }, 0.0, 0.0);
    let mut w = shuffled_box(model, 10, false);
    let mut s = w.settings().clone();
    s.domain = Some([-0.01, 0.2, -0.01, 0.2]);
    w.set_settings(s).unwrap();
    // the highest disc, shot upwards out of the domain
    let runaway = (0..w.n_bodies())
        .max_by(|&a, &b| w.body(a).y.total_cmp(&w.body(b).y))
        .unwrap();
    w.set_velocity(runaway, 0.0, 50.0, 0.0).unwrap();
    match w.run(5000) {
        Err(DemError::EscapedDomain { body, .. }) => assert_eq!(body, runaway),
        other => panic!("expected the escape of body {runaway}, got {other:?}"),
    }
}

#[test]
fn wall_contacts_in_chunks_do_not_depend_on_threads() {
    // 3000 discs resting on one floor: several parallel chunks of the particle-wall list
    let run = |threads: usize| {
        let mut w = World::new(Settings {
            dt: 2e-6,
            threads,
            ..Default::default()
        })
        .unwrap();
        let m = w.material("a");
        w.set_contact(
            "a",
            "a",
            hooke(Stiffness::Direct { kn: 1e6, ks: 5e5 }, 0.0, 0.0),
        )
        .unwrap();
        let mut rng = Rng::new(3);
        for k in 0..3000 {
            let r = 0.001 + 0.0005 * rng.uniform();
            w.add_disc(k as f64 * 0.0031, r - 2e-5, r, 2650.0, m)
                .unwrap();
            w.set_velocity(k, rng.uniform() - 0.5, 0.0, 0.0).unwrap();
        }
        w.add_wall(
            vec![[-1.0, 0.0], [10.0, 0.0]],
            false,
            None,
            m,
            Motion::fixed(),
        )
        .unwrap();
        w.run(300).unwrap();
        assert!(w.wall_list_len() > 2000);
        let f = w.walls()[0].force;
        (
            user_state(&w)
                .iter()
                .flatten()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>(),
            f[0].to_bits(),
            f[1].to_bits(),
        )
    };
    let one = run(1);
    assert!(one == run(2), "2 threads differ");
    assert!(one == run(3), "3 threads differ");
}
