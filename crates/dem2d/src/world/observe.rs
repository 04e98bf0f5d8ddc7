//! Observers (energies, contact counts, coordination, the contact list) and the step-periodic recorders that
//! sample them inside the run (see `crate::recorders`).

use crate::bodies::Elem;
use crate::contact::{force_law, Dissipation, LAW_MIXED};
use crate::error::{invalid, Result};
use crate::recorders::{Recorder, RecorderKind};

use super::particle_pass::pair_kinematics;
use super::wall_pass::wall_geometry;
use super::{World, MAX_EVERY};

impl World {
    /// Add a recorder of `kind` taking a record at the end of every step n with n % every == 0; `ids` (bodies
    /// recorder only) are the user ids to record, default every body. Returns its id.
    pub fn add_recorder(
        &mut self,
        kind: RecorderKind,
        every: u64,
        ids: Option<&[usize]>,
    ) -> Result<usize> {
        if !(1..=MAX_EVERY).contains(&every) {
            return Err(invalid(
                "recorder period every",
                every,
                &format!("a period of 1..={MAX_EVERY} steps"),
            ));
        }
        let ids = match ids {
            None => None,
            Some(_) if kind != RecorderKind::Bodies => {
                return Err(invalid(
                    "recorder ids",
                    format!("ids for a {} recorder", kind.name()),
                    "ids only for the bodies recorder",
                ))
            }
            Some(ids) => {
                let n = self.bodies.n_bodies();
                if ids.is_empty() {
                    return Err(invalid(
                        "recorder ids",
                        "[]",
                        "at least one body id (or none for every body)",
                    ));
                }
                let mut seen = vec![false; n];
                for &id in ids {
                    if id >= n {
                        return Err(invalid(
                            "recorder body id",
                            id,
                            &format!("an existing body id (0..{n})"),
                        ));
                    }
                    if std::mem::replace(&mut seen[id], true) {
                        return Err(invalid("recorder body id", id, "each id once"));
                    }
                }
                Some(ids.iter().map(|&i| i as u32).collect())
            }
        };
        Ok(self.recorders.push(
            Recorder {
                kind,
                every,
                ids,
                data: vec![],
            },
            self.step,
        ))
    }

    pub fn recorder(&self, id: usize) -> Result<&Recorder> {
        self.recorders.get(id)
    }

    /// Drop the rows a recorder took so far; it goes on recording.
    pub fn clear_recorder(&mut self, id: usize) -> Result<()> {
        self.recorders.get_mut(id)?.clear();
        Ok(())
    }

    /// Stop and delete a recorder (its id is not reused; removing the `record_walls_every` recorder sets that
    /// setting to 0).
    pub fn remove_recorder(&mut self, id: usize) -> Result<()> {
        if self.recorders.legacy_walls == Some(id) {
            // the record_walls_every recorder: that setting is off from now on (or it would come back)
            self.settings.record_walls_every = 0;
        }
        self.recorders.remove(id, self.step)
    }

    /// The walls recorder behind `Settings::record_walls_every`, if that setting was ever on.
    pub fn wall_history_recorder(&self) -> Option<usize> {
        self.recorders.legacy_walls
    }

