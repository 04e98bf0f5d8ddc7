//! The world: bodies, walls, materials, lists and the time step
//! (first half kick + drift -> walls -> broad phase -> contacts -> reduction + gravity + second half kick).
//!
//! Velocity Verlet as LAMMPS `fix nve/sphere` (equivalent to PFC's leapfrog): velocities are full-step between
//! calls. All parallel work is split in chunks of fixed size and every sum runs in a fixed order, so results are
//! bitwise identical for any thread count.

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use crate::bodies::{BodySet, BodyState, Elem, FIX_ROT, FIX_X, FIX_Y};
use crate::broadphase::{Contact, NeighborLists, WallContact};
use crate::contact::{force_law, ContactForce, Dissipation, Kinematics, LAW_LAMMPS, LAW_MIXED, LAW_PFC};
use crate::error::{invalid, DemError, Result};
use crate::material::{ContactModel, MaterialTable, PairConstants};
use crate::pair_batch::{lammps_lanes, pfc_lanes, Batch, BatchOut, LANES};
use crate::recorders::{Recorder, RecorderKind, Recorders};
use crate::team::{SyncPtr, Team};
use crate::walls::{build_segments, refresh_segments, seg_param, Motion, Segment, Wall, NONE};

const BODY_CHUNK: usize = 1024;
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
    /// Largest overlap allowed, as a fraction of the smaller radius, before the run stops.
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
        acc.diss.add(&o.diss);
        acc.local += o.local;
    }
    acc
}

