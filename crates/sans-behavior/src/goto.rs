use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Goal, SwarmView, Weighting};

/// Go-to coordinates, thesis Eq. 4: `goal - p_i`, not normalised; the thesis's `K_g`
/// is the behaviour's gain. On a wrapped world, the minimum image of `goal - p_i`.
#[derive(Debug, Clone, Copy)]
pub struct GoTo {
    /// The goal, metres.
    pub goal: [f64; 2],
}

impl Behavior for GoTo {
    fn reads_unit_vectors(&self) -> bool {
        false
    }

    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        // On a torus the goal is taken into the domain, then the minimum image.
        view.space.offset(view.positions[i], view.space.wrap(self.goal))
    }

    fn goal(&self) -> Goal {
        Goal::Point(self.goal)
    }
}

/// `kind = "goto"`: `goal = [x, y]` (required).
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(GoTo { goal: r.req_array("goal")? }))
}
