//! Robot models for SANS (thesis section 2.1): how a bearing command becomes motion.
//!
//! Every behaviour ends in a bearing `phi`; the robot turns it into a desired world
//! velocity `v* = M_v (cos phi, sin phi)` (the engine forms it as `M_v V / |V|`, model.md's
//! rounding freedom) and then into the velocity it actually has:
//! at once for the [`RobotModel::Point`] model, through three lagged omni-wheels for
//! the [`Omnibot`] of the thesis's simulator.

pub use nalgebra::Matrix3;

/// Why a robot model could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// The wheel layout gives a singular Jacobian (a zero radius or base).
    #[error(
        "the omnibot's wheel layout is singular (wheel_radius_m = {wheel_radius_m}, wheel_base_m = {wheel_base_m})"
    )]
    Singular {
        /// `r`.
        wheel_radius_m: f64,
        /// `L`.
        wheel_base_m: f64,
    },
}

/// The robot model of a scenario (`[robot] model`).
#[derive(Debug, Clone)]
pub enum RobotModel {
    /// Velocity equals the desired velocity; heading never changes.
    Point,
    /// The thesis simulator's three-wheel omnibot.
    Omnibot(Omnibot),
}

/// A three omni-wheel robot (thesis 2.1): wheels at mount angles `2 pi k / 3`, radius
/// `L` from the centre, each a first-order lag `1 / (tau s + 1)` on its speed command.
#[derive(Debug, Clone)]
pub struct Omnibot {
    /// `r`, metres; default 0.03.
    pub wheel_radius_m: f64,
    /// `L`, centre to wheel, metres; default 0.1.
    pub wheel_base_m: f64,
    /// `tau`, seconds; default 1.0: the thesis's simulator modelled each wheel as `1/(s+1)`.
    pub wheel_tau_s: f64,
    /// Optional wheel speed limit `w_max`, rad/s, applied after the lag.
    pub wheel_max_radps: Option<f64>,
    /// Wheels start at the first step's command instead of at rest.
    pub start_at_speed: bool,
    jinv: [[f64; 3]; 3],
    j: [[f64; 3]; 3],
}

fn to_rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]]
}

fn apply(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

impl Omnibot {
    /// An omnibot with the given layout; its Jacobian is the exact inverse of the
    /// inverse-Jacobian matrix, computed once here.
    pub fn new(
        wheel_radius_m: f64,
        wheel_base_m: f64,
        wheel_tau_s: f64,
        wheel_max_radps: Option<f64>,
        start_at_speed: bool,
    ) -> Result<Self, RobotError> {
        let jinv_m = Self::inverse_jacobian_of(wheel_radius_m, wheel_base_m);
        let j_m = jinv_m
            .try_inverse()
            .filter(|m| m.iter().all(|x| x.is_finite()))
            .ok_or(RobotError::Singular { wheel_radius_m, wheel_base_m })?;
        Ok(Self {
            wheel_radius_m,
            wheel_base_m,
            wheel_tau_s,
            wheel_max_radps,
            start_at_speed,
            jinv: to_rows(&jinv_m),
            j: to_rows(&j_m),
        })
    }

    /// Row k maps robot-frame `(b_x, b_y, omega)` to wheel k's speed:
    /// `(-sin a_k, cos a_k, L) / r`.
    #[must_use]
    pub fn inverse_jacobian_of(r: f64, l: f64) -> Matrix3<f64> {
        let mut m = Matrix3::zeros();
        for k in 0..3 {
            let a = 2.0 * std::f64::consts::PI * k as f64 / 3.0;
            let (sin, cos) = libm::sincos(a);
            m[(k, 0)] = -sin / r;
            m[(k, 1)] = cos / r;
            m[(k, 2)] = l / r;
        }
        m
    }

    /// The inverse Jacobian (body velocity to wheel speeds).
    #[must_use]
    pub fn inverse_jacobian(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, k| self.jinv[i][k])
    }

    /// The Jacobian (wheel speeds to body velocity).
    #[must_use]
    pub fn jacobian(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, k| self.j[i][k])
    }

    /// The wheel speed commands for a desired world velocity at heading `theta`
    /// (yaw-rate command 0).
    #[must_use]
    pub fn wheel_command(&self, theta: f64, v_star: [f64; 2]) -> [f64; 3] {
        self.command_at(libm::sincos(theta), v_star)
    }

    /// [`Omnibot::wheel_command`] with `(sin theta, cos theta)` given.
    fn command_at(&self, (s, c): (f64, f64), v_star: [f64; 2]) -> [f64; 3] {
        let bx = c * v_star[0] + s * v_star[1];
        let by = -s * v_star[0] + c * v_star[1];
        apply(&self.jinv, [bx, by, 0.0])
    }

    /// One step of the wheels: the lag (exact for a command held over the step, with
    /// `decay = exp(-dt / tau)`), the optional limit, then the world velocity and yaw
    /// rate. `sin theta` and `cos theta` are computed once (`libm`), for both frames.
    pub fn step(
        &self,
        theta: f64,
        v_star: [f64; 2],
        wheels: &mut [f64; 3],
        decay: f64,
        first_step: bool,
    ) -> ([f64; 2], f64) {
        let sc = libm::sincos(theta);
        let cmd = self.command_at(sc, v_star);
        if first_step && self.start_at_speed {
            *wheels = cmd;
        }
        for k in 0..3 {
            let mut w = cmd[k] + (wheels[k] - cmd[k]) * decay;
            if let Some(limit) = self.wheel_max_radps {
                w = w.clamp(-limit, limit);
            }
            wheels[k] = w;
        }
        let b = apply(&self.j, *wheels);
        let (s, c) = sc;
        ([c * b[0] - s * b[1], s * b[0] + c * b[1]], b[2])
    }

    /// `exp(-dt / tau)`, the per-step decay of the wheel lag.
    #[must_use]
    pub fn decay(&self, dt: f64) -> f64 {
        libm::exp(-dt / self.wheel_tau_s)
    }
}

