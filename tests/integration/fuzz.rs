//! The shipped files, mutated (issue 12: "the fuzz corpus of the shipped files runs in CI
//! at small size"): a few hundred deterministic mutants of every scenario, sweep and
//! field file, each validated by the CLI, and the scenarios that validate run. None may
//! panic or abort, every refusal is one `error:` line naming the file, and no run that
//! says ok reports a non-finite metric.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
/// Mutants per shipped file.
const PER_FILE: usize = 14;
/// Mutants checked at once (each check waits on a `sans` process).
const WORKERS: usize = 2;

/// `SplitMix64`: the mutants are the same on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Values a mutation writes in place of a number or a string.
const ODD: [&str; 18] = [
    "0",
    "-1",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "1e-300",
    "18446744073709551615",
    "9223372036854775807",
    "-9223372036854775808",
    "3.5",
    "\"\"",
    "\"x\"",
    "[]",
    "{}",
    "true",
    "[1e308, -1e308]",
];

/// One mutant of `text`.
fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let at = rng.below(lines.len());
    match rng.below(6) {
        // A value replaced by an odd one.
        0 | 1 => {
            let candidates: Vec<usize> = (0..lines.len())
                .filter(|&i| lines[i].contains('=') && !lines[i].trim_start().starts_with('#'))
                .collect();
            if let Some(&i) = candidates.get(rng.below(candidates.len())) {
                let key = lines[i].split('=').next().unwrap_or("").to_string();
                lines[i] = format!("{key}= {}", ODD[rng.below(ODD.len())]);
            }
        }
        // A line dropped, or written twice.
        2 => {
            lines.remove(at);
        }
        3 => {
            let l = lines[at].clone();
            lines.insert(at, l);
        }
        // Cut short, somewhere in a line.
        4 => {
            lines.truncate(at + 1);
            let l = &mut lines[at];
            let cut = rng.below(l.len() + 1);
            l.truncate(l.char_indices().map(|(i, _)| i).take_while(|&i| i <= cut).last().unwrap_or(0));
        }
        // A byte changed.
        _ => {
            let l = &mut lines[at];
            if !l.is_empty() {
                let mut bytes = l.clone().into_bytes();
                let i = rng.below(bytes.len());
                bytes[i] = b"[]{}=\"'#.,-0e9x\\"[rng.below(16)];
                *l = String::from_utf8_lossy(&bytes).into_owned();
            }
        }
    }
    lines.join("\n") + "\n"
}

fn sans(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sans")).args(args).current_dir(dir).output().unwrap()
}

/// `sans run` with a time limit: a mutant may legitimately ask for a long run.
fn run_limited(scenario: &Path, out: &Path, limit: Duration) -> Option<Output> {
    common::output_within(
        Command::new(env!("CARGO_BIN_EXE_sans")).args([
            "run",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--force",
            "--record",
            "none",
        ]),
        limit,
    )
}

/// A status that is not a crash: the process exited (no signal), and not with Rust's
/// panic status.
fn assert_no_crash(o: &Output, what: &str) {
    let code = o.status.code();
    assert!(code.is_some_and(|c| c != 101), "{what}: crashed ({:?}): {}", o.status, String::from_utf8_lossy(&o.stderr));
}

