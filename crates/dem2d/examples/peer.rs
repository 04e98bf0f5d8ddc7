//! The peer scenarios of `bench/` (data files made by `bench/peer_data.py`) straight from their LAMMPS data files, without Python: prints
//! throughput and the stage timers (a profiling aid; `bench/settle.py` is the benchmark of record).
//!
//!     cargo run --release -p dem2d --example peer -- DATA_DIR settle|dense N THREADS [STEPS]
use std::time::Instant;

use dem2d::*;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 5 {
        eprintln!("usage: peer DATA_DIR settle|dense N THREADS [STEPS]");
        std::process::exit(2);
    }
    let (dir, scenario, n, threads) = (
        &a[1],
        a[2].as_str(),
        a[3].parse::<usize>().unwrap(),
        a[4].parse::<usize>().unwrap(),
    );
    let steps: u64 = a
        .get(5)
        .map(|s| s.parse().unwrap())
        .unwrap_or(if scenario == "settle" { 20_000 } else { 10_000 });
    let file = format!(
        "{dir}/{}_{n}.data",
        if scenario == "settle" {
            "settle"
        } else {
            "bed"
        }
    );
    let text = std::fs::read_to_string(&file).expect("data file");
    let mut width = 0.0;
    let mut atoms: Vec<(u64, f64, f64, f64)> = vec![];
    let mut in_atoms = false;
    for line in text.lines() {
        let line = line.split('#').next().unwrap().trim();
        if line.is_empty() {
            continue;
        }
        let p: Vec<&str> = line.split_whitespace().collect();
        if line.ends_with("xlo xhi") {
            width = p[1].parse().unwrap();
        } else if p[0].chars().next().unwrap().is_alphabetic() {
            in_atoms = p[0] == "Atoms";
        } else if in_atoms {
            atoms.push((
                p[0].parse().unwrap(),
                p[2].parse::<f64>().unwrap() / 2.0,
                p[4].parse().unwrap(),
                p[5].parse().unwrap(),
            ));
        }
    }
    atoms.sort_by_key(|t| t.0);
    let mut w = World::new(Settings {
        dt: 1.5e-5,
        threads,
        skin: Some(5e-4),
        ..Default::default()
    })
    .unwrap();
    let m = w.material("disc");
    let law = ContactModel {
        stiffness: Stiffness::Direct { kn: 1e6, ks: 5e5 },
        damping: Damping::MassProportional {
            gamma_n: 4450.0,
            gamma_t: 0.0,
        },
        friction: 0.7,
        rolling_friction: 0.0,
        no_tension: false,
        slip_cut: false,
    };
    w.set_contact("disc", "disc", law).unwrap();
    let discs: Vec<(f64, f64, f64)> = atoms.iter().map(|&(_, r, x, y)| (x, y, r)).collect();
    w.add_discs(&discs, 2650.0, m).unwrap();
    let far = 100.0;
    w.add_wall(
        vec![[0.0, far], [0.0, -far]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    w.add_wall(
        vec![[width, -far], [width, far]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    w.add_wall(
        vec![[-far, 0.0], [width + far, 0.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    if scenario == "dense" {
        let y0 = atoms
            .iter()
            .map(|a| a.3 + a.1)
            .fold(f64::NEG_INFINITY, f64::max);
        w.add_wall(
            vec![[width + far, y0], [-far, y0]],
            false,
            None,
            m,
            Motion::Velocity {
                vx: TimeFn::zero(),
                vy: TimeFn::constant(-0.005),
                omega: TimeFn::zero(),
            },
        )
        .unwrap();
    }
    w.prepare().unwrap();
    let t0 = Instant::now();
    w.run(steps).unwrap();
    let dt = t0.elapsed().as_secs_f64();
    let t = w.timers;
    // FNV-1a of every body's state bits in id order: equal hashes = bitwise-equal end states
    let mut hash: u64 = 0xcbf29ce484222325;
    for e in (0..w.n_bodies()).map(|id| w.body(id)) {
        for v in [e.x, e.y, e.vx, e.vy, e.w] {
            hash = (hash ^ v.to_bits()).wrapping_mul(0x100000001b3);
        }
    }
    println!(
        "scenario={scenario} N={n} threads={threads} steps={steps} particle_steps_per_s={:.4e} Z={:.4} builds={} \
         integrate={:.3} walls={:.3} neighbor={:.3} contacts={:.3} reduce={:.3} entries={} hash={hash:016x}",
        (n as f64) * steps as f64 / dt,
        w.coordination_number(),
        w.neighbor_builds(),
        t.integrate,
        t.walls,
        t.neighbor,
        t.contacts,
        t.reduce,
        w.particle_list_len()
    );
}
