//! One PNG per metric against each varied key, with 95% intervals drawn: a grid key's
//! points, or a drawn key's runs in bins of the drawn value.

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use rayon::prelude::*;
use sans_metrics::Metrics;
use sans_record::plot::DrawError;

use crate::SweepError;
use crate::output::PointSummary;
use crate::row::{Columns, RunRow};
use crate::stats::summarize;

/// A series: its label and its points `(x, mean, ci low, ci high)`.
type Series = (String, Vec<(f64, f64, f64, f64)>);

fn color(i: usize) -> RGBColor {
    sans_record::plot::robot_rgb(i)
}

/// One picture to draw: `plots/<metric>_vs_<key>.png`, what its points are (for the
/// caption) and its series.
pub struct Plot {
    key: String,
    metric: &'static str,
    what: String,
    series: Vec<Series>,
}

/// Draws `plots` into `out/plots` on the current thread pool's threads (each picture is
/// its own file), and returns their paths in the order given; where some cannot be
/// written, the first of them in that order is the error.
pub fn draw_all(out: &Path, plots: Vec<Plot>) -> Result<Vec<PathBuf>, SweepError> {
    sans_record::plot::register_font();
    let dir = out.join("plots");
    let drawn: Vec<Result<PathBuf, SweepError>> =
        plots.into_par_iter().map(|mut p| save(&dir, &p.key, p.metric, &p.what, &mut p.series)).collect();
    drawn.into_iter().collect()
}

/// The plots of every numeric grid key against every metric with data. Points that
/// differ in other grid keys (or base) are separate series.
#[must_use]
pub fn metric_plots(columns: &Columns, points: &[PointSummary]) -> Vec<Plot> {
    let mut plots = Vec::new();
    for (g, key) in columns.grid_keys().iter().enumerate() {
        let xs: Vec<Option<f64>> = points.iter().map(|p| p.key[1 + g].parse::<f64>().ok()).collect();
        if xs.iter().any(Option::is_none) {
            continue; // a list-valued key (a centre) has no axis
        }
        for (m, name) in Metrics::NAMES.iter().enumerate() {
            let mut series: Vec<Series> = Vec::new();
            for (p, x) in points.iter().zip(&xs) {
                let Some(s) = p.metrics[m] else { continue };
                let label: Vec<String> =
                    p.key.iter().enumerate().filter(|(k, _)| *k != 1 + g).map(|(_, v)| v.clone()).collect();
                let label = label.join(", ");
                let (lo, hi) = s.ci95.unwrap_or((s.mean, s.mean));
                let entry = (x.unwrap_or(0.0), s.mean, lo, hi);
                // Nothing infinite on an axis (an axis to infinity is never drawn).
                if ![entry.0, entry.1, entry.2, entry.3].iter().all(|v| v.is_finite()) {
                    continue;
                }
                match series.iter_mut().find(|(l, _)| *l == label) {
                    Some((_, v)) => v.push(entry),
                    None => series.push((label, vec![entry])),
                }
            }
            if series.is_empty() || !spans_are_finite(&series) {
                continue;
            }
            plots.push(Plot { key: key.clone(), metric: name, what: "mean, 95% interval".to_string(), series });
        }
    }
    plots
}

/// Bins a drawn key's runs fall in, over the values drawn ([`draw_plots`]).
pub const DRAW_BINS: usize = 10;

