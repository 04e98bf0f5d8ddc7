//! dem2d: a native-2D discrete-element engine.
//!
//! Discs and rigid clumps of discs (pebbles), linear spring-dashpot contacts with Coulomb friction and PFC-style
//! rolling resistance, polyline walls with prescribed or servo-controlled kinematics, a cell grid with Verlet
//! skin, velocity Verlet integration, rayon threads with thread-count-independent results, energy bookkeeping,
//! and bitwise snapshots. SI units throughout; bodies have the out-of-plane thickness `Settings::thickness`.

pub mod bodies;
pub mod broadphase;
pub mod contact;
pub mod error;
pub mod generate;
pub mod material;
mod pair_batch;
pub mod recorders;
pub mod snapshot;
mod team;
pub mod timefn;
pub mod walls;
pub mod world;

pub use bodies::{FIX_ROT, FIX_X, FIX_Y};
pub use error::{DemError, Result};
pub use material::{ContactModel, Damping, Stiffness};
pub use recorders::{Recorder, RecorderKind, Recorders};
pub use timefn::{Term, TimeFn};
pub use walls::Motion;
pub use world::{EnergyAccount, Settings, StageTimers, World};
