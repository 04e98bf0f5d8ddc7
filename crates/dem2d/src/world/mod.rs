//! The world: bodies, walls, materials, lists and the time step
//! (first half kick + drift -> walls -> broad phase -> contacts -> reduction + gravity + second half kick).
//!
//! Velocity Verlet as LAMMPS `fix nve/sphere` (equivalent to PFC's leapfrog): velocities are full-step between
//! calls. All parallel work is split in chunks of fixed size and every sum runs in a fixed order, so results are
//! bitwise identical for any thread count.
//!
//! The code follows the seams of the step: `build` (materials, bodies, walls), `pipeline` (preparation and
//! `step()` as the list of its stages), `integrate` (the body sweep), `particle_pass` and `wall_pass` (the
//! contact passes), `observe` (observers and recorders). Storage is private; bodies are read by user id.

use std::sync::Arc;

use crate::bodies::{BodySet, BodyState};
use crate::broadphase::NeighborLists;
use crate::contact::Dissipation;
use crate::error::{invalid, DemError, Result};
use crate::material::MaterialTable;
use crate::recorders::{Recorder, RecorderKind, Recorders};
use crate::team::Team;
use crate::walls::{Segment, Wall};

mod build;
mod integrate;
mod observe;
mod particle_pass;
mod pipeline;
mod wall_pass;

use particle_pass::CrossLists;

/// Elements per integration chunk (bodies are chunked whole, so a chunk of clumps holds fewer bodies): a fixed
/// size, so results do not depend on the thread count, and small enough that a layer of a thousand clumps
/// (11 000 elements) is split among the threads.
const BODY_CHUNK_ELEMS: usize = 1024;
/// Particle-wall list entries per parallel chunk (at least; a chunk never splits one element's entries).
const WALL_CHUNK: usize = 512;
/// Elements per contact block (fixed, so results do not depend on the thread count). Small enough that the
/// last block of a step leaves the other threads idle only briefly: 1024 ran 2-3 % faster than 2048 on 2 threads
/// at N = 40 000 and the same on one.
const BLOCK: usize = 1024;
/// Largest step count of a world (and recorder period): step numbers and times stay exact in an f64.
pub const MAX_STEPS: u64 = 1 << 53;
const MAX_EVERY: u64 = MAX_STEPS;
/// More worker threads than this many per core (and at least `MIN_THREAD_LIMIT`) are refused: they only slow
/// the run, and a mistyped huge count would try to start that many threads.
const MAX_THREADS_PER_CORE: usize = 8;
const MIN_THREAD_LIMIT: usize = 64;

/// Accumulated energy bookkeeping (only while `track_energy` is on) [J].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyAccount {
    pub dashpot: f64,
    pub friction: f64,
    pub rolling: f64,
    pub local_damping: f64,
}

/// Wall-clock seconds spent per stage of the step.
#[derive(Clone, Copy, Debug, Default)]
pub struct StageTimers {
    pub integrate: f64,
    pub walls: f64,
    pub neighbor: f64,
    pub contacts: f64,
    pub reduce: f64,
}

/// Settings of a world.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Time step [s].
    pub dt: f64,
    /// Gravity [m/s^2].
    pub gravity: [f64; 2],
    /// Out-of-plane thickness of every body [m] (PFC2D: 1 m).
    pub thickness: f64,
    /// Verlet skin [m]; None = 0.25 x the largest element radius.
    pub skin: Option<f64>,
    /// Bodies leaving [xmin, xmax] x [ymin, ymax] stop the run.
    pub domain: Option<[f64; 4]>,
    /// Largest overlap allowed before the run stops: between particles, a fraction of the smaller body's largest
    /// element radius (a disc's radius, a clump's largest pebble); against a wall, of the element's radius (past
    /// it the element's centre would cross the wall).
    pub max_overlap: f64,
    /// Accumulate dissipated energies (costs a little per contact).
    pub track_energy: bool,
    /// Record the wall time series every this many steps (0 = off).
    pub record_walls_every: u64,
    /// Worker threads (0 = all cores).
    pub threads: usize,
    /// Store the bodies in spatial order every this many steps (0 = never); see `World::sort_bodies`.
    pub sort_every: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            dt: 1e-6,
            gravity: [0.0, -9.81],
            thickness: 1.0,
            skin: None,
            domain: None,
            max_overlap: 0.5,
            track_energy: false,
            record_walls_every: 0,
            threads: 0,
            sort_every: 1000,
        }
    }
}

