//! The studio: `sans studio` serves a page on loopback where a researcher sets up a
//! scenario (its keys as controls, `sans validate`'s message beside a bad value), watches
//! it run (the simulation steps in the server, the page draws binary frames from a
//! WebSocket), replays a run folder and runs a sweep.
//!
//! Every asset is built into the binary ([`assets`]); the only files the studio reads or
//! writes are inside the project folder and the folders it was given ([`Roots`]). Each
//! socket is a session of its own on its own thread ([`session`]): two tabs are two
//! sessions, a closed tab ends only its own.

pub mod assets;
pub mod doc;
pub mod http;
pub mod roots;
pub mod session;
pub mod view;

use std::io;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

pub use roots::Roots;

/// The port `sans studio` listens on unless `--port` says otherwise.
pub const DEFAULT_PORT: u16 = 8642;

/// Why the studio could not start.
#[derive(Debug, thiserror::Error)]
pub enum StudioError {
    /// The port is taken, or loopback refused it.
    #[error("cannot listen on 127.0.0.1:{port}: {source} (pass --port to choose another, --port 0 for any free one)")]
    Bind {
        /// The port asked for.
        port: u16,
        /// Why.
        source: io::Error,
    },
    /// The folder or file given does not exist.
    #[error("{0}")]
    Input(String),
}

/// What the page opens with: the path given on the command line, if any.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Opening {
    /// Nothing: the page lists the project's scenarios and folders.
    Nothing,
    /// A scenario file, set up and ready to play.
    Scenario(PathBuf),
    /// A sweep file: started at once.
    SweepFile(PathBuf),
    /// A run folder (`samples.csv` or `run.mcap` beside `scenario.toml`): replayed.
    Run(PathBuf),
    /// A sweep's output folder (`summary.csv`): its plots.
    SweepDir(PathBuf),
}

impl Opening {
    /// What `path` is: a folder with `summary.csv` is a sweep's, any other folder a
    /// run's; a TOML file with a `[sweep]` table is a sweep file, any other a scenario.
    pub fn of(path: &Path) -> Result<Opening, StudioError> {
        if path.is_dir() {
            if path.join("summary.csv").is_file() || path.join("runs.csv").is_file() {
                return Ok(Opening::SweepDir(path.to_path_buf()));
            }
            if ["samples.csv", "run.mcap"].iter().any(|f| path.join(f).is_file()) {
                return Ok(Opening::Run(path.to_path_buf()));
            }
            return Err(StudioError::Input(format!(
                "{}: expected a scenario file, a run folder (with samples.csv or run.mcap) or a sweep folder (with summary.csv)",
                path.display()
            )));
        }
        if !path.is_file() {
            return Err(StudioError::Input(format!("{}: no such file or folder", path.display())));
        }
        Ok(if sans_sweep::is_sweep_file(path) {
            Opening::SweepFile(path.to_path_buf())
        } else {
            Opening::Scenario(path.to_path_buf())
        })
    }

    /// What the page calls it: `scenario`, `sweep`, `run` or `sweep_dir` (`None`: nothing).
    #[must_use]
    pub fn kind(&self) -> Option<&'static str> {
        match self {
            Opening::Nothing => None,
            Opening::Scenario(_) => Some("scenario"),
            Opening::SweepFile(_) => Some("sweep"),
            Opening::Run(_) => Some("run"),
            Opening::SweepDir(_) => Some("sweep_dir"),
        }
    }

    /// The path, if any.
    #[must_use]
    pub fn path(&self) -> Option<&Path> {
        match self {
            Opening::Nothing => None,
            Opening::Scenario(p) | Opening::SweepFile(p) | Opening::Run(p) | Opening::SweepDir(p) => Some(p),
        }
    }
}

/// Makes a sweep's output folder from its name (the CLI's `out/<name>-<stamp>/`).
pub type OutDir = dyn Fn(&str) -> PathBuf + Send + Sync;

