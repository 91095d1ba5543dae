//! One page's session: its socket, the scenario it set up, the run it plays (a live
//! [`Player`] or a replayed [`Trace`]) and the sweep it started.
//!
//! The page sends JSON (`{"op": "play"}`...), the session answers with JSON and binary
//! frames ([`crate::view`]). Frames wait for the page: at most [`IN_FLIGHT`] are sent
//! before the page says it drew one (`{"op": "drawn"}`), so a slow page slows the run's
//! pictures, never piles them up. A bad message gets an error back and changes nothing.

use std::io::ErrorKind;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use sans_behavior::Registry;
use sans_engine::{FieldCache, Scenario};
use sans_record::Trace;
use sans_run::Player;
use sans_sweep::{Progress, SweepOptions, SweepSpec, run_sweep};
use serde_json::{Value, json};
use tungstenite::{Message, WebSocket};

use crate::doc::Doc;
use crate::view::{self, Measures, Swarm};
use crate::{Opening, Shared};

/// Frames sent and not yet drawn, at most.
pub const IN_FLIGHT: usize = 2;
/// How long one frame's stepping may take when the run plays as fast as it can.
const SLICE: Duration = Duration::from_millis(10);
/// The most work (robots x samples) a pause spends playing a run again to the sample
/// the page shows: about a second here.
pub const REWIND_ROBOT_STEPS: usize = 2_000_000;
/// The most samples taken between two looks at the page's messages.
const STEPS_A_CHUNK: usize = 64;
/// The fewest frames a run played as fast as it goes is drawn in.
const FRAMES_A_RUN: usize = 300;
/// Why the page does not edit a sweep file.
const SWEEP_AS_SAVED: &str = "a sweep file is run as it is saved: edit it in its file, then Run sweep";
/// How often a sweep's progress is sent.
const PROGRESS_EVERY: Duration = Duration::from_millis(100);

/// A session ends when its socket does.
struct Closed;

type Step = Result<(), Closed>;

/// What is played.
enum Play {
    /// Nothing yet.
    Idle,
    /// A run stepped in the server.
    Live(Box<Live>),
    /// A recorded run.
    Replay(Box<Replay>),
}

struct Live {
    scenario: Arc<Scenario>,
    player: Player,
    /// When the field (one that changes in time) is sent next, seconds.
    next_field_s: Option<f64>,
}

struct Replay {
    scenario: Arc<Scenario>,
    trace: Trace,
    index: usize,
    /// The time of the field the page has (one that changes in time is sent again
    /// once the replay is `record_every_s` from it, either way).
    field_t: f64,
}

impl Replay {
    /// The field at the replay's time, when the page's is out of date.
    fn field_due(&mut self) -> Option<Vec<u8>> {
        let t = self.trace.times.get(self.index).copied()?;
        let every = self.scenario.field_record_every_s.max(self.scenario.dt_s);
        if !self.scenario.field.changes_in_time() || (t - self.field_t).abs() < every {
            return None;
        }
        self.field_t = t;
        Some(view::field_grid(&self.scenario.field, t))
    }
}

/// Runs done, runs in all, and once the sweep ended, the runs that failed or its error.
type SweepState = (usize, usize, Option<Result<usize, String>>);

/// A sweep running on a thread of its own: it outlives the tab that started it (Stop
/// stops it), and every tab watching it sees its progress.
pub struct SweepRun {
    /// Its output folder.
    pub out: PathBuf,
    /// Its file.
    pub path: PathBuf,
    started: Instant,
    stop: Arc<AtomicBool>,
    /// Runs done, runs in all, and once it ended, the runs that failed or its error.
    state: Mutex<SweepState>,
}

impl Progress for SweepRun {
    fn update(&self, done: usize, total: usize) {
        let mut s = self.state.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        (s.0, s.1) = (done, total);
    }
}

impl SweepRun {
    /// Starts the sweep of `path` into `out` (which it makes).
    pub fn start(path: &Path, out: PathBuf) -> Result<Arc<SweepRun>, String> {
        let spec = SweepSpec::load(path).map_err(|e| e.to_string())?;
        std::fs::create_dir_all(&out).map_err(|e| format!("cannot create output folder {}: {e}", out.display()))?;
        let stop = Arc::new(AtomicBool::new(false));
        let run = Arc::new(SweepRun {
            out: out.clone(),
            path: path.to_path_buf(),
            started: Instant::now(),
            stop: Arc::clone(&stop),
            state: Mutex::new((0, 0, None)),
        });
        let options = SweepOptions { out, jobs: None, resume: false, shard: None, stop: Some(stop) };
        let job = Arc::clone(&run);
        std::thread::spawn(move || {
            let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                run_sweep(&spec, &Registry::builtin(), &options, job.as_ref())
            }));
            let ended = match result {
                Ok(Ok(outcome)) => Ok(outcome.failed),
                Ok(Err(e)) => Err(e.to_string()),
                Err(_) => Err("the sweep stopped on an internal error".to_string()),
            };
            job.state.lock().unwrap_or_else(std::sync::PoisonError::into_inner).2 = Some(ended);
        });
        Ok(run)
    }

    fn snapshot(&self) -> SweepState {
        self.state.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone()
    }
}

