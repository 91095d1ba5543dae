use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Weighting};
use crate::ridge::read;

/// `kind = "trench"`: find and follow a trench, the ridge law of [`crate::Ridge`] on the
/// negated readings (`sign = -1`); the same keys as `ridge`.
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(read(r, -1.0)?))
}
