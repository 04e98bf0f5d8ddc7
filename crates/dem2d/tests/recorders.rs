//! Step-periodic recorders: independent of how `run` is chunked, correct for walls added late, part of the
//! snapshot, and an energy series whose balance closes.

mod common;
use common::*;
use dem2d::*;

/// Discs dropped into a box whose floor shakes sideways; `sort_every` small so the storage order changes often.
fn pour(n: usize, track: bool) -> World {
    let settings = Settings {
        dt: 2e-6,
        threads: 1,
        track_energy: track,
        sort_every: 97,
        ..Default::default()
    };
    let mut w = World::new(settings).unwrap();
    let m = w.material("a");
    w.set_contact("a", "a", linear(1e5, 5e4, 0.3, 0.2, 0.5, 0.2, false))
        .unwrap();
    let mut rng = dem2d::generate::Rng::new(7);
    for k in 0..n {
        let (c, row) = (k % 8, k / 8);
        let r = 0.0015 + 0.001 * rng.uniform();
        let b = w
            .add_disc(
                0.004 + c as f64 * 0.0065,
                0.004 + row as f64 * 0.0062,
                r,
                2650.0,
                m,
            )
            .unwrap();
        w.set_velocity(
            b,
            0.3 * (rng.uniform() - 0.5),
            -0.2 * rng.uniform(),
            20.0 * (rng.uniform() - 0.5),
        )
        .unwrap();
    }
    let shake = Motion::Velocity {
        vx: TimeFn {
            terms: vec![Term::Sine {
                amplitude: 0.03,
                freq_hz: 40.0,
                phase: 0.0,
            }],
        },
        vy: TimeFn::zero(),
        omega: TimeFn::zero(),
    };
    w.add_wall(
        vec![[0.0, 0.2], [0.0, 0.0], [0.055, 0.0], [0.055, 0.2]],
        false,
        None,
        m,
        shake,
    )
    .unwrap();
    w
}

/// A flat tamper above the bed moving down at `speed`.
fn add_tamper(w: &mut World, y: f64, speed: f64) -> usize {
    let motion = Motion::Velocity {
        vx: TimeFn::zero(),
        vy: TimeFn {
            terms: vec![Term::Constant(-speed)],
        },
        omega: TimeFn::zero(),
    };
    w.add_wall(
        vec![[0.05, y], [0.005, y]],
        false,
        Some([0.0275, y]),
        0,
        motion,
    )
    .unwrap()
}