/// A 2D DEM world.
pub struct World {
    pub settings: Settings,
    pub bodies: BodySet,
    pub walls: Vec<Wall>,
    pub segments: Vec<Segment>,
    pub materials: MaterialTable,
    pub lists: NeighborLists,
    pub step: u64,
    pub time: f64,
    pub energy: EnergyAccount,
    /// Step-periodic recorders (see `crate::recorders`).
    pub recorders: Recorders,
    pub timers: StageTimers,
    pub(crate) forces_valid: bool,
    /// Step at (or after) which the bodies are next sorted.
    pub(crate) next_sort_step: u64,
    pub(crate) skin: f64,
    /// Smallest element radius (set by prepare).
    pub(crate) rmin: f64,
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
            return Err(invalid("gravity", format!("{:?}", s.gravity), "finite components [m/s^2]"));
        }
        if !(s.thickness.is_finite() && s.thickness > 0.0) {
            return Err(invalid("thickness", s.thickness, "a finite thickness > 0 m"));
        }
        if let Some(skin) = s.skin {
            if !(skin.is_finite() && skin > 0.0) {
                return Err(invalid("skin", skin, "a finite Verlet skin > 0 m"));
            }
        }
        if let Some(d) = s.domain {
            if !(d.iter().all(|v| v.is_finite()) && d[0] < d[1] && d[2] < d[3]) {
                return Err(invalid("domain", format!("{d:?}"), "[xmin, xmax, ymin, ymax] with xmin < xmax, ymin < ymax"));
            }
        }
        if !(s.max_overlap.is_finite() && s.max_overlap > 0.0) {
            return Err(invalid("max_overlap", s.max_overlap, "a fraction > 0 of the smaller radius"));
        }
        if s.record_walls_every > MAX_EVERY {
            return Err(invalid("record_walls_every", s.record_walls_every, &format!("0 (off) or a period of 1..={MAX_EVERY} steps")));
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let max_threads = MAX_THREADS_PER_CORE * cores;
        if s.threads > max_threads.max(MIN_THREAD_LIMIT) {
            return Err(invalid(
                "threads",
                s.threads,
                &format!("0 (all cores) or 1..={} threads (this machine has {cores} cores)", max_threads.max(MIN_THREAD_LIMIT)),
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
                let rec = Recorder { kind: RecorderKind::Walls, every, ids: None, data: vec![] };
                self.recorders.legacy_walls = Some(self.recorders.push(rec, self.step));
            }
            None => {}
        }
        if rebuild_pool {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(self.settings.threads)
                .build()
                .map_err(|e| invalid("threads", self.settings.threads, &format!("a usable thread count ({e})")))?;
            self.pool = Some(Arc::new(pool));
        }
        if thickness_changed {
            self.forces_valid = false;
        }
        Ok(())
    }

    pub fn threads(&self) -> usize {
        self.pool.as_ref().map(|p| p.current_num_threads()).unwrap_or(1)
    }

    // ----------------------------------------------------------------------------------------- building

    /// Index of a material, created if new.
    pub fn material(&mut self, name: &str) -> usize {
        self.materials.material(name)
    }

    pub fn set_contact(&mut self, a: &str, b: &str, model: ContactModel) -> Result<()> {
        let ia = self.material(a);
        let ib = self.material(b);
        self.materials.set(ia, ib, model)?;
        self.forces_valid = false;
        Ok(())
    }

    /// Add a disc of radius r and areal density rho_t = rho * thickness ... given as density [kg/m^3].
    pub fn add_disc(&mut self, x: f64, y: f64, r: f64, density: f64, material: usize) -> Result<usize> {
        self.add_discs(&[(x, y, r)], density, material)
    }

    /// Add discs (x, y, r) [m] of one density and material; returns the id of the first. Every disc is checked
    /// before any is added, so a bad one leaves the world unchanged.
    pub fn add_discs(&mut self, discs: &[(f64, f64, f64)], density: f64, material: usize) -> Result<usize> {
        if !(density.is_finite() && density > 0.0) {
            return Err(invalid("density", density, "a finite density > 0 kg/m^3"));
        }
        self.check_material(material)?;
        for (i, &(x, y, r)) in discs.iter().enumerate() {
            if !(x.is_finite() && y.is_finite()) {
                return Err(invalid(&format!("disc {i} position"), format!("({x}, {y})"), "finite coordinates [m]"));
            }
            if !(r.is_finite() && r > 0.0) {
                return Err(invalid(&format!("disc {i} radius"), r, "a finite radius > 0 m"));
            }
        }
        let first = self.bodies.n_bodies();
        for &(x, y, r) in discs {
            let m = std::f64::consts::PI * r * r * density * self.settings.thickness;
            self.bodies.push_body(x, y, 0.0, m, 0.5 * m * r * r, material as u32, &[(0.0, 0.0, r)]);
        }
        self.forces_valid = false;
        Ok(first)
    }

    /// Add a rigid clump: pebbles (x, y, r) in its body frame about its centre of mass, with mass [kg] and polar
    /// inertia about the centre of mass [kg m^2], placed at (x, y) with angle theta.
    #[allow(clippy::too_many_arguments)]
    pub fn add_clump(
        &mut self,
        x: f64,
        y: f64,
        theta: f64,
        pebbles: &[(f64, f64, f64)],
        mass: f64,
        inertia: f64,
        material: usize,
    ) -> Result<usize> {
        if pebbles.is_empty() {
            return Err(invalid("clump pebbles", 0, "at least one pebble"));
        }
        if pebbles.iter().any(|p| !(p.0.is_finite() && p.1.is_finite() && p.2.is_finite() && p.2 > 0.0)) {
            return Err(invalid("clump pebbles", "a pebble", "finite offsets and radii > 0 [m]"));
        }
        if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
            return Err(invalid("clump pose", format!("({x}, {y}, {theta})"), "finite position [m] and angle [rad]"));
        }
        if !(mass.is_finite() && mass > 0.0) {
            return Err(invalid("clump mass", mass, "a finite mass > 0 kg"));
        }
        if !(inertia.is_finite() && inertia > 0.0) {
            return Err(invalid("clump inertia", inertia, "a finite polar inertia > 0 kg m^2"));
        }
        self.check_material(material)?;
        self.bodies.push_body(x, y, theta, mass, inertia, material as u32, pebbles);
        self.forces_valid = false;
        Ok(self.bodies.n_bodies() - 1)
    }

    pub fn add_wall(&mut self, vertices: Vec<[f64; 2]>, closed: bool, pivot: Option<[f64; 2]>, material: usize, motion: Motion) -> Result<usize> {
        self.check_material(material)?;
        self.walls.push(Wall::new(vertices, closed, pivot, material as u32, motion)?);
        self.forces_valid = false;
        Ok(self.walls.len() - 1)
    }

    pub fn set_wall_motion(&mut self, wall: usize, motion: Motion) -> Result<()> {
        motion.validate()?;
        let w = self.walls.get_mut(wall).ok_or_else(|| invalid("wall", wall, "an existing wall id"))?;
        w.motion = motion;
        Ok(())
    }

    fn check_material(&self, m: usize) -> Result<()> {
        if m >= self.materials.n() {
            return Err(invalid("material", m, &format!("an existing material id (0..{})", self.materials.n())));
        }
        Ok(())
    }

    fn check_body(&self, b: usize) -> Result<()> {
        if b >= self.bodies.n_bodies() {
            return Err(invalid("body", b, &format!("an existing body id (0..{})", self.bodies.n_bodies())));
        }
        Ok(())
    }

    /// Fix degrees of freedom (bits FIX_X, FIX_Y, FIX_ROT) at prescribed velocities.
    pub fn set_fixity(&mut self, b: usize, flags: u8, vx: f64, vy: f64, w: f64) -> Result<()> {
        self.check_body(b)?;
        let b = self.bodies.stored_index(b);
        if !(vx.is_finite() && vy.is_finite() && w.is_finite()) {
            return Err(invalid("prescribed velocity", format!("({vx}, {vy}, {w})"), "finite values"));
        }
        self.bodies.state[b].fix = flags & (FIX_X | FIX_Y | FIX_ROT);
        self.bodies.fix_vx[b] = vx;
        self.bodies.fix_vy[b] = vy;
        self.bodies.fix_w[b] = w;
        if flags & FIX_X != 0 {
            self.bodies.state[b].vx = vx;
        }
        if flags & FIX_Y != 0 {
            self.bodies.state[b].vy = vy;
        }
        if flags & FIX_ROT != 0 {
            self.bodies.state[b].w = w;
        }
        self.sync_elems_of(b);
        self.forces_valid = false;
        Ok(())
    }

    pub fn set_velocity(&mut self, b: usize, vx: f64, vy: f64, w: f64) -> Result<()> {
        self.check_body(b)?;
        let b = self.bodies.stored_index(b);
        if !(vx.is_finite() && vy.is_finite() && w.is_finite()) {
            return Err(invalid("velocity", format!("({vx}, {vy}, {w})"), "finite values"));
        }
        self.bodies.state[b].vx = vx;
        self.bodies.state[b].vy = vy;
        self.bodies.state[b].w = w;
        self.sync_elems_of(b);
        Ok(())
    }

    pub fn set_pose(&mut self, b: usize, x: f64, y: f64, theta: f64) -> Result<()> {
        self.check_body(b)?;
        let b = self.bodies.stored_index(b);
        if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
            return Err(invalid("pose", format!("({x}, {y}, {theta})"), "finite values"));
        }
        self.bodies.state[b].x = x;
        self.bodies.state[b].y = y;
        self.bodies.state[b].theta = theta;
        self.sync_elems_of(b);
        self.forces_valid = false;
        Ok(())
    }

    pub fn set_local_damping(&mut self, b: usize, alpha: f64) -> Result<()> {
        self.check_body(b)?;
        let b = self.bodies.stored_index(b);
        if !(alpha.is_finite() && (0.0..1.0).contains(&alpha)) {
            return Err(invalid("local damping", alpha, "a coefficient in [0, 1)"));
        }
        self.bodies.local_damping[b] = alpha;
        self.bodies.damped |= alpha > 0.0;
        Ok(())
    }

    fn sync_elems_of(&mut self, b: usize) {
        let bs = &mut self.bodies;
        let (s, c) = bs.state[b].theta.sin_cos();
        let m = bs.contact_mass(b);
        for e in bs.elems_of(b) {
            let ox = c * bs.local_x[e] - s * bs.local_y[e];
            let oy = s * bs.local_x[e] + c * bs.local_y[e];
            let el = &mut bs.elems[e];
            el.x = bs.state[b].x + ox;
            el.y = bs.state[b].y + oy;
            el.vx = bs.state[b].vx - bs.state[b].w * oy;
            el.vy = bs.state[b].vy + bs.state[b].w * ox;
            el.w = bs.state[b].w;
            el.m = m;
        }
    }

    // ----------------------------------------------------------------------------------------- checks

    /// Critical time-step estimate [s]: min over bodies of sqrt(m / k) and sqrt(I / k_rot), with the stiffest
    /// contact the body can have, corrected for dashpots (k / (sqrt(1 + beta^2) - beta)^2). Returns the bound and
    /// the body that sets it.
    pub fn critical_dt(&mut self) -> Result<(f64, usize)> {
        self.materials.derive(self.settings.thickness);
        self.require_materials()?;
        let nm = self.materials.n();
        let mut used = vec![false; nm];
        for &m in &self.bodies.material {
            used[m as usize] = true;
        }
        for w in &self.walls {
            used[w.material as usize] = true;
        }
        let mut best = (f64::INFINITY, 0usize);
        for b in 0..self.bodies.n_bodies() {
            let mb = self.bodies.material[b] as usize;
            let m = self.bodies.mass[b];
            let mut k = 0.0f64;
            let mut ks = 0.0f64;
            let mut beta = 0.0f64;
            let mut rolling = false;
            for (other, &u) in used.iter().enumerate() {
                if !u || !self.materials.pair(mb, other).defined {
                    continue;
                }
                let p = self.materials.pair(mb, other);
                k = k.max(p.kn_max());
                ks = ks.max(p.kn_max() * p.ks_over_kn);
                beta = beta.max(p.beta_max(m));
                rolling |= p.mu_r > 0.0;
            }
            if k == 0.0 {
                continue;
            }
            let corr = ((1.0 + beta * beta).sqrt() - beta).powi(2);
            let arm = self
                .bodies
                .elems_of(b)
                .map(|e| (self.bodies.local_x[e].hypot(self.bodies.local_y[e])) + self.bodies.elems[e].r)
                .fold(0.0, f64::max);
            let rmax = self.bodies.elems_of(b).map(|e| self.bodies.elems[e].r).fold(0.0, f64::max);
            let k_rot = ks * arm * arm + if rolling { ks * rmax * rmax } else { 0.0 };
            let mut dt_b = (m * corr / k).sqrt();
            if k_rot > 0.0 {
                dt_b = dt_b.min((self.bodies.inertia[b] * corr / k_rot).sqrt());
            }
            if dt_b < best.0 {
                best = (dt_b, self.bodies.user_id[b] as usize);
            }
        }
        Ok(best)
    }

    fn require_materials(&self) -> Result<()> {
        let nm = self.materials.n();
        let mut body_mats = vec![false; nm];
        for &m in &self.bodies.material {
            body_mats[m as usize] = true;
        }
        for a in 0..nm {
            if !body_mats[a] {
                continue;
            }
            for b in 0..nm {
                if body_mats[b] {
                    self.materials.require(a, b)?;
                }
            }
            for w in &self.walls {
                self.materials.require(a, w.material as usize)?;
            }
        }
        Ok(())
    }

    /// Validate, derive constants, build lists and evaluate the forces of the current state (history untouched).
    pub fn prepare(&mut self) -> Result<()> {
        self.guarded(|w| w.in_team(|w, team| w.prepare_stored(team)))
    }

    /// Run `f`, naming bodies by their ids in its error, and turning a panic (a bug) into `DemError::Internal`
    /// so that none crosses the engine's API.
    fn guarded(&mut self, f: impl FnOnce(&mut Self) -> Result<()>) -> Result<()> {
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
                Err(DemError::Internal { step: step.max(self.step), cause })
            }
        }
    }

    /// Run `f` on this world's thread pool with its threads as one team (see `crate::team`).
    fn in_team<R: Send>(&mut self, f: impl FnOnce(&mut Self, &Team) -> R + Send) -> R {
        let pool = self.pool.clone().expect("thread pool");
        pool.install(|| Team::run(|team| f(self, team)))
    }

    fn prepare_stored(&mut self, team: &Team) -> Result<()> {
        if self.bodies.n_bodies() == 0 {
            return Err(invalid("bodies", 0, "at least one body before running"));
        }
        self.require_materials()?;
        let (crit, body) = self.critical_dt()?;
        if self.settings.dt > crit {
            return Err(DemError::UnsafeTimeStep { dt: self.settings.dt, critical: crit, body });
        }
        self.materials.derive(self.settings.thickness);
        for b in 0..self.bodies.n_bodies() {
            self.sync_elems_of(b);
        }
        let rmax = self.bodies.elems.iter().map(|e| e.r).fold(0.0, f64::max);
        self.skin = self.settings.skin.unwrap_or(0.25 * rmax);
        self.derive_element_facts();
        self.segments = build_segments(&mut self.walls);
        let n = self.bodies.n_elems();
        // Elements appended since the last build keep the history of the old ones.
        if self.lists.builds > 0 && self.lists.start.len() < n + 1 {
            let last = *self.lists.start.last().unwrap();
            self.lists.start.resize(n + 1, last);
        }
        self.lists.rebuild(&self.bodies.elems, &self.segments, self.skin);
        for w in self.walls.iter_mut() {
            w.moved_since_build = 0.0;
        }
        self.compute_forces(team, false)?;
        self.bodies.update_kick_factors(self.settings.dt);
        let out = self.finish_sweep(team, false);
        if let Some(e) = out.error {
            return Err(e);
        }
        self.forces_valid = true;
        Ok(())
    }

    // ----------------------------------------------------------------------------------------- stepping

    /// Advance `steps` time steps.
    pub fn run(&mut self, steps: u64) -> Result<()> {
        if steps == 0 {
            return Ok(());
        }
        if steps > MAX_STEPS - self.step.min(MAX_STEPS) {
            return Err(invalid(
                "steps",
                steps,
                &format!("at most {} more steps (a world counts at most 2^53 steps; it is at step {})", MAX_STEPS - self.step.min(MAX_STEPS), self.step),
            ));
        }
        if !self.forces_valid {
            self.prepare()?;
        }
        self.guarded(|w| w.in_team(|w, team| w.run_inner(team, steps)))
    }

    /// An error raised inside the step names stored bodies: name them by their ids.
    fn to_user(&self, e: DemError) -> DemError {
        let id = |b: usize| self.bodies.user_id.get(b).map_or(b, |&u| u as usize);
        match e {
            DemError::NonFinite { step, body, what } => DemError::NonFinite { step, body: id(body), what },
            DemError::RunawayOverlap { step, body_a, body_b, wall, overlap_ratio } => {
                DemError::RunawayOverlap { step, body_a: id(body_a), body_b: body_b.map(id), wall, overlap_ratio }
            }
            DemError::EscapedDomain { step, body, x, y } => DemError::EscapedDomain { step, body: id(body), x, y },
            DemError::Tunnelling { step, body, wall, displacement, radius } => {
                DemError::Tunnelling { step, body: body.map(id), wall, displacement, radius }
            }
            other => other,
        }
    }

    /// Store the bodies in Morton (Z-curve) order of their broad-phase cells, so that neighbours sit close in
    /// memory and in the same contact block (LAMMPS sorts its atoms for the same reason). Changes no physics,
    /// only the order in which forces are summed; the ids users see do not change.
    fn sort_bodies(&mut self) {
        let nb = self.bodies.n_bodies();
        if nb < 2 {
            return;
        }
        let st = &self.bodies.state;
        let rmax = self.bodies.elems.iter().map(|e| e.r).fold(0.0, f64::max);
        let inv = 1.0 / (2.0 * rmax + self.skin).max(1e-300);
        let x0 = st.iter().map(|s| s.x).fold(f64::INFINITY, f64::min);
        let y0 = st.iter().map(|s| s.y).fold(f64::INFINITY, f64::min);
        // float-to-int casts saturate, so far-flung bodies share the last cells
        let keys: Vec<u64> = st.iter().map(|s| morton(((s.x - x0) * inv) as u32, ((s.y - y0) * inv) as u32)).collect();
        let mut order: Vec<usize> = (0..nb).collect();
        order.par_sort_by_key(|&b| keys[b]); // stable: ties keep their order
        if order.iter().enumerate().all(|(k, &b)| k == b) {
            return;
        }
        let map = self.bodies.permute(&order);
        self.lists.renumber(&map);
    }

    /// Smallest element radius and the shared element material, if any.
    pub(crate) fn derive_element_facts(&mut self) {
        let elems = &self.bodies.elems;
        self.rmin = elems.iter().map(|e| e.r).fold(f64::INFINITY, f64::min);
        let first = elems.first().map(|e| e.material);
        self.particle_material = first.filter(|&m| elems.iter().all(|e| e.material == m)).map(|m| m as usize);
    }

    /// State of the body with id `id` (ids are given in the order bodies were added).
    pub fn body(&self, id: usize) -> &BodyState {
        &self.bodies.state[self.bodies.stored_index(id)]
    }

    fn run_inner(&mut self, team: &Team, steps: u64) -> Result<()> {
        self.bodies.update_kick_factors(self.settings.dt);
        let mut pending_finish = false;
        for _ in 0..steps {
            let t0 = Instant::now();
            let out = if !pending_finish {
                self.start_sweep(team)
            } else if self.step >= self.recorders.due {
                // a recording step: finish it on its own (the same operations as the fused sweep), record, start
                let fin = self.finish_sweep(team, true);
                if let Some(e) = fin.error {
                    self.forces_valid = false;
                    return Err(e);
                }
                self.energy.local_damping += fin.local;
                self.record();
                self.start_sweep(team)
            } else {
                self.finish_and_start(team)
            };
            self.timers.integrate += t0.elapsed().as_secs_f64();
            if let Some(e) = out.error {
                self.forces_valid = false;
                return Err(e);
            }
            self.energy.local_damping += out.local;
            let mut max_disp_sq = out.max_disp_sq;

            let t1 = Instant::now();
            let dt = self.settings.dt;
            let t = self.time;
            if !self.walls.is_empty() {
                for (k, w) in self.walls.iter_mut().enumerate() {
                    if !w.is_static() {
                        let before = w.moved_since_build;
                        w.advance(t, dt);
                        let moved = w.moved_since_build - before;
                        if moved > self.rmin {
                            self.forces_valid = false;
                            let step = self.step + 1;
                            return Err(DemError::Tunnelling { step, body: None, wall: Some(k), displacement: moved, radius: self.rmin });
                        }
                    }
                    max_disp_sq = max_disp_sq.max(w.moved_since_build * w.moved_since_build);
                }
                refresh_segments(&self.walls, &mut self.segments);
            }
            self.step += 1;
            self.time = t + dt;
            let t2 = Instant::now();
            self.timers.walls += (t2 - t1).as_secs_f64();

            let mut rebuild = self.lists.needs_rebuild(max_disp_sq, self.skin);
            if self.settings.sort_every > 0 && self.step >= self.next_sort_step {
                self.sort_bodies();
                self.next_sort_step = self.step + self.settings.sort_every;
                rebuild = true;
            }
            if rebuild {
                self.lists.rebuild(&self.bodies.elems, &self.segments, self.skin);
                for w in self.walls.iter_mut() {
                    w.moved_since_build = 0.0;
                }
            }
            let t3 = Instant::now();
            self.timers.neighbor += (t3 - t2).as_secs_f64();

            if let Err(e) = self.compute_forces(team, true) {
                self.forces_valid = false;
                return Err(e);
            }
            self.timers.contacts += t3.elapsed().as_secs_f64();
            pending_finish = true;
        }
        let t4 = Instant::now();
        let out = self.finish_sweep(team, true);
        self.timers.reduce += t4.elapsed().as_secs_f64();
        if let Some(e) = out.error {
            self.forces_valid = false;
            return Err(e);
        }
        self.energy.local_damping += out.local;
        if self.step >= self.recorders.due {
            self.record();
        }
        Ok(())
    }

    /// Evaluate all contact forces at the current positions (half-step velocities).
    fn compute_forces(&mut self, team: &Team, update: bool) -> Result<()> {
        let track = self.settings.track_energy && update;
        let out = if track { self.particle_contacts::<true>(team, update) } else { self.particle_contacts::<false>(team, update) };
        if let Some(e) = out.error {
            return Err(e);
        }
        let wout = if track { self.wall_contacts::<true>(team, update) } else { self.wall_contacts::<false>(team, update) };
        if let Some(e) = wout.error {
            return Err(e);
        }
        if track {
            self.energy.dashpot += out.diss.dashpot + wout.diss.dashpot;
            self.energy.friction += out.diss.friction + wout.diss.friction;
            self.energy.rolling += out.diss.rolling + wout.diss.rolling;
        }
        self.wall_totals(update);
        Ok(())
    }

    /// Particle-particle contacts. Elements are split in blocks of fixed size (independent of the thread count);
    /// each block scatters its forces into the accumulators of its own elements in list order, and forces on
    /// elements of later blocks go to a per-block buffer that is applied afterwards in block order. Every
    /// element therefore sums its forces in the same order whatever the number of threads.
    fn particle_contacts<const ENERGY: bool>(&mut self, team: &Team, update: bool) -> ChunkOut {
        let n = self.bodies.n_elems();
        self.acc.resize(n, [0.0; 3]);
        let nblocks = n.div_ceil(BLOCK);
        self.cross.resize_with(nblocks, Vec::new);
        let mats = &self.materials;
        let pass = PairPass {
            elems: &self.bodies.elems,
            start: &self.lists.start,
            owner: &self.lists.owner,
            contacts: SyncPtr(self.lists.contacts.as_mut_ptr()),
            acc: SyncPtr(self.acc.as_mut_ptr()),
            mats,
            // every particle of one material: no table look-up per contact
            single: self.particle_material.map(|m| *mats.pair(m, m)),
            dt: self.settings.dt,
            max_overlap: self.settings.max_overlap,
            overlap_screen: self.settings.max_overlap * self.rmin,
            step: self.step,
            update,
        };
        let batched = update && !ENERGY && pass.single.is_some();
        let law = match &pass.single {
            Some(p) if p.damping_critical => LAW_PFC,
            Some(_) => LAW_LAMMPS,
            None => mats.law,
        };
        let block = match law {
            LAW_LAMMPS if batched => PairPass::block_batched::<LAW_LAMMPS>,
            LAW_PFC if batched => PairPass::block_batched::<LAW_PFC>,
            LAW_PFC => PairPass::block::<LAW_PFC, ENERGY>,
            LAW_LAMMPS => PairPass::block::<LAW_LAMMPS, ENERGY>,
            _ => PairPass::block::<LAW_MIXED, ENERGY>,
        };
        let crosses = SyncPtr(self.cross.as_mut_ptr());
        // SAFETY: task blk is the only user of cross[blk]
        let outs = team.map(nblocks, |blk| block(&pass, blk, unsafe { crosses.at(blk) }));
        // Forces across blocks, applied in block order: the partial sum of every earlier block comes first.
        // Each target block is done in parallel; within it, source blocks in order, entries in list order.
        self.cross_stamp.resize(n, 0);
        self.cross_acc.resize(n, [0.0; 3]);
        self.cross_epoch += 1;
        let epoch = self.cross_epoch;
        let cross = &self.cross;
        let acc = SyncPtr(self.acc.as_mut_ptr());
        let cacc = SyncPtr(self.cross_acc.as_mut_ptr());
        let stamp = SyncPtr(self.cross_stamp.as_mut_ptr());
        team.map(nblocks.saturating_sub(1), |b| {
            let b = b + 1;
            let mut touched: Vec<u32> = Vec::new();
            for (src, lists) in cross[..b].iter().enumerate() {
                for &(j, f) in &lists[b - src - 1] {
                    let j = j as usize;
                    // SAFETY: j lies in target block b, which only this task touches
                    unsafe {
                        if *stamp.at(j) != epoch {
                            *stamp.at(j) = epoch;
                            *cacc.at(j) = [0.0; 3];
                            touched.push(j as u32);
                        }
                        let a = cacc.at(j);
                        a[0] += f[0];
                        a[1] += f[1];
                        a[2] += f[2];
                    }
                }
            }
            for &j in &touched {
                let (c, a) = unsafe { (*cacc.at(j as usize), acc.at(j as usize)) };
                *a = [c[0] + a[0], c[1] + a[1], c[2] + a[2]];
            }
        });
        merge(outs)
    }

    /// Particle-wall contacts, in parallel chunks of the list that never split one element's entries, so each
    /// element sums its wall forces in list order (element, segment) whatever the number of threads.
    fn wall_contacts<const ENERGY: bool>(&mut self, team: &Team, update: bool) -> ChunkOut {
        let wcs = &mut self.lists.wall_contacts;
        let mut pieces: Vec<&mut [WallContact]> = Vec::new();
        let mut rest: &mut [WallContact] = wcs;
        while rest.len() > WALL_CHUNK {
            let mut cut = WALL_CHUNK;
            while cut < rest.len() && rest[cut].e == rest[cut - 1].e {
                cut += 1;
            }
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(cut);
            pieces.push(head);
            rest = tail;
        }
        pieces.push(rest);
        let acc = SyncPtr(self.acc.as_mut_ptr());
        let (elems, segs, walls, mats) = (&self.bodies.elems, &self.segments, &self.walls, &self.materials);
        let (dt, step, max_overlap) = (self.settings.dt, self.step, self.settings.max_overlap);
        let npieces = pieces.len();
        let pieces = SyncPtr(pieces.as_mut_ptr());
        let outs = team.map(npieces, |k| {
            // SAFETY: task k is the only user of piece k
            let piece: &mut [WallContact] = unsafe { pieces.at(k) };
            let mut out = ChunkOut::default();
            for wc in piece.iter_mut() {
                let e = &elems[wc.e as usize];
                let s = &segs[wc.seg as usize];
                let touching = wall_geometry(e, s, wc.seg, segs);
                let Some((qx, qy, rsq)) = touching else {
                    reset_wall_contact(wc, update);
                    continue;
                };
                let r = rsq.sqrt();
                let delta = e.r - r;
                if (delta / e.r > max_overlap || r == 0.0) && out.error.is_none() {
                    out.error = Some(DemError::RunawayOverlap {
                        step,
                        body_a: e.body as usize,
                        body_b: None,
                        wall: Some(s.wall as usize),
                        overlap_ratio: delta / e.r,
                    });
                }
                let wall = &walls[s.wall as usize];
                let piv = wall.pivot();
                let vwx = wall.vel[0] - wall.omega * (qy - piv[1]);
                let vwy = wall.vel[1] + wall.omega * (qx - piv[0]);
                let p = mats.pair(e.material as usize, wall.material as usize);
                let kin = Kinematics {
                    dx: e.x - qx,
                    dy: e.y - qy,
                    rsq,
                    r,
                    rinv: 1.0 / r,
                    reach: e.r,
                    vrx: e.vx - vwx,
                    vry: e.vy - vwy,
                    wr: e.r * e.w,
                    dw: e.w - wall.omega,
                    m_eff: e.m,
                    kn: p.kn_wall(),
                    ks: p.ks(p.kn_wall()),
                    r1: e.r,
                    r2: f64::INFINITY,
                };
                let f = force_law::<LAW_MIXED, ENERGY>(&kin, p, &mut wc.sx, &mut wc.sy, &mut wc.m, dt, update, &mut out.diss);
                wc.fx = f.fx;
                wc.fy = f.fy;
                wc.t = -e.r * f.tor_shear + f.m_roll;
                wc.qx = qx;
                wc.qy = qy;
                wc.touching = true;
                // after the particle contacts, in list order: a fixed summation order
                // SAFETY: the entries of one element all lie in this piece
                let a = unsafe { acc.at(wc.e as usize) };
                a[0] += wc.fx;
                a[1] += wc.fy;
                a[2] += wc.t;
            }
            out
        });
        merge(outs)
    }

    /// Sum the forces on each wall (fixed order), then power and work.
    fn wall_totals(&mut self, update: bool) {
        if self.walls.is_empty() {
            return;
        }
        let mut f = vec![[0.0f64; 3]; self.walls.len()];
        for wc in &self.lists.wall_contacts {
            if !wc.touching {
                continue;
            }
            let w = self.segments[wc.seg as usize].wall as usize;
            let piv = self.walls[w].pivot();
            let fx = -wc.fx;
            let fy = -wc.fy;
            f[w][0] += fx;
            f[w][1] += fy;
            f[w][2] += (wc.qx - piv[0]) * fy - (wc.qy - piv[1]) * fx - wc.m;
        }
        let dt = self.settings.dt;
        for (wall, fw) in self.walls.iter_mut().zip(f) {
            let (old_f, old_m) = (wall.force, wall.moment);
            wall.force = [fw[0], fw[1]];
            wall.moment = fw[2];
            // power delivered to the particles: minus the particles' force on the wall times the wall velocity
            wall.power = -(fw[0] * wall.vel[0] + fw[1] * wall.vel[1] + fw[2] * wall.omega);
            if update {
                let fx = 0.5 * (old_f[0] + fw[0]);
                let fy = 0.5 * (old_f[1] + fw[1]);
                let m = 0.5 * (old_m + fw[2]);
                wall.work -= (fx * wall.vel[0] + fy * wall.vel[1] + m * wall.omega) * dt;
            }
        }
    }

    /// Reduce the element forces to body forces, add gravity and local damping, and give the second half kick.
    fn finish_sweep(&mut self, team: &Team, kick: bool) -> ChunkOut {
        self.body_sweep(team, true, kick, false)
    }

    fn start_sweep(&mut self, team: &Team) -> ChunkOut {
        self.body_sweep(team, false, false, true)
    }

    fn finish_and_start(&mut self, team: &Team) -> ChunkOut {
        self.body_sweep(team, true, true, true)
    }

    /// One parallel sweep over bodies: optionally finish the previous step (reduce, kick), optionally start the
    /// next one (kick, drift, refresh elements).
    fn body_sweep(&mut self, team: &Team, finish: bool, kick2: bool, start: bool) -> ChunkOut {
        let nb = self.bodies.n_bodies();
        let ctx = SweepCtx {
            dt: self.settings.dt,
            g: self.settings.gravity,
            // errors of the start part name the step being started
            step: self.step + 1,
            domain: self.settings.domain,
            max_step_sq: self.rmin * self.rmin,
            rmin: self.rmin,
            track: self.settings.track_energy,
            lists: &self.lists,
            acc: &self.acc,
            bodies: &self.bodies,
            state: SyncPtr(self.bodies.state.as_ptr() as *mut BodyState),
            elems: SyncPtr(self.bodies.elems.as_ptr() as *mut Elem),
        };
        let bs = &self.bodies;
        let discs_only = bs.n_clumps == 0 && !bs.damped && self.lists.ref_x.len() == bs.n_elems();
        let chunk = match (finish, kick2, start) {
            (true, true, true) if discs_only => SweepCtx::disc_chunk,
            (true, true, true) => SweepCtx::chunk::<true, true, true>,
            (true, true, false) => SweepCtx::chunk::<true, true, false>,
            (true, false, false) => SweepCtx::chunk::<true, false, false>,
            (false, _, true) => SweepCtx::chunk::<false, false, true>,
            _ => SweepCtx::chunk::<true, false, true>,
        };
        let outs = team.map(nb.div_ceil(BODY_CHUNK), |c| chunk(&ctx, c * BODY_CHUNK, ((c + 1) * BODY_CHUNK).min(nb)));
        merge(outs)
    }

    // ----------------------------------------------------------------------------------------- recorders

    /// Add a recorder of `kind` taking a record at the end of every step n with n % every == 0; `ids` (bodies
    /// recorder only) are the user ids to record, default every body. Returns its id.
    pub fn add_recorder(&mut self, kind: RecorderKind, every: u64, ids: Option<&[usize]>) -> Result<usize> {
        if !(1..=MAX_EVERY).contains(&every) {
            return Err(invalid("recorder period every", every, &format!("a period of 1..={MAX_EVERY} steps")));
        }
        let ids = match ids {
            None => None,
            Some(_) if kind != RecorderKind::Bodies => {
                return Err(invalid("recorder ids", format!("ids for a {} recorder", kind.name()), "ids only for the bodies recorder"))
            }
            Some(ids) => {
                let n = self.bodies.n_bodies();
                if ids.is_empty() {
                    return Err(invalid("recorder ids", "[]", "at least one body id (or none for every body)"));
                }
                let mut seen = vec![false; n];
                for &id in ids {
                    if id >= n {
                        return Err(invalid("recorder body id", id, &format!("an existing body id (0..{n})")));
                    }
                    if std::mem::replace(&mut seen[id], true) {
                        return Err(invalid("recorder body id", id, "each id once"));
                    }
                }
                Some(ids.iter().map(|&i| i as u32).collect())
            }
        };
        Ok(self.recorders.push(Recorder { kind, every, ids, data: vec![] }, self.step))
    }

    pub fn recorder(&self, id: usize) -> Result<&Recorder> {
        self.recorders.get(id)
    }

    /// Drop the rows a recorder took so far; it goes on recording.
    pub fn clear_recorder(&mut self, id: usize) -> Result<()> {
        self.recorders.get_mut(id)?.clear();
        Ok(())
    }

    /// Stop and delete a recorder (its id is not reused).
    pub fn remove_recorder(&mut self, id: usize) -> Result<()> {
        self.recorders.remove(id, self.step)
    }

    /// The walls recorder behind `Settings::record_walls_every`, if that setting was ever on.
    pub fn wall_history_recorder(&self) -> Option<usize> {
        self.recorders.legacy_walls
    }

    /// Take the records due at the end of the current step (called only on recording steps).
    fn record(&mut self) {
        let step = self.step;
        let mut slots = std::mem::take(&mut self.recorders.slots);
        for r in slots.iter_mut().flatten() {
            if r.every > 0 && step % r.every == 0 {
                self.record_into(r);
            }
        }
        self.recorders.slots = slots;
        self.recorders.refresh_due(step);
    }

    fn record_into(&self, r: &mut Recorder) {
        let (t, step) = (self.time, self.step as f64);
        let d = &mut r.data;
        match r.kind {
            RecorderKind::Walls => {
                for (k, w) in self.walls.iter().enumerate() {
                    let p = w.pivot();
                    d.extend_from_slice(&[
                        t, step, k as f64, w.force[0], w.force[1], w.moment, w.power, w.work, p[0], p[1], w.disp[0],
                        w.disp[1], w.angle, w.vel[0], w.vel[1], w.omega,
                    ]);
                }
            }
            RecorderKind::Energy => {
                let (kt, kr) = self.kinetic_energy();
                let e = self.energy;
                let diss = if self.settings.track_energy {
                    [e.dashpot, e.friction, e.rolling, e.local_damping]
                } else {
                    [f64::NAN; 4]
                };
                d.extend_from_slice(&[t, step, kt, kr, self.potential_energy(), self.elastic_energy()]);
                d.extend_from_slice(&diss);
                d.push(self.wall_work());
            }
            RecorderKind::Contacts => {
                let (pp, pw) = self.contact_counts();
                d.extend_from_slice(&[t, step, pp as f64, pw as f64, self.coordination_number()]);
            }
            RecorderKind::Bodies => {
                let bs = &self.bodies;
                let mut row = |id: usize| {
                    let s = &bs.state[bs.stored_index(id)];
                    d.extend_from_slice(&[t, step, id as f64, s.x, s.y, s.theta, s.vx, s.vy, s.w]);
                };
                match &r.ids {
                    Some(ids) => ids.iter().for_each(|&id| row(id as usize)),
                    None => (0..bs.n_bodies()).for_each(row),
                }
            }
        }
    }

    // ----------------------------------------------------------------------------------------- observers

    /// Translational and rotational kinetic energy [J].
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let b = &self.bodies;
        let mut et = 0.0;
        let mut er = 0.0;
        for i in 0..b.n_bodies() {
            et += 0.5 * b.mass[i] * (b.state[i].vx * b.state[i].vx + b.state[i].vy * b.state[i].vy);
            er += 0.5 * b.inertia[i] * b.state[i].w * b.state[i].w;
        }
        (et, er)
    }

    /// Gravitational potential energy relative to the origin [J].
    pub fn potential_energy(&self) -> f64 {
        let b = &self.bodies;
        let g = self.settings.gravity;
        (0..b.n_bodies()).map(|i| -b.mass[i] * (g[0] * b.state[i].x + g[1] * b.state[i].y)).sum()
    }

    /// Elastic energy stored in the springs of all touching contacts [J].
    pub fn elastic_energy(&self) -> f64 {
        let elems = &self.bodies.elems;
        let mut e = 0.0;
        for i in 0..elems.len().min(self.lists.start.len().saturating_sub(1)) {
            let ei = &elems[i];
            for c in &self.lists.contacts[self.lists.start[i] as usize..self.lists.start[i + 1] as usize] {
                let ej = &elems[c.j as usize];
                let d = ((ei.x - ej.x).powi(2) + (ei.y - ej.y).powi(2)).sqrt();
                let delta = ei.r + ej.r - d;
                if delta > 0.0 {
                    let p = self.materials.pair(ei.material as usize, ej.material as usize);
                    let rbar = ei.r * ej.r / (ei.r + ej.r);
                    e += crate::contact::elastic_energy(p, p.kn_pair(ei.r, ej.r), delta, rbar, c.sx, c.sy, c.m);
                }
            }
        }
        for wc in &self.lists.wall_contacts {
            let el = &elems[wc.e as usize];
            if let Some((_, _, rsq)) = wall_geometry(el, &self.segments[wc.seg as usize], wc.seg, &self.segments) {
                let delta = el.r - rsq.sqrt();
                let wall = &self.walls[self.segments[wc.seg as usize].wall as usize];
                let p = self.materials.pair(el.material as usize, wall.material as usize);
                e += crate::contact::elastic_energy(p, p.kn_wall(), delta, el.r, wc.sx, wc.sy, wc.m);
            }
        }
        e
    }

    /// Work done by all walls on the particles so far [J].
    pub fn wall_work(&self) -> f64 {
        self.walls.iter().map(|w| w.work).sum()
    }

    /// Number of touching particle-particle contacts and of touching wall contacts.
    pub fn contact_counts(&self) -> (usize, usize) {
        let pp = self.lists.contacts.iter().filter(|c| c.touching != 0).count();
        let pw = self.lists.wall_contacts.iter().filter(|c| c.touching).count();
        (pp, pw)
    }

    /// Coordination number 2 C / N over bodies (particle-particle contacts only, as LAMMPS contact/atom).
    pub fn coordination_number(&self) -> f64 {
        let elems = &self.bodies.elems;
        let mut pairs = std::collections::BTreeSet::new();
        for i in 0..self.lists.start.len().saturating_sub(1) {
            for c in &self.lists.contacts[self.lists.start[i] as usize..self.lists.start[i + 1] as usize] {
                let (a, b) = (elems[i].body, elems[c.j as usize].body);
                let (ei, ej) = (&elems[i], &elems[c.j as usize]);
                let rsq = (ei.x - ej.x).powi(2) + (ei.y - ej.y).powi(2);
                if rsq < (ei.r + ej.r).powi(2) {
                    pairs.insert((a.min(b), a.max(b)));
                }
            }
        }
        2.0 * pairs.len() as f64 / self.bodies.n_bodies().max(1) as f64
    }

    /// Touching particle-particle contacts: (body i, body j, contact point x, y, force on i fx, fy) [m, N].
    ///
    /// The forces are evaluated afresh from the current state and history (nothing is changed).
    pub fn contact_list(&self) -> Vec<(usize, usize, f64, f64, f64, f64)> {
        let elems = &self.bodies.elems;
        let mut out = Vec::new();
        let mut sink = Dissipation::default();
        for i in 0..self.lists.start.len().saturating_sub(1) {
            for c in &self.lists.contacts[self.lists.start[i] as usize..self.lists.start[i + 1] as usize] {
                let (ei, ej) = (&elems[i], &elems[c.j as usize]);
                let (dx, dy) = (ei.x - ej.x, ei.y - ej.y);
                let d = (dx * dx + dy * dy).sqrt();
                let radsum = ei.r + ej.r;
                if d >= radsum || d == 0.0 {
                    continue;
                }
                let p = self.materials.pair(ei.material as usize, ej.material as usize);
                let kin = pair_kinematics(ei, ej, dx, dy, dx * dx + dy * dy, d, c.m_eff, p);
                let (mut sx, mut sy, mut m) = (c.sx, c.sy, c.m);
                let f = force_law::<LAW_MIXED, false>(&kin, p, &mut sx, &mut sy, &mut m, self.settings.dt, false, &mut sink);
                let s = (ei.r - 0.5 * (radsum - d)) / d;
                let id = |e: &Elem| self.bodies.user_id[e.body as usize] as usize;
                out.push((id(ei), id(ej), ei.x - dx * s, ei.y - dy * s, f.fx, f.fy));
            }
        }
        out
    }
}

