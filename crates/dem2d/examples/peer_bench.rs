//! Run the peer benchmark scenarios from a LAMMPS data file: cargo run --release --example peer_bench -- FILE STEPS [threads] [dense]
use dem2d::*;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&a[1]).unwrap();
    let steps: u64 = a[2].parse().unwrap();
    let threads: usize = a.get(3).map(|s| s.parse().unwrap()).unwrap_or(1);
    let dense = a.get(4).map(|s| s == "dense").unwrap_or(false);
    let d = lammps::read_data(&text).unwrap();
    let mut w = World::new(Settings { dt: 1.5e-5, threads, skin: Some(std::env::var("SKIN").map(|s| s.parse().unwrap()).unwrap_or(5e-4)), ..Default::default() }).unwrap();
    let mat = w.material("disc");
    w.set_contact("disc", "disc", ContactModel {
        stiffness: Stiffness::Direct { kn: 1e6, ks: 5e5 },
        damping: Damping::MassProportional { gamma_n: 4450.0, gamma_t: 0.0 },
        friction: 0.7, rolling_friction: 0.0, no_tension: false, slip_cut: false }).unwrap();
    for i in 0..d.id.len() { w.add_disc(d.x[i], d.y[i], d.r[i], 2650.0, mat).unwrap(); }
    let wd = d.bbox[1];
    w.add_wall(vec![[0.0, 10.0], [0.0, -10.0]], false, None, mat, Motion::fixed()).unwrap();
    w.add_wall(vec![[wd, -10.0], [wd, 10.0]], false, None, mat, Motion::fixed()).unwrap();
    w.add_wall(vec![[-10.0, 0.0], [wd + 10.0, 0.0]], false, None, mat, Motion::fixed()).unwrap();
    if dense {
        let y0 = (0..d.id.len()).map(|i| d.y[i] + d.r[i]).fold(f64::MIN, f64::max);
        w.add_wall(vec![[wd + 10.0, y0], [-10.0, y0]], false, None, mat,
            Motion::Velocity { vx: TimeFn::zero(), vy: TimeFn::constant(-0.005), omega: TimeFn::zero() }).unwrap();
    }
    w.prepare().unwrap();
    let t = std::time::Instant::now();
    w.run(steps).unwrap();
    let s = t.elapsed().as_secs_f64();
    let (ke, kr) = w.kinetic_energy();
    println!("N={} steps={} threads={} particle_steps_per_s={:.3e} Z={:.4} ke={:.4e} kr={:.4e} builds={} timers={:?}",
        d.id.len(), steps, threads, d.id.len() as f64 * steps as f64 / s, w.coordination_number(), ke, kr, w.lists.builds, w.timers);
}