impl RobotModel {
    /// The model's name as scenario files spell it.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            RobotModel::Point => "point",
            RobotModel::Omnibot(_) => "omnibot",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_times_inverse_is_identity() {
        let bot = Omnibot::new(0.03, 0.1, 1.0, None, false).unwrap();
        let id = bot.jacobian() * bot.inverse_jacobian();
        for i in 0..3 {
            for k in 0..3 {
                let want = if i == k { 1.0 } else { 0.0 };
                assert!((id[(i, k)] - want).abs() < 1e-12, "{id}");
            }
        }
    }

    #[test]
    fn singular_layout_is_refused() {
        assert!(Omnibot::new(0.03, 0.0, 1.0, None, false).is_err());
    }

    #[test]
    fn vanishing_lag_follows_the_point_model() {
        let bot = Omnibot::new(0.03, 0.1, 1e-9, None, false).unwrap();
        let mut wheels = [0.0; 3];
        let v_star = [30.0, -12.0];
        let (v, omega) = bot.step(0.7, v_star, &mut wheels, bot.decay(0.01), true);
        assert!((v[0] - v_star[0]).abs() < 1e-9 && (v[1] - v_star[1]).abs() < 1e-9, "{v:?}");
        assert!(omega.abs() < 1e-9);
    }

    #[test]
    fn lag_reaches_63_percent_after_tau() {
        let bot = Omnibot::new(0.03, 0.1, 1.0, None, false).unwrap();
        let mut wheels = [0.0; 3];
        let mut v = [0.0; 2];
        for k in 0..100 {
            v = bot.step(0.0, [1.0, 0.0], &mut wheels, bot.decay(0.01), k == 0).0;
        }
        assert!((v[0] - (1.0 - (-1.0f64).exp())).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn wheel_limit_clamps() {
        let bot = Omnibot::new(0.03, 0.1, 1e-9, Some(10.0), false).unwrap();
        let mut wheels = [0.0; 3];
        bot.step(0.0, [45.0, 0.0], &mut wheels, bot.decay(0.01), true);
        assert!(wheels.iter().all(|w| w.abs() <= 10.0));
        assert!(wheels.iter().any(|w| (w.abs() - 10.0).abs() < 1e-12));
    }
}
