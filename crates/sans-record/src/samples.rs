use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use sans_engine::{Observer, OutputError, Sample};

use crate::RecordError;

/// samples.csv's columns, in order (spec/files.md).
pub const COLUMNS: [&str; 9] =
    ["t_s", "robot", "x_m", "y_m", "heading_rad", "value", "bearing_rad", "reading", "working"];

/// The column a mission's samples add after [`COLUMNS`].
pub const PHASE_COLUMN: &str = "phase";

/// `samples.csv`: `t_s,robot,x_m,y_m,heading_rad,value,bearing_rad,reading,working`, one
/// row per robot per kept sample (every `every`-th), in robot order, floats in shortest
/// round-trip form; `value` is the true field value, `reading` what the robot's
/// behaviours used (through the `[sensor]` model, held once it failed), `working` 1 or 0;
/// in a mission (docs/missions.md) a last column, `phase`, the index of the phase whose
/// behaviours decided the sample.
pub struct SamplesCsv {
    path: PathBuf,
    every: usize,
    phase: bool,
    writer: csv::Writer<BufWriter<File>>,
    error: Option<RecordError>,
}

impl SamplesCsv {
    /// Creates the file and writes the header.
    pub fn create(path: &Path, every: usize) -> Result<Self, RecordError> {
        Self::create_for(path, every, false)
    }

    /// Like [`SamplesCsv::create`], with the `phase` column when `phase` is set (a
    /// mission's samples).
    pub fn create_for(path: &Path, every: usize, phase: bool) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|e| RecordError::new(path, e))?;
        let mut writer = csv::Writer::from_writer(BufWriter::new(file));
        let phase_column = phase.then_some(PHASE_COLUMN);
        writer.write_record(COLUMNS.iter().copied().chain(phase_column)).map_err(|e| RecordError::new(path, e))?;
        Ok(Self { path: path.to_path_buf(), every: every.max(1), phase, writer, error: None })
    }

    /// Flushes the file; reports the first write error of the run, if any.
    pub fn finish(mut self) -> Result<(), RecordError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.writer.flush().map_err(|e| RecordError::new(&self.path, e))
    }
}

impl SamplesCsv {
    fn record(&mut self, s: &Sample<'_>) {
        if self.error.is_some() || !s.k.is_multiple_of(self.every) {
            return;
        }
        // Display of f64 is the shortest string that reads back to the same bits.
        let mut cells: [String; 10] = Default::default();
        let used = if self.phase { 10 } else { 9 };
        if let Some(phase) = s.phase {
            cells[9] = phase.to_string();
        }
        for r in 0..s.len() {
            let i = s.slot(r);
            let p = s.positions[i];
            let values = [s.time_s, 0.0, p[0], p[1], s.headings[i], s.values[i], s.bearing(i), s.view.readings[i], 0.0];
            for (c, (cell, v)) in cells.iter_mut().zip(values).enumerate() {
                cell.clear();
                let _ = match c {
                    1 => write!(cell, "{r}"),
                    8 => write!(cell, "{}", u8::from(s.alive[i])),
                    _ => write!(cell, "{v}"),
                };
            }
            if let Err(e) = self.writer.write_record(&cells[..used]) {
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

impl Observer for SamplesCsv {
    fn observe(&mut self, s: &Sample<'_>) -> Result<(), OutputError> {
        self.record(s);
        self.status()
    }

    /// It never reads the neighbour lists.
    fn reads_neighbor_lists(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use sans_engine::Simulation;

    use super::*;
    use crate::testing::{dispersing, folder};
    use crate::{Trace, TraceRecorder};

    #[test]
    fn every_kth_sample_is_written_by_robot_and_reads_back_to_the_same_bits() {
        let scenario = dispersing(80);
        let dir = folder("samples");
        let path = dir.join("samples.csv");
        let mut csv = SamplesCsv::create(&path, 3).unwrap();
        let mut trace = TraceRecorder::new(3);
        Simulation::new(&scenario).run(&mut (&mut csv, &mut trace)).unwrap();
        csv.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(COLUMNS.join(",").as_str()));
        // Samples 0, 3, 6 and 9 of 11, 80 robots each, robot 0 first.
        assert_eq!(lines.clone().count(), 4 * 80);
        let second: Vec<&str> = lines.nth(80).unwrap().split(',').collect();
        assert_eq!((second[0], second[1], second[8]), ("0.30000000000000004", "0", "1"));
        let read = Trace::read_csv(&path).unwrap();
        assert_eq!((read.samples(), read.robots()), (4, 80));
        assert_eq!(read, trace.trace, "the file holds the run's numbers, bit for bit");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_write_error_stops_the_run_and_is_reported_at_finish_not_dropped() {
        let dir = folder("samples-error");
        assert!(SamplesCsv::create(&dir.join("no-such-folder").join("samples.csv"), 1).is_err());
        let full = std::path::Path::new("/dev/full");
        if full.exists() {
            let scenario = dispersing(80);
            let mut csv = SamplesCsv::create(full, 1).unwrap();
            // The first write that fails stops the run at its step, naming the file.
            let stopped = Simulation::new(&scenario).run(&mut csv).unwrap_err();
            let sans_engine::EngineError::Output { step, message } = &stopped else { panic!("{stopped}") };
            assert!(*step < scenario.steps() && message.contains("/dev/full"), "{stopped}");
            let err = csv.finish().unwrap_err();
            assert!(!err.reading && err.path == full, "{err}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
