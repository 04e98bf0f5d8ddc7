//! Snapshots: the whole state of a world (bodies, walls, contact history, lists, counters) as bytes.
//!
//! Continuing from a snapshot is bitwise identical to never stopping, because the neighbour lists, their build
//! reference positions and the forces of the last evaluation are saved too. The format is a little-endian
//! record stream with a magic header, a version and an FNV-1a checksum at the end.

use crate::bodies::{BodySet, BodyState, Elem};
use crate::broadphase::{Contact, NeighborLists, WallContact, NEAR_SKIN};
use crate::error::{DemError, Result};
use crate::material::{ContactModel, Damping, MaterialTable, Stiffness};
use crate::recorders::{Recorder, RecorderKind, Recorders, INTEGER_COLUMNS, WALL_COLUMNS};
use crate::timefn::{Term, TimeFn};
use crate::walls::{build_segments, Motion, Wall};
use crate::world::{EnergyAccount, Settings, World};

const MAGIC: &[u8; 8] = b"DEM2DSNP";
/// Version 2 added the spatial body order (`sort_every`, user ids, next sort step); version 3 replaced the wall
/// history by the recorders (configurations and data). Versions 1 and 2 still load: their wall history becomes
/// the `record_walls_every` recorder.
const VERSION: u32 = 3;

fn fnv1a(data: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in data {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

#[derive(Default)]
struct W(Vec<u8>);

impl W {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn bool(&mut self, v: bool) {
        self.u8(v as u8);
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.f64(x);
        }
    }
    fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.u32(x);
        }
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.0.extend_from_slice(s.as_bytes());
    }
    fn timefn(&mut self, f: &TimeFn) {
        self.u64(f.terms.len() as u64);
        for t in &f.terms {
            match t {
                Term::Constant(c) => {
                    self.u8(0);
                    self.f64(*c);
                }
                Term::PiecewiseLinear { t, v } => {
                    self.u8(1);
                    self.f64s(t);
                    self.f64s(v);
                }
                Term::Sine {
                    amplitude,
                    freq_hz,
                    phase,
                } => {
                    self.u8(2);
                    self.f64(*amplitude);
                    self.f64(*freq_hz);
                    self.f64(*phase);
                }
            }
        }
    }
}

struct R<'a> {
    d: &'a [u8],
    p: usize,
}

fn short() -> DemError {
    DemError::CorruptSnapshot("the data ends early (truncated file?)".into())
}

impl<'a> R<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.p + n > self.d.len() {
            return Err(short());
        }
        let s = &self.d[self.p..self.p + n];
        self.p += n;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn bool(&mut self) -> Result<bool> {
        Ok(self.u8()? != 0)
    }
    fn len(&mut self, item: usize) -> Result<usize> {
        let n = self.u64()? as usize;
        if n.saturating_mul(item) > self.d.len() - self.p {
            return Err(short());
        }
        Ok(n)
    }
    fn f64s(&mut self) -> Result<Vec<f64>> {
        let n = self.len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
    fn u32s(&mut self) -> Result<Vec<u32>> {
        let n = self.len(4)?;
        (0..n).map(|_| self.u32()).collect()
    }
    fn str(&mut self) -> Result<String> {
        let n = self.len(1)?;
        String::from_utf8(self.take(n)?.to_vec())
            .map_err(|_| DemError::CorruptSnapshot("a name is not UTF-8".into()))
    }
    fn timefn(&mut self) -> Result<TimeFn> {
        let n = self.len(1)?;
        let mut terms = Vec::with_capacity(n);
        for _ in 0..n {
            terms.push(match self.u8()? {
                0 => Term::Constant(self.f64()?),
                1 => Term::PiecewiseLinear {
                    t: self.f64s()?,
                    v: self.f64s()?,
                },
                2 => Term::Sine {
                    amplitude: self.f64()?,
                    freq_hz: self.f64()?,
                    phase: self.f64()?,
                },
                k => {
                    return Err(DemError::CorruptSnapshot(format!(
                        "unknown time-function term {k}"
                    )))
                }
            });
        }
        Ok(TimeFn { terms })
    }
}