/// A tab's view of a sweep.
struct Watch {
    run: Arc<SweepRun>,
    sent: Option<(Instant, usize, usize)>,
}

struct Session<'a> {
    ws: WebSocket<TcpStream>,
    shared: &'a Shared,
    registry: Registry,
    fields: FieldCache,
    doc: Option<Doc>,
    play: Play,
    playing: bool,
    /// Simulated seconds a wall second; 0: as fast as it goes.
    speed: f64,
    /// A frame every this many samples.
    draw_every: usize,
    /// When play started, and the run's time then.
    clock: (Instant, f64),
    in_flight: usize,
    sweep: Option<Watch>,
    /// How many of the mission's marks the page has.
    marks_sent: usize,
}

/// Serves one page until its socket closes.
pub fn run(ws: WebSocket<TcpStream>, shared: &Shared) {
    let mut s = Session {
        ws,
        shared,
        registry: Registry::builtin(),
        fields: FieldCache::default(),
        doc: None,
        play: Play::Idle,
        playing: false,
        speed: 1.0,
        draw_every: 1,
        clock: (Instant::now(), 0.0),
        in_flight: 0,
        sweep: None,
        marks_sent: 0,
    };
    let _ = s.serve();
}

/// When a field that changes in time is next sent after time `t`: the next multiple of
/// `[field] record_every_s` (at least a step); `None` for a field that does not change.
fn next_field_after(scenario: &Scenario, t: f64) -> Option<f64> {
    let every = scenario.field_record_every_s.max(scenario.dt_s);
    scenario.field.changes_in_time().then(|| ((t / every).floor() + 1.0) * every)
}

fn str_of<'v>(msg: &'v Value, key: &str) -> Result<&'v str, String> {
    msg.get(key).and_then(Value::as_str).ok_or_else(|| format!("expected `{key}`, a string"))
}

fn num_of(msg: &Value, key: &str) -> Result<f64, String> {
    msg.get(key).and_then(Value::as_f64).filter(|v| v.is_finite()).ok_or_else(|| format!("expected `{key}`, a number"))
}

impl Session<'_> {
    fn serve(&mut self) -> Step {
        loop {
            let busy = (self.playing && self.in_flight < IN_FLIGHT) || self.sweep.is_some();
            let wait = if busy { Duration::from_millis(2) } else { Duration::from_millis(100) };
            let _ = self.ws.get_mut().set_read_timeout(Some(wait));
            match self.ws.read() {
                Ok(Message::Text(text)) => {
                    let message = serde_json::from_str::<Value>(text.as_str()).map_err(|e| format!("not JSON: {e}"));
                    if let Err(e) = message.and_then(|m| self.handle(&m)) {
                        self.send(&json!({"type": "error", "message": e}))?;
                    }
                }
                Ok(Message::Binary(_)) => {
                    self.send(&json!({"type": "error", "message": "the studio reads JSON text messages only"}))?;
                }
                Ok(Message::Close(_)) => {
                    let _ = self.ws.flush();
                    return Err(Closed);
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e)) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(_) => return Err(Closed),
            }
            self.poll_sweep()?;
            if self.playing {
                self.advance()?;
            }
        }
    }

    fn send(&mut self, v: &Value) -> Step {
        self.ws.send(Message::text(v.to_string())).map_err(|_| Closed)
    }

    fn send_bytes(&mut self, b: Vec<u8>) -> Step {
        self.ws.send(Message::binary(b)).map_err(|_| Closed)
    }

    /// Answers one message; an `Err` is the message's fault, sent back to it.
    fn handle(&mut self, m: &Value) -> Result<(), String> {
        let op = str_of(m, "op")?;
        let r = match op {
            "hello" => self.hello(),
            "list" => self.list(),
            "open" => self.open(str_of(m, "path")?),
            "set" => {
                self.set(str_of(m, "key")?, str_of(m, "value")?, m.get("kind").and_then(Value::as_str).unwrap_or(""))
            }
            "text" => self.set_text(str_of(m, "text")?),
            "save" => self.save(m.get("path").and_then(Value::as_str)),
            "play" => self.start_playing(),
            "pause" => self.pause(m.get("k").and_then(Value::as_f64)),
            "step" => self.step(m.get("k").and_then(Value::as_f64)),
            "reset" => self.reset(),
            "seek" => self.seek(num_of(m, "index")?),
            "speed" => {
                let v = num_of(m, "value")?;
                if v < 0.0 {
                    return Err(format!("speed: expected 0 (as fast as it goes) or more, found {v}"));
                }
                self.speed = v;
                self.restart_clock();
                self.state()
            }
            "draw_every" => {
                let v = num_of(m, "value")?;
                if v < 1.0 || v.fract() != 0.0 || v > 1e9 {
                    return Err(format!("draw every: expected a whole number of steps, 1 or more, found {v}"));
                }
                self.draw_every = v as usize;
                self.state()
            }
            "drawn" => {
                let n = m.get("n").and_then(Value::as_u64).unwrap_or(1);
                self.in_flight = self.in_flight.saturating_sub(usize::try_from(n).unwrap_or(usize::MAX));
                Ok(Ok(()))
            }
            "sweep" => self.start_sweep(str_of(m, "path")?),
            "stop_sweep" => {
                if let Some(w) = &self.sweep {
                    w.run.stop.store(true, Ordering::Relaxed);
                }
                Ok(Ok(()))
            }
            "replay" => self.open_replay(str_of(m, "path")?),
            other => return Err(format!("unknown op `{other}`")),
        };
        r.unwrap_or_else(|Closed| Err("the socket closed".to_string()))
    }
}

