#!/usr/bin/env bash
# Builds everything from scratch and runs every check and test SANS has.
# Used by CI (.ci/run) and by anyone before they push.
set -euo pipefail
cd "$(dirname "$0")/.."

# Each stage's share of the time, printed at the end (BENCHMARKS.md, Set-up).
TIMES=()
STAGE=""
STARTED=$SECONDS
LAST=$SECONDS
stage() {
  if [[ -n $STAGE ]]; then TIMES+=("$(printf '%5d s  %s' $((SECONDS - LAST)) "$STAGE")"); fi
  STAGE="$*"
  LAST=$SECONDS
  [[ $STAGE == end ]] || echo "== $STAGE"
}
report() {
  stage end
  echo "== time by stage (the checks of a round run side by side: the round's row is its wall time)"
  printf '%s\n' "${TIMES[@]}"
  printf '%5d s  in all\n' $((SECONDS - STARTED))
}
trap report EXIT

stage "cargo fmt --check"
cargo fmt --all -- --check

# The Python environments, Debian's chromium and ROS 2's wheels are downloads and
# unpacking, not compiling: they are made in the background while cargo builds, into
# fresh venvs (target/test-venv, target/ros-venv), logged to target/environments.log.
# The stages that use them wait for them (`environments`); the wheel SANS builds goes in
# at its own stage.
install_chromium() {
  local sudo=()
  [[ $(id -u) -eq 0 ]] || sudo=(sudo "$@")
  "${sudo[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq chromium >/dev/null
}
make_environments() {
  set -euo pipefail
  local deps
  # The wheel's own dependencies (py/pyproject.toml), one requirement a line.
  mapfile -t deps < <(python3 -c 'import tomllib; print("\n".join(tomllib.load(open("py/pyproject.toml", "rb"))["project"]["dependencies"]))')
  rm -rf target/test-venv target/ros-venv
  python3 -m venv target/test-venv
  target/test-venv/bin/pip install --quiet -r tests/python/requirements.txt -r py/tests/requirements.txt \
    -r tests/studio/requirements.txt -r scripts/requirements.txt "${deps[@]}"
  python3 -m venv target/ros-venv
  target/ros-venv/bin/pip install --quiet -r tests/ros2/requirements.txt "${deps[@]}"
  # Playwright drives the system's chromium (executable_path): it downloads no browser.
  # Here only where no password is asked (else the studio's stage asks for it).
  if ! command -v chromium >/dev/null && { [[ $(id -u) -eq 0 ]] || sudo -n true 2>/dev/null; }; then
    install_chromium -n
  fi
}
# The checks run side by side further down (`job`, `side_by_side`), and stopped with the
# run if it stops early.
JOBS=()
declare -A JOB_PIDS JOB_NAMES JOB_STARTED
stop_checks() {
  local id
  for id in "${JOBS[@]}"; do
    kill -TERM -- "-${JOB_PIDS[$id]}" 2>/dev/null || true
  done
  if [[ ${#JOBS[@]} -gt 0 ]]; then
    echo "stopped early: the checks' logs so far are in target/checks" >&2
  fi
  JOBS=()
}
mkdir -p target
make_environments >target/environments.log 2>&1 &
ENVIRONMENTS=$!
# A run that stops early lets the background's installs end first (an apt-get stopped
# midway would leave dpkg to be repaired).
trap 'stop_checks; [[ -z ${ENVIRONMENTS:-} ]] || wait "$ENVIRONMENTS" 2>/dev/null || true; report' EXIT
environments() {
  if [[ -n ${ENVIRONMENTS:-} ]]; then
    if ! wait "$ENVIRONMENTS"; then
      cat target/environments.log
      echo "making the Python environments failed (target/environments.log above)" >&2
      exit 1
    fi
    ENVIRONMENTS=""
  fi
}

stage "The wheel's and the docs' crates resolve the tests' features (scripts/check_features.py)"
# Else the wheel's build below builds some sixty crates a second time (py/Cargo.toml),
# and cargo doc checks Zenoh's stack a second time (crates/sans-testbed/Cargo.toml).
python3 scripts/check_features.py

stage "cargo clippy (pedantic, warnings are errors)"
cargo clippy --workspace --all-targets --release --locked -- -D warnings

stage "cargo doc"
# In release, as clippy ran, and with the dev-dependencies' features (`doc-resolution`,
# crates/sans-testbed/Cargo.toml): the dependencies' metadata clippy built serves rustdoc too.
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --release --locked -F sans-testbed/doc-resolution

stage "cargo test (release: the scenarios run at full length)"
# Testbed mode's own crates and the dev-dependencies no test runs for long unoptimised
# (scripts/test_profile.py): no check needs their speed, and they compile in a fraction
# of the time. The same bits: opt-levels change no result.
python3 scripts/test_profile.py >target/test-profile.toml
cargo test --workspace --release --locked --config target/test-profile.toml

# Each check below that needs only what cargo built runs side by side with the others
# (`side_by_side`): most of them wait on real time (a testbed's timeouts, a subprocess's
# signal, a browser), so one at a time left the two cores idle. The CPU-bound ones
# (figures.py's sweeps, identical.py) run at a lower priority. Each
# check's output goes to its own log, printed whole, in this order, once its round has
# ended; each keeps its own time.
#
# Each check runs in a session of its own (`setsid`), so a run that stops early (an
# error, Ctrl-C, a CI timeout) ends every process of every check (`stop_checks`, from
# the EXIT trap) instead of leaving them running. `env --default-signal=INT`: where
# test.sh itself was started with SIGINT ignored (from a background job of a
# non-interactive shell), the checks get its default back, since the interrupt tests
# send it.
job() {
  local id=$1 name=$2
  shift 2
  JOBS+=("$id")
  JOB_NAMES[$id]=$name
  JOB_STARTED[$id]=$EPOCHSECONDS
  # Not a process group's leader (no job control here), setsid makes the session in
  # place: the job's pid is its process group.
  # shellcheck disable=SC2016
  setsid --wait bash -c 'env --default-signal=INT "${@:2}" >"$1.log" 2>&1
    status=$?
    echo "$EPOCHSECONDS" >"$1.ended"
    exit "$status"' job "target/checks/$id" "$@" &
  JOB_PIDS[$id]=$!
}
side_by_side() {
  local failed=() id took
  for id in "${JOBS[@]}"; do
    wait "${JOB_PIDS[$id]}" || failed+=("$id")
  done
  for id in "${JOBS[@]}"; do
    echo "== ${JOB_NAMES[$id]}"
    cat "target/checks/$id.log"
    took=$(($(<"target/checks/$id.ended") - ${JOB_STARTED[$id]}))
    TIMES+=("$(printf '%5d s  %s (side by side)' "$took" "${JOB_NAMES[$id]}")")
  done
  JOBS=()
  if [[ ${#failed[@]} -gt 0 ]]; then
    echo "failed: ${failed[*]} (their logs above, in target/checks)" >&2
    exit 1
  fi
}
stage "The Python wheel, built once from ./py into a fresh venv"
environments
# One target folder for cargo and maturin: the wheel reuses the crates built above (the
# features agree, as checked at the start), building only PyO3's and its own.
rm -rf target/wheels
CARGO_TARGET_DIR="$PWD/target" target/test-venv/bin/pip wheel --quiet --no-deps -w target/wheels ./py
target/test-venv/bin/pip install --quiet target/wheels/sans-*.whl
# ROS 2's wheels re-run Python with their libraries' path set, so they have a venv apart
# from the other tests' (made in the background above, about 240 MB).
target/ros-venv/bin/pip install --quiet --no-deps target/wheels/sans-*.whl
# The studio's tests drive Debian's chromium; installing it may ask for a password.
command -v chromium >/dev/null || install_chromium

# Two rounds, the timed tests that use little CPU (ROS 2, the studio) apart from
# py/tests's three workers: ROS 2's robots missed the sink in their 24 s beside them.
rm -rf target/checks
mkdir -p target/checks
export SANS_BIN="$PWD/target/release/sans"

stage "Side by side: ROS 2, the studio, the outputs, identical.py, cargo-shear"
job ros2 "tests/ros2: testbed mode against ROS 2 Jazzy (rclpy, Fast DDS, its type descriptions)" \
  target/ros-venv/bin/python -m pytest -q tests/ros2
job studio "tests/studio: the studio in a real browser (Debian's chromium, Playwright for Python)" \
  target/test-venv/bin/python -m pytest -q tests/studio
job outputs "tests/python: Python checks of the outputs (mcap reader, Foxglove schemas)" \
  target/test-venv/bin/python -m pytest -q tests/python
# target/release/sans is the command cargo test built for the integration tests (a
# second `cargo build` would rebuild the crates whose features the dev-dependencies
# widen, for the same outputs).
job identical "The engine's outputs bit-identical to tests/identical.sha256 (scripts/identical.py, cut down)" \
  nice -n 10 python3 scripts/identical.py --quick --sans "$SANS_BIN"
# cargo-shear reads the manifests and sources (scripts/requirements.txt; its exceptions
# are the manifests' `[*.metadata.cargo-shear]`).
job shear "cargo shear (no unused or misplaced dependencies)" target/test-venv/bin/cargo-shear --locked --deny-warnings
side_by_side

stage "Side by side: py/tests, figures.py"
job py "py/tests: the wheel against the Python API" target/test-venv/bin/python -m pytest -q -n 3 --dist worksteal py/tests
job figures "Every table and sample output in README.md and docs/ from its command (scripts/figures.py --check)" \
  nice -n 10 target/test-venv/bin/python scripts/figures.py --check --sans "$SANS_BIN"
side_by_side
