use sans_config::{ConfigError, TableReader};

use crate::behavior::{Behavior, Decide, Describe, Goal, Needs, SwarmView, Weighting};
use crate::sums::Reads;

/// Go-to coordinates, thesis Eq. 4: `goal - p_i`, not normalised; the thesis's `K_g`
/// is the behaviour's gain. On a wrapped world, the minimum image of `goal - p_i`.
#[derive(Debug, Clone, Copy)]
pub struct GoTo {
    /// The goal, metres.
    pub goal: [f64; 2],
}

impl Decide for GoTo {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        // On a torus the goal is taken into the domain, then the minimum image.
        view.space.offset(view.positions[i], view.space.wrap(self.goal))
    }
}

impl Describe for GoTo {
    fn needs(&self) -> Needs {
        Needs::NONE
    }

    fn reads(&self) -> Reads {
        Reads::Nobody
    }

    fn goal(&self) -> Goal {
        Goal::Point(self.goal)
    }
}

/// `kind = "goto"`: `goal = [x, y]` (required).
pub fn build(r: &mut TableReader<'_>, _: Weighting) -> Result<Box<dyn Behavior>, ConfigError> {
    Ok(Box::new(GoTo { goal: r.req_array("goal")? }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::behavior::testing::view;
    use crate::{Neighbors, Space};

    #[test]
    fn goto_points_at_the_goal_unnormalised() {
        let positions = [[1.0, 2.0], [10.0, -3.0]];
        let n = Neighbors::all_pairs(2);
        let g = GoTo { goal: [4.0, 6.0] };
        let v = view(&positions, &[0.0; 2], &n, 1.0);
        assert_eq!(g.vector(0, &v), [3.0, 4.0]);
        assert_eq!(g.vector(1, &v), [-6.0, 9.0]);
        assert_eq!(g.goal(), Goal::Point([4.0, 6.0]));
        // On a torus 10 m wide, the goal 8 m east is 2 m west.
        let torus = SwarmView { space: Space::Torus { x0: 0.0, y0: 0.0, width: 10.0, height: 10.0 }, ..v };
        assert_eq!(GoTo { goal: [9.0, 2.0] }.vector(0, &torus), [-2.0, 0.0]);
    }
}