/// What a handler gives: `Err(Closed)` when the socket is gone, else the message's
/// own result.
type Handled = Result<Result<(), String>, Closed>;

impl Session<'_> {
    fn hello(&mut self) -> Handled {
        let o = &self.shared.opening;
        let opening = o.kind().map(|kind| {
            let path = o
                .path()
                .map(|p| self.shared.roots.shown(&std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())));
            json!({"kind": kind, "path": path})
        });
        self.send(&json!({"type": "hello", "version": env!("CARGO_PKG_VERSION"), "opening": opening, "project": self.shared.roots.project().display().to_string()}))?;
        self.list()?.ok();
        let r = match self.shared.opening.clone() {
            Opening::Nothing => Ok(()),
            Opening::Scenario(p) => self.open_scenario(&p)?,
            Opening::SweepFile(p) => {
                self.open_scenario(&p)?.ok();
                // The sweep named on the command line runs once, whatever the tabs do;
                // a tab opened later (or a reload) watches it.
                let started = self.start_sweep_shared(&p, false);
                self.watch(started)?
            }
            Opening::Run(p) => self.replay_at(&p)?,
            Opening::SweepDir(p) => self.sweep_results(&p, None)?,
        };
        // A sweep a tab started (this one before a reload, or another) is watched.
        let latest = self.shared.latest_sweep.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone();
        if let (Some(run), None) = (latest, &self.sweep) {
            self.watch(Ok(run))?.ok();
        }
        Ok(r)
    }

    fn list(&mut self) -> Handled {
        let files = self.shared.roots.list();
        self.send(&json!({"type": "files", "files": files}))?;
        Ok(Ok(()))
    }

    fn open(&mut self, written: &str) -> Handled {
        let path = match self.shared.roots.existing(written) {
            Ok(p) => p,
            Err(e) => return Ok(Err(e)),
        };
        match Opening::of(&path) {
            Ok(Opening::Run(p)) => self.replay_at(&p),
            Ok(Opening::SweepDir(p)) => self.sweep_results(&p, None),
            Ok(Opening::Scenario(p) | Opening::SweepFile(p)) => self.open_scenario(&p),
            Ok(Opening::Nothing) => Ok(Ok(())),
            Err(e) => Ok(Err(e.to_string())),
        }
    }

    fn open_scenario(&mut self, path: &Path) -> Handled {
        let doc = match Doc::open(path, &self.registry, &self.fields) {
            Ok(d) => d,
            Err(e) => return Ok(Err(e)),
        };
        self.adopt(doc, None)
    }

    /// Makes `doc` the scenario being set up: the page gets its controls, and a valid
    /// one its field and a run at its start.
    fn adopt(&mut self, doc: Doc, key: Option<&str>) -> Handled {
        let controls = doc.controls(&self.registry);
        let shown = self.shared.roots.shown(&doc.path);
        let sweep = sans_sweep::is_sweep_text(&doc.text);
        let summary = doc.scenario.as_ref().map(|s| {
            json!({
                "name": s.name, "count": s.swarm.count, "steps": s.steps(), "dt_s": s.dt_s,
                "duration_s": s.duration_s, "field": s.field.name(),
                "phases": s.mission.phases.iter().map(|p| p.name.clone()).collect::<Vec<_>>(),
            })
        });
        self.send(&json!({
            "type": "doc", "path": shown, "text": doc.text, "controls": controls,
            "error": doc.error, "key": key, "scenario": summary, "sweep": sweep,
        }))?;
        let Some(scenario) = doc.scenario.clone() else {
            self.doc = Some(doc);
            return Ok(Ok(()));
        };
        let same_field = self
            .doc
            .as_ref()
            .and_then(|d| d.scenario.as_ref())
            .is_some_and(|old| Arc::ptr_eq(&old.field, &scenario.field))
            && matches!(self.play, Play::Live(_));
        self.doc = Some(doc);
        // The overlay goes again after every edit (an obstacle moved, a contour's level
        // changed); the grid only with another field.
        self.send(&view::overlay(&scenario))?;
        if !same_field {
            self.send_bytes(view::field_grid(&scenario.field, 0.0))?;
        }
        self.new_live(scenario)
    }

    fn send_field(&mut self, scenario: &Scenario, t: f64) -> Step {
        self.send(&view::overlay(scenario))?;
        self.send_bytes(view::field_grid(&scenario.field, t))
    }

    /// A live run of `scenario` at its first sample, paused.
    fn new_live(&mut self, scenario: Arc<Scenario>) -> Handled {
        self.playing = false;
        let pool = &self.shared.pool;
        let mut player = match pool.install(|| Player::new(Arc::clone(&scenario))) {
            Ok(p) => p,
            Err(e) => return Ok(Err(e.to_string())),
        };
        if let Err(e) = pool.install(|| player.step()) {
            return Ok(Err(e.to_string()));
        }
        let next_field_s = next_field_after(&scenario, 0.0);
        self.play = Play::Live(Box::new(Live { scenario, player, next_field_s }));
        self.in_flight = 0;
        self.marks_sent = usize::MAX;
        self.send_frame()?;
        self.state()
    }

    fn set(&mut self, key: &str, value: &str, kind: &str) -> Handled {
        let Some(doc) = &self.doc else { return Ok(Err("no scenario is open".to_string())) };
        if sans_sweep::is_sweep_text(&doc.text) {
            return Ok(Err(SWEEP_AS_SAVED.to_string()));
        }
        let text = match doc.set(key, value, kind) {
            Ok(t) => t,
            Err(e) => {
                self.send(&json!({"type": "invalid", "key": key, "message": e}))?;
                return Ok(Ok(()));
            }
        };
        self.edit(text, Some(key))
    }

    fn set_text(&mut self, text: &str) -> Handled {
        let Some(doc) = &self.doc else { return Ok(Err("no scenario is open".to_string())) };
        if sans_sweep::is_sweep_text(&doc.text) || sans_sweep::is_sweep_text(text) {
            return Ok(Err(SWEEP_AS_SAVED.to_string()));
        }
        self.edit(text.to_string(), None)
    }

    /// An edit: a valid text becomes the scenario (and its run starts over); an invalid
    /// one is kept out, its message sent beside the key.
    fn edit(&mut self, text: String, key: Option<&str>) -> Handled {
        let Some(doc) = &self.doc else { return Ok(Err("no scenario is open".to_string())) };
        let new = Doc::with_text(&doc.path, text, &self.registry, &self.fields);
        if let Some(e) = &new.error {
            self.send(&json!({"type": "invalid", "key": key, "message": e}))?;
            return Ok(Ok(()));
        }
        self.adopt(new, key)
    }

    fn save(&mut self, written: Option<&str>) -> Handled {
        let Some(doc) = &self.doc else { return Ok(Err("no scenario is open".to_string())) };
        let target = match written {
            Some(w) => match self.shared.roots.writable(w) {
                Ok(p) => p,
                Err(e) => return Ok(Err(e)),
            },
            None => doc.path.clone(),
        };
        if let Err(e) = std::fs::write(&target, &doc.text) {
            return Ok(Err(format!("{}: {e}", target.display())));
        }
        let shown = self.shared.roots.shown(&target);
        self.send(&json!({"type": "saved", "path": shown}))?;
        Ok(Ok(()))
    }

    fn state(&mut self) -> Handled {
        let mode = match self.play {
            Play::Idle => "idle",
            Play::Live(_) => "live",
            Play::Replay(_) => "replay",
        };
        let v = json!({"type": "state", "playing": self.playing, "speed": self.speed, "draw_every": self.draw_every, "mode": mode});
        self.send(&v)?;
        Ok(Ok(()))
    }

    fn restart_clock(&mut self) {
        let t = match &self.play {
            Play::Live(l) => l.player.last().time_s,
            Play::Replay(r) => r.trace.times.get(r.index).copied().unwrap_or(0.0),
            Play::Idle => 0.0,
        };
        self.clock = (Instant::now(), t);
    }

    fn start_playing(&mut self) -> Handled {
        let done = match &self.play {
            Play::Idle => return Ok(Err("nothing to play: open a scenario or a run folder".to_string())),
            Play::Live(l) => l.player.is_done(),
            Play::Replay(r) => r.index + 1 >= r.trace.times.len(),
        };
        if done {
            return Ok(Err("the run is over: reset to play it again".to_string()));
        }
        self.playing = true;
        self.restart_clock();
        self.state()
    }

    fn reset(&mut self) -> Handled {
        match &mut self.play {
            Play::Idle => Ok(Err("nothing to reset: open a scenario or a run folder".to_string())),
            Play::Live(l) => {
                let scenario = Arc::clone(&l.scenario);
                self.new_live(scenario)
            }
            Play::Replay(r) => {
                r.index = 0;
                self.playing = false;
                self.send_frame()?;
                self.state()
            }
        }
    }

    /// Pauses at the sample the page shows (`shown`): frames sent after it and not yet
    /// drawn are taken back, so what the page shows is where the run stands. A live
    /// run is played again from its start to that sample (the same bits; at most
    /// [`REWIND_ROBOT_STEPS`] of work, else the page is sent where the run is).
    fn pause(&mut self, shown: Option<f64>) -> Handled {
        let was_playing = std::mem::replace(&mut self.playing, false);
        // Not playing (the run ended as the pause went): the page may not show where
        // the run stands, and is sent it.
        let held = if was_playing { self.hold_at(shown) } else { Ok(shown.is_some_and(|k| k == self.current_k())) };
        // In flight frames are dropped by a pausing page: none is owed.
        self.in_flight = 0;
        let r = self.state()?;
        match held {
            Ok(true) => {}
            Ok(false) => self.send_frame()?,
            Err(e) => return Ok(Err(e)),
        }
        Ok(r)
    }

    /// Takes the run back to sample `shown`; `false` when it stays ahead (too costly to
    /// play again, or nothing shown).
    fn hold_at(&mut self, shown: Option<f64>) -> Result<bool, String> {
        let Some(shown) = shown.filter(|k| k.is_finite() && *k >= 0.0).map(|k| k as usize) else { return Ok(false) };
        match &mut self.play {
            Play::Idle => Ok(true),
            Play::Replay(r) => {
                if r.index > shown {
                    r.index = shown.min(r.trace.times.len().saturating_sub(1));
                }
                Ok(true)
            }
            Play::Live(l) => {
                let k = l.player.last().k.unwrap_or(0);
                if k <= shown {
                    return Ok(k == shown);
                }
                if shown.saturating_mul(l.scenario.swarm.count) > REWIND_ROBOT_STEPS {
                    return Ok(false);
                }
                let scenario = Arc::clone(&l.scenario);
                let player = self.shared.pool.install(|| -> Result<Player, String> {
                    let mut p = Player::new(scenario).map_err(|e| e.to_string())?;
                    p.run_until(shown).map_err(|e| e.to_string())?;
                    Ok(p)
                })?;
                l.player = player;
                l.next_field_s = next_field_after(&l.scenario, l.player.last().time_s);
                Ok(true)
            }
        }
    }

    /// The sample the run stands at (-1 before the first).
    fn current_k(&self) -> f64 {
        match &self.play {
            Play::Idle => -1.0,
            Play::Live(l) => l.player.last().k.map_or(-1.0, |k| k as f64),
            Play::Replay(r) => r.index as f64,
        }
    }

    fn step(&mut self, shown: Option<f64>) -> Handled {
        if std::mem::replace(&mut self.playing, false) {
            // Stepping while playing: from the sample shown, as a pause would; the
            // page, holding, drops what was on its way until this state.
            let _ = self.hold_at(shown);
            self.in_flight = 0;
            let _ = self.state()?;
        }
        let done = match &self.play {
            Play::Live(l) => l.player.is_done(),
            Play::Replay(r) => r.index + 1 >= r.trace.times.len(),
            Play::Idle => false,
        };
        if done {
            return Ok(Err("the run is over: reset to play it again".to_string()));
        }
        let r = match &mut self.play {
            Play::Idle => return Ok(Err("nothing to step: open a scenario or a run folder".to_string())),
            Play::Live(l) => self.shared.pool.install(|| l.player.step()).map(|_| ()).map_err(|e| e.to_string()),
            Play::Replay(r) => {
                r.index = (r.index + 1).min(r.trace.times.len().saturating_sub(1));
                Ok(())
            }
        };
        if let Err(e) = r {
            return Ok(Err(e));
        }
        self.after_steps()?;
        self.state()
    }

    fn seek(&mut self, index: f64) -> Handled {
        let Play::Replay(r) = &mut self.play else {
            return Ok(Err("seek: only a replay has a time slider".to_string()));
        };
        if index < 0.0 {
            return Ok(Err(format!("seek: expected a sample index, 0 or more, found {index}")));
        }
        r.index = (index as usize).min(r.trace.times.len().saturating_sub(1));
        let grid = r.field_due();
        self.restart_clock();
        if let Some(grid) = grid {
            self.send_bytes(grid)?;
        }
        self.send_frame()?;
        Ok(Ok(()))
    }

    /// Plays on: the next frame's samples, when the clock (or the page) allows.
    fn advance(&mut self) -> Step {
        if self.in_flight >= IN_FLIGHT {
            return Ok(());
        }
        let (started, t0) = self.clock;
        let allowed = t0 + started.elapsed().as_secs_f64() * self.speed;
        let every = self.draw_every;
        let fast = self.speed == 0.0;
        let shared = self.shared;
        let result: Result<bool, String> = match &mut self.play {
            Play::Idle => Ok(false),
            Play::Live(l) => {
                let dt = l.scenario.dt_s;
                // The last sample to draw: the next one a multiple of `every` as fast as
                // it goes, else the last such one the clock has reached (the samples
                // between frames are taken, not drawn).
                let reached = ((allowed / dt + 1e-9).floor().max(0.0) as usize / every) * every;
                let player = &mut l.player;
                // As fast as it goes, a frame at least every 1/300 of the run: a short
                // run still plays over some frames, and its plots get their points.
                let cap = every.max(l.scenario.steps().div_ceil(FRAMES_A_RUN));
                shared.pool.install(|| {
                    let slice = Instant::now();
                    let from = player.last().k.unwrap_or(0);
                    let mut moved = false;
                    loop {
                        if player.is_done() {
                            break Ok(moved);
                        }
                        let k = player.last().k.unwrap_or(0);
                        let next_drawn = (k / every + 1) * every;
                        let goal = if fast { next_drawn } else { reached.min(next_drawn + 63 * every) };
                        if goal <= k {
                            break Ok(false);
                        }
                        // A chunk at a time, so that a large draw-every still reads the
                        // page's messages (a pause) every slice; a frame only at a sample
                        // drawn.
                        let next = goal.min(k + STEPS_A_CHUNK);
                        if let Err(e) = player.run_until(next) {
                            break Err(e.to_string());
                        }
                        moved = true;
                        let at_drawn = next % every == 0 || player.is_done();
                        if slice.elapsed() >= SLICE {
                            break Ok(at_drawn);
                        }
                        if at_drawn && ((!fast && next >= reached) || (fast && next >= from + cap)) {
                            break Ok(true);
                        }
                    }
                })
            }
            Play::Replay(r) => {
                let last = r.trace.times.len().saturating_sub(1);
                let mut next = (r.index + every).min(last);
                if fast {
                    r.index = next;
                    Ok(true)
                } else if r.trace.times[next] <= allowed + 1e-12 {
                    // Skip what the clock passed while the page drew.
                    while next < last && r.trace.times[(next + every).min(last)] <= allowed {
                        next = (next + every).min(last);
                    }
                    r.index = next;
                    Ok(true)
                } else {
                    Ok(false)
                }
            }
        };
        match result {
            Ok(true) => self.after_steps(),
            Ok(false) => Ok(()),
            Err(e) => {
                self.playing = false;
                self.send(&json!({"type": "error", "message": e}))?;
                self.state().map(|_| ())
            }
        }
    }

    /// After the run moved: its frame, the field where it changed, and at the end the
    /// metrics.
    fn after_steps(&mut self) -> Step {
        self.send_frame()?;
        let mut field_now = None;
        let mut field_bytes = None;
        let mut finished = None;
        let mut replay_ended = false;
        match &mut self.play {
            Play::Live(l) => {
                let t = l.player.last().time_s;
                if l.next_field_s.is_some_and(|n| t + 1e-9 >= n) {
                    field_now = Some((Arc::clone(&l.scenario), t));
                    l.next_field_s = next_field_after(&l.scenario, t);
                }
                if l.player.is_done() {
                    finished = Some(l.player.metrics());
                }
            }
            Play::Replay(r) => {
                if r.index + 1 >= r.trace.times.len() && self.playing {
                    self.playing = false;
                    replay_ended = true;
                }
                if let Some(grid) = r.field_due() {
                    field_bytes = Some(grid);
                }
            }
            Play::Idle => {}
        }
        if let Some(grid) = field_bytes {
            self.send_bytes(grid)?;
        }
        if replay_ended {
            self.state().map(|_| ())?;
        }
        if let Some((s, t)) = field_now {
            self.send_bytes(view::field_grid(&s.field, t))?;
        }
        if let Some(metrics) = finished {
            self.playing = false;
            self.send(&json!({"type": "metrics", "metrics": metrics}))?;
            self.state().map(|_| ())?;
        }
        Ok(())
    }

    fn send_frame(&mut self) -> Step {
        let bytes = match &self.play {
            Play::Idle => return Ok(()),
            Play::Live(l) => {
                let s = l.player.last();
                let swarm = Swarm {
                    k: s.k,
                    time_s: s.time_s,
                    positions: &s.positions,
                    headings: &s.headings,
                    readings: &s.readings,
                    working: &s.working,
                    phase: s.phase,
                };
                let flags = if l.player.is_done() { view::DONE } else { 0 };
                view::frame(&swarm, &Measures::of(&l.scenario, &swarm), flags, 0)
            }
            Play::Replay(r) => {
                let (i, t) = (r.index, &r.trace);
                let swarm = Swarm::of_trace(t, i);
                let flags = view::REPLAY | if i + 1 >= t.times.len() { view::DONE } else { 0 };
                view::frame(&swarm, &Measures::of(&r.scenario, &swarm), flags, t.times.len())
            }
        };
        self.in_flight += 1;
        self.send_bytes(bytes)?;
        self.send_marks()
    }

    /// A mission's marks, when they changed: a live run's made so far, a replay's made
    /// by its time (from `mission.csv`).
    fn send_marks(&mut self) -> Step {
        let marks: Vec<[f64; 2]> = match &self.play {
            Play::Idle => return Ok(()),
            Play::Live(l) => l.player.last().marks.clone(),
            Play::Replay(r) => {
                let t = r.trace.times.get(r.index).copied().unwrap_or(0.0);
                r.trace.changes.iter().filter(|c| c.time_s <= t + 1e-9).filter_map(|c| c.mark).collect()
            }
        };
        if marks.len() == self.marks_sent {
            return Ok(());
        }
        self.marks_sent = marks.len();
        let points: Vec<Value> = marks.iter().map(|p| json!([p[0], p[1]])).collect();
        self.send(&json!({"type": "marks", "points": points}))
    }

    fn open_replay(&mut self, written: &str) -> Handled {
        match self.shared.roots.existing(written) {
            Ok(p) => self.replay_at(&p),
            Err(e) => Ok(Err(e)),
        }
    }

    /// Replays a run folder: `samples.csv` (every bit) or else `run.mcap`, over the
    /// field of the `scenario.toml` beside it.
    fn replay_at(&mut self, dir: &Path) -> Handled {
        let roots = &self.shared.roots;
        let loaded = (|| -> Result<(Scenario, Trace), String> {
            let scenario_path = roots.file_in(dir, "scenario.toml")?;
            let scenario = Scenario::load_with(&scenario_path, &self.registry).map_err(|e| e.to_string())?;
            let mut trace = if dir.join("samples.csv").is_file() {
                Trace::read_csv(&roots.file_in(dir, "samples.csv")?)
            } else {
                Trace::read_mcap(&roots.file_in(dir, "run.mcap")?)
            }
            .map_err(|e| e.to_string())?;
            if dir.join("mission.csv").is_file() {
                trace.read_mission_csv(&roots.file_in(dir, "mission.csv")?, &scenario).map_err(|e| e.to_string())?;
            }
            Ok((scenario, trace))
        })();
        let (scenario, trace) = match loaded {
            Ok(x) => x,
            Err(e) => return Ok(Err(e)),
        };
        self.playing = false;
        self.send_field(&scenario, 0.0)?;
        let shown = self.shared.roots.shown(dir);
        let t_end = trace.times.last().copied().unwrap_or(0.0);
        self.send(&json!({
            "type": "replay", "path": shown, "samples": trace.times.len(), "t_end_s": t_end,
            "name": scenario.name, "count": trace.robots(),
        }))?;
        // The whole run's measures, for the plots (a replay's are known at once).
        let mut series = [(); 5].map(|()| Vec::with_capacity(trace.times.len()));
        let finite = |v: f64| if v.is_finite() { json!(v) } else { json!(null) };
        for i in 0..trace.times.len() {
            let swarm = Swarm::of_trace(&trace, i);
            let m = Measures::of(&scenario, &swarm);
            for (column, v) in
                series.iter_mut().zip([trace.times[i], m.mean_reading, m.goal_value, m.spread, m.distance])
            {
                column.push(finite(v));
            }
        }
        let [t, mean, goal, spread, dist] = series;
        self.send(&json!({"type": "series", "t": t, "mean": mean, "goal": goal, "spread": spread, "dist": dist}))?;
        self.play = Play::Replay(Box::new(Replay { scenario: Arc::new(scenario), trace, index: 0, field_t: 0.0 }));
        self.in_flight = 0;
        self.marks_sent = usize::MAX;
        self.send_frame()?;
        self.state()
    }

    fn start_sweep(&mut self, written: &str) -> Handled {
        match self.shared.roots.existing(written) {
            Ok(p) => self.start_sweep_at(&p),
            Err(e) => Ok(Err(e)),
        }
    }

    /// Where a sweep of `path` writes: the CLI's `out/<name>-<stamp>/`.
    fn sweep_out(&self, path: &Path) -> PathBuf {
        let name = SweepSpec::load(path).map_or_else(|_| "sweep".to_string(), |s| s.name);
        let out = (self.shared.out_dir)(&name);
        if out.is_absolute() { out } else { self.shared.roots.project().join(out) }
    }

    /// Starts a sweep file on a thread of its own, into a new output folder.
    fn start_sweep_at(&mut self, path: &Path) -> Handled {
        if self.sweep.as_ref().is_some_and(|w| w.run.snapshot().2.is_none()) {
            return Ok(Err("a sweep is running: stop it first".to_string()));
        }
        let started = self.start_sweep_shared(path, true);
        self.watch(started)
    }

    /// Starts a sweep of `path` and makes it the one later tabs watch; unless `again`,
    /// a sweep started before is returned instead (the command line's runs once).
    fn start_sweep_shared(&self, path: &Path, again: bool) -> Result<Arc<SweepRun>, String> {
        let mut latest = self.shared.latest_sweep.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let (Some(run), false) = (latest.as_ref(), again) {
            return Ok(Arc::clone(run));
        }
        let run = SweepRun::start(path, self.sweep_out(path))?;
        *latest = Some(Arc::clone(&run));
        Ok(run)
    }

    fn watch(&mut self, started: Result<Arc<SweepRun>, String>) -> Handled {
        let run = match started {
            Ok(r) => r,
            Err(e) => {
                self.send(&json!({"type": "sweep_failed", "message": e}))?;
                return Ok(Ok(()));
            }
        };
        let shown = self.shared.roots.shown(&run.out);
        let sweep_file = self.shared.roots.shown(&run.path);
        self.send(&json!({"type": "sweep_started", "out": shown, "path": sweep_file}))?;
        self.sweep = Some(Watch { run, sent: None });
        Ok(Ok(()))
    }

    fn poll_sweep(&mut self) -> Step {
        let Some(w) = &mut self.sweep else { return Ok(()) };
        let (d, t, ended) = w.run.snapshot();
        let changed = w.sent.is_none_or(|(_, sd, st)| (sd, st) != (d, t));
        let due = w.sent.is_none_or(|(at, _, _)| at.elapsed() >= PROGRESS_EVERY) || ended.is_some();
        if changed && due && t > 0 {
            w.sent = Some((Instant::now(), d, t));
            let elapsed = w.run.started.elapsed().as_secs_f64();
            let eta = if d > 0 { elapsed / d as f64 * (t - d) as f64 } else { f64::NAN };
            let eta = if eta.is_finite() { json!(eta) } else { json!(null) };
            let v = json!({"type": "sweep_progress", "done": d, "total": t, "elapsed_s": elapsed, "eta_s": eta});
            self.send(&v)?;
        }
        let Some(result) = ended else { return Ok(()) };
        let Some(w) = self.sweep.take() else { return Ok(()) };
        match result {
            Ok(failed) => match self.sweep_results(&w.run.out, Some(failed))? {
                Ok(()) => Ok(()),
                Err(e) => self.send(&json!({"type": "sweep_failed", "message": e})),
            },
            Err(e) => self.send(&json!({"type": "sweep_failed", "message": e})),
        }
    }

    /// A finished sweep's folder: `summary.csv` and `runs.csv` as tables, the keys
    /// varied, and the runs recorded (a point's replay).
    fn sweep_results(&mut self, dir: &Path, failed: Option<usize>) -> Handled {
        let roots = &self.shared.roots;
        let table = |name: &str| -> Result<(Vec<String>, Vec<Vec<String>>), String> {
            let path = roots.file_in(dir, name)?;
            let mut r = csv::Reader::from_path(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let header =
                r.headers().map_err(|e| format!("{}: {e}", path.display()))?.iter().map(str::to_string).collect();
            let mut rows = Vec::new();
            for rec in r.records() {
                rows.push(rec.map_err(|e| format!("{}: {e}", path.display()))?.iter().map(str::to_string).collect());
            }
            Ok((header, rows))
        };
        let (summary, runs) = match (table("summary.csv"), table("runs.csv")) {
            (Ok(s), Ok(r)) => (s, r),
            (Err(e), _) | (_, Err(e)) => return Ok(Err(e)),
        };
        let metrics = sans_metrics::Metrics::NAMES;
        // runs.csv: `run_id,base,<each varied key>,replica,...` (spec/files.md).
        let column = |name: &str| runs.0.iter().position(|c| c == name);
        let keys: Vec<&String> = match (column("base"), column("replica")) {
            // The grid's keys: a drawn key (uniform, normal) varies per run, not per point.
            (Some(b), Some(r)) if b < r => runs.0[b + 1..r].iter().filter(|k| summary.0.contains(k)).collect(),
            _ => Vec::new(),
        };
        let run_id = runs.0.iter().position(|c| c == "run_id");
        let recorded: Vec<&String> = run_id
            .map(|i| {
                runs.1
                    .iter()
                    .filter_map(|r| r.get(i))
                    .filter(|id| dir.join("runs").join(id.as_str()).join("run.mcap").is_file())
                    .collect()
            })
            .unwrap_or_default();
        let shown = self.shared.roots.shown(dir);
        let v = json!({
            "type": "sweep_done", "out": shown, "keys": keys, "metrics": metrics,
            "summary": {"header": summary.0, "rows": summary.1},
            "runs": {"header": runs.0, "rows": runs.1},
            "recorded": recorded, "failed": failed,
        });
        self.send(&v)?;
        Ok(Ok(()))
    }
}