/// Everything one block of the particle-contact loop reads, passed by value so the loop keeps it in registers.
struct PairPass<'a> {
    elems: &'a [Elem],
    start: &'a [u32],
    owner: &'a [u32],
    contacts: SyncPtr<Contact>,
    acc: SyncPtr<[f64; 3]>,
    mats: &'a MaterialTable,
    single: Option<PairConstants>,
    dt: f64,
    max_overlap: f64,
    overlap_screen: f64,
    step: u64,
    update: bool,
}

impl PairPass<'_> {
    /// The contacts of the elements of block `blk`: each scatters its forces into the accumulators of its own
    /// elements in list order; forces on elements of later blocks go to `cross`, applied afterwards in block order.
    #[inline(never)]
    fn block<const LAW: u8, const ENERGY: bool>(&self, blk: usize, cross: &mut CrossLists) -> ChunkOut {
        let PairPass { elems, start, contacts, acc, mats, single, dt, max_overlap, overlap_screen, step, update, .. } = *self;
        let mut out = ChunkOut::default();
        let n = elems.len();
        let (i0, i1) = (blk * BLOCK, ((blk + 1) * BLOCK).min(n));
        reset_cross(cross, n.div_ceil(BLOCK) - blk - 1);
        // SAFETY: a block writes only the accumulators of its own elements and its own contacts.
        for e in i0..i1 {
            *unsafe { acc.at(e) } = [0.0; 3];
        }
        for i in i0..i1 {
            let ei = &elems[i];
            let mut fi = *unsafe { acc.at(i) };
            for k in start[i] as usize..start[i + 1] as usize {
                let c = unsafe { contacts.at(k) };
                // SAFETY: list entries index existing elements (built from this element array)
                let ej = unsafe { elems.get_unchecked(c.j as usize) };
                let dx = ei.x - ej.x;
                let dy = ei.y - ej.y;
                let rsq = dx * dx + dy * dy;
                let radsum = ei.r + ej.r;
                if rsq >= radsum * radsum {
                    if update && c.touching != 0 {
                        c.sx = 0.0;
                        c.sy = 0.0;
                        c.m = 0.0;
                        c.touching = 0;
                    }
                    continue;
                }
                let r = rsq.sqrt();
                let delta = radsum - r;
                // cheap screen against the smallest radius first; the exact test only when it trips
                if delta > overlap_screen {
                    check_overlap(&mut out, step, ei, ej, delta, r, max_overlap);
                }
                let p = match &single {
                    Some(p) => p,
                    None => mats.pair(ei.material as usize, ej.material as usize),
                };
                let kin = pair_kinematics(ei, ej, dx, dy, rsq, r, c.m_eff, p);
                let f = force_law::<LAW, ENERGY>(&kin, p, &mut c.sx, &mut c.sy, &mut c.m, dt, update, &mut out.diss);
                c.touching = 1;
                scatter(&mut fi, &f, ei.r, ej.r, c.j, i1, acc, cross);
            }
            *unsafe { acc.at(i) } = fi;
        }
        out
    }

    /// [`PairPass::block`] for one pair of either law, history updated, no energy tracking: the law is evaluated
    /// on batches of list entries (see `pair_batch`); bitwise the same result. Wider vector units where the CPU
    /// has them (the same operations in the same order: no fused multiply-add, so still bitwise the same).
    fn block_batched<const LAW: u8>(&self, blk: usize, cross: &mut CrossLists) -> ChunkOut {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU has the feature
                return unsafe { self.block_batched_avx512::<LAW>(blk, cross) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has the feature
                return unsafe { self.block_batched_avx2::<LAW>(blk, cross) };
            }
        }
        self.block_batched_impl::<LAW>(blk, cross)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn block_batched_avx2<const LAW: u8>(&self, blk: usize, cross: &mut CrossLists) -> ChunkOut {
        self.block_batched_impl::<LAW>(blk, cross)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn block_batched_avx512<const LAW: u8>(&self, blk: usize, cross: &mut CrossLists) -> ChunkOut {
        self.block_batched_impl::<LAW>(blk, cross)
    }

    #[inline(always)]
    fn block_batched_impl<const LAW: u8>(&self, blk: usize, cross: &mut CrossLists) -> ChunkOut {
        let PairPass { elems, start, contacts, acc, single, dt, max_overlap, overlap_screen, step, .. } = *self;
        let p = single.expect("batched pass needs a single pair");
        let mut out = ChunkOut::default();
        let n = elems.len();
        let (i0, i1) = (blk * BLOCK, ((blk + 1) * BLOCK).min(n));
        reset_cross(cross, n.div_ceil(BLOCK) - blk - 1);
        // SAFETY: a block writes only the accumulators of its own elements and its own contacts.
        for e in i0..i1 {
            *unsafe { acc.at(e) } = [0.0; 3];
        }
        let (k1, mut k) = (start[i1] as usize, start[i0] as usize);
        let owners = &self.owner[k..k1];
        let mut b = Batch::default();
        let mut o = BatchOut::default();
        let mut owner = [0usize; LANES];
        while k < k1 {
            let nb = LANES.min(k1 - k);
            for l in 0..LANES {
                if l < nb {
                    // SAFETY: k + l < k1 lies in this block's list range; list entries index existing elements
                    let i = owners[k + l - start[i0] as usize] as usize;
                    let c = unsafe { contacts.at(k + l) };
                    let (ei, ej) = unsafe { (elems.get_unchecked(i), elems.get_unchecked(c.j as usize)) };
                    b.set(l, ei, ej, c);
                    owner[l] = i;
                } else {
                    b.pad(l);
                }
            }
            if LAW == LAW_PFC {
                pfc_lanes(&mut b, &mut o, &p, dt);
            } else {
                lammps_lanes(&mut b, &mut o, &p, dt);
            }
            for l in 0..nb {
                let c = unsafe { contacts.at(k + l) };
                c.sx = b.sx[l];
                c.sy = b.sy[l];
                c.m = b.m[l];
                c.touching = o.touch[l] as u32;
                if !o.touch[l] {
                    continue;
                }
                let (ri, rj) = (b.ri[l], b.rj[l]);
                let (delta, r) = (o.delta[l], o.r[l]);
                if delta > overlap_screen {
                    check_overlap(&mut out, step, &elems[owner[l]], &elems[c.j as usize], delta, r, max_overlap);
                }
                let f = ContactForce { fx: o.fx[l], fy: o.fy[l], tor_shear: o.tor[l], m_roll: o.m_roll[l] };
                scatter(unsafe { acc.at(owner[l]) }, &f, ri, rj, c.j, i1, acc, cross);
            }
            k += nb;
        }
        out
    }
}

