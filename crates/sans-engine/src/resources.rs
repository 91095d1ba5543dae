//! What a run will need, against what the machine has, checked before the run starts:
//! a swarm too large for the memory, or so dense that its neighbour lists would pass
//! [`MAX_NEIGHBOR_ENTRIES`], is refused with the figures instead of failing to allocate.

use crate::neighbors::MAX_NEIGHBOR_ENTRIES;
use crate::scenario::Scenario;

/// Memory a robot takes at a modest density, bytes: its state, its neighbour list (a
/// dozen neighbours) and its metrics (measured: 188 bytes at W2's density, BENCHMARKS.md).
pub const BYTES_PER_ROBOT: u64 = 256;

/// What one step's messages cost beyond their robots' bytes: four arrays, each a
/// header and an allocation's bookkeeping.
pub const STEP_ARRAYS_BYTES: u64 = 4 * (24 + 16);

/// The share of the memory a run may plan to fill: the rest is left for what no
/// estimate counts (the allocator's arenas, threads' stacks, the writers' buffers).
pub const PLANNED_SHARE: f64 = 0.875;

/// From this many robots the pages of the blocks a step frees are given back to the
/// system ([`give_back_freed`]).
pub(crate) const GIVE_BACK_MIN_ROBOTS: usize = 1 << 17;

/// Gives the pages of freed heap blocks back to the system (glibc's `malloc_trim`), for
/// a swarm of at least [`GIVE_BACK_MIN_ROBOTS`] robots; nothing elsewhere. glibc keeps
/// what a thread's arena frees resident, and a large swarm's step frees large blocks
/// (a rebuild's reorder buffers, the lists' blocks they grew out of) that the next
/// allocations do not fit in: at 10^6 robots the peak resident set was 32 MB above the
/// heap's peak without it (W2 for 2 steps: 200,600 -> 183,600 KiB with it after the
/// reorder and each `hear`, BENCHMARKS.md). A call costs a walk over the free blocks.
pub(crate) fn give_back_freed(robots: usize) {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if robots >= GIVE_BACK_MIN_ROBOTS {
        // SAFETY: `malloc_trim` only hands free blocks' whole pages back to the kernel
        // (under the allocator's own lock); no live allocation is touched.
        #[allow(unsafe_code, reason = "malloc_trim touches no live allocation")]
        unsafe {
            libc::malloc_trim(0);
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    let _ = robots;
}

/// What a run will need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Needs {
    /// Bytes, at least.
    pub bytes: u64,
    /// Neighbour-list entries at the first step, at least (each pair twice).
    pub entries: u64,
}

/// A lower bound of what `scenario` will need: [`BYTES_PER_ROBOT`] a robot, and the
/// neighbour-list entries of the pairs at the start that share a square of side `R_s /
/// sqrt(2)` (two robots in one are always in range), four bytes each.
#[must_use]
pub fn needs(scenario: &Scenario) -> Needs {
    needs_drawing(scenario).0
}

/// [`needs`], and the start it drew (`None` where it drew none: a swarm that does not
/// fit is not placed).
fn needs_drawing(scenario: &Scenario) -> (Needs, Option<Start>) {
    let n = scenario.swarm.count as u64;
    // The real world's history: the sensor's last `d + 1` true values, and the last
    // `D + 1` steps' messages (41 bytes a robot each, and each step's four arrays:
    // [`STEP_ARRAYS_BYTES`]), per robot.
    let world = &scenario.world;
    let history = world.sensor.as_ref().map_or(0, |s| 8 * (s.delay_steps as u64 + 1))
        + world.comm.as_ref().map_or(0, |c| 41 * (c.delay_steps as u64 + 1));
    let steps = world.comm.as_ref().map_or(0, |c| c.delay_steps as u64 + 1);
    let bytes = n.saturating_mul(BYTES_PER_ROBOT.saturating_add(history)).saturating_add(steps * STEP_ARRAYS_BYTES);
    // Placing a swarm that does not fit would itself exhaust the memory: the pairs are
    // counted only for swarms that fit.
    if available_memory().is_some_and(|have| bytes > have) {
        return (Needs { bytes, entries: 0 }, None);
    }
    let (positions, headings) = scenario.initial.place(scenario.swarm.count, scenario.seed, scenario.field.domain());
    let side = scenario.swarm.comm_range_m / std::f64::consts::SQRT_2 * (1.0 - 1e-9);
    let mut cells: Vec<(i64, i64)> =
        positions.iter().map(|p| ((p[0] / side).floor() as i64, (p[1] / side).floor() as i64)).collect();
    cells.sort_unstable();
    let mut entries = 0u64;
    for run in cells.chunk_by(|a, b| a == b) {
        let k = run.len() as u64;
        entries = entries.saturating_add(k * (k - 1));
    }
    let needs = Needs { bytes: bytes.saturating_add(entries.saturating_mul(4)), entries };
    (
        needs,
        Some(Start {
            positions,
            headings,
            seed: scenario.seed,
            initial: scenario.initial.clone(),
            domain: *scenario.field.domain(),
        }),
    )
}

/// A start drawn as [`crate::Initial::place`] draws it, before any wrapping.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Start {
    pub(crate) positions: Vec<[f64; 2]>,
    pub(crate) headings: Vec<f64>,
    seed: u64,
    initial: crate::Initial,
    domain: sans_field::Domain,
}