/// The plots of every numeric drawn key (`uniform`, `normal`) against every metric with
/// data: each series' finished runs in [`DRAW_BINS`] equal bins of the values drawn,
/// each bin's mean of the metric and its 95% interval at the bin's mean drawn value
/// (bins with no run left out). Runs at different grid points (or bases) are separate
/// series. A key drawn per component (a centre) has no axis.
#[must_use]
pub fn draw_plots(columns: &Columns, rows: &[RunRow]) -> Vec<Plot> {
    let mut plots = Vec::new();
    for d in columns.grid..columns.varied.len() {
        let key = &columns.varied[d];
        let xs: Vec<Option<f64>> = rows.iter().map(|r| r.varied[d].parse::<f64>().ok()).collect();
        if xs.iter().any(|x| !x.is_some_and(f64::is_finite)) {
            continue;
        }
        let xs: Vec<f64> = xs.into_iter().flatten().collect();
        let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
        let width = (hi - lo) / DRAW_BINS as f64;
        let bin = |x: f64| if width > 0.0 { (((x - lo) / width) as usize).min(DRAW_BINS - 1) } else { 0 };
        // Each run's series (its point's cells, joined, in the order first seen) and bin,
        // found once for every metric.
        let mut labels: Vec<String> = Vec::new();
        let places: Vec<(usize, usize)> = rows
            .iter()
            .zip(&xs)
            .map(|(r, &x)| {
                let label = r.point(columns).join(", ");
                let series = labels.iter().position(|l| *l == label).unwrap_or_else(|| {
                    labels.push(label);
                    labels.len() - 1
                });
                (series, bin(x))
            })
            .collect();
        for (m, name) in Metrics::NAMES.iter().enumerate() {
            // Per series, per bin: the values drawn and the metric's.
            let mut binned = vec![vec![(Vec::new(), Vec::new()); DRAW_BINS]; labels.len()];
            for ((r, &x), &(series, b)) in rows.iter().zip(&xs).zip(&places) {
                let Some(v) = r.outcome.metrics().and_then(|v| v[m].number()) else { continue };
                let (drawn, values) = &mut binned[series][b];
                drawn.push(x);
                values.push(v);
            }
            let series: Vec<Series> = labels
                .iter()
                .cloned()
                .zip(binned)
                .map(|(label, bins)| {
                    let points = bins.iter().filter_map(|(drawn, values)| {
                        let s = summarize(values)?;
                        let x = drawn.iter().sum::<f64>() / drawn.len() as f64;
                        let (lo, hi) = s.ci95.unwrap_or((s.mean, s.mean));
                        Some((x, s.mean, lo, hi)).filter(|p| [p.0, p.1, p.2, p.3].iter().all(|v| v.is_finite()))
                    });
                    (label, points.collect::<Vec<_>>())
                })
                .filter(|(_, points)| !points.is_empty())
                .collect();
            if series.is_empty() || !spans_are_finite(&series) {
                continue;
            }
            let what = format!("{DRAW_BINS} bins of the draws: mean, 95% interval");
            plots.push(Plot { key: key.clone(), metric: name, what, series });
        }
    }
    plots
}

/// Draws `plots/<metric>_vs_<key>.png` (the key's characters other than letters, digits
/// and `_` as `_`).
fn save(dir: &Path, key: &str, metric: &str, what: &str, series: &mut [Series]) -> Result<PathBuf, SweepError> {
    std::fs::create_dir_all(dir).map_err(|e| SweepError::output(dir, e))?;
    let safe_key: String = key.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect();
    let path = dir.join(format!("{metric}_vs_{safe_key}.png"));
    sans_record::plot::save_png(&path, SIZE, |root| draw(root, key, metric, what, series))
        .map_err(|e| SweepError::output(&e.path, &e.message))?;
    Ok(path)
}

/// Whether the points' extent (and so the axes) is finite: values near the largest
/// numbers can be finite while their differences are not.
fn spans_are_finite(series: &[Series]) -> bool {
    let all = || series.iter().flat_map(|(_, v)| v.iter());
    let span = |f: fn(&(f64, f64, f64, f64)) -> f64| {
        let (lo, hi) = all().map(f).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        (hi - lo).is_finite()
    };
    span(|p| p.0) && span(|p| p.2) && span(|p| p.3) && span(|p| p.3 - p.2)
}

/// Size of a metric's picture, pixels.
const SIZE: (u32, u32) = (900, 600);

fn draw(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    key: &str,
    metric: &str,
    what: &str,
    series: &mut [Series],
) -> Result<(), DrawError> {
    let all = series.iter().flat_map(|(_, v)| v.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, _, lo, hi) in all {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*lo);
        y1 = y1.max(*hi);
    }
    let (dx, dy) = ((x1 - x0).max(1e-9) * 0.08, (y1 - y0).max(1e-9) * 0.1);
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(format!("{metric} against {key} ({what})"), ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((x0 - dx)..(x1 + dx), (y0 - dy)..(y1 + dy))?;
    chart.configure_mesh().x_desc(key).y_desc(metric).label_style(("sans-serif", 15)).draw()?;
    for (i, (label, points)) in series.iter_mut().enumerate() {
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        let c = color(i);
        chart
            .draw_series(LineSeries::new(points.iter().map(|p| (p.0, p.1)), c.stroke_width(2)))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
        chart.draw_series(points.iter().map(|p| ErrorBar::new_vertical(p.0, p.2, p.1, p.3, c.stroke_width(2), 10)))?;
        chart.draw_series(points.iter().map(|p| Circle::new((p.0, p.1), 4, c.filled())))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()
}
