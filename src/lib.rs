//! SANS, the Swarm Adaptive Navigation Simulator: the facade over its crates and the
//! library behind the `sans` command.
//!
//! Robots that each know only their neighbours' positions and scalar-field readings
//! find a field's extrema and follow its contours by stacking simple behaviours
//! (Metzger 2019, "Swarm-Based Techniques for Adaptive Navigation Primitives").
//!
//! ```
//! use sans::{Scenario, run};
//! let scenario = Scenario::load("scenarios/find_max_source.toml".as_ref()).unwrap();
//! let metrics = run::metrics_only(&scenario).unwrap();
//! assert_eq!(metrics.success, Some(true));
//! ```

pub use sans_run as run;

pub use sans_behavior as behavior;
pub use sans_config as config;
pub use sans_engine as engine;
pub use sans_field as field;
pub use sans_metrics as metrics;
pub use sans_record as record;
pub use sans_robot as robot;
pub use sans_studio as studio;
pub use sans_sweep as sweep;

pub use sans_engine::{Controller, Scenario, Simulation};
pub use sans_field::Field;
pub use sans_metrics::Metrics;

/// The version written into every output.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
