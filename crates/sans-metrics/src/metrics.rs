use serde::Serialize;

/// Every metric of one run, by the names `metrics.json` and `runs.csv` use.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Metrics {
    /// First `t_k` with the mean reading 90% of the way from its start to the extremum.
    pub rise_time_s: Option<f64>,
    /// `|S* - mean of m over the last steady_state_fraction of the samples|`.
    pub steady_state_error: Option<f64>,
    /// The time by which every robot had reached the contour's buffer.
    pub time_to_contour_s: Option<f64>,
    /// Mean over robots of the share of samples in the buffer after first entering it.
    pub percent_time_in_buffer: Option<f64>,
    /// Mean net progress along the contour, in laps (1.0 = once around).
    pub distance_along_contour: Option<f64>,
    /// Extremum runs: final centroid within the success radius; contour and feature
    /// runs: every robot reached the buffer and stayed in it at least half the time;
    /// go-to runs: final centroid within the success radius of the goal. `None` for an
    /// extremum or go-to run with no robot working at the last sample (no centroid).
    pub success: Option<bool>,
    /// The least distance between two robots over the whole run.
    pub min_pairwise_distance_m: Option<f64>,
    /// Distinct pairs ever closer than two robot radii.
    pub collisions: u64,
    /// Whether the communication graph of the robots working at the last sample is
    /// connected; `None` where none works then, or where the run stopped before its
    /// last planned sample (a testbed's run, a player's metrics so far).
    pub connected_at_end: Option<bool>,
    /// Mean distance travelled per robot working at the last sample; `None` where none
    /// works then.
    pub path_length_m: Option<f64>,
    /// Mean angle between the bearing and the true gradient (Kitts et al. 2018), for
    /// extremum runs.
    pub gradient_alignment_error_rad: Option<f64>,
    /// Robots that failed over the run (model.md's failures).
    pub failed: u64,
    /// `(robot, step)` pairs whose move an obstacle stopped.
    pub obstacle_contacts: u64,
    /// Feature runs (ridge, trench, front: robot by robot; saddle: at the centroid): the
    /// time by which every robot had come within the behaviour's buffer of the feature.
    pub time_to_feature_s: Option<f64>,
    /// Mean over the robots that arrived of their mean distance to the feature from
    /// their arrival on, metres.
    pub mean_distance_to_feature_m: Option<f64>,
    /// Mean over the robots that arrived of their share of samples within the buffer
    /// from their arrival on, percent.
    pub percent_time_on_feature: Option<f64>,
    /// Mean net progress along the feature line each robot reached, metres (lines only).
    pub distance_along_feature: Option<f64>,
    /// First `t_k` with the working robots' centroid within `success_radius_m` of the
    /// sought extremum as it is then (it moves in a field that changes in time).
    pub time_to_target_s: Option<f64>,
    /// The centroid's mean distance to the sought extremum as it is at each sample, from
    /// the first arrival (`time_to_target_s`) on.
    pub tracking_error_m: Option<f64>,
}

impl Metrics {
    /// These metrics, or the error that names the first one that is not finite: a run
    /// whose metric overflowed failed, it does not report a silent `null` or `inf`.
    pub fn check_finite(self) -> Result<Self, sans_engine::EngineError> {
        match Self::NAMES.iter().zip(self.values()).find(|(_, v)| v.is_some_and(|v| !v.is_finite())) {
            Some((metric, value)) => {
                Err(sans_engine::EngineError::NonFiniteMetric { metric, value: value.unwrap_or(f64::NAN) })
            }
            None => Ok(self),
        }
    }

    /// The metric names, in the order they are written.
    pub const NAMES: [&'static str; 19] = [
        "rise_time_s",
        "steady_state_error",
        "time_to_contour_s",
        "percent_time_in_buffer",
        "distance_along_contour",
        "success",
        "min_pairwise_distance_m",
        "collisions",
        "connected_at_end",
        "path_length_m",
        "gradient_alignment_error_rad",
        "failed",
        "obstacle_contacts",
        "time_to_feature_s",
        "mean_distance_to_feature_m",
        "percent_time_on_feature",
        "distance_along_feature",
        "time_to_target_s",
        "tracking_error_m",
    ];

    /// Each metric by name, typed as `metrics.json` writes it, in [`Metrics::NAMES`]'s
    /// order: the one list every writer (runs.csv, the CLI's table, Python's dict) reads.
    #[must_use]
    pub fn entries(&self) -> [(&'static str, Value); 19] {
        let typed = [
            Value::Number(self.rise_time_s),
            Value::Number(self.steady_state_error),
            Value::Number(self.time_to_contour_s),
            Value::Number(self.percent_time_in_buffer),
            Value::Number(self.distance_along_contour),
            Value::Flag(self.success),
            Value::Number(self.min_pairwise_distance_m),
            Value::Count(self.collisions),
            Value::Flag(self.connected_at_end),
            Value::Number(self.path_length_m),
            Value::Number(self.gradient_alignment_error_rad),
            Value::Count(self.failed),
            Value::Count(self.obstacle_contacts),
            Value::Number(self.time_to_feature_s),
            Value::Number(self.mean_distance_to_feature_m),
            Value::Number(self.percent_time_on_feature),
            Value::Number(self.distance_along_feature),
            Value::Number(self.time_to_target_s),
            Value::Number(self.tracking_error_m),
        ];
        let mut k = 0;
        typed.map(|v| {
            k += 1;
            (Self::NAMES[k - 1], v)
        })
    }

    /// Each metric as a number (booleans as 0 or 1), `None` where undefined: the form
    /// sweeps average.
    #[must_use]
    pub fn values(&self) -> [Option<f64>; 19] {
        self.entries().map(|(_, v)| v.number())
    }
}

/// One metric's value, as `metrics.json` types it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// A measurement, `None` where it does not apply.
    Number(Option<f64>),
    /// A yes or no, `None` where it does not apply.
    Flag(Option<bool>),
    /// A count.
    Count(u64),
}

impl Value {
    /// As a number: booleans as 0 or 1, counts as floats.
    #[must_use]
    pub fn number(self) -> Option<f64> {
        match self {
            Value::Number(x) => x,
            Value::Flag(b) => b.map(|b| if b { 1.0 } else { 0.0 }),
            Value::Count(n) => Some(n as f64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_names_are_the_json_keys_in_order() {
        let json = serde_json::to_value(Metrics::default()).unwrap();
        let keys: Vec<&str> = json.as_object().unwrap().keys().map(String::as_str).collect();
        let mut names = Metrics::NAMES.to_vec();
        names.sort_unstable();
        let mut sorted = keys.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, names, "every field is a metric of NAMES");
        let m = Metrics { collisions: 3, connected_at_end: Some(true), success: Some(false), ..Metrics::default() };
        let e = m.entries();
        assert_eq!(e[7], ("collisions", Value::Count(3)));
        assert_eq!((e[5].1.number(), e[8].1.number()), (Some(0.0), Some(1.0)));
    }
}
