//! SANS's integration tests, one binary (one link, one monomorphised copy of the
//! engine, and libtest running the files' tests side by side): each module is a file
//! of tests as a person or a program uses SANS from outside. Their shared helpers stay
//! in `tests/common/`, where any other test binary finds them too.

#[path = "../common/mod.rs"]
mod common;

mod bad_input;
mod cli;
mod cluster;
mod controller;
mod custom_behavior;
mod determinism;
mod fields_in_time;
mod findings;
mod flocking;
mod fuzz;
mod laws;
mod live;
mod missions;
mod plots;
mod primitives;
mod properties;
mod real_world;
mod recording;
mod red_team;
mod robustness;
mod scenarios;
mod studio;
mod sweeps;
