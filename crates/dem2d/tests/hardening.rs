//! Faults and absurd input end in errors naming step, body and cause, never in a panic or a hang.

mod common;
use common::*;
use dem2d::*;

fn floor_and_disc(domain: Option<[f64; 4]>) -> (World, usize) {
    let settings = Settings {
        dt: 1e-5,
        threads: 1,
        domain,
        ..Default::default()
    };
    let mut w = World::new(settings).unwrap();
    let m = w.material("a");
    w.set_contact("a", "a", linear(1e6, 5e5, 0.2, 0.1, 0.5, 0.0, false))
        .unwrap();
    w.add_wall(
        vec![[-1.0, 0.0], [1.0, 0.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    w.add_disc(0.0, 0.0021, 0.002, 2650.0, m).unwrap();
    let b = w.add_disc(0.01, 0.01, 0.001, 2650.0, m).unwrap();
    (w, b)
}

#[test]
fn a_body_far_outside_the_grid_does_not_panic() {
    for far in [1e6, 1e300, -1e300] {
        let (mut w, b) = floor_and_disc(None);
        w.set_pose(b, far, far, 0.0).unwrap();
        w.run(20).unwrap();
        assert!(w.body(0).y > 0.0 && w.body(b).x == far);
        // with a domain it is stopped and named
        let (mut w, b) = floor_and_disc(Some([-1.0, 1.0, -1.0, 1.0]));
        w.set_pose(b, far, 0.5, 0.0).unwrap();
        let e = w.run(20).unwrap_err();
        assert!(
            matches!(
                e,
                DemError::EscapedDomain {
                    step: 1,
                    body: 1,
                    ..
                }
            ),
            "{e}"
        );
    }
    // at the edge of the floats the step's overflow check stops it (an error, not a panic)
    let (mut w, b) = floor_and_disc(None);
    w.set_pose(b, -1e308, -1e308, 0.0).unwrap();
    assert!(matches!(
        w.run(20).unwrap_err(),
        DemError::NonFinite {
            step: 1,
            body: 1,
            ..
        }
    ));
}

#[test]
fn a_fast_body_is_caught_before_it_tunnels_through_a_wall() {
    // 1.5 mm per step against a 1 mm radius, no domain: without the check it would pass the floor unnoticed
    let (mut w, b) = floor_and_disc(None);
    w.set_velocity(b, 0.0, -150.0, 0.0).unwrap();
    let e = w.run(100).unwrap_err();
    assert!(
        matches!(
            e,
            DemError::Tunnelling {
                step: 1,
                body: Some(1),
                wall: None,
                ..
            }
        ),
        "{e}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("step 1: body 1 moved 1.500e-3 m")
            && msg.contains("tunnelling")
            && msg.contains("reduce dt"),
        "{msg}"
    );
    // a runaway velocity is the same error, not a panic
    let (mut w, b) = floor_and_disc(None);
    w.set_velocity(b, 1e12, 0.0, 0.0).unwrap();
    assert!(matches!(
        w.run(10).unwrap_err(),
        DemError::Tunnelling { body: Some(1), .. }
    ));
    // the ids named are the user's, also after the bodies were resorted
    let (mut w, _) = floor_and_disc(None);
    let m = w.material("a");
    for k in 0..40 {
        w.add_disc(0.3 - 0.007 * k as f64, 0.5, 0.001, 2650.0, m)
            .unwrap();
    }
    w.set_settings(Settings {
        sort_every: 1,
        ..w.settings().clone()
    })
    .unwrap();
    w.run(3).unwrap();
    assert!((0..42).any(|id| w.stored_index(id) != id));
    w.set_velocity(20, 0.0, -1e3, 0.0).unwrap();
    assert!(matches!(
        w.run(10).unwrap_err(),
        DemError::Tunnelling { body: Some(20), .. }
    ));
    // a clump spinning so fast that its pebbles jump
    let (mut w, _) = floor_and_disc(None);
    let m = w.material("a");
    let c = w
        .add_clump(
            0.5,
            0.5,
            0.0,
            &[(-0.003, 0.0, 0.001), (0.003, 0.0, 0.001)],
            0.02,
            1e-7,
            m,
        )
        .unwrap();
    w.set_velocity(c, 0.0, 0.0, 1e5).unwrap();
    assert!(matches!(
        w.run(10).unwrap_err(),
        DemError::Tunnelling { body: Some(2), .. }
    ));
    // a wall driven faster than that
    let (mut w, _) = floor_and_disc(None);
    let fast = Motion::Velocity {
        vx: TimeFn::zero(),
        vy: TimeFn {
            terms: vec![Term::Constant(-500.0)],
        },
        omega: TimeFn::zero(),
    };
    w.add_wall(vec![[-1.0, 0.5], [1.0, 0.5]], false, None, 0, fast)
        .unwrap();
    let e = w.run(10).unwrap_err();
    assert!(
        matches!(
            e,
            DemError::Tunnelling {
                step: 1,
                body: None,
                wall: Some(1),
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("wall 1 moved"), "{e}");
    // an ordinary fast impact (a fiftieth of the radius per step) still runs
    let (mut w, b) = floor_and_disc(None);
    w.set_velocity(b, 0.0, -2.0, 0.0).unwrap();
    w.run(100).unwrap();
}

#[test]
fn absurd_arguments_are_refused() {
    let e = World::new(Settings {
        threads: 1_000_000,
        ..Default::default()
    })
    .err()
    .unwrap();
    assert!(
        matches!(&e, DemError::InvalidParameter { name, .. } if name == "threads"),
        "{e}"
    );
    let (mut w, _) = floor_and_disc(None);
    assert!(w
        .set_settings(Settings {
            threads: usize::MAX,
            ..w.settings().clone()
        })
        .is_err());
    w.run(5).unwrap();
    let e = w.run(u64::MAX).unwrap_err();
    assert!(
        matches!(&e, DemError::InvalidParameter { name, .. } if name == "steps"),
        "{e}"
    );
    assert!(e.to_string().contains("at step 5"), "{e}");
    assert!(w.run(u64::MAX - 4).is_err());
    assert!(w.add_recorder(RecorderKind::Walls, u64::MAX, None).is_err());
    assert!(w
        .set_settings(Settings {
            record_walls_every: u64::MAX,
            ..w.settings().clone()
        })
        .is_err());
    assert_eq!(w.step, 5);
    w.run(5).unwrap();
}

#[test]
fn a_snapshot_with_a_valid_checksum_but_bad_indices_is_refused() {
    fn fnv1a(data: &[u8]) -> u64 {
        data.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
            (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
        })
    }
    let (mut w, _) = floor_and_disc(None);
    w.run(10).unwrap();
    let good = w.snapshot();
    // rewrite every u32 that holds a small index (body, material, partner) to a large one, fix the checksum
    let mut refused = 0;
    let mut tried = 0;
    for k in (12..good.len() - 8 - 4).step_by(1) {
        let v = u32::from_le_bytes(good[k..k + 4].try_into().unwrap());
        if v == 0 || v > 3 {
            continue;
        }
        let mut bad = good.clone();
        bad[k..k + 4].copy_from_slice(&(v + 1000).to_le_bytes());
        let n = bad.len();
        let h = fnv1a(&bad[..n - 8]);
        bad[n - 8..].copy_from_slice(&h.to_le_bytes());
        tried += 1;
        match World::from_snapshot(&bad) {
            Err(DemError::CorruptSnapshot(_)) => refused += 1,
            Err(e) => panic!("offset {k}: {e}"),
            Ok(mut x) => {
                // accepted (the word was not an index): the world still runs or stops with an error, no panic
                let _ = x.run(3);
            }
        }
    }
    assert!(tried > 5 && refused > 0, "{refused} of {tried}");
}