struct SweepCtx<'a> {
    dt: f64,
    g: [f64; 2],
    step: u64,
    domain: Option<[f64; 4]>,
    /// Square of the largest displacement allowed in one step (the smallest element radius): farther, contacts
    /// could be missed (tunnelling).
    max_step_sq: f64,
    rmin: f64,
    track: bool,
    lists: &'a NeighborLists,
    acc: &'a [[f64; 3]],
    bodies: &'a BodySet,
    state: SyncPtr<BodyState>,
    elems: SyncPtr<Elem>,
}

impl SweepCtx<'_> {
    /// A body outside the domain stops the run (the first of a chunk is reported).
    #[inline(always)]
    fn check_domain(&self, out: &mut ChunkOut, b: usize, st: &BodyState) {
        if let Some(d) = self.domain {
            if (st.x < d[0] || st.x > d[1] || st.y < d[2] || st.y > d[3]) && out.error.is_none() {
                out.error = Some(DemError::EscapedDomain { step: self.step, body: b, x: st.x, y: st.y });
            }
        }
    }

    #[cold]
    fn tunnelling(&self, b: usize, displacement_sq: f64) -> DemError {
        DemError::Tunnelling { step: self.step, body: Some(b), wall: None, displacement: displacement_sq.sqrt(), radius: self.rmin }
    }

    /// `chunk::<true, true, true>` for a world of discs without local damping (body b is element b): the same
    /// operations without the per-body branches and look-ups that clumps and damping need.
    #[inline(never)]
    fn disc_chunk(&self, b0: usize, b1: usize) -> ChunkOut {
        let mut out = ChunkOut::default();
        let bs = self.bodies;
        let (dt, g) = (self.dt, self.g);
        let (acc, mass) = (&self.acc[b0..b1], &bs.mass[b0..b1]);
        let (rx, ry) = (&self.lists.ref_x[b0..b1], &self.lists.ref_y[b0..b1]);
        let mut finite = true;
        let mut fast = false;
        for (k, b) in (b0..b1).enumerate() {
            // SAFETY: each body and its element are touched by exactly one chunk
            let st = unsafe { self.state.at(b) };
            let [fx, fy, t] = acc[k];
            st.fx = fx + mass[k] * g[0];
            st.fy = fy + mass[k] * g[1];
            st.torque = t;
            kick(st, bs, b);
            kick(st, bs, b);
            let (ux, uy) = (dt * st.vx, dt * st.vy);
            st.x += ux;
            st.y += uy;
            st.theta += dt * st.w;
            finite &= (st.x + st.y + st.vx + st.vy + st.w).is_finite();
            fast |= ux * ux + uy * uy > self.max_step_sq;
            self.check_domain(&mut out, b, st);
            let el = unsafe { self.elems.at(b) };
            el.follow_disc(st);
            out.max_disp_sq = out.max_disp_sq.max((el.x - rx[k]).powi(2) + (el.y - ry[k]).powi(2));
        }
        if !finite {
            // a NaN or infinity is the root cause: report it before any escape it led to
            let st = unsafe { std::slice::from_raw_parts(self.state.0.add(b0), b1 - b0) };
            let k = st.iter().position(|s| !(s.x + s.y + s.vx + s.vy + s.w).is_finite()).unwrap_or(0);
            out.error = Some(DemError::NonFinite { step: self.step, body: b0 + k, what: "position or velocity" });
        } else if fast && out.error.is_none() {
            let st = unsafe { std::slice::from_raw_parts(self.state.0.add(b0), b1 - b0) };
            let d2 = |s: &BodyState| (dt * s.vx).powi(2) + (dt * s.vy).powi(2);
            let k = st.iter().position(|s| d2(s) > self.max_step_sq).unwrap_or(0);
            out.error = Some(self.tunnelling(b0 + k, d2(&st[k])));
        }
        out
    }

    #[inline(never)]
    fn chunk<const FINISH: bool, const KICK2: bool, const START: bool>(&self, b0: usize, b1: usize) -> ChunkOut {
        let mut out = ChunkOut::default();
        let bs = self.bodies;
        let (dt, g) = (self.dt, self.g);
        for b in b0..b1 {
            // SAFETY: each body and its elements are touched by exactly one chunk; `bodies` is only read
            // in fields other than `state` and `elems`.
            let st = unsafe { self.state.at(b) };
            let (e0, e1) = (bs.elem_start[b] as usize, bs.elem_start[b + 1] as usize);
            if FINISH {
                let (mut fx, mut fy, mut t);
                if st.disc {
                    [fx, fy, t] = self.acc[e0];
                } else {
                    (fx, fy, t) = (0.0, 0.0, 0.0);
                    for e in e0..e1 {
                        let el = unsafe { self.elems.at(e) };
                        let [fex, fey, te] = self.acc[e];
                        fx += fex;
                        fy += fey;
                        t += te + (el.x - st.x) * fey - (el.y - st.y) * fex;
                    }
                }
                let m = bs.mass[b];
                fx += m * g[0];
                fy += m * g[1];
                let alpha = bs.local_damping[b];
                if alpha > 0.0 {
                    // Cundall local damping with the on-step velocity estimate (as Yade)
                    let ex = st.vx + st.dtfm * fx;
                    let ey = st.vy + st.dtfm * fy;
                    let ew = st.w + st.dtfi * t;
                    let (dfx, dfy, dtq) = (-alpha * fx.abs() * sgn(ex), -alpha * fy.abs() * sgn(ey), -alpha * t.abs() * sgn(ew));
                    if self.track {
                        out.local -= (dfx * ex + dfy * ey + dtq * ew) * dt;
                    }
                    fx += dfx;
                    fy += dfy;
                    t += dtq;
                }
                st.fx = fx;
                st.fy = fy;
                st.torque = t;
                if KICK2 {
                    kick(st, bs, b);
                }
            }
            if START {
                kick(st, bs, b);
                let (ux, uy) = (dt * st.vx, dt * st.vy);
                st.x += ux;
                st.y += uy;
                st.theta += dt * st.w;
                // one test for all five: a NaN or an infinity anywhere makes the sum non-finite
                if !(st.x + st.y + st.vx + st.vy + st.w).is_finite() {
                    if out.error.is_none() {
                        out.error = Some(DemError::NonFinite { step: self.step, body: b, what: "position or velocity" });
                    }
                    continue;
                }
                self.check_domain(&mut out, b, st);
                let lists = self.lists;
                if st.disc {
                    let d2 = ux * ux + uy * uy;
                    if d2 > self.max_step_sq && out.error.is_none() {
                        out.error = Some(self.tunnelling(b, d2));
                    }
                    let el = unsafe { self.elems.at(e0) };
                    el.follow_disc(st);
                    if let (Some(rx), Some(ry)) = (lists.ref_x.get(e0), lists.ref_y.get(e0)) {
                        out.max_disp_sq = out.max_disp_sq.max((el.x - rx).powi(2) + (el.y - ry).powi(2));
                    }
                } else {
                    let (s, c) = st.theta.sin_cos();
                    for e in e0..e1 {
                        let el = unsafe { self.elems.at(e) };
                        let ox = c * bs.local_x[e] - s * bs.local_y[e];
                        let oy = s * bs.local_x[e] + c * bs.local_y[e];
                        let (x, y) = (st.x + ox, st.y + oy);
                        let d2 = (x - el.x) * (x - el.x) + (y - el.y) * (y - el.y);
                        if d2 > self.max_step_sq && out.error.is_none() {
                            out.error = Some(self.tunnelling(b, d2));
                        }
                        el.x = x;
                        el.y = y;
                        el.vx = st.vx - st.w * oy;
                        el.vy = st.vy + st.w * ox;
                        el.w = st.w;
                        if let (Some(rx), Some(ry)) = (lists.ref_x.get(e), lists.ref_y.get(e)) {
                            out.max_disp_sq = out.max_disp_sq.max((el.x - rx).powi(2) + (el.y - ry).powi(2));
                        }
                    }
                }
                            }
        }
        out
    }
}

