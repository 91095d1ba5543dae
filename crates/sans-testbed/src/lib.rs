//! Testbed mode (thesis 2.4, 2.7): a scenario's behaviours drive real robots. The
//! decision half is `sans_engine::Controller`; this crate is the wire: ROS 2's own
//! messages ([`cdr`]) over Zenoh, laid out as ROS 2's `rmw_zenoh` middleware lays them
//! out ([`ros`]), so a ROS 2 graph running `rmw_zenoh` sees ordinary topics.

pub mod cdr;
pub mod drive;
pub mod ros;