fn put_model(w: &mut W, m: &Option<ContactModel>) {
    match m {
        None => w.u8(0),
        Some(m) => {
            w.u8(1);
            match m.stiffness {
                Stiffness::Direct { kn, ks } => {
                    w.u8(0);
                    w.f64(kn);
                    w.f64(ks);
                }
                Stiffness::Deformability { emod, kratio } => {
                    w.u8(1);
                    w.f64(emod);
                    w.f64(kratio);
                }
            }
            match m.damping {
                Damping::Critical { beta_n, beta_s } => {
                    w.u8(0);
                    w.f64(beta_n);
                    w.f64(beta_s);
                }
                Damping::MassProportional { gamma_n, gamma_t } => {
                    w.u8(1);
                    w.f64(gamma_n);
                    w.f64(gamma_t);
                }
            }
            w.f64(m.friction);
            w.f64(m.rolling_friction);
            w.bool(m.no_tension);
            w.bool(m.slip_cut);
        }
    }
}

fn get_model(r: &mut R) -> Result<Option<ContactModel>> {
    if r.u8()? == 0 {
        return Ok(None);
    }
    let stiffness = match r.u8()? {
        0 => Stiffness::Direct {
            kn: r.f64()?,
            ks: r.f64()?,
        },
        _ => Stiffness::Deformability {
            emod: r.f64()?,
            kratio: r.f64()?,
        },
    };
    let damping = match r.u8()? {
        0 => Damping::Critical {
            beta_n: r.f64()?,
            beta_s: r.f64()?,
        },
        _ => Damping::MassProportional {
            gamma_n: r.f64()?,
            gamma_t: r.f64()?,
        },
    };
    Ok(Some(ContactModel {
        stiffness,
        damping,
        friction: r.f64()?,
        rolling_friction: r.f64()?,
        no_tension: r.bool()?,
        slip_cut: r.bool()?,
    }))
}

impl World {
    /// Serialise the whole state.
    pub fn snapshot(&self) -> Vec<u8> {
        let mut w = W::default();
        w.0.extend_from_slice(MAGIC);
        w.u32(VERSION);
        let s = &self.settings;
        w.f64(s.dt);
        w.f64(s.gravity[0]);
        w.f64(s.gravity[1]);
        w.f64(s.thickness);
        w.f64(s.skin.unwrap_or(f64::NAN));
        w.bool(s.domain.is_some());
        for v in s.domain.unwrap_or([0.0; 4]) {
            w.f64(v);
        }
        w.f64(s.max_overlap);
        w.bool(s.track_energy);
        w.u64(s.record_walls_every);
        w.u64(s.threads as u64);
        w.u64(s.sort_every);
        // materials
        w.u64(self.materials.names.len() as u64);
        for n in &self.materials.names {
            w.str(n);
        }
        for m in self.materials.models() {
            put_model(&mut w, m);
        }
        // bodies
        let b = &self.bodies;
        w.u64(b.state.len() as u64);
        for s in &b.state {
            for v in [
                s.x, s.y, s.theta, s.vx, s.vy, s.w, s.fx, s.fy, s.torque, s.dtfm, s.dtfi,
            ] {
                w.f64(v);
            }
            w.u8(s.fix);
            w.bool(s.disc);
        }
        for v in [
            &b.mass,
            &b.inertia,
            &b.fix_vx,
            &b.fix_vy,
            &b.fix_w,
            &b.local_damping,
            &b.local_x,
            &b.local_y,
        ] {
            w.f64s(v);
        }
        w.u32s(&b.material);
        w.u32s(&b.elem_start);
        w.u64(b.elems.len() as u64);
        for e in &b.elems {
            for v in [e.x, e.y, e.vx, e.vy, e.w, e.r, e.m] {
                w.f64(v);
            }
            w.u32(e.body);
            w.u32(e.material);
        }
        w.u32s(&b.user_id);
        // walls
        w.u64(self.walls.len() as u64);
        for wall in &self.walls {
            w.u64(wall.vertices0.len() as u64);
            for v in &wall.vertices0 {
                w.f64(v[0]);
                w.f64(v[1]);
            }
            w.bool(wall.closed);
            w.f64(wall.pivot0[0]);
            w.f64(wall.pivot0[1]);
            w.u32(wall.material);
            match &wall.motion {
                Motion::Velocity { vx, vy, omega } => {
                    w.u8(0);
                    w.timefn(vx);
                    w.timefn(vy);
                    w.timefn(omega);
                }
                Motion::Position { x, y, angle } => {
                    w.u8(1);
                    w.timefn(x);
                    w.timefn(y);
                    w.timefn(angle);
                }
                Motion::Servo {
                    axis,
                    target,
                    gain,
                    max_speed,
                    base_vx,
                    base_vy,
                } => {
                    w.u8(2);
                    w.f64(axis[0]);
                    w.f64(axis[1]);
                    w.f64(*target);
                    w.f64(*gain);
                    w.f64(*max_speed);
                    w.timefn(base_vx);
                    w.timefn(base_vy);
                }
            }
            for v in [
                wall.disp[0],
                wall.disp[1],
                wall.angle,
                wall.vel[0],
                wall.vel[1],
                wall.omega,
                wall.force[0],
                wall.force[1],
                wall.moment,
                wall.power,
                wall.work,
                wall.moved_since_build,
            ] {
                w.f64(v);
            }
        }
        // lists
        let l = &self.lists;
        w.u32s(&l.start);
        w.u64(l.contacts.len() as u64);
        for c in &l.contacts {
            for v in [c.sx, c.sy, c.m, c.m_eff] {
                w.f64(v);
            }
            w.u32(c.j);
            w.u32(c.touching);
        }
        w.u64(l.wall_contacts.len() as u64);
        for c in &l.wall_contacts {
            w.u32(c.e);
            w.u32(c.seg);
            for v in [c.sx, c.sy, c.m, c.fx, c.fy, c.t, c.qx, c.qy] {
                w.f64(v);
            }
            w.bool(c.touching);
        }
        w.f64s(&l.ref_x);
        w.f64s(&l.ref_y);
        w.u64(l.builds);
        // counters
        w.u64(self.step);
        w.f64(self.time);
        for v in [
            self.energy.dashpot,
            self.energy.friction,
            self.energy.rolling,
            self.energy.local_damping,
            self.skin,
        ] {
            w.f64(v);
        }
        w.bool(self.forces_valid);
        w.u64(self.next_sort_step);
        // recorders
        let rec = &self.recorders;
        w.u64(rec.slots.len() as u64);
        for slot in &rec.slots {
            w.bool(slot.is_some());
            if let Some(r) = slot {
                w.u8(r.kind.code());
                w.u64(r.every);
                w.bool(r.ids.is_some());
                w.u32s(r.ids.as_deref().unwrap_or(&[]));
                w.f64s(&r.data);
            }
        }
        w.u64(rec.legacy_walls.map_or(u64::MAX, |id| id as u64));
        let h = fnv1a(&w.0);
        w.u64(h);
        w.0
    }