    /// Take the records due at the end of the current step (called only on recording steps).
    pub(super) fn record(&mut self) {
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

    pub(super) fn record_into(&self, r: &mut Recorder) {
        let (t, step) = (self.time, self.step as f64);
        let d = &mut r.data;
        match r.kind {
            RecorderKind::Walls => {
                for (k, w) in self.walls.iter().enumerate() {
                    let p = w.pivot();
                    d.extend_from_slice(&[
                        t, step, k as f64, w.force[0], w.force[1], w.moment, w.power, w.work, p[0],
                        p[1], w.disp[0], w.disp[1], w.angle, w.vel[0], w.vel[1], w.omega,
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
                d.extend_from_slice(&[
                    t,
                    step,
                    kt,
                    kr,
                    self.potential_energy(),
                    self.elastic_energy(),
                ]);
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
        (0..b.n_bodies())
            .map(|i| -b.mass[i] * (g[0] * b.state[i].x + g[1] * b.state[i].y))
            .sum()
    }

    /// Elastic energy stored in the springs of all touching contacts [J].
    pub fn elastic_energy(&self) -> f64 {
        let elems = &self.bodies.elems;
        let mut e = 0.0;
        for i in 0..elems.len().min(self.lists.start.len().saturating_sub(1)) {
            let ei = &elems[i];
            for c in
                &self.lists.contacts[self.lists.start[i] as usize..self.lists.start[i + 1] as usize]
            {
                let ej = &elems[c.j as usize];
                let d = ((ei.x - ej.x).powi(2) + (ei.y - ej.y).powi(2)).sqrt();
                let delta = ei.r + ej.r - d;
                if delta > 0.0 {
                    let p = self
                        .materials
                        .pair(ei.material as usize, ej.material as usize);
                    let rbar = ei.r * ej.r / (ei.r + ej.r);
                    e += crate::contact::elastic_energy(
                        p,
                        p.kn_pair(ei.r, ej.r),
                        delta,
                        rbar,
                        c.sx,
                        c.sy,
                        c.m,
                    );
                }
            }
        }
        for wc in &self.lists.wall_contacts {
            let el = &elems[wc.e as usize];
            if let Some((_, _, rsq)) =
                wall_geometry(el, &self.segments[wc.seg as usize], wc.seg, &self.segments)
            {
                let delta = el.r - rsq.sqrt();
                let wall = &self.walls[self.segments[wc.seg as usize].wall as usize];
                let p = self
                    .materials
                    .pair(el.material as usize, wall.material as usize);
                e +=
                    crate::contact::elastic_energy(p, p.kn_wall(), delta, el.r, wc.sx, wc.sy, wc.m);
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
        let pp = self
            .lists
            .contacts
            .iter()
            .filter(|c| c.touching != 0)
            .count();
        let pw = self
            .lists
            .wall_contacts
            .iter()
            .filter(|c| c.touching)
            .count();
        (pp, pw)
    }

    /// Coordination number 2 C / N over bodies (particle-particle contacts only, as LAMMPS contact/atom).
    pub fn coordination_number(&self) -> f64 {
        let elems = &self.bodies.elems;
        let mut pairs = std::collections::BTreeSet::new();
        for i in 0..self.lists.start.len().saturating_sub(1) {
            for c in
                &self.lists.contacts[self.lists.start[i] as usize..self.lists.start[i + 1] as usize]
            {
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
            for c in
                &self.lists.contacts[self.lists.start[i] as usize..self.lists.start[i + 1] as usize]
            {
                let (ei, ej) = (&elems[i], &elems[c.j as usize]);
                let (dx, dy) = (ei.x - ej.x, ei.y - ej.y);
                let d = (dx * dx + dy * dy).sqrt();
                let radsum = ei.r + ej.r;
                if d >= radsum || d == 0.0 {
                    continue;
                }
                let p = self
                    .materials
                    .pair(ei.material as usize, ej.material as usize);
                let kin = pair_kinematics(ei, ej, dx, dy, dx * dx + dy * dy, d, c.m_eff, p);
                let (mut sx, mut sy, mut m) = (c.sx, c.sy, c.m);
                let f = force_law::<LAW_MIXED, false>(
                    &kin,
                    p,
                    &mut sx,
                    &mut sy,
                    &mut m,
                    self.settings.dt,
                    false,
                    &mut sink,
                );
                let s = (ei.r - 0.5 * (radsum - d)) / d;
                let id = |e: &Elem| self.bodies.user_id[e.body as usize] as usize;
                out.push((id(ei), id(ej), ei.x - dx * s, ei.y - dy * s, f.fx, f.fy));
            }
        }
        out
    }
}