#[inline(always)]
fn sgn(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Half kick of a body; fixed degrees of freedom take their prescribed velocity.
#[inline(always)]
fn kick(st: &mut BodyState, bs: &BodySet, b: usize) {
    if st.fix == 0 {
        st.vx += st.dtfm * st.fx;
        st.vy += st.dtfm * st.fy;
        st.w += st.dtfi * st.torque;
        return;
    }
    if st.fix & FIX_X == 0 {
        st.vx += st.dtfm * st.fx;
    } else {
        st.vx = bs.fix_vx[b];
    }
    if st.fix & FIX_Y == 0 {
        st.vy += st.dtfm * st.fy;
    } else {
        st.vy = bs.fix_vy[b];
    }
    if st.fix & FIX_ROT == 0 {
        st.w += st.dtfi * st.torque;
    } else {
        st.w = bs.fix_w[b];
    }
}

/// Kinematics of the touching pair (i, j) at distance r, d = (dx, dy) from j to i.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_kinematics(ei: &Elem, ej: &Elem, dx: f64, dy: f64, rsq: f64, r: f64, m_eff: f64, p: &PairConstants) -> Kinematics {
    let kn = p.kn_pair(ei.r, ej.r);
    Kinematics {
        dx,
        dy,
        rsq,
        r,
        rinv: 1.0 / r,
        reach: ei.r + ej.r,
        vrx: ei.vx - ej.vx,
        vry: ei.vy - ej.vy,
        wr: ei.r * ei.w + ej.r * ej.w,
        dw: ei.w - ej.w,
        m_eff,
        kn,
        ks: p.ks(kn),
        r1: ei.r,
        r2: ej.r,
    }
}

