use crate::behavior::{Behavior, Records, SwarmView, Weighting, add_each, block_records};

/// Obstacle avoidance, thesis Eq. 3: `sum over j in N_i with d_ij < R_a of
/// (R_a / d_ij)^4 * (-u_ij)`. Always on, with gain `swarm.avoid_gain`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Avoid;

/// One neighbour's term, `(R_a / d)^4` as model.md pins it: `q = R_a / d; q2 = q * q;
/// q2 * q2`.
#[inline]
fn magnitude(ra: f64, d: f64) -> f64 {
    let q = ra / d;
    let q2 = q * q;
    q2 * q2
}

impl Avoid {
    fn sum_of(r: &Records, k: usize, ra: f64) -> [f64; 2] {
        let m = r.range(k);
        let mut v = [0.0, 0.0];
        for ((&d, &ux), &uy) in r.distance[m.clone()].iter().zip(&r.ux[m.clone()]).zip(&r.uy[m]) {
            if d < ra {
                let w = magnitude(ra, d);
                v[0] -= w * ux;
                v[1] -= w * uy;
            }
        }
        v
    }
}

impl Behavior for Avoid {
    fn vector(&self, i: usize, view: &SwarmView<'_>) -> [f64; 2] {
        let ra = view.avoid_range_m;
        let mut v = [0.0, 0.0];
        for n in view.neighbors_of(i) {
            if n.distance_m < ra {
                let w = magnitude(ra, n.distance_m);
                v[0] -= w * n.unit[0];
                v[1] -= w * n.unit[1];
            }
        }
        v
    }

    fn add_weighted(&self, view: &SwarmView<'_>, weighting: Weighting, sums: &mut [[f64; 2]]) {
        let r = block_records(view);
        add_each(sums, weighting, |k| Self::sum_of(r, k, view.avoid_range_m));
    }
}