    /// Rebuild a world from [`World::snapshot`] bytes.
    pub fn from_snapshot(data: &[u8]) -> Result<World> {
        if data.len() < 20 || &data[..8] != MAGIC {
            return Err(DemError::CorruptSnapshot(
                "not a dem2d snapshot (bad magic bytes)".into(),
            ));
        }
        let body = &data[..data.len() - 8];
        let stored = u64::from_le_bytes(data[data.len() - 8..].try_into().unwrap());
        if fnv1a(body) != stored {
            return Err(DemError::CorruptSnapshot(
                "checksum mismatch: the file is damaged or truncated".into(),
            ));
        }
        let mut r = R { d: body, p: 8 };
        let version = r.u32()?;
        if !(1..=VERSION).contains(&version) {
            return Err(DemError::CorruptSnapshot(format!(
                "snapshot format version {version}, this engine reads version {VERSION}"
            )));
        }
        let dt = r.f64()?;
        let gravity = [r.f64()?, r.f64()?];
        let thickness = r.f64()?;
        let skin = r.f64()?;
        let has_domain = r.bool()?;
        let dom = [r.f64()?, r.f64()?, r.f64()?, r.f64()?];
        let settings = Settings {
            dt,
            gravity,
            thickness,
            skin: if skin.is_nan() { None } else { Some(skin) },
            domain: if has_domain { Some(dom) } else { None },
            max_overlap: r.f64()?,
            track_energy: r.bool()?,
            record_walls_every: r.u64()?,
            threads: r.u64()? as usize,
            sort_every: if version >= 2 {
                r.u64()?
            } else {
                Settings::default().sort_every
            },
        };
        // a thread count beyond this machine's limit (the snapshot came from a larger one): all cores instead;
        // results do not depend on the thread count
        let settings = match World::new(settings.clone()) {
            Err(DemError::InvalidParameter { name, .. }) if name == "threads" => Settings {
                threads: 0,
                ..settings
            },
            _ => settings,
        };
        let mut world = World::new(settings)
            .map_err(|e| DemError::CorruptSnapshot(format!("settings: {e}")))?;
        let nm = r.len(1)?;
        let names = (0..nm).map(|_| r.str()).collect::<Result<Vec<_>>>()?;
        let models = (0..nm * nm)
            .map(|_| get_model(&mut r))
            .collect::<Result<Vec<_>>>()?;
        world.materials = MaterialTable::from_parts(names, models);
        let mut b = BodySet::default();
        let ns = r.len(90)?;
        for _ in 0..ns {
            let mut v = [0.0; 11];
            for x in v.iter_mut() {
                *x = r.f64()?;
            }
            let [x, y, theta, vx, vy, w, fx, fy, torque, dtfm, dtfi] = v;
            b.state.push(BodyState {
                x,
                y,
                theta,
                vx,
                vy,
                w,
                fx,
                fy,
                torque,
                dtfm,
                dtfi,
                fix: r.u8()?,
                disc: r.bool()?,
            });
        }
        {
            let fields: [&mut Vec<f64>; 8] = [
                &mut b.mass,
                &mut b.inertia,
                &mut b.fix_vx,
                &mut b.fix_vy,
                &mut b.fix_w,
                &mut b.local_damping,
                &mut b.local_x,
                &mut b.local_y,
            ];
            for f in fields {
                *f = r.f64s()?;
            }
        }
        b.material = r.u32s()?;
        b.elem_start = r.u32s()?;
        let ne = r.len(64)?;
        for _ in 0..ne {
            b.elems.push(Elem {
                x: r.f64()?,
                y: r.f64()?,
                vx: r.f64()?,
                vy: r.f64()?,
                w: r.f64()?,
                r: r.f64()?,
                m: r.f64()?,
                body: r.u32()?,
                material: r.u32()?,
            });
        }
        let nbody = b.state.len();
        b.user_id = if version >= 2 {
            r.u32s()?
        } else {
            (0..nbody as u32).collect()
        };
        if b.user_id.len() != nbody {
            return Err(DemError::CorruptSnapshot(
                "inconsistent body array lengths".into(),
            ));
        }
        b.stored = vec![u32::MAX; nbody];
        for (k, &u) in b.user_id.iter().enumerate() {
            match b.stored.get_mut(u as usize) {
                Some(slot) if *slot == u32::MAX => *slot = k as u32,
                _ => {
                    return Err(DemError::CorruptSnapshot(
                        "the body ids are not a permutation".into(),
                    ))
                }
            }
        }
        // a world without bodies has no element ranges at all (not even the leading 0)
        let starts = if nbody == 0 && b.elem_start.is_empty() {
            1
        } else {
            b.elem_start.len()
        };
        if [
            b.inertia.len(),
            b.fix_vx.len(),
            b.fix_vy.len(),
            b.fix_w.len(),
            b.mass.len(),
            b.local_damping.len(),
            b.material.len(),
        ]
        .iter()
        .any(|&l| l != nbody)
            || starts != nbody + 1
            || b.local_x.len() != ne
            || b.local_y.len() != ne
        {
            return Err(DemError::CorruptSnapshot(
                "inconsistent body array lengths".into(),
            ));
        }
        b.n_clumps = b.state.iter().filter(|s| !s.disc).count();
        b.damped = b.local_damping.iter().any(|&a| a > 0.0);
        world.bodies = b;
        let nw = r.len(1)?;
        for _ in 0..nw {
            let nv = r.len(16)?;
            let vertices = (0..nv)
                .map(|_| Ok([r.f64()?, r.f64()?]))
                .collect::<Result<Vec<_>>>()?;
            let closed = r.bool()?;
            let pivot = [r.f64()?, r.f64()?];
            let material = r.u32()?;
            let motion = match r.u8()? {
                0 => Motion::Velocity {
                    vx: r.timefn()?,
                    vy: r.timefn()?,
                    omega: r.timefn()?,
                },
                1 => Motion::Position {
                    x: r.timefn()?,
                    y: r.timefn()?,
                    angle: r.timefn()?,
                },
                _ => Motion::Servo {
                    axis: [r.f64()?, r.f64()?],
                    target: r.f64()?,
                    gain: r.f64()?,
                    max_speed: r.f64()?,
                    base_vx: r.timefn()?,
                    base_vy: r.timefn()?,
                },
            };
            let mut wall = Wall::new(vertices, closed, Some(pivot), material, motion)
                .map_err(|e| DemError::CorruptSnapshot(format!("wall: {e}")))?;
            wall.disp = [r.f64()?, r.f64()?];
            wall.angle = r.f64()?;
            wall.vel = [r.f64()?, r.f64()?];
            wall.omega = r.f64()?;
            wall.force = [r.f64()?, r.f64()?];
            wall.moment = r.f64()?;
            wall.power = r.f64()?;
            wall.work = r.f64()?;
            wall.moved_since_build = r.f64()?;
            world.walls.push(wall);
        }
        let mut l = NeighborLists {
            start: r.u32s()?,
            ..Default::default()
        };
        let nc = r.len(40)?;
        for _ in 0..nc {
            l.contacts.push(Contact {
                sx: r.f64()?,
                sy: r.f64()?,
                m: r.f64()?,
                m_eff: r.f64()?,
                j: r.u32()?,
                touching: r.u32()?,
            });
        }
        let nwc = r.len(8)?;
        for _ in 0..nwc {
            l.wall_contacts.push(WallContact {
                e: r.u32()?,
                seg: r.u32()?,
                sx: r.f64()?,
                sy: r.f64()?,
                m: r.f64()?,
                fx: r.f64()?,
                fy: r.f64()?,
                t: r.f64()?,
                qx: r.f64()?,
                qy: r.f64()?,
                touching: r.bool()?,
            });
        }
        l.ref_x = r.f64s()?;
        l.ref_y = r.f64s()?;
        l.builds = r.u64()?;
        if l.start.last().map_or(0, |&e| e as usize) != l.contacts.len()
            || l.start.first().is_some_and(|&s| s != 0)
            || l.start.windows(2).any(|w| w[0] > w[1])
        {
            return Err(DemError::CorruptSnapshot(
                "inconsistent contact list".into(),
            ));
        }
        l.derive_owner();
        world.lists = l;
        world.step = r.u64()?;
        world.time = r.f64()?;
        world.energy = EnergyAccount {
            dashpot: r.f64()?,
            friction: r.f64()?,
            rolling: r.f64()?,
            local_damping: r.f64()?,
        };
        world.skin = r.f64()?;
        world.forces_valid = r.bool()?;
        let old_history = if version < 3 { Some(r.f64s()?) } else { None };
        world.next_sort_step = if version >= 2 { r.u64()? } else { world.step };
        world.recorders = match old_history {
            Some(h) => legacy_recorders(&world, &h),
            None => read_recorders(&mut r, nbody)?,
        };
        world.recorders.refresh_due(world.step);
        if r.p != body.len() {
            return Err(DemError::CorruptSnapshot(
                "trailing bytes after the last record".into(),
            ));
        }
        world.materials.derive(world.settings.thickness);
        world.segments = build_segments(&mut world.walls);
        check_consistency(&world)
            .map_err(|why| DemError::CorruptSnapshot(format!("inconsistent state: {why}")))?;
        // derived from the element ranges and the list, so only once they are known to be sound
        world.derive_element_facts();
        if world.lists.builds > 0 {
            world
                .lists
                .rebuild_near(&world.bodies.elems, NEAR_SKIN * world.skin);
        }
        Ok(world)
    }
}