/// The exact runaway test of a pair that tripped the cheap screen (overlap above max_overlap of the smallest
/// radius): the first runaway of a chunk is kept.
#[cold]
fn check_overlap(out: &mut ChunkOut, step: u64, ei: &Elem, ej: &Elem, delta: f64, r: f64, max_overlap: f64) {
    let rmin = ei.r.min(ej.r);
    if (delta > max_overlap * rmin || r == 0.0) && out.error.is_none() {
        out.error = Some(DemError::RunawayOverlap {
            step,
            body_a: ei.body as usize,
            body_b: Some(ej.body as usize),
            wall: None,
            overlap_ratio: delta / rmin,
        });
    }
}

/// Interleave the bits of x and y (Morton / Z-curve key).
fn morton(x: u32, y: u32) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut x = v as u64;
        x = (x | x << 16) & 0x0000_ffff_0000_ffff;
        x = (x | x << 8) & 0x00ff_00ff_00ff_00ff;
        x = (x | x << 4) & 0x0f0f_0f0f_0f0f_0f0f;
        x = (x | x << 2) & 0x3333_3333_3333_3333;
        (x | x << 1) & 0x5555_5555_5555_5555
    }
    spread(x) | spread(y) << 1
}

/// Forces a block sends to elements of later blocks: one list per target block (index target - source - 1),
/// each in list order, so applying them needs no sort.
type CrossLists = Vec<Vec<(u32, [f64; 3])>>;

