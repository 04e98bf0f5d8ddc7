//! Errors of the engine. Every message names what is wrong and, where it helps, how to fix it.

use std::fmt;

/// Why a step or a setup call failed.
#[derive(Clone, Debug, PartialEq)]
pub enum DemError {
    /// A parameter is out of its valid range (name, value, what is allowed).
    InvalidParameter {
        name: String,
        value: String,
        expected: String,
    },
    /// A pair of materials meets without contact properties.
    MissingContactModel { a: String, b: String },
    /// The time step exceeds the critical estimate.
    UnsafeTimeStep { dt: f64, critical: f64, body: usize },
    /// A non-finite position, velocity or force.
    NonFinite {
        step: u64,
        body: usize,
        what: &'static str,
    },
    /// Overlap beyond the allowed fraction of the guard radius (see `Settings::max_overlap`).
    RunawayOverlap {
        step: u64,
        body_a: usize,
        body_b: Option<usize>,
        wall: Option<usize>,
        overlap_ratio: f64,
    },
    /// A body left the simulation domain.
    EscapedDomain {
        step: u64,
        body: usize,
        x: f64,
        y: f64,
    },
    /// A body (or a wall) moved farther in one step than the smallest element radius, so contacts could be
    /// missed: it could pass through a wall or another body unnoticed.
    Tunnelling {
        step: u64,
        body: Option<usize>,
        wall: Option<usize>,
        displacement: f64,
        radius: f64,
    },
    /// An unexpected failure inside the engine (a bug): the state of the world may be inconsistent.
    Internal { step: u64, cause: String },
    /// A snapshot could not be read.
    CorruptSnapshot(String),
    /// Generation could not place all bodies.
    PlacementFailed {
        placed: usize,
        requested: usize,
        radius: f64,
        attempts: usize,
    },
}

impl fmt::Display for DemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DemError::InvalidParameter { name, value, expected } => {
                write!(f, "invalid {name} = {value}: expected {expected}")
            }
            DemError::MissingContactModel { a, b } => write!(
                f,
                "no contact properties for the material pair ({a}, {b}): define them (set_contact) before running"
            ),
            DemError::UnsafeTimeStep { dt, critical, body } => write!(
                f,
                "time step {dt:.4e} s exceeds the critical estimate {critical:.4e} s (body {body}): \
                 use a smaller dt, e.g. the recommended 0.2 x critical = {:.4e} s",
                0.2 * critical
            ),
            DemError::NonFinite { step, body, what } => write!(
                f,
                "step {step}: body {body} has a non-finite {what}; the run is unstable (reduce dt or check the input)"
            ),
            DemError::RunawayOverlap { step, body_a, body_b, wall, overlap_ratio } => {
                let (other, of) = match (body_b, wall) {
                    (Some(b), _) => (format!("body {b}"), "the smaller body's radius, a clump's largest pebble"),
                    (None, Some(w)) => (format!("wall {w}"), "the element's radius"),
                    _ => ("?".to_string(), "the radius"),
                };
                write!(
                    f,
                    "step {step}: runaway overlap between body {body_a} and {other} ({:.0} % of {of}); \
                     the contact stiffness is too low for the load or dt is too large",
                    overlap_ratio * 100.0
                )
            }
            DemError::EscapedDomain { step, body, x, y } => write!(
                f,
                "step {step}: body {body} left the domain at ({x:.6e}, {y:.6e}) m; enlarge the domain or close the walls"
            ),
            DemError::Tunnelling { step, body, wall, displacement, radius } => {
                let (who, fix) = match (body, wall) {
                    (Some(b), _) => (format!("body {b}"), "reduce dt or check the velocities given to the bodies"),
                    (None, Some(w)) => (format!("wall {w}"), "reduce dt or the wall's speed"),
                    _ => ("?".to_string(), "reduce dt"),
                };
                write!(
                    f,
                    "step {step}: {who} moved {displacement:.3e} m in one step, more than the smallest element radius \
                     {radius:.3e} m, so it could pass through a wall or another body unnoticed (tunnelling): {fix}"
                )
            }
            DemError::Internal { step, cause } => write!(
                f,
                "step {step}: internal engine error ({cause}); the world may be inconsistent: reload the last \
                 snapshot, and please report this with the scene"
            ),
            DemError::CorruptSnapshot(why) => write!(f, "corrupt or incompatible snapshot: {why}"),
            DemError::PlacementFailed { placed, requested, radius, attempts } => write!(
                f,
                "placed only {placed} of {requested} bodies: no free spot for radius {radius:.4e} m after {attempts} attempts; \
                 enlarge the region or ask for fewer bodies"
            ),
        }
    }
}

impl std::error::Error for DemError {}

pub type Result<T> = std::result::Result<T, DemError>;

pub(crate) fn invalid(name: &str, value: impl fmt::Display, expected: &str) -> DemError {
    DemError::InvalidParameter {
        name: name.to_string(),
        value: value.to_string(),
        expected: expected.to_string(),
    }
}