fn read_recorders(r: &mut R, nbody: usize) -> Result<Recorders> {
    let bad = |why: &str| DemError::CorruptSnapshot(format!("recorders: {why}"));
    let mut rec = Recorders::new();
    let n = r.len(1)?;
    for _ in 0..n {
        if !r.bool()? {
            rec.slots.push(None);
            continue;
        }
        let kind = RecorderKind::from_code(r.u8()?).ok_or_else(|| bad("unknown kind"))?;
        let every = r.u64()?;
        let has_ids = r.bool()?;
        let ids = r.u32s()?;
        if ids.iter().any(|&i| i as usize >= nbody) {
            return Err(bad("a body id out of range"));
        }
        let data = r.f64s()?;
        let nc = kind.columns().len();
        if data.len() % nc != 0 {
            return Err(bad("a table with a partial row"));
        }
        let counts: Vec<usize> = (0..nc)
            .filter(|&c| INTEGER_COLUMNS.contains(&kind.columns()[c]))
            .collect();
        if data.chunks(nc).any(|row| {
            counts.iter().any(|&c| {
                !(row[c] >= 0.0 && row[c] <= 9.007_199_254_740_992e15 && row[c].fract() == 0.0)
            })
        }) {
            return Err(bad(
                "a step, id or count that is not a non-negative integer",
            ));
        }
        rec.slots.push(Some(Recorder {
            kind,
            every,
            ids: has_ids.then_some(ids),
            data,
        }));
    }
    let legacy = r.u64()?;
    if legacy != u64::MAX {
        match rec.slots.get(legacy as usize) {
            Some(Some(x)) if x.kind == RecorderKind::Walls => {
                rec.legacy_walls = Some(legacy as usize)
            }
            _ => return Err(bad("the wall-history recorder is not a walls recorder")),
        }
    }
    Ok(rec)
}