fn add_all(w: &mut World, every: u64) -> Vec<usize> {
    vec![
        w.add_recorder(RecorderKind::Walls, every, None).unwrap(),
        w.add_recorder(RecorderKind::Energy, every, None).unwrap(),
        w.add_recorder(RecorderKind::Contacts, every, None).unwrap(),
        w.add_recorder(RecorderKind::Bodies, every, None).unwrap(),
        w.add_recorder(RecorderKind::Bodies, 3 * every, Some(&[5, 2, 17]))
            .unwrap(),
    ]
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn state_bits(w: &World) -> Vec<u64> {
    (0..w.n_bodies())
        .flat_map(|id| {
            let s = w.body(id);
            [s.x, s.y, s.theta, s.vx, s.vy, s.w, s.fx, s.fy, s.torque]
        })
        .map(f64::to_bits)
        .collect()
}

#[test]
fn series_do_not_depend_on_chunking_and_do_not_change_the_run() {
    let total = 2100u64;
    let mut reference: Option<(Vec<Vec<u64>>, Vec<u64>)> = None;
    for chunk in [1u64, 7, 1000] {
        let mut w = pour(48, true);
        let ids = add_all(&mut w, 50);
        let mut done = 0;
        while done < total {
            let k = chunk.min(total - done);
            w.run(k).unwrap();
            done += k;
        }
        let series: Vec<Vec<u64>> = ids
            .iter()
            .map(|&r| bits(w.recorder(r).unwrap().data()))
            .collect();
        let state = state_bits(&w);
        match &reference {
            None => reference = Some((series, state)),
            Some((s, st)) => {
                assert!(s == &series, "chunk {chunk}: recorded series differ");
                assert!(st == &state, "chunk {chunk}: state differs");
            }
        }
    }
    let (series, state) = reference.unwrap();
    // recording does not perturb the run: the same end state with no recorder at all, in one call
    let mut plain = pour(48, true);
    plain.run(total).unwrap();
    assert_eq!(state_bits(&plain), state);
    // one record per 50 steps, at steps 50, 100, ..., 2100
    let mut w = pour(48, true);
    let ids = add_all(&mut w, 50);
    w.run(total).unwrap();
    let e = w.recorder(ids[1]).unwrap();
    assert_eq!(e.rows(), 42);
    let steps: Vec<f64> = e.data().chunks(e.columns().len()).map(|r| r[1]).collect();
    assert_eq!(steps, (1..=42).map(|k| (50 * k) as f64).collect::<Vec<_>>());
    assert_eq!(bits(e.data()), series[1]);
    // the last row is the state at the end of the run
    let row = &e.data()[e.data().len() - 11..];
    let (kt, kr) = w.kinetic_energy();
    assert_eq!(
        bits(&row[2..6]),
        bits(&[kt, kr, w.potential_energy(), w.elastic_energy()])
    );
}

#[test]
fn bodies_recorder_names_bodies_by_user_id_through_resorting() {
    let mut w = pour(48, false);
    let rid = w
        .add_recorder(RecorderKind::Bodies, 100, Some(&[5, 2, 17]))
        .unwrap();
    w.run(1000).unwrap();
    assert!(
        (0..48).any(|id| w.stored_index(id) != id),
        "the test needs a resorted world"
    );
    let r = w.recorder(rid).unwrap();
    let last: Vec<&[f64]> = r.data().chunks(9).skip(r.rows() - 3).collect();
    for (row, id) in last.iter().zip([5usize, 2, 17]) {
        let s = w.body(id);
        assert_eq!(row[2], id as f64);
        assert_eq!(
            bits(&row[3..9]),
            bits(&[s.x, s.y, s.theta, s.vx, s.vy, s.w])
        );
    }
    // bad configurations are refused
    assert!(w
        .add_recorder(RecorderKind::Bodies, 10, Some(&[48]))
        .is_err());
    assert!(w
        .add_recorder(RecorderKind::Bodies, 10, Some(&[1, 1]))
        .is_err());
    assert!(w.add_recorder(RecorderKind::Walls, 10, Some(&[1])).is_err());
    assert!(w.add_recorder(RecorderKind::Energy, 0, None).is_err());
    assert!(RecorderKind::parse("wall").is_err());
    assert!(w.recorder(99).is_err());
}

#[test]
fn a_wall_added_after_the_pour_has_a_consistent_history() {
    let settings_every = 1;
    let mut w = pour(48, true);
    w.set_settings(Settings {
        record_walls_every: 25,
        ..w.settings().clone()
    })
    .unwrap();
    let rid = w
        .add_recorder(RecorderKind::Walls, settings_every, None)
        .unwrap();
    w.run(3000).unwrap();
    let added_at = w.step;
    let top = (0..w.n_bodies())
        .flat_map(|id| w.elements(id))
        .map(|(_, y, r)| y + r)
        .fold(0.0, f64::max);
    let (y0, speed) = (top + 5e-4, 0.3);
    let tamper = add_tamper(&mut w, y0, speed);
    w.run(6000).unwrap();
    let r = w.recorder(rid).unwrap();
    let nc = r.columns().len();
    let rows = |wall: usize| -> Vec<&[f64]> {
        r.data()
            .chunks(nc)
            .filter(|row| row[2] == wall as f64)
            .collect()
    };
    let (floor, tool) = (rows(0), rows(tamper));
    assert_eq!(floor.len(), 9000);
    assert_eq!(tool.len(), 6000);
    assert_eq!(
        tool[0][1],
        (added_at + 1) as f64,
        "the tamper's rows start at its addition"
    );
    assert!(floor
        .iter()
        .enumerate()
        .all(|(k, row)| row[1] == (k + 1) as f64));
    // the tamper touched the bed, and its work is the integral of its power (constant speed: trapezoid)
    let (col_p, col_w, col_y, col_vy) = (6, 7, 9, 14);
    assert!(
        tool.iter().any(|row| row[4] != 0.0),
        "the tamper never touched"
    );
    let dt = w.settings().dt;
    let mut integral = 0.0;
    let mut prev_p = 0.0; // no contact and no motion before its first step
    for row in &tool {
        integral += 0.5 * (prev_p + row[col_p]) * dt;
        prev_p = row[col_p];
    }
    let work = tool.last().unwrap()[col_w];
    assert!(work > 0.0, "the tamper pushes the bed: {work}");
    eprintln!("tamper: work {work:.6e} J, integral of its power {integral:.6e} J");
    assert!(
        (integral / work - 1.0).abs() < 1e-6,
        "work {work} vs integral of power {integral}"
    );
    // its reference point moves down at its speed from where it was added
    for row in &tool {
        let t_since = (row[1] - added_at as f64) * dt;
        assert!((row[col_y] - (y0 - speed * t_since)).abs() < 1e-12);
        assert!((row[col_vy] + speed).abs() < 1e-6);
    }
    // the last rows are the walls' current state
    for (rows, wall) in [(&floor, 0), (&tool, tamper)] {
        let s = &w.walls()[wall];
        assert_eq!(
            bits(&rows.last().unwrap()[3..8]),
            bits(&[s.force[0], s.force[1], s.moment, s.power, s.work])
        );
    }
    // the record_walls_every recorder shows the same rows every 25 steps
    let legacy = w.recorder(w.wall_history_recorder().unwrap()).unwrap();
    let sampled: Vec<&[f64]> = r
        .data()
        .chunks(nc)
        .filter(|row| row[1] as u64 % 25 == 0)
        .collect();
    assert_eq!(legacy.data(), sampled.concat().as_slice());
}

#[test]
fn snapshot_round_trip_keeps_recorders_bitwise() {
    let mut a = pour(48, true);
    let ids = add_all(&mut a, 40);
    a.run(1500).unwrap();
    let snap = a.snapshot();
    a.run(1500).unwrap();
    add_tamper(&mut a, 0.045, 0.3);
    a.run(500).unwrap();
    let mut b = World::from_snapshot(&snap).unwrap();
    b.run(1500).unwrap();
    add_tamper(&mut b, 0.045, 0.3);
    b.run(500).unwrap();
    assert_eq!(state_bits(&a), state_bits(&b));
    for &r in &ids {
        assert_eq!(
            bits(a.recorder(r).unwrap().data()),
            bits(b.recorder(r).unwrap().data()),
            "recorder {r}"
        );
    }
    // removed recorders stay removed, ids are not reused
    a.remove_recorder(ids[0]).unwrap();
    let c = World::from_snapshot(&a.snapshot()).unwrap();
    assert!(c.recorder(ids[0]).is_err());
    assert_eq!(
        c.recorders().iter().map(|(i, _)| i).collect::<Vec<_>>(),
        ids[1..].to_vec()
    );
}

#[test]
fn energy_series_balance_closes() {
    let mut w = pour(48, true);
    w.set_local_damping(3, 0.2).unwrap();
    let rid = w.add_recorder(RecorderKind::Energy, 500, None).unwrap();
    w.prepare().unwrap();
    let (kt, kr) = w.kinetic_energy();
    let e0 = kt + kr + w.potential_energy() + w.elastic_energy();
    w.run(20_000).unwrap();
    add_tamper(&mut w, 0.04, 0.1);
    w.run(40_000).unwrap();
    let r = w.recorder(rid).unwrap();
    let mut worst: f64 = 0.0;
    let mut last = (0.0, 0.0);
    for row in r.data().chunks(11) {
        let mech = row[2] + row[3] + row[4] + row[5];
        let dissipated = row[6] + row[7] + row[8] + row[9];
        let wall_work = row[10];
        worst = worst.max((wall_work - (mech - e0) - dissipated).abs());
        last = (dissipated, wall_work);
    }
    let (dissipated, wall_work) = last;
    eprintln!("energy series: dissipated {dissipated:.4e} J, wall work {wall_work:.4e} J, worst imbalance {worst:.3e} J");
    assert!(wall_work > 0.0 && dissipated > 0.0);
    assert!(
        worst < 0.01 * dissipated,
        "imbalance {worst} vs dissipated {dissipated}"
    );
    // without track_energy the dissipated terms are unknown, not zero
    let mut q = pour(16, false);
    let rid = q.add_recorder(RecorderKind::Energy, 10, None).unwrap();
    q.run(10).unwrap();
    assert!(q.recorder(rid).unwrap().data()[6..10]
        .iter()
        .all(|v| v.is_nan()));
}

/// A version-2 snapshot written by the engine before recorders (tests/dem/data, made with record_walls_every
/// = 50 after 1200 steps) loads, continues, and its wall history becomes the record_walls_every recorder.
#[test]
fn version_2_snapshot_still_loads_and_continues() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/dem/data");
    let snap = std::fs::read(dir.join("snapshot_v2.snap")).unwrap();
    assert_eq!(u32::from_le_bytes(snap[8..12].try_into().unwrap()), 2);
    let mut w = World::from_snapshot(&snap).unwrap();
    assert_eq!(w.step, 1200);
    let rid = w.wall_history_recorder().expect("the old wall history");
    assert_eq!(w.recorder(rid).unwrap().rows(), 24);
    w.run(800).unwrap();
    // the old engine's state after the same 800 steps: poses and velocities in id order, from the .npy
    let npy = std::fs::read(dir.join("snapshot_v2_after800.npy")).unwrap();
    let header = u16::from_le_bytes([npy[8], npy[9]]) as usize;
    let expected: Vec<f64> = npy[10 + header..]
        .chunks(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let got: Vec<f64> = (0..w.n_bodies())
        .flat_map(|id| {
            let s = w.body(id);
            [s.x, s.y, s.theta, s.vx, s.vy, s.w]
        })
        .collect();
    assert_eq!(bits(&got), bits(&expected));
    let r = w.recorder(rid).unwrap();
    assert_eq!(r.rows(), 40);
    let steps: Vec<f64> = r.data().chunks(16).map(|row| row[1]).collect();
    assert_eq!(steps, (1..=40).map(|k| (50 * k) as f64).collect::<Vec<_>>());
    // the converted rows have the old columns and unknown velocities; the new ones have them all
    assert!(r.data()[13].is_nan() && r.data()[16 * 39 + 13].is_finite());
}
