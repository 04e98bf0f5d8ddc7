//! Criterion benchmark of the step loop on a "settle"-like bed (the peer benchmark's physics, a generated
//! lattice so no data file is needed). `bench/settle.py` reproduces the peer scenarios exactly from their files.
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use dem2d::generate::Rng;
use dem2d::*;

fn bed(n: usize, threads: usize) -> World {
    let mut w = World::new(Settings {
        dt: 1.5e-5,
        threads,
        skin: Some(5e-4),
        ..Default::default()
    })
    .unwrap();
    let m = w.material("disc");
    w.set_contact(
        "disc",
        "disc",
        ContactModel {
            stiffness: Stiffness::Direct { kn: 1e6, ks: 5e5 },
            damping: Damping::MassProportional {
                gamma_n: 4450.0,
                gamma_t: 0.0,
            },
            friction: 0.7,
            rolling_friction: 0.0,
            no_tension: false,
            slip_cut: false,
        },
    )
    .unwrap();
    let cols = n.div_ceil(40);
    let s = 0.0044;
    let mut rng = Rng::new(20240601);
    for k in 0..n {
        let r = 0.001 + 0.001 * rng.uniform();
        let x = ((k % cols) as f64 + 0.5) * s + 2e-4 * (rng.uniform() - 0.5);
        let y = ((k / cols) as f64 + 0.5) * s;
        w.add_disc(x, y, r, 2650.0, m).unwrap();
    }
    let width = cols as f64 * s;
    w.add_wall(
        vec![[0.0, 10.0], [0.0, -10.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    w.add_wall(
        vec![[width, -10.0], [width, 10.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    w.add_wall(
        vec![[-10.0, 0.0], [width + 10.0, 0.0]],
        false,
        None,
        m,
        Motion::fixed(),
    )
    .unwrap();
    // settle into a dense bed first, then time the steps of the dense state
    w.run(8000).unwrap();
    w
}

fn steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("settled_bed_100_steps");
    g.sample_size(10);
    for &n in &[1000usize, 10_000] {
        for &threads in &[1usize, 2] {
            let mut w = bed(n, threads);
            g.throughput(Throughput::Elements((n * 100) as u64));
            g.bench_with_input(
                BenchmarkId::new(format!("threads{threads}"), n),
                &n,
                |b, _| b.iter(|| w.run(100).unwrap()),
            );
        }
    }
    g.finish();
}

criterion_group!(benches, steps);
criterion_main!(benches);