fn reset_cross(cross: &mut CrossLists, later_blocks: usize) {
    cross.resize_with(later_blocks, Vec::new);
    for list in cross.iter_mut() {
        list.clear();
    }
}

/// Add a contact's force to element i (a register) and to j (its accumulator if j is in this block, else the
/// block's cross list, applied later in block order).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn scatter(fi: &mut [f64; 3], f: &ContactForce, ri: f64, rj: f64, j: u32, block_end: usize, acc: SyncPtr<[f64; 3]>, cross: &mut CrossLists) {
    fi[0] += f.fx;
    fi[1] += f.fy;
    fi[2] += -ri * f.tor_shear + f.m_roll;
    let fj = [-f.fx, -f.fy, -rj * f.tor_shear - f.m_roll];
    if (j as usize) < block_end {
        // SAFETY: j belongs to the calling block
        let a = unsafe { acc.at(j as usize) };
        a[0] += fj[0];
        a[1] += fj[1];
        a[2] += fj[2];
    } else {
        // j > i, so j lies in a later block
        cross[j as usize / BLOCK - block_end.div_ceil(BLOCK)].push((j, fj));
    }
}

fn reset_wall_contact(wc: &mut WallContact, update: bool) {
    if update {
        wc.sx = 0.0;
        wc.sy = 0.0;
        wc.m = 0.0;
        wc.touching = false;
    }
    wc.fx = 0.0;
    wc.fy = 0.0;
    wc.t = 0.0;
}

