//! Step-periodic recorders: time series sampled by the engine itself, so that what is recorded does not depend
//! on how often the caller runs the engine.
//!
//! A recorder of period `every` takes one record at the end of every step `n` with `n % every == 0` (after the
//! second half kick, so velocities are the full-step ones), whatever the lengths of the `World::run` calls.
//! Each record appends rows of fixed columns to a flat `f64` table (row-major); integer columns (step, wall,
//! body) are stored exactly as floats. The kinds and their columns:
//!
//! * `walls`, one row per wall that exists at the record: [`WALL_COLUMNS`];
//! * `energy`, one row: [`ENERGY_COLUMNS`] (the dissipated terms are NaN while `track_energy` is off);
//! * `contacts`, one row: [`CONTACT_COLUMNS`];
//! * `bodies`, one row per body (all bodies existing at the record, or a given list of ids): [`BODY_COLUMNS`].
//!
//! Bodies are always named by the ids users see, never by their storage index.

use crate::error::{invalid, Result};

pub const WALL_COLUMNS: &[&str] = &[
    "t", "step", "wall", "fx", "fy", "moment", "power", "work", "x", "y", "dx", "dy", "angle",
    "vx", "vy", "omega",
];
pub const ENERGY_COLUMNS: &[&str] = &[
    "t",
    "step",
    "kinetic_translational",
    "kinetic_rotational",
    "potential",
    "elastic",
    "dissipated_dashpot",
    "dissipated_friction",
    "dissipated_rolling",
    "dissipated_local_damping",
    "wall_work",
];
pub const CONTACT_COLUMNS: &[&str] = &[
    "t",
    "step",
    "particle_contacts",
    "wall_contacts",
    "coordination",
];
pub const BODY_COLUMNS: &[&str] = &["t", "step", "body", "x", "y", "theta", "vx", "vy", "omega"];
/// Columns holding integers (steps, ids, counts), stored exactly as floats.
pub const INTEGER_COLUMNS: &[&str] =
    &["step", "wall", "body", "particle_contacts", "wall_contacts"];

/// What a recorder samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecorderKind {
    Walls,
    Energy,
    Contacts,
    Bodies,
}

impl RecorderKind {
    pub fn parse(name: &str) -> Result<Self> {
        Ok(match name {
            "walls" => Self::Walls,
            "energy" => Self::Energy,
            "contacts" => Self::Contacts,
            "bodies" => Self::Bodies,
            _ => {
                return Err(invalid(
                    "recorder kind",
                    format!("{name:?}"),
                    "one of \"walls\", \"energy\", \"contacts\", \"bodies\"",
                ))
            }
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Walls => "walls",
            Self::Energy => "energy",
            Self::Contacts => "contacts",
            Self::Bodies => "bodies",
        }
    }

    pub fn columns(self) -> &'static [&'static str] {
        match self {
            Self::Walls => WALL_COLUMNS,
            Self::Energy => ENERGY_COLUMNS,
            Self::Contacts => CONTACT_COLUMNS,
            Self::Bodies => BODY_COLUMNS,
        }
    }

    pub(crate) fn code(self) -> u8 {
        match self {
            Self::Walls => 0,
            Self::Energy => 1,
            Self::Contacts => 2,
            Self::Bodies => 3,
        }
    }

    pub(crate) fn from_code(c: u8) -> Option<Self> {
        [Self::Walls, Self::Energy, Self::Contacts, Self::Bodies]
            .get(c as usize)
            .copied()
    }
}

/// One recorder: its configuration and the rows recorded so far.
#[derive(Clone, Debug, PartialEq)]
pub struct Recorder {
    pub kind: RecorderKind,
    /// Record at the end of every step n with n % every == 0 (0: paused, used by the `record_walls_every`
    /// recorder when that setting is 0).
    pub every: u64,
    /// Bodies recorder: the user ids to record (None: every body existing at the record).
    pub ids: Option<Vec<u32>>,
    pub(crate) data: Vec<f64>,
}

impl Recorder {
    pub fn columns(&self) -> &'static [&'static str] {
        self.kind.columns()
    }
    /// The recorded rows, row-major, `columns().len()` values per row.
    pub fn data(&self) -> &[f64] {
        &self.data
    }
    pub fn rows(&self) -> usize {
        self.data.len() / self.columns().len()
    }
    /// Drop the rows recorded so far (recording continues).
    pub fn clear(&mut self) {
        self.data.clear();
    }
    fn due_after(&self, step: u64) -> u64 {
        step.checked_div(self.every)
            .map_or(u64::MAX, |q| q.saturating_add(1).saturating_mul(self.every))
    }
}

/// The recorders of a world, by id (ids of removed recorders are not reused).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recorders {
    pub(crate) slots: Vec<Option<Recorder>>,
    /// The recorder behind `Settings::record_walls_every` and `World::wall_history`, if any.
    pub(crate) legacy_walls: Option<usize>,
    /// First step after the current one at which some recorder records (u64::MAX: none); derived.
    pub(crate) due: u64,
}

impl Recorders {
    pub(crate) fn new() -> Self {
        Self {
            due: u64::MAX,
            ..Default::default()
        }
    }

    pub fn get(&self, id: usize) -> Result<&Recorder> {
        self.slots
            .get(id)
            .and_then(|s| s.as_ref())
            .ok_or_else(|| self.no_such(id))
    }

    pub(crate) fn get_mut(&mut self, id: usize) -> Result<&mut Recorder> {
        let err = self.no_such(id);
        self.slots.get_mut(id).and_then(|s| s.as_mut()).ok_or(err)
    }

    fn no_such(&self, id: usize) -> crate::error::DemError {
        let live: Vec<String> = self.iter().map(|(i, _)| i.to_string()).collect();
        invalid(
            "recorder",
            id,
            &format!("an existing recorder id (now: [{}])", live.join(", ")),
        )
    }

    /// Live recorders with their ids.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &Recorder)> {
        self.slots
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.as_ref().map(|r| (i, r)))
    }

    pub(crate) fn push(&mut self, r: Recorder, step: u64) -> usize {
        self.slots.push(Some(r));
        self.refresh_due(step);
        self.slots.len() - 1
    }

    pub(crate) fn remove(&mut self, id: usize, step: u64) -> Result<()> {
        self.get(id)?;
        self.slots[id] = None;
        if self.legacy_walls == Some(id) {
            self.legacy_walls = None;
        }
        self.refresh_due(step);
        Ok(())
    }

    /// Recompute the next recording step after `step`.
    pub(crate) fn refresh_due(&mut self, step: u64) {
        self.due = self
            .iter()
            .map(|(_, r)| r.due_after(step))
            .min()
            .unwrap_or(u64::MAX);
    }
}
