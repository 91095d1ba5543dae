//! Writers of a run's outputs (spec/files.md): `samples.csv`, `metrics.json`, and
//! `run.mcap`, the recording Foxglove opens with no setup.

mod error;
pub mod files;
pub mod live;
mod mcap_file;
mod metrics_json;
mod mission_csv;
pub mod plot;
mod samples;
pub mod scene;
mod trace;

pub use error::RecordError;
pub use mcap_file::McapRecorder;
pub use metrics_json::{MetricsFile, write_metrics_json};
pub use mission_csv::{MISSION_COLUMNS, MissionCsv};
pub use samples::SamplesCsv;
pub use trace::{PhaseChange, Trace, TraceRecorder};

/// Small scenarios for the writers' unit tests.
#[cfg(test)]
pub(crate) mod testing {
    use sans_engine::Scenario;

    /// `count` point robots dispersing from a random start on the flat field, 1 s at
    /// 0.1 s steps (11 samples).
    pub fn dispersing(count: usize) -> Scenario {
        dispersing_with(count, "")
    }

    /// [`dispersing`] with `extra` tables (the real world's) appended.
    pub fn dispersing_with(count: usize, extra: &str) -> Scenario {
        let flat = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fields/flat.toml");
        let text = format!(
            "name = \"unit\"\nduration_s = 1.0\ndt_s = 0.1\nseed = 7\n[field]\npath = \"{flat}\"\n\
             [swarm]\ncount = {count}\nspeed_mps = 1.0\ncomm_range_m = 5.0\navoid_range_m = 2.0\n\
             [initial]\nkind = \"random\"\nbox = [40.0, 60.0, 40.0, 60.0]\n[[behavior]]\nkind = \"disperse\"\n{extra}"
        );
        Scenario::from_text("unit.toml".as_ref(), &text, &sans_behavior::Registry::builtin()).unwrap()
    }

    /// A fresh folder under the system's temporary one.
    pub fn folder(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("sans-record-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }
}