/// What every session shares.
pub struct Shared {
    /// The folders the studio may read and write in.
    pub roots: Roots,
    /// What the page opens with.
    pub opening: Opening,
    /// Where a sweep started from the page writes.
    pub out_dir: Box<OutDir>,
    /// The port, for the origin check.
    pub port: u16,
    /// The threads the sessions' runs step on: every core but one, which the browser
    /// (on this machine: the studio serves loopback only) draws on. Idle workers of a
    /// pool on every core spin, and took the page's frames from 36 to 30 a second at
    /// 10^4 robots on two cores (BENCHMARKS.md, The studio).
    pub pool: rayon::ThreadPool,
    /// The latest sweep started (the command line's, or a tab's): a tab opened later,
    /// or reloaded, watches it.
    pub latest_sweep: std::sync::Mutex<Option<Arc<session::SweepRun>>>,
}

/// A studio listening on loopback.
pub struct Studio {
    listener: TcpListener,
    shared: Arc<Shared>,
}

impl Studio {
    /// Listens on `127.0.0.1:port` (0: any free port). `project` is the folder the
    /// studio serves from; `opening`'s path (a folder, or a file alone) is allowed too.
    pub fn bind(project: &Path, opening: Opening, port: u16, out_dir: Box<OutDir>) -> Result<Studio, StudioError> {
        let listener = TcpListener::bind(("127.0.0.1", port)).map_err(|source| StudioError::Bind { port, source })?;
        let port = listener.local_addr().map_err(|source| StudioError::Bind { port, source })?.port();
        let given: Vec<PathBuf> = opening.path().map(Path::to_path_buf).into_iter().collect();
        let roots = Roots::new(project, &given).map_err(StudioError::Input)?;
        let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cores.saturating_sub(1).max(1))
            .thread_name(|i| format!("sans-studio-step-{i}"))
            .build()
            .map_err(|e| StudioError::Input(format!("cannot start the studio's threads: {e}")))?;
        Ok(Studio {
            listener,
            shared: Arc::new(Shared { roots, opening, out_dir, port, pool, latest_sweep: std::sync::Mutex::new(None) }),
        })
    }

    /// Where the page is.
    #[must_use]
    pub fn url(&self) -> String {
        format!("http://127.0.0.1:{}/", self.shared.port)
    }

    /// The address listened on.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Serves until `stop` is set: a thread per connection; a connection's failure
    /// ends only that connection.
    pub fn serve(self, stop: &AtomicBool) -> io::Result<()> {
        self.listener.set_nonblocking(true)?;
        while !stop.load(Ordering::Relaxed) {
            match self.listener.accept() {
                Ok((stream, _)) => {
                    let shared = Arc::clone(&self.shared);
                    std::thread::spawn(move || connection(stream, &shared));
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => std::thread::sleep(Duration::from_millis(20)),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                // A connection reset before it was accepted, a descriptor limit: the
                // next one may do.
                Err(_) => std::thread::sleep(Duration::from_millis(50)),
            }
        }
        Ok(())
    }
}

/// One connection: a request for an asset, or the upgrade to the session's socket.
fn connection(stream: TcpStream, shared: &Shared) {
    if stream.set_nonblocking(false).is_err() {
        return;
    }
    let _ = stream.set_read_timeout(Some(Duration::from_secs(10)));
    let mut stream = stream;
    let request = match http::read_request(&mut stream) {
        Ok(r) => r,
        Err(message) => {
            let _ = http::respond(&mut stream, 400, "text/plain; charset=utf-8", message.as_bytes());
            return;
        }
    };
    if let Err(why) = http::check_origin(&request, shared.port) {
        let _ = http::respond(&mut stream, 403, "text/plain; charset=utf-8", why.as_bytes());
        return;
    }
    if request.path == "/ws" {
        if let Some(socket) = http::upgrade(stream, &request) {
            session::run(socket, shared);
        }
        return;
    }
    if request.method != "GET" && request.method != "HEAD" {
        let _ = http::respond(&mut stream, 405, "text/plain; charset=utf-8", b"only GET is served");
        return;
    }
    match assets::find(&request.path) {
        Some(asset) => {
            let body = if request.method == "HEAD" { &[][..] } else { asset.body };
            let _ = http::respond(&mut stream, 200, asset.mime, body);
        }
        None => {
            let _ = http::respond(&mut stream, 404, "text/plain; charset=utf-8", b"not found");
        }
    }
}