/// Per-chunk result of a parallel stage: first error (lowest index wins), largest displacement, energies.
#[derive(Default)]
struct ChunkOut {
    error: Option<DemError>,
    max_disp_sq: f64,
    /// Largest element displacement since the last near-list build (squared).
    max_near_sq: f64,
    diss: Dissipation,
    local: f64,
}

fn merge(outs: Vec<ChunkOut>) -> ChunkOut {
    let mut acc = ChunkOut::default();
    for o in outs {
        if acc.error.is_none() {
            acc.error = o.error;
        }
        acc.max_disp_sq = acc.max_disp_sq.max(o.max_disp_sq);
        acc.max_near_sq = acc.max_near_sq.max(o.max_near_sq);
        acc.diss.add(&o.diss);
        acc.local += o.local;
    }
    acc
}

/// A 2D DEM world.
///
/// Storage is private: bodies live in a spatial order of their own (see `pipeline::sort_bodies`), so they are
/// read through accessors that take the ids users know ([`World::body`], [`World::mass`], ...). Walls keep
/// their ids as storage indices. The counters (step, time, energy, timers) are plain values.
pub struct World {
    pub(crate) settings: Settings,
    pub(crate) bodies: BodySet,
    pub(crate) walls: Vec<Wall>,
    pub(crate) segments: Vec<Segment>,
    pub(crate) materials: MaterialTable,
    pub(crate) lists: NeighborLists,
    /// Steps done and simulation time [s].
    pub step: u64,
    pub time: f64,
    pub energy: EnergyAccount,
    /// Step-periodic recorders (see `crate::recorders`).
    pub(crate) recorders: Recorders,
    pub timers: StageTimers,
    pub(crate) forces_valid: bool,
    /// Step at (or after) which the bodies are next sorted.
    pub(crate) next_sort_step: u64,
    pub(crate) skin: f64,
    /// Smallest element radius (set by prepare).
    pub(crate) rmin: f64,
    /// Smallest guard radius of any body (its largest element radius; set by prepare): the runaway screen.
    pub(crate) guard_rmin: f64,
    /// The material of every element when they all share one (set by prepare): particle pairs then have one law.
    pub(crate) particle_material: Option<usize>,
    /// Per-element force accumulators of the last evaluation [fx, fy, moment] (derived each step).
    acc: Vec<[f64; 3]>,
    cross: Vec<CrossLists>,
    cross_acc: Vec<[f64; 3]>,
    cross_stamp: Vec<u64>,
    cross_epoch: u64,
    pool: Option<Arc<rayon::ThreadPool>>,
}

impl World {
    pub fn new(settings: Settings) -> Result<Self> {
        let mut w = World {
            settings: Settings::default(),
            bodies: BodySet::default(),
            walls: vec![],
            segments: vec![],
            materials: MaterialTable::default(),
            lists: NeighborLists::default(),
            step: 0,
            time: 0.0,
            energy: EnergyAccount::default(),
            recorders: Recorders::new(),
            timers: StageTimers::default(),
            forces_valid: false,
            next_sort_step: 0,
            skin: 0.0,
            rmin: 0.0,
            guard_rmin: 0.0,
            particle_material: None,
            acc: vec![],
            cross: vec![],
            cross_acc: vec![],
            cross_stamp: vec![],
            cross_epoch: 0,
            pool: None,
        };
        w.set_settings(settings)?;
        Ok(w)
    }