impl Start {
    /// Whether this is the start `scenario` draws (its seed, count, initial table and
    /// domain).
    pub(crate) fn is_of(&self, scenario: &Scenario) -> bool {
        self.seed == scenario.seed
            && self.positions.len() == scenario.swarm.count
            && self.initial == scenario.initial
            && self.domain == *scenario.field.domain()
            && scenario.world.obstacles.is_empty()
    }
}

/// Proof that [`check_keeping_start`] passed for a scenario, holding the start it drew,
/// so that [`crate::Simulation::checked`] does not draw a large swarm a second time (it
/// draws its own where obstacles make the simulation's start another one).
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    pub(crate) start: Option<Start>,
}

/// [`check`], keeping the start the check drew for the simulation
/// ([`crate::Simulation::checked`]).
pub fn check_keeping_start(scenario: &Scenario) -> Result<Checked, String> {
    let (needs, start) = needs_drawing(scenario);
    refuse(scenario, needs)?;
    Ok(Checked { start })
}

/// The memory this process may still use, bytes, where the system says: the least of
/// the memory available (`/proc/meminfo`), the address-space limit (`RLIMIT_AS`, from
/// `/proc/self/limits`, less the address space taken) and the control group's limit less its use (cgroup v2 or v1).
/// `None` where none of them can be read.
#[must_use]
pub fn available_memory() -> Option<u64> {
    let read = |path: &str| std::fs::read_to_string(path).ok();
    let number = |text: Option<String>| text.and_then(|t| t.trim().parse::<u64>().ok());
    let mut limits: Vec<u64> = Vec::new();
    if let Some(info) = read("/proc/meminfo") {
        let kib = info
            .lines()
            .find_map(|l| l.strip_prefix("MemAvailable:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok());
        limits.extend(kib.map(|k| k * 1024));
    }
    if let Some(text) = read("/proc/self/limits") {
        // "Max address space  <soft>  <hard>  bytes"
        let soft = text.lines().find(|l| l.starts_with("Max address space")).and_then(|l| {
            l.trim_start_matches("Max address space").split_whitespace().next().and_then(|v| v.parse::<u64>().ok())
        });
        // The limit counts the address space already taken.
        let taken = read("/proc/self/status").and_then(|status| {
            status
                .lines()
                .find_map(|l| l.strip_prefix("VmSize:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        });
        limits.extend(soft.map(|s| s.saturating_sub(taken.unwrap_or(0) * 1024)));
    }
    let v2 = number(read("/sys/fs/cgroup/memory.max")).map(|max| (max, number(read("/sys/fs/cgroup/memory.current"))));
    let v1 = number(read("/sys/fs/cgroup/memory/memory.limit_in_bytes"))
        .map(|max| (max, number(read("/sys/fs/cgroup/memory/memory.usage_in_bytes"))));
    if let Some((max, used)) = v2.or(v1) {
        limits.push(max.saturating_sub(used.unwrap_or(0)));
    }
    limits.into_iter().min()
}

/// An error with the figures when `scenario` will not fit: its neighbour lists would
/// pass [`MAX_NEIGHBOR_ENTRIES`] from the first step, or it needs more memory than there is.
pub fn check(scenario: &Scenario) -> Result<(), String> {
    refuse(scenario, needs(scenario))
}

fn refuse(scenario: &Scenario, needs: Needs) -> Result<(), String> {
    if needs.entries > MAX_NEIGHBOR_ENTRIES as u64 {
        return Err(format!(
            "{} robots this close together (comm_range_m = {}) would list at least {} neighbours at the start, more than the {MAX_NEIGHBOR_ENTRIES} SANS allows: fewer robots, a shorter range or a wider start",
            scenario.swarm.count, scenario.swarm.comm_range_m, needs.entries
        ));
    }
    match available_memory() {
        Some(have) if needs.bytes as f64 > PLANNED_SHARE * have as f64 => Err(format!(
            "{} robots need at least {} MB, and {} MB are available (the memory available, the address-space limit and the control group's, the least of them; a run plans to fill at most {:.1}% of it)",
            scenario.swarm.count,
            needs.bytes / 1_000_000,
            have / 1_000_000,
            100.0 * PLANNED_SHARE
        )),
        _ => Ok(()),
    }
}
