//! GRAINS granular test bed: a Rapier 3-D particle bed, a kinematic probe, a virtual F/T sensor
//! and buried objects.
//!
//! The force the probe feels comes from Rapier's contact impulses on the probe's contact pairs
//! (normal and tangent), summed over the physics steps of one 16 ms sample and divided by the
//! sample's duration: never from a formula of the probe–object gap. The gap is reported only as
//! ground truth.
//!
//! Flow: [`SettledBed::settle`] pours and settles a bed once (the expensive part; cache it),
//! [`ProbeRun::new`] builds a fresh world from the settled grains, inserts the probe, and
//! [`ProbeRun::advance`] moves it one 62.5 Hz sample along a path and returns the reading.
//!
//! Coordinates: x, y from the bed's corner, z up from the floor, metres, seconds, newtons.

mod bed;
pub mod material;
pub mod object;
pub mod rng;
pub mod threads;

pub use bed::probe::{ProbeRun, RunOptions, SampleReading};
pub use bed::{
    BedSpec, Grain, RollingTally, SettledBed, SimSettings, Slump, MAX_OMEGA_H, PROBE_DIAMETER_M, PROBE_LENGTH_M,
    SAMPLE_RATE_HZ,
};
pub use material::{ClumpShape, GrainShape, Material, SHAPE_LIBRARY_SIZE};
pub use object::{ObjectShape, ObjectSpec, PlacedObject};
pub use threads::{set_threads, threads};

/// Everything that can go wrong building or driving a bed: bad input, or an interruption.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TestbedError {
    /// A material name that is not a preset.
    #[error("unknown material {name:?}; choose one of \"sand\", \"cat_litter\", \"cassia_seed\", \"soybean\"")]
    UnknownMaterial {
        /// The name given.
        name: String,
    },
    /// A material field out of range.
    #[error("invalid material: {what}")]
    InvalidMaterial {
        /// What is wrong.
        what: String,
    },
    /// A bad bed size or fill height.
    #[error("invalid bed: {what}")]
    InvalidBed {
        /// What is wrong.
        what: String,
    },
    /// An object that does not fit the bed, or with bad sizes.
    #[error("invalid object {index}: {what}")]
    InvalidObject {
        /// Index of the object in the list given.
        index: usize,
        /// What is wrong.
        what: String,
    },
    /// A probe depth the bed cannot hold.
    #[error("invalid probe depth {depth_m} m: {what}")]
    InvalidDepth {
        /// The depth given.
        depth_m: f64,
        /// What is wrong.
        what: String,
    },
    /// A path point that is NaN/Inf or outside the bed.
    #[error("invalid path point {index} ({x}, {y}): {what}")]
    InvalidPath {
        /// Sample index in the path (0 = start point).
        index: usize,
        /// x, m.
        x: f64,
        /// y, m.
        y: f64,
        /// What is wrong.
        what: String,
    },
    /// The caller asked to stop (see [`SettledBed::settle_with`]).
    #[error("interrupted")]
    Interrupted,
    /// Another bad run option.
    #[error("invalid option: {what}")]
    InvalidOption {
        /// What is wrong.
        what: String,
    },
}
