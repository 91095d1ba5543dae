use crate::behavior::{Behavior, SwarmView};

/// Obstacle avoidance, thesis Eq. 3: `sum over j in N_i with d_ij < R_a of
/// (R_a / d_ij)^4 * (-u_ij)`. Always on, with gain `swarm.avoid_gain`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Avoid;

impl Behavior for Avoid {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let ra = view.avoid_range_m;
        let mut v = [0.0, 0.0];
        for n in view.neighbors_of(i) {
            if n.distance_m < ra {
                // model.md pins this arithmetic: q = R_a / d; q2 = q * q; q2 * q2.
                let q = ra / n.distance_m;
                let q2 = q * q;
                let m = q2 * q2;
                v[0] -= m * n.unit[0];
                v[1] -= m * n.unit[1];
            }
        }
        v
    }
}