/// Closest point of segment s to element e if they touch (distance <= r), honouring the rule that a vertex
/// shared by two segments of a polyline belongs to one of them only. Returns (qx, qy, distance^2).
#[inline]
fn wall_geometry(e: &Elem, s: &Segment, si: u32, segs: &[Segment]) -> Option<(f64, f64, f64)> {
    let t = seg_param(s, e.x, e.y);
    if t <= 0.0 && s.prev != NONE {
        let tp = seg_param(&segs[s.prev as usize], e.x, e.y);
        if (tp > 0.0 && tp < 1.0) || (tp >= 1.0 && s.prev < si) {
            return None;
        }
    }
    if t >= 1.0 && s.next != NONE {
        let tn = seg_param(&segs[s.next as usize], e.x, e.y);
        if (tn > 0.0 && tn < 1.0) || (tn <= 0.0 && s.next < si) {
            return None;
        }
    }
    let tc = t.clamp(0.0, 1.0);
    // exact closest points on axis-aligned segments (floors and side walls): no rounding in the normal
    let (qx, qy) = if s.ay == s.by && tc > 0.0 && tc < 1.0 {
        (e.x, s.ay)
    } else if s.ax == s.bx && tc > 0.0 && tc < 1.0 {
        (s.ax, e.y)
    } else {
        (s.ax + tc * (s.bx - s.ax), s.ay + tc * (s.by - s.ay))
    };
    let dx = e.x - qx;
    let dy = e.y - qy;
    let rsq = dx * dx + dy * dy;
    if rsq > e.r * e.r {
        return None;
    }
    Some((qx, qy, rsq))
}