/// Validates one mutant (a field through `sans field info`, a scenario or sweep through
/// `sans validate`) and runs it if it validates and is small; whether it was refused, and
/// whether it ran.
fn check_mutant(is_field: bool, name: &str, path: &Path, mutant: &str, dir: &Path, out: &Path) -> (bool, bool) {
    let (mut refused, mut ran) = (false, false);
    let o = if is_field {
        sans(&["field", "info", path.to_str().unwrap()], dir)
    } else {
        sans(&["validate", path.to_str().unwrap()], dir)
    };
    let what = format!("{name}:\n{mutant}");
    assert_no_crash(&o, &what);
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    match o.status.code() {
        Some(0) => {
            assert!(!stdout.contains("NaN") && !stdout.contains("inf"), "{what}\nsays ok with: {stdout}");
        }
        Some(2) => {
            refused = true;
            assert!(stderr.starts_with("error: ") && stderr.trim_end().lines().count() == 1, "{what}\n{stderr}");
            assert!(stderr.contains(".toml"), "the message names the file: {stderr}");
        }
        other => panic!("{what}\nexit {other:?}: {stderr}"),
    }
    // Scenarios that validate and are small enough run (a mutant may ask for
    // hours; those are validated only).
    let small = stdout.contains("ok: scenario") && {
        let words: Vec<&str> = stdout.split_whitespace().collect();
        let robots = words.iter().position(|w| *w == "robots").and_then(|i| words[i - 1].parse::<f64>().ok());
        let steps = words.iter().position(|w| *w == "steps").and_then(|i| words[i - 1].parse::<f64>().ok());
        robots.zip(steps).is_some_and(|(n, k)| n * k <= 2e6)
    };
    if small {
        // A run of at most 2e6 robot-steps takes well under a second here: one
        // still running after 30 s hangs, and a hang is a failure.
        let Some(o) = run_limited(path, out, Duration::from_secs(30)) else {
            panic!("{what}\nstill running after 30 s: a hang")
        };
        ran = true;
        assert_no_crash(&o, &what);
        let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        match o.status.code() {
            Some(0) => {
                assert!(!stdout.contains("NaN") && !stdout.contains("inf"), "{what}\nran ok with: {stdout}");
            }
            Some(1 | 2) => assert!(stderr.contains("error: "), "{what}\n{stderr}"),
            other => panic!("{what}\nrun exit {other:?}: {stderr}"),
        }
    }
    (refused, ran)
}

#[test]
fn mutants_of_the_shipped_files_never_crash_and_never_pass_non_finite_as_ok() {
    let dir = std::env::temp_dir().join(format!("sans-fuzz-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // The layout of the repository, so relative paths (`../fields/...`) resolve.
    for sub in ["scenarios", "fields"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        for e in std::fs::read_dir(Path::new(ROOT).join(sub)).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, dir.join(sub).join(p.file_name().unwrap())).unwrap();
        }
    }
    let mut files: Vec<PathBuf> = ["scenarios", "fields"]
        .iter()
        .flat_map(|sub| std::fs::read_dir(Path::new(ROOT).join(sub)).unwrap().map(|e| e.unwrap().path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    let mut rng = Rng(2019);
    // Every mutant first, in one order (the same on every machine), then checked by two
    // workers: each check waits on a `sans` process, and one worker at a time made this
    // the slowest test by far.
    let mut all = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let sub = file.parent().unwrap().file_name().unwrap().to_owned();
        for m in 0..PER_FILE {
            let mutant = mutate(&text, &mut rng);
            let name = format!("mutant-{m}-{}", file.file_name().unwrap().to_string_lossy());
            let path = dir.join(&sub).join(&name);
            std::fs::write(&path, &mutant).unwrap();
            all.push((sub == "fields", name, path, mutant));
        }
    }
    let mutants = all.len();
    let (refused, ran) = std::thread::scope(|s| {
        let workers: Vec<_> = (0..WORKERS)
            .map(|w| {
                let (all, dir) = (&all, &dir);
                s.spawn(move || {
                    let out = dir.join(format!("out-{w}"));
                    all.iter()
                        .skip(w)
                        .step_by(WORKERS)
                        .map(|(is_field, name, path, mutant)| check_mutant(*is_field, name, path, mutant, dir, &out))
                        .fold((0, 0), |(r, n), (refused, ran)| (r + usize::from(refused), n + usize::from(ran)))
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().expect("a worker")).fold((0, 0), |(r, n), (a, b)| (r + a, n + b))
    });
    eprintln!("{mutants} mutants: {refused} refused, {ran} ran");
    assert!(mutants >= 250, "{mutants} mutants");
    assert!(
        refused > mutants / 4 && ran > 20,
        "a corpus that exercises both: {refused} refused, {ran} ran of {mutants}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
