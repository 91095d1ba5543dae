//! Behaviours for SANS (thesis chapter 3), composed as trait objects.
//!
//! Each behaviour turns a read-only [`SwarmView`] into one world-frame vector for robot
//! `i`; the engine weights each (gain, optional normalisation) and adds them up in the
//! order the scenario lists them, after obstacle avoidance. The [`Registry`] maps a
//! scenario's `kind = "..."` to a constructor.
//!
//! Adding a behaviour is one new file (a type implementing [`Behavior`] and a
//! `build` function reading its keys) and one line in [`Registry::builtin`], or a call
//! to [`Registry::register`] from outside this crate.

mod align;
mod attract;
mod avoid;
mod avoid_adaptive;
mod avoid_marks;
mod behavior;
pub mod blocks;
pub mod cluster;
mod cohere;
mod contour;
mod disperse;
mod find_max;
mod find_min;
pub mod fit;
mod front;
mod goto;
mod heading;
mod momentum;
pub mod msun;
pub mod random;
mod records;
mod registry;
pub mod ridge;
mod saddle;
mod stay_within;
pub mod sums;
mod trench;
mod wander;

pub use align::Align;
pub use attract::Attract;
pub use avoid::Avoid;
pub use avoid_adaptive::AvoidAdaptive;
pub use avoid_marks::AvoidMarks;
pub use behavior::{
    Behavior, CHUNK_ROBOTS, Cause, Decide, Describe, Failure, Failures, Feature, Goal, Needs, Neighbor, NeighborChunk,
    NeighborIter, Neighbors, Records, Space, SwarmFacts, SwarmView, Weighting, minimum_image, normalized, sqrt_below,
};
pub use cluster::Cluster;
pub use cohere::Cohere;
pub use contour::{AdaptiveContour, Band, Contour, Turn};
pub use disperse::Disperse;
pub use find_max::FindMax;
pub use find_min::FindMin;
pub use front::Front;
pub use goto::GoTo;
pub use heading::Heading;
pub use momentum::Momentum;
pub use registry::{Configured, Constructor, Registry};
pub use ridge::Ridge;
pub use saddle::Saddle;
pub use stay_within::StayWithin;
pub use wander::Wander;