    pub fn set_settings(&mut self, s: Settings) -> Result<()> {
        if !(s.dt.is_finite() && s.dt > 0.0) {
            return Err(invalid("dt", s.dt, "a finite time step > 0 s"));
        }
        if !s.gravity.iter().all(|g| g.is_finite()) {
            return Err(invalid(
                "gravity",
                format!("{:?}", s.gravity),
                "finite components [m/s^2]",
            ));
        }
        if !(s.thickness.is_finite() && s.thickness > 0.0) {
            return Err(invalid(
                "thickness",
                s.thickness,
                "a finite thickness > 0 m",
            ));
        }
        if let Some(skin) = s.skin {
            if !(skin.is_finite() && skin > 0.0) {
                return Err(invalid("skin", skin, "a finite Verlet skin > 0 m"));
            }
        }
        if let Some(d) = s.domain {
            if !(d.iter().all(|v| v.is_finite()) && d[0] < d[1] && d[2] < d[3]) {
                return Err(invalid(
                    "domain",
                    format!("{d:?}"),
                    "[xmin, xmax, ymin, ymax] with xmin < xmax, ymin < ymax",
                ));
            }
        }
        if !(s.max_overlap.is_finite() && s.max_overlap > 0.0) {
            return Err(invalid(
                "max_overlap",
                s.max_overlap,
                "a fraction > 0 of the guard radius",
            ));
        }
        if s.record_walls_every > MAX_EVERY {
            return Err(invalid(
                "record_walls_every",
                s.record_walls_every,
                &format!("0 (off) or a period of 1..={MAX_EVERY} steps"),
            ));
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let max_threads = MAX_THREADS_PER_CORE * cores;
        if s.threads > max_threads.max(MIN_THREAD_LIMIT) {
            return Err(invalid(
                "threads",
                s.threads,
                &format!(
                    "0 (all cores) or 1..={} threads (this machine has {cores} cores)",
                    max_threads.max(MIN_THREAD_LIMIT)
                ),
            ));
        }
        let rebuild_pool = self.pool.is_none() || self.settings.threads != s.threads;
        let thickness_changed = self.settings.thickness != s.thickness;
        let every = s.record_walls_every;
        self.settings = s;
        match self.recorders.legacy_walls {
            Some(id) => {
                self.recorders.get_mut(id)?.every = every;
                self.recorders.refresh_due(self.step);
            }
            None if every > 0 => {
                let rec = Recorder {
                    kind: RecorderKind::Walls,
                    every,
                    ids: None,
                    data: vec![],
                };
                self.recorders.legacy_walls = Some(self.recorders.push(rec, self.step));
            }
            None => {}
        }
        if rebuild_pool {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(self.settings.threads)
                .build()
                .map_err(|e| {
                    invalid(
                        "threads",
                        self.settings.threads,
                        &format!("a usable thread count ({e})"),
                    )
                })?;
            self.pool = Some(Arc::new(pool));
        }
        if thickness_changed {
            self.forces_valid = false;
        }
        Ok(())
    }

    pub fn threads(&self) -> usize {
        self.pool
            .as_ref()
            .map(|p| p.current_num_threads())
            .unwrap_or(1)
    }

    /// Run `f`, naming bodies by their ids in its error, and turning a panic (a bug) into `DemError::Internal`
    /// so that none crosses the engine's API.
    pub(super) fn guarded(&mut self, f: impl FnOnce(&mut Self) -> Result<()>) -> Result<()> {
        let step = self.step;
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(self))) {
            Ok(r) => r.map_err(|e| self.to_user(e)),
            Err(p) => {
                self.forces_valid = false;
                let cause = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a panic".to_string());
                Err(DemError::Internal {
                    step: step.max(self.step),
                    cause,
                })
            }
        }
    }

    /// Run `f` on this world's thread pool with its threads as one team (see `crate::team`).
    pub(super) fn in_team<R: Send>(&mut self, f: impl FnOnce(&mut Self, &Team) -> R + Send) -> R {
        let pool = self.pool.clone().expect("thread pool");
        pool.install(|| Team::run(|team| f(self, team)))
    }

    /// An error raised inside the step names stored bodies: name them by their ids.
    pub(super) fn to_user(&self, e: DemError) -> DemError {
        let id = |b: usize| self.bodies.user_id.get(b).map_or(b, |&u| u as usize);
        match e {
            DemError::NonFinite { step, body, what } => DemError::NonFinite {
                step,
                body: id(body),
                what,
            },
            DemError::RunawayOverlap {
                step,
                body_a,
                body_b,
                wall,
                overlap_ratio,
            } => DemError::RunawayOverlap {
                step,
                body_a: id(body_a),
                body_b: body_b.map(id),
                wall,
                overlap_ratio,
            },
            DemError::EscapedDomain { step, body, x, y } => DemError::EscapedDomain {
                step,
                body: id(body),
                x,
                y,
            },
            DemError::Tunnelling {
                step,
                body,
                wall,
                displacement,
                radius,
            } => DemError::Tunnelling {
                step,
                body: body.map(id),
                wall,
                displacement,
                radius,
            },
            other => other,
        }
    }

    /// Smallest element radius, smallest guard radius and the shared element material, if any.
    pub(crate) fn derive_element_facts(&mut self) {
        let elems = &self.bodies.elems;
        self.rmin = elems.iter().map(|e| e.r).fold(f64::INFINITY, f64::min);
        let starts = &self.bodies.elem_start;
        self.guard_rmin = (0..self.bodies.n_bodies())
            .map(|b| particle_pass::guard_radius(elems, starts, b))
            .fold(f64::INFINITY, f64::min);
        let first = elems.first().map(|e| e.material);
        self.particle_material = first
            .filter(|&m| elems.iter().all(|e| e.material == m))
            .map(|m| m as usize);
    }

    // ----------------------------------------------------------------------------------------- accessors

    /// State of the body with id `id` (ids are given in the order bodies were added).
    pub fn body(&self, id: usize) -> &BodyState {
        &self.bodies.state[self.bodies.stored_index(id)]
    }

    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    pub fn n_bodies(&self) -> usize {
        self.bodies.n_bodies()
    }

    pub fn n_elements(&self) -> usize {
        self.bodies.n_elems()
    }

    /// Mass [kg] of body `id`.
    pub fn mass(&self, id: usize) -> f64 {
        self.bodies.mass[self.bodies.stored_index(id)]
    }

    /// Polar inertia about the centre of mass [kg m^2] of body `id`.
    pub fn inertia(&self, id: usize) -> f64 {
        self.bodies.inertia[self.bodies.stored_index(id)]
    }

    /// Material index of body `id`.
    pub fn body_material(&self, id: usize) -> usize {
        self.bodies.material[self.bodies.stored_index(id)] as usize
    }

    /// Contact elements (x, y, r) [m] of body `id` (one for a disc, its pebbles for a clump), in world frame.
    pub fn elements(&self, id: usize) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        self.bodies.elems_of(self.bodies.stored_index(id)).map(|e| {
            let el = &self.bodies.elems[e];
            (el.x, el.y, el.r)
        })
    }

    /// Where body `id` sits in storage (diagnostics: the order changes at every spatial sort).
    pub fn stored_index(&self, id: usize) -> usize {
        self.bodies.stored_index(id)
    }

    pub fn n_walls(&self) -> usize {
        self.walls.len()
    }

    /// The walls, by id.
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    pub fn material_names(&self) -> &[String] {
        &self.materials.names
    }

    /// Neighbour-list builds so far.
    pub fn neighbor_builds(&self) -> u64 {
        self.lists.builds
    }

    /// Entries of the particle-particle neighbour list.
    pub fn particle_list_len(&self) -> usize {
        self.lists.contacts.len()
    }

    /// Entries of the particle-wall neighbour list.
    pub fn wall_list_len(&self) -> usize {
        self.lists.wall_contacts.len()
    }

    pub fn recorders(&self) -> &Recorders {
        &self.recorders
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bodies::{FIX_ROT, FIX_X, FIX_Y};
    use crate::material::{ContactModel, Damping, Stiffness};
    use crate::walls::Motion;

    /// A one-thread world at dt = 1e-5 s with material "a" (a damped linear contact with itself) and a fixed
    /// floor along y = 0; returns it and the material.
    fn world_with_floor() -> (World, usize) {
        let mut w = World::new(Settings {
            dt: 1e-5,
            threads: 1,
            ..Default::default()
        })
        .unwrap();
        let m = w.material("a");
        let model = ContactModel {
            stiffness: Stiffness::Direct { kn: 1e6, ks: 5e5 },
            damping: Damping::Critical {
                beta_n: 0.2,
                beta_s: 0.1,
            },
            friction: 0.5,
            rolling_friction: 0.0,
            no_tension: false,
            slip_cut: true,
        };
        w.set_contact("a", "a", model).unwrap();
        w.add_wall(
            vec![[-1.0, 0.0], [1.0, 0.0]],
            false,
            None,
            m,
            Motion::fixed(),
        )
        .unwrap();
        (w, m)
    }

    /// The contact loop walks the near list; a world that walks the whole list instead (its near list rebuilt
    /// with an infinite skin before every step) ends bitwise the same: positions, velocities and dissipation.
    /// Clumps of 0.3-3 mm pebbles and discs rain onto the floor, one law, rolling resistance, energy tracked.
    #[test]
    fn the_near_list_changes_nothing() {
        let make = || {
            let (mut w, m) = world_with_floor();
            let mut s = w.settings().clone();
            s.dt = 2e-6;
            s.track_energy = true;
            w.set_settings(s).unwrap();
            let model = ContactModel {
                stiffness: Stiffness::Direct { kn: 1e7, ks: 5e6 },
                damping: Damping::Critical {
                    beta_n: 0.2,
                    beta_s: 0.1,
                },
                friction: 0.5,
                rolling_friction: 0.1,
                no_tension: false,
                slip_cut: false,
            };
            w.set_contact("a", "a", model).unwrap();
            let mut rng = crate::generate::Rng::new(3);
            let pebbles = [
                (0.0, 0.0, 0.003),
                (0.0035, 0.0, 0.001),
                (-0.003, 0.001, 0.0005),
                (0.0, 0.0032, 0.0003),
            ];
            for k in 0..60 {
                let (col, row) = ((k % 5) as f64, (k / 5) as f64);
                let (x, y) = (
                    -0.02 + 0.01 * col + 5e-4 * rng.uniform(),
                    0.005 + 0.0095 * row,
                );
                if k % 2 == 0 {
                    let b = w
                        .add_clump(x, y, 6.3 * rng.uniform(), &pebbles, 0.08, 4e-7, m)
                        .unwrap();
                    w.set_velocity(b, 0.0, -0.5, 0.0).unwrap();
                } else {
                    w.add_disc(x, y, 0.0005 + 0.002 * rng.uniform(), 2650.0, m)
                        .unwrap();
                }
            }
            w.add_wall(
                vec![[-0.028, 0.3], [-0.028, 0.0]],
                false,
                None,
                m,
                Motion::fixed(),
            )
            .unwrap();
            w.add_wall(
                vec![[0.028, 0.0], [0.028, 0.3]],
                false,
                None,
                m,
                Motion::fixed(),
            )
            .unwrap();
            w
        };
        let (mut a, mut b) = (make(), make());
        let mut shorter = false;
        for _ in 0..600 {
            a.run(100).unwrap();
            for _ in 0..100 {
                b.run(1).unwrap();
                b.lists.rebuild_near(&b.bodies.elems, f64::INFINITY);
            }
            shorter |= a.lists.near.len() < a.lists.contacts.len() / 2;
        }
        assert!(shorter, "the near list never left out half the list");
        assert!(
            a.contact_counts().0 > 30,
            "too few contacts to test: {:?}",
            a.contact_counts()
        );
        let state = |w: &World| {
            let mut v: Vec<u64> = (0..w.n_bodies())
                .flat_map(|i| {
                    let s = w.body(i);
                    [s.x, s.y, s.theta, s.vx, s.vy, s.w]
                })
                .map(f64::to_bits)
                .collect();
            v.extend([w.energy.dashpot, w.energy.friction, w.energy.rolling].map(f64::to_bits));
            v
        };
        assert!(state(&a) == state(&b), "the near list changed the run");
    }

    /// A panic inside the step (here provoked by breaking the storage behind the engine's back) comes out as
    /// `DemError::Internal` naming the step, not as a panic.
    #[test]
    fn a_panic_inside_the_engine_becomes_an_internal_error() {
        let (mut w, m) = world_with_floor();
        w.add_disc(0.0, 0.0021, 0.002, 2650.0, m).unwrap();
        w.run(5).unwrap();
        w.bodies.elem_start.truncate(1);
        let e = w.run(5).unwrap_err();
        assert!(matches!(&e, DemError::Internal { step: 5, .. }), "{e}");
        assert!(e.to_string().contains("internal engine error"), "{e}");
    }

    /// A non-finite contact force stops the run naming the body, the step that evaluated it and "force", also
    /// on a body fixed in every degree of freedom (whose state ignores its force, so the state check cannot see
    /// it) and on the sweep that the disc-only fast path does not take (local damping).
    #[test]
    fn a_non_finite_force_is_named_even_on_a_fixed_body() {
        for (flags, damped) in [
            (FIX_X | FIX_Y | FIX_ROT, false),
            (FIX_X | FIX_Y | FIX_ROT, true),
            (0, false),
            (0, true),
        ] {
            let (mut w, m) = world_with_floor();
            w.add_disc(0.5, 0.5, 0.002, 2650.0, m).unwrap();
            let b = w.add_disc(0.0, 0.0019, 0.002, 2650.0, m).unwrap();
            w.set_fixity(b, flags, 0.0, 0.0, 0.0).unwrap();
            if damped {
                w.set_local_damping(b, 0.1).unwrap();
            }
            w.run(5).unwrap();
            // a broken history: the shear spring of the disc's wall contact
            let k = w
                .lists
                .wall_contacts
                .iter()
                .position(|c| c.touching)
                .unwrap();
            w.lists.wall_contacts[k].sx = f64::NAN;
            let e = w.run(5).unwrap_err();
            assert_eq!(
                e,
                DemError::NonFinite {
                    step: 6,
                    body: b,
                    what: "force or moment"
                },
                "flags {flags} damped {damped}"
            );
        }
    }
}
