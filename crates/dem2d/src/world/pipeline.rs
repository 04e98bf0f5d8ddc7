//! The step pipeline: validation and preparation, then `step()` as the list of its stages (integrate, move the
//! walls, update the neighbour lists, evaluate the contact forces), with the spatial sort of the bodies.

use std::time::Instant;

use rayon::prelude::*;

use crate::broadphase::NEAR_SKIN;
use crate::error::{invalid, DemError, Result};
use crate::team::Team;
use crate::walls::{build_segments, refresh_segments};

use super::{StageTimers, World, MAX_STEPS};

impl World {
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
                .map(|e| {
                    (self.bodies.local_x[e].hypot(self.bodies.local_y[e])) + self.bodies.elems[e].r
                })
                .fold(0.0, f64::max);
            let rmax = self
                .bodies
                .elems_of(b)
                .map(|e| self.bodies.elems[e].r)
                .fold(0.0, f64::max);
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

    pub(super) fn require_materials(&self) -> Result<()> {
        let nm = self.materials.n();
        let mut body_mats = vec![false; nm];
        for &m in &self.bodies.material {
            body_mats[m as usize] = true;
        }
        for a in 0..nm {
            if !body_mats[a] {
                continue;
            }
            for (b, &used) in body_mats.iter().enumerate() {
                if used {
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

    pub(super) fn prepare_stored(&mut self, team: &Team) -> Result<()> {
        if self.bodies.n_bodies() == 0 {
            return Err(invalid("bodies", 0, "at least one body before running"));
        }
        self.require_materials()?;
        let (crit, body) = self.critical_dt()?;
        if self.settings.dt > crit {
            return Err(DemError::UnsafeTimeStep {
                dt: self.settings.dt,
                critical: crit,
                body,
            });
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
        self.lists
            .rebuild(&self.bodies.elems, &self.segments, self.skin);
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

    /// Advance `steps` time steps.
    pub fn run(&mut self, steps: u64) -> Result<()> {
        if steps == 0 {
            return Ok(());
        }
        if steps > MAX_STEPS - self.step.min(MAX_STEPS) {
            return Err(invalid(
                "steps",
                steps,
                &format!(
                    "at most {} more steps (a world counts at most 2^53 steps; it is at step {})",
                    MAX_STEPS - self.step.min(MAX_STEPS),
                    self.step
                ),
            ));
        }
        if !self.forces_valid {
            self.prepare()?;
        }
        self.guarded(|w| w.in_team(|w, team| w.run_inner(team, steps)))
    }

    /// Store the bodies in Morton (Z-curve) order of their broad-phase cells, so that neighbours sit close in
    /// memory and in the same contact block (LAMMPS sorts its atoms for the same reason). Changes no physics,
    /// only the order in which forces are summed; the ids users see do not change.
    pub(super) fn sort_bodies(&mut self) {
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
        let keys: Vec<u64> = st
            .iter()
            .map(|s| morton(((s.x - x0) * inv) as u32, ((s.y - y0) * inv) as u32))
            .collect();
        let mut order: Vec<usize> = (0..nb).collect();
        order.par_sort_by_key(|&b| keys[b]); // stable: ties keep their order
        if order.iter().enumerate().all(|(k, &b)| k == b) {
            return;
        }
        let map = self.bodies.permute(&order);
        self.lists.renumber(&map);
    }

    pub(super) fn run_inner(&mut self, team: &Team, steps: u64) -> Result<()> {
        self.bodies.update_kick_factors(self.settings.dt);
        for k in 0..steps {
            if let Err(e) = self.step(team, k > 0) {
                self.forces_valid = false;
                return Err(e);
            }
        }
        let t = Instant::now();
        let out = self.finish_sweep(team, true);
        self.timers.reduce += t.elapsed().as_secs_f64();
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

    /// One time step, as the list of its stages. `finish_previous`: the second half kick of the previous step
    /// is still due (it is fused into this step's first sweep); a run ends with that half kick on its own.
    fn step(&mut self, team: &Team, finish_previous: bool) -> Result<()> {
        let (moved_sq, near_sq) =
            self.timed(|t| &mut t.integrate, |w| w.integrate(team, finish_previous))?;
        let moved_sq = self.timed(|t| &mut t.walls, |w| w.move_walls(moved_sq))?;
        self.timed(|t| &mut t.neighbor, |w| w.update_lists(moved_sq, near_sq));
        self.timed(|t| &mut t.contacts, |w| w.compute_forces(team, true))
    }

    /// Run a stage and add its wall-clock time to its timer.
    #[inline(always)]
    fn timed<R>(
        &mut self,
        timer: fn(&mut StageTimers) -> &mut f64,
        stage: impl FnOnce(&mut Self) -> R,
    ) -> R {
        let t = Instant::now();
        let r = stage(self);
        *timer(&mut self.timers) += t.elapsed().as_secs_f64();
        r
    }

    /// Stage 1: finish the previous step if due (reduce, second half kick; on a recording step on its own, then
    /// record), first half kick and drift. Returns the largest element displacements (squared) since the last list
    /// build and since the last near-list build.
    fn integrate(&mut self, team: &Team, finish_previous: bool) -> Result<(f64, f64)> {
        let out = if !finish_previous {
            self.start_sweep(team)
        } else if self.step >= self.recorders.due {
            // a recording step: finish it on its own (the same operations as the fused sweep), record, start
            let fin = self.finish_sweep(team, true);
            if let Some(e) = fin.error {
                return Err(e);
            }
            self.energy.local_damping += fin.local;
            self.record();
            self.start_sweep(team)
        } else {
            self.finish_and_start(team)
        };
        if let Some(e) = out.error {
            return Err(e);
        }
        self.energy.local_damping += out.local;
        Ok((out.max_disp_sq, out.max_near_sq))
    }

    /// Stage 2: advance the moving walls and the clock. Returns the largest displacement since the last list
    /// build of an element or a wall.
    fn move_walls(&mut self, mut max_disp_sq: f64) -> Result<f64> {
        let dt = self.settings.dt;
        let t = self.time;
        if !self.walls.is_empty() {
            for (k, w) in self.walls.iter_mut().enumerate() {
                if !w.is_static() {
                    let before = w.moved_since_build;
                    w.advance(t, dt);
                    let moved = w.moved_since_build - before;
                    if moved > self.rmin {
                        let step = self.step + 1;
                        return Err(DemError::Tunnelling {
                            step,
                            body: None,
                            wall: Some(k),
                            displacement: moved,
                            radius: self.rmin,
                        });
                    }
                }
                max_disp_sq = max_disp_sq.max(w.moved_since_build * w.moved_since_build);
            }
            refresh_segments(&self.walls, &mut self.segments);
        }
        self.step += 1;
        self.time = t + dt;
        Ok(max_disp_sq)
    }

    /// Stage 3: store the bodies in spatial order when due, and rebuild the neighbour lists when anything moved
    /// more than half the skin (or the order changed), else the near list when an element moved more than half
    /// the near skin (walls have no near list: their list is walked whole).
    fn update_lists(&mut self, max_disp_sq: f64, max_near_sq: f64) {
        let mut rebuild = self.lists.needs_rebuild(max_disp_sq, self.skin);
        if self.settings.sort_every > 0 && self.step >= self.next_sort_step {
            self.sort_bodies();
            self.next_sort_step = self.step + self.settings.sort_every;
            rebuild = true;
        }
        if rebuild {
            self.lists
                .rebuild(&self.bodies.elems, &self.segments, self.skin);
            for w in self.walls.iter_mut() {
                w.moved_since_build = 0.0;
            }
        } else if self.lists.needs_near_rebuild(max_near_sq) {
            self.lists
                .rebuild_near(&self.bodies.elems, NEAR_SKIN * self.skin);
        }
    }

    /// Stage 4: evaluate all contact forces at the current positions (half-step velocities).
    pub(super) fn compute_forces(&mut self, team: &Team, update: bool) -> Result<()> {
        let track = self.settings.track_energy && update;
        let out = if track {
            self.particle_contacts::<true>(team, update)
        } else {
            self.particle_contacts::<false>(team, update)
        };
        if let Some(e) = out.error {
            return Err(e);
        }
        let wout = if track {
            self.wall_contacts::<true>(team, update)
        } else {
            self.wall_contacts::<false>(team, update)
        };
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
}

/// Interleave the bits of x and y (Morton / Z-curve key).
pub(super) fn morton(x: u32, y: u32) -> u64 {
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