/// The wall history of a version 1-2 snapshot (per record and wall t, fx, fy, moment, power, work, dx, dy,
/// angle; only the walls existing at each record, in id order) as the `record_walls_every` recorder. A record
/// is a run of rows with the same time; step, reference point and velocities come from the time step, the
/// wall's start pivot and nothing (NaN) respectively.
fn legacy_recorders(world: &World, history: &[f64]) -> Recorders {
    let mut rec = Recorders::new();
    let every = world.settings.record_walls_every;
    if every == 0 && history.is_empty() {
        return rec;
    }
    let nw = world.walls.len().max(1);
    let mut data = Vec::with_capacity(history.len() / 9 * WALL_COLUMNS.len());
    let (mut prev_t, mut k) = (f64::NAN, 0usize);
    for row in history.chunks_exact(9) {
        let [t, fx, fy, moment, power, work, dx, dy, angle] = row.try_into().unwrap();
        k = if t == prev_t && k + 1 < nw { k + 1 } else { 0 };
        prev_t = t;
        let p0 = world.walls.get(k).map_or([f64::NAN; 2], |w| w.pivot0);
        let step = (t / world.settings.dt).round();
        let nan = f64::NAN;
        data.extend_from_slice(&[
            t,
            step,
            k as f64,
            fx,
            fy,
            moment,
            power,
            work,
            p0[0] + dx,
            p0[1] + dy,
            dx,
            dy,
            angle,
            nan,
            nan,
            nan,
        ]);
    }
    let id = rec.push(
        Recorder {
            kind: RecorderKind::Walls,
            every,
            ids: None,
            data,
        },
        world.step,
    );
    rec.legacy_walls = Some(id);
    rec
}

