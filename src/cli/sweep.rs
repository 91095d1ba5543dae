use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use clap::Args;
use sans::behavior::Registry;
use sans::sweep::{Progress, SweepError, SweepOptions, SweepSpec, execute::parse_shard, run_sweep};

use super::{Failure, output};

/// `sans sweep FILE [--out DIR] [--jobs N] [--resume] [--shard K/N]`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The sweep file (a scenario-like file with a [sweep] table).
    sweep: PathBuf,
    /// Output folder (default: out/<name>-<YYYYmmdd-HHMMSS>/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores); results are the same for any number.
    #[arg(long)]
    jobs: Option<usize>,
    /// Continue the sweep in --out: keep its finished runs, run the rest.
    #[arg(long, requires = "out", conflicts_with = "force")]
    resume: bool,
    /// Replace --out if it exists and is not empty.
    #[arg(long)]
    force: bool,
    /// Run only shard K of N (1-based), for batch schedulers; `sans merge` joins them.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Override a key of every base scenario before the grid applies (repeatable),
    /// e.g. `--set duration_s=5`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Override the sweep's replicas per point.
    #[arg(long)]
    replicas: Option<usize>,
}

/// A bar on a terminal, plain lines (every 10%) otherwise.
struct Reporter {
    bar: Option<indicatif::ProgressBar>,
    start: Instant,
    last_tenth: Mutex<usize>,
}

impl Progress for Reporter {
    fn update(&self, done: usize, total: usize) {
        if let Some(bar) = &self.bar {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            return;
        }
        let tenth = (done * 10).checked_div(total).unwrap_or(10);
        let mut last = self.last_tenth.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if tenth > *last || done == total {
            *last = tenth;
            let secs = self.start.elapsed().as_secs_f64().max(1e-9);
            let rate = done as f64 / secs;
            let eta = if rate > 0.0 { (total - done) as f64 / rate } else { 0.0 };
            eprintln!("{done}/{total} runs done ({rate:.1} runs/s, ETA {eta:.0} s)");
        }
    }
}

fn parse_set(s: &str) -> Result<(String, toml::Value), Failure> {
    let bad = || Failure::Input(format!("--set expects KEY=VALUE with a TOML value, found `{s}`"));
    let (k, v) = s.split_once('=').ok_or_else(bad)?;
    let table: toml::Table = format!("v = {v}").parse().map_err(|_| bad())?;
    Ok((k.trim().to_string(), table.get("v").cloned().ok_or_else(bad)?))
}

pub fn sweep(args: &SweepArgs) -> Result<(), Failure> {
    let input =
        |e: SweepError| if e.is_output() { Failure::Output(e.to_string()) } else { Failure::Input(e.to_string()) };
    let mut spec = SweepSpec::load(&args.sweep).map_err(input)?;
    for s in &args.set {
        let (key, value) = parse_set(s)?;
        spec.set_override(&key, value).map_err(|e| Failure::Input(format!("--set {e}")))?;
    }
    if let Some(r) = args.replicas {
        spec.set_replicas(r).map_err(|e| Failure::Input(format!("--replicas: {e}")))?;
    }
    // Checked before the output folder is made (run_sweep checks it again).
    if let Some(n) = args.jobs {
        sans::engine::check_thread_count(n).map_err(|e| Failure::Input(format!("--jobs: {e}")))?;
    }
    // A folder a sweep was cut short in (Ctrl-C, a kill): --resume finishes it.
    if let Some(d) = args.out.as_deref().filter(|_| !args.resume && !args.force)
        && let Some((done, runs)) = unfinished(d)
    {
        return Err(Failure::Input(format!(
            "output folder {} holds a sweep that did not finish ({done} of {runs} runs done): \
             pass --resume to finish it, keeping the runs done, or --force to replace it",
            d.display()
        )));
    }
    let out = match (&args.out, args.resume) {
        (Some(d), true) => {
            output::not_a_file(d)?;
            d.clone()
        }
        (d, _) => output::prepare(d.as_deref(), &spec.name, args.force)?,
    };
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {per_sec}  ETA {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    let reporter = Reporter { bar, start: Instant::now(), last_tenth: Mutex::new(0) };
    let options =
        SweepOptions { out: out.clone(), jobs: args.jobs, resume: args.resume, shard: args.shard, stop: None };
    let outcome = run_sweep(&spec, &Registry::builtin(), &options, &reporter).map_err(input)?;
    if let Some(bar) = &reporter.bar {
        bar.finish_and_clear();
    }
    println!(
        "{}: {} runs ({} run now, {} failed){}",
        spec.name,
        outcome.runs,
        outcome.ran,
        outcome.failed,
        args.shard.map_or(String::new(), |(k, n)| format!(", shard {k}/{n}"))
    );
    print_files(&out, &outcome.files);
    if outcome.failed > 0 {
        return Err(Failure::Run(format!(
            "{} of {} runs failed: see the status and error columns of {}",
            outcome.failed,
            outcome.runs,
            out.join("runs.csv").display()
        )));
    }
    Ok(())
}

/// A sweep cut short in `d` (a manifest, no runs.csv yet, and no sweep running there
/// now): the rows its journal holds and the runs its manifest counts.
fn unfinished(d: &Path) -> Option<(usize, usize)> {
    use sans::sweep::execute::{JOURNAL, MANIFEST, Manifest, folder_in_use};
    if !d.join(MANIFEST).is_file() || d.join("runs.csv").exists() || folder_in_use(d) {
        return None;
    }
    let runs = Manifest::read(d).ok()?.runs;
    let done = std::fs::read_to_string(d.join(JOURNAL)).map_or(0, |t| t.matches('\n').count());
    Some((done.min(runs), runs))
}

fn print_files(out: &Path, files: &[PathBuf]) {
    println!("wrote {}", out.display());
    let plots = files.iter().filter(|f| f.extension().is_some_and(|e| e == "png")).count();
    for f in files.iter().filter(|f| f.extension().is_none_or(|e| e != "png")) {
        println!("  {}", f.display());
    }
    if plots > 0 {
        println!("  {} ({plots} plots)", out.join("plots").display());
    }
    if out.join("runs").exists() {
        println!("  {} (recorded and failed runs)", out.join("runs").display());
    }
}

/// `sans merge DIR... --out DIR`.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<(), Failure> {
    let out = output::prepare(Some(out), "merge", force)?;
    let files = sans::sweep::merge::merge(dirs, &out).map_err(|e| Failure::Input(e.to_string()))?;
    println!("merged {} folders", dirs.len());
    print_files(&out, &files);
    Ok(())
}
