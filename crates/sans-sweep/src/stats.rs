//! Mean, standard deviation and Student-t 95% confidence intervals.

use statrs::distribution::{ContinuousCDF, StudentsT};

/// The summary of one metric at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n - 1); `None` below two values.
    pub std: Option<f64>,
    /// `mean -+ t(0.975, n - 1) * std / sqrt(n)`; `None` below two values.
    pub ci95: Option<(f64, f64)>,
}

pub fn summarize(values: &[f64]) -> Option<Summary> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Some(Summary { n, mean, std: None, ci95: None });
    }
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64).map_or(f64::NAN, |d| d.inverse_cdf(0.975));
    let half = t * std / (n as f64).sqrt();
    Some(Summary { n, mean, std: Some(std), ci95: Some((mean - half, mean + half)) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn student_t_interval_by_hand() {
        // n = 4: t(0.975, 3) = 3.182446305284263.
        let s = summarize(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(s.mean, 2.5);
        let std = (5.0f64 / 3.0).sqrt();
        assert!((s.std.unwrap() - std).abs() < 1e-12);
        let half = 3.182_446_305_284_263 * std / 2.0;
        let (lo, hi) = s.ci95.unwrap();
        assert!((lo - (2.5 - half)).abs() < 1e-9 && (hi - (2.5 + half)).abs() < 1e-9);
        assert!(summarize(&[]).is_none());
        assert!(summarize(&[3.0]).unwrap().ci95.is_none());
    }
}
