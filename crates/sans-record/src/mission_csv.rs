//! `mission.csv`: a mission's changes of phase and the marks they made
//! (docs/missions.md).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use sans_engine::{Held, Observer, OutputError, Sample};

use crate::RecordError;

/// mission.csv's columns, in order.
pub const MISSION_COLUMNS: [&str; 6] = ["t_s", "step", "from", "to", "mark_x_m", "mark_y_m"];

/// `mission.csv`: one row for the start (`from` empty) and one per change of phase,
/// phases by name, the mark's cells empty where the phase left made none. Every change
/// is written, whatever `--record every=K` keeps of the samples.
pub struct MissionCsv<'s> {
    path: PathBuf,
    scenario: Held<'s>,
    writer: csv::Writer<BufWriter<File>>,
    error: Option<RecordError>,
}

impl<'s> MissionCsv<'s> {
    /// Creates the file and writes the header.
    pub fn create(path: &Path, scenario: impl Into<Held<'s>>) -> Result<Self, RecordError> {
        let scenario = scenario.into();
        let file = File::create(path).map_err(|e| RecordError::new(path, e))?;
        let mut writer = csv::Writer::from_writer(BufWriter::new(file));
        writer.write_record(MISSION_COLUMNS).map_err(|e| RecordError::new(path, e))?;
        Ok(Self { path: path.to_path_buf(), scenario, writer, error: None })
    }

    /// Flushes the file; reports the first write error of the run, if any.
    pub fn finish(mut self) -> Result<(), RecordError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.writer.flush().map_err(|e| RecordError::new(&self.path, e))
    }

    fn name(&self, phase: usize) -> &str {
        self.scenario.mission.phases.get(phase).map_or("", |p| p.name.as_str())
    }
}

impl MissionCsv<'_> {
    fn record(&mut self, s: &Sample<'_>) {
        if self.error.is_some() {
            return;
        }
        let mut rows = Vec::new();
        if s.k == 0 {
            let first = self.name(s.change.map_or(s.phase.unwrap_or(0), |c| c.from)).to_string();
            rows.push([s.time_s.to_string(), "0".to_string(), String::new(), first, String::new(), String::new()]);
        }
        if let Some(c) = s.change {
            let (x, y) = c.mark.map_or((String::new(), String::new()), |m| (m[0].to_string(), m[1].to_string()));
            let (from, to) = (self.name(c.from).to_string(), self.name(c.to).to_string());
            rows.push([s.time_s.to_string(), s.k.to_string(), from, to, x, y]);
        }
        for row in rows {
            if let Err(e) = self.writer.write_record(&row) {
                self.error = Some(RecordError::new(&self.path, e));
                return;
            }
        }
    }

    /// The first write error, which stops the run.
    fn status(&self) -> Result<(), OutputError> {
        self.error.as_ref().map_or(Ok(()), |e| Err(OutputError(e.to_string())))
    }
}

impl Observer for MissionCsv<'_> {
    fn observe(&mut self, s: &Sample<'_>) -> Result<(), OutputError> {
        self.record(s);
        self.status()
    }

    fn wants_samples(&self) -> bool {
        false
    }

    /// It never reads the neighbour lists.
    fn reads_neighbor_lists(&self) -> bool {
        false
    }
}