/// The indices a snapshot holds all point where the step expects them (the checksum only catches accidents):
/// element ranges, bodies, materials, list partners and wall segments.
fn check_consistency(w: &World) -> std::result::Result<(), &'static str> {
    let b = &w.bodies;
    let (nb, ne, nm, nseg) = (b.n_bodies(), b.n_elems(), w.materials.n(), w.segments.len());
    let no_bodies = nb == 0 && ne == 0; // then there are no element ranges either
    if !no_bodies
        && (b.elem_start.first() != Some(&0)
            || b.elem_start.last().map(|&e| e as usize) != Some(ne))
    {
        return Err("element ranges");
    }
    for k in 0..nb {
        let r = b.elems_of(k);
        if r.is_empty() || r.end > ne || b.material[k] as usize >= nm {
            return Err("element ranges or body materials");
        }
        let disc = r.len() == 1 && b.local_x[r.start] == 0.0 && b.local_y[r.start] == 0.0;
        if b.state[k].disc != disc {
            return Err("disc flags");
        }
        if r.clone()
            .any(|e| b.elems[e].body as usize != k || b.elems[e].material as usize >= nm)
        {
            return Err("element owners or materials");
        }
    }
    if w.walls.iter().any(|x| x.material as usize >= nm) {
        return Err("wall materials");
    }
    let l = &w.lists;
    if !l.start.is_empty() && l.start.len() != ne + 1 {
        return Err("contact list length");
    }
    for i in 0..l.start.len().saturating_sub(1) {
        let mut prev = i as u32;
        for c in &l.contacts[l.start[i] as usize..l.start[i + 1] as usize] {
            if c.j <= prev || c.j as usize >= ne {
                return Err("contact list partners");
            }
            prev = c.j;
        }
    }
    if l.wall_contacts
        .iter()
        .any(|c| c.e as usize >= ne || c.seg as usize >= nseg)
        || l.wall_contacts
            .windows(2)
            .any(|p| (p[0].e, p[0].seg) >= (p[1].e, p[1].seg))
    {
        return Err("wall contact list");
    }
    if l.ref_x.len() != l.ref_y.len() || (l.ref_x.len() != ne && l.builds > 0 && w.forces_valid) {
        return Err("list reference positions");
    }
    if w.forces_valid && (l.start.len() != ne + 1 || l.builds == 0) {
        return Err("lists of a world marked ready");
    }
    Ok(())
}
