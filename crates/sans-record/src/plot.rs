//! The thesis's post-processing pictures (section 2.5): trajectories over the field
//! (Figs. 21, 38), sensor values over time (Fig. 22) and an animation of the run
//! (Fig. 20). Drawn with `plotters` and the shipped `DejaVu Sans` font, so no system
//! font is needed.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use sans_behavior::{Goal, Space};
use sans_engine::Scenario;
use sans_engine::obstacles::Obstacle;

use crate::RecordError;
use crate::scene::robot_color;

/// The font every picture uses, shipped with SANS (`DejaVu Sans`, free license beside it).
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
/// Size of the trajectories and values pictures, pixels.
pub const PICTURE_SIZE: (u32, u32) = (1000, 800);
/// Size of the animation, pixels.
pub const ANIMATION_SIZE: (u32, u32) = (560, 520);
/// The most frames an animation has.
pub const ANIMATION_FRAMES: usize = 60;
/// Heatmap cells a side in the still pictures (the animation uses half).
const HEATMAP_CELLS: usize = 160;
/// Contour lines drawn over the heatmap.
const CONTOUR_LEVELS: usize = 12;

/// Registers the shipped font as `sans-serif` (once per process).
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in; registering it cannot fail for a valid TTF.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

pub use crate::trace::Trace;

/// Where the trajectories picture put the world: pixel `(u, v)` of a world point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelMap {
    x: (f64, f64),
    y: (f64, f64),
    u: (i32, i32),
    v: (i32, i32),
}

impl PixelMap {
    /// The pixel a world point is drawn at.
    pub fn pixel(&self, p: [f64; 2]) -> (i32, i32) {
        let fx = (p[0] - self.x.0) / (self.x.1 - self.x.0);
        let fy = (p[1] - self.y.0) / (self.y.1 - self.y.0);
        let u = f64::from(self.u.0) + fx * f64::from(self.u.1 - self.u.0);
        let v = f64::from(self.v.1) - fy * f64::from(self.v.1 - self.v.0);
        (u.round() as i32, v.round() as i32)
    }
}

/// Draws a picture of `size` pixels in memory with `draw`, then writes it to `path` as an
/// 8-bit RGB PNG: how the still pictures and a sweep's plots reach the disk.
pub fn save_png<T>(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<T, DrawError>,
) -> Result<T, RecordError> {
    let err = draw_err(path);
    let mut rgb = vec![0; size.0 as usize * size.1 as usize * 3];
    let value = draw(&BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area()).map_err(|e| err(&e))?;
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), size.0, size.1);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| err(&e))?;
    writer.write_image_data(&rgb).map_err(|e| err(&e))?;
    writer.finish().map_err(|e| err(&e))?;
    Ok(value)
}

fn draw_err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> RecordError + '_ {
    move |e| RecordError::new(path, e)
}

/// The region shown: the field's domain, grown to hold every position, square-ish.
fn view(scenario: &Scenario, trace: &Trace) -> ((f64, f64), (f64, f64)) {
    let d = scenario.field.domain();
    let (mut x0, mut x1, mut y0, mut y1) = (d.xmin, d.xmax, d.ymin, d.ymax);
    for p in trace.positions.iter().flatten() {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    ((x0, x1), (y0, y1))
}

/// Robot `i`'s colour as plotters takes it (the same as in recordings).
pub fn robot_rgb(i: usize) -> RGBColor {
    let c = robot_color(i);
    RGBColor((c[0] * 255.0) as u8, (c[1] * 255.0) as u8, (c[2] * 255.0) as u8)
}

fn heat_color(v: f64, lo: f64, hi: f64) -> RGBColor {
    let t = if hi > lo { ((v - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.5 };
    ViridisRGB.get_color(t as f32)
}

/// Field values on a `cells` by `cells` grid over the view, and their range.
fn sample_field(field: &sans_field::Field, xr: (f64, f64), yr: (f64, f64), cells: usize) -> (Vec<f64>, f64, f64) {
    let mut values = Vec::with_capacity(cells * cells);
    for j in 0..cells {
        for i in 0..cells {
            let x = xr.0 + (i as f64 + 0.5) * (xr.1 - xr.0) / cells as f64;
            let y = yr.0 + (j as f64 + 0.5) * (yr.1 - yr.0) / cells as f64;
            values.push(field.value([x, y]));
        }
    }
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (values, lo, hi)
}

type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A polyline in world coordinates, as plotters takes it.
type Line = Vec<(f64, f64)>;

/// Why a picture could not be drawn (plotters' error for a PNG).
pub type DrawError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// The field as drawn: heatmap cells, contour lines and the desired contour, computed
/// once per picture (an animation draws it on every frame).
struct FieldLayer {
    xr: (f64, f64),
    yr: (f64, f64),
    cells: usize,
    values: Vec<f64>,
    lo: f64,
    hi: f64,
    lines: Vec<Vec<(f64, f64)>>,
    desired: Option<(f64, Vec<Line>)>,
}

fn polyline(c: &sans_field::Polyline) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = c.points.iter().map(|p| (p[0], p[1])).collect();
    if c.closed && !pts.is_empty() {
        pts.push(pts[0]);
    }
    pts
}

impl FieldLayer {
    /// `field` (the scenario's, or as it is at a time) over the view; its colours and
    /// contour levels spread over `range` where given (an animation's frames share one),
    /// else over its own values.
    fn new(
        scenario: &Scenario,
        field: &sans_field::Field,
        view: ((f64, f64), (f64, f64)),
        cells: usize,
        range: Option<(f64, f64)>,
    ) -> Self {
        let (xr, yr) = view;
        let (values, lo, hi) = sample_field(field, xr, yr, cells);
        let (lo, hi) = range.unwrap_or((lo, hi));
        let lines = (1..=CONTOUR_LEVELS)
            .flat_map(|l| {
                let level = lo + (hi - lo) * l as f64 / (CONTOUR_LEVELS + 1) as f64;
                field.contours_on_grid(level, 121).components.iter().map(polyline).collect::<Vec<_>>()
            })
            .collect();
        let desired = scenario
            .contour_goal()
            .map(|(value, _)| (value, field.contours(value).components.iter().map(polyline).collect()));
        Self { xr, yr, cells, values, lo, hi, lines, desired }
    }

    /// Heatmap and contour lines.
    fn draw_background(&self, chart: &mut Chart<'_, '_>) -> Result<(), DrawError> {
        let cells = self.cells;
        let (w, h) = ((self.xr.1 - self.xr.0) / cells as f64, (self.yr.1 - self.yr.0) / cells as f64);
        chart.draw_series((0..cells * cells).map(|k| {
            let (i, j) = ((k % cells) as f64, (k / cells) as f64);
            let (x, y) = (self.xr.0 + i * w, self.yr.0 + j * h);
            Rectangle::new([(x, y), (x + w, y + h)], heat_color(self.values[k], self.lo, self.hi).filled())
        }))?;
        for pts in &self.lines {
            chart.draw_series(LineSeries::new(pts.clone(), WHITE.mix(0.45).stroke_width(1)))?;
        }
        Ok(())
    }

    /// The desired contour, highlighted (drawn over the trajectories so it stays seen).
    fn draw_desired(&self, chart: &mut Chart<'_, '_>, label: bool) -> Result<(), DrawError> {
        let Some((value, pieces)) = &self.desired else { return Ok(()) };
        for (k, pts) in pieces.iter().enumerate() {
            let series = chart.draw_series(LineSeries::new(pts.clone(), MAGENTA.stroke_width(2)))?;
            if k == 0 && label {
                series
                    .label(format!("desired contour F = {value}"))
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], MAGENTA.stroke_width(3)));
            }
        }
        Ok(())
    }
}

/// Font sizes and margins of a map chart, pixels.
#[derive(Clone, Copy)]
struct Sizes {
    caption: u32,
    labels: u32,
    margin: u32,
    x_area: u32,
    y_area: u32,
}

/// A chart of the world in metres, axes labelled, no mesh (the field fills it).
fn map_chart<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    caption: &str,
    (xr, yr): ((f64, f64), (f64, f64)),
    sizes: Sizes,
) -> Result<Chart<'a, 'b>, DrawError> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", sizes.caption))
        .margin(sizes.margin)
        .x_label_area_size(sizes.x_area)
        .y_label_area_size(sizes.y_area)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", sizes.labels))
        .draw()?;
    Ok(chart)
}

/// The vertical colour bar beside the trajectories.
fn colour_bar(area: &DrawingArea<BitMapBackend<'_>, Shift>, lo: f64, hi: f64) -> Result<(), DrawError> {
    let mut bar = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(60)
        .margin_right(10)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    bar.configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .y_desc("field value F")
        .label_style(("sans-serif", 16))
        .draw()?;
    let steps = 200u32;
    bar.draw_series((0..steps).map(|k| {
        let a = lo + (hi - lo) * f64::from(k) / f64::from(steps);
        let b = lo + (hi - lo) * f64::from(k + 1) / f64::from(steps);
        Rectangle::new([(0.0, a), (1.0, b)], heat_color(0.5 * (a + b), lo, hi).filled())
    }))?;
    Ok(())
}

/// Robots named in a trajectories picture's legend.
const LEGEND_ROBOTS: usize = 12;

/// A path cut where it wraps around a torus (a step longer than half the domain), so
/// no line crosses the picture; on the plane, the path whole.
fn unwrapped_pieces(scenario: &Scenario, pts: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut pieces = vec![Vec::new()];
    for (k, &p) in pts.iter().enumerate() {
        if let (Space::Torus { width, height, .. }, Some(&q)) =
            (scenario.space, k.checked_sub(1).and_then(|k| pts.get(k)))
            && ((p.0 - q.0).abs() > 0.5 * width || (p.1 - q.1).abs() > 0.5 * height)
        {
            pieces.push(Vec::new());
        }
        pieces.last_mut().expect("a piece").push(p);
    }
    pieces
}

/// (a) The trajectories over the field's heatmap with contour lines, start (x) and
/// end (o) markers and the desired contour highlighted.
pub fn plot_trajectories(scenario: &Scenario, trace: &Trace, path: &Path) -> Result<PixelMap, RecordError> {
    save_png(path, PICTURE_SIZE, |root| draw_trajectories(scenario, trace, root))
}

fn draw_trajectories(
    scenario: &Scenario,
    trace: &Trace,
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
) -> Result<PixelMap, DrawError> {
    register_font();
    root.fill(&WHITE)?;
    let (main, side) = root.split_horizontally(PICTURE_SIZE.0 - 110);
    let (xr, yr) = view(scenario, trace);
    // A field that changes in time is drawn as it is at the last sample.
    let end_s = trace.times.last().copied().unwrap_or(0.0);
    let changing = scenario.field.changes_in_time();
    let at_end = changing.then(|| scenario.field.at(end_s));
    let field = at_end.as_ref().unwrap_or(&scenario.field);
    let caption = if changing {
        format!("{}: trajectories on {} as it is at t = {end_s:.1} s", scenario.name, scenario.field.name())
    } else {
        format!("{}: trajectories on {}", scenario.name, scenario.field.name())
    };
    let mut chart =
        map_chart(&main, &caption, (xr, yr), Sizes { caption: 24, labels: 16, margin: 15, x_area: 45, y_area: 60 })?;
    let layer = FieldLayer::new(scenario, field, (xr, yr), HEATMAP_CELLS, None);
    layer.draw_background(&mut chart)?;
    let n = trace.robots();
    for i in 0..n {
        let rgb = robot_rgb(i);
        let pts: Vec<(f64, f64)> = trace.positions.iter().map(|ps| (ps[i][0], ps[i][1])).collect();
        let mut pieces = unwrapped_pieces(scenario, &pts).into_iter();
        let first = chart.draw_series(LineSeries::new(pieces.next().unwrap_or_default(), rgb.stroke_width(2)))?;
        // The legend names the first robots only: it has room for about twenty lines.
        if i < LEGEND_ROBOTS {
            let label = if i + 1 == LEGEND_ROBOTS && n > LEGEND_ROBOTS {
                format!("robot {i}, ...")
            } else {
                format!("robot {i}")
            };
            first.label(label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], rgb.stroke_width(3)));
        }
        for piece in pieces {
            chart.draw_series(LineSeries::new(piece, rgb.stroke_width(2)))?;
        }
        let (start, end) = (pts[0], pts[pts.len() - 1]);
        chart.draw_series(std::iter::once(Cross::new(start, 7, BLACK.stroke_width(3))))?;
        chart.draw_series(std::iter::once(Circle::new(end, 7, BLACK.stroke_width(3))))?;
    }
    layer.draw_desired(&mut chart, true)?;
    draw_obstacles(&mut chart, scenario)?;
    draw_mission(&mut chart, scenario, trace)?;
    // Where each robot failed: its position at its first sample not working.
    let failures: Vec<(f64, f64)> = (0..n)
        .filter_map(|i| {
            trace.working.iter().position(|w| !w[i]).map(|k| (trace.positions[k][i][0], trace.positions[k][i][1]))
        })
        .collect();
    if !failures.is_empty() {
        chart
            .draw_series(failures.iter().map(|p| TriangleMarker::new(*p, 9, RED.filled())))?
            .label("failed here")
            .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, RED.filled()));
    }
    // Legend entries for the markers: series with nothing to draw.
    chart
        .draw_series(std::iter::empty::<Cross<(f64, f64), i32>>())?
        .label("start (x)")
        .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
        .label("end (o)")
        .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    let (u, v) = chart.plotting_area().get_pixel_range();
    let map = PixelMap { x: xr, y: yr, u: (u.start, u.end - 1), v: (v.start, v.end - 1) };
    colour_bar(&side, layer.lo, layer.hi)?;
    root.present()?;
    Ok(map)
}

/// How many of a mission's changes of phase the trajectories name.
const MISSION_LABELS: usize = 12;

/// The kept sample at or just after `time_s`.
fn sample_at(trace: &Trace, time_s: f64) -> usize {
    trace.times.partition_point(|t| *t < time_s).min(trace.times.len().saturating_sub(1))
}

/// A mission's changes of phase: a diamond at the working robots' centroid where each
/// phase began, labelled with its name, and each mark a red cross.
fn draw_mission(chart: &mut Chart<'_, '_>, scenario: &Scenario, trace: &Trace) -> Result<(), DrawError> {
    if trace.changes.is_empty() || trace.times.is_empty() {
        return Ok(());
    }
    let name = |p: usize| scenario.mission.phases.get(p).map_or("?", |p| p.name.as_str()).to_string();
    let centroid = |k: usize| {
        let (mut c, mut n) = ([0.0, 0.0], 0.0);
        for (p, w) in trace.positions[k].iter().zip(&trace.working[k]) {
            if *w {
                c = [c[0] + p[0], c[1] + p[1]];
                n += 1.0;
            }
        }
        if n > 0.0 { (c[0] / n, c[1] / n) } else { (c[0], c[1]) }
    };
    let starts: Vec<((f64, f64), String)> =
        trace.changes.iter().map(|c| (centroid(sample_at(trace, c.time_s)), name(c.to))).collect();
    chart
        .draw_series(starts.iter().map(|(p, _)| {
            EmptyElement::at(*p)
                + Polygon::new(vec![(0, -7), (7, 0), (0, 7), (-7, 0)], BLACK.filled())
                + Polygon::new(vec![(0, -5), (5, 0), (0, 5), (-5, 0)], YELLOW.filled())
        }))?
        .label("phase began")
        .legend(|(x, y)| {
            Polygon::new(vec![(x + 10, y - 6), (x + 16, y), (x + 10, y + 6), (x + 4, y)], YELLOW.filled())
        });
    // Names for the first changes only: a long mission's would cover the map.
    chart.draw_series(
        starts
            .iter()
            .take(MISSION_LABELS)
            .map(|(p, label)| Text::new(label.clone(), *p, ("sans-serif", 14).into_font().color(&BLACK))),
    )?;
    let marks: Vec<(f64, f64)> = trace.changes.iter().filter_map(|c| c.mark).map(|m| (m[0], m[1])).collect();
    if !marks.is_empty() {
        chart
            .draw_series(marks.iter().map(|p| {
                EmptyElement::at(*p)
                    + Cross::new((0, 0), 9, BLACK.stroke_width(5))
                    + Cross::new((0, 0), 8, RED.stroke_width(3))
            }))?
            .label("marked")
            .legend(|(x, y)| Cross::new((x + 10, y), 6, RED.stroke_width(3)));
    }
    Ok(())
}

/// The scenario's obstacles, filled grey with a black edge.
fn draw_obstacles(chart: &mut Chart<'_, '_>, scenario: &Scenario) -> Result<(), DrawError> {
    for o in &scenario.world.obstacles {
        let outline: Vec<(f64, f64)> = match o {
            Obstacle::Circle { center, radius_m } => (0..=96)
                .map(|k| {
                    let a = std::f64::consts::TAU * f64::from(k) / 96.0;
                    (center[0] + radius_m * a.cos(), center[1] + radius_m * a.sin())
                })
                .collect(),
            Obstacle::Polygon { points } => points.iter().chain(points.first()).map(|p| (p[0], p[1])).collect(),
        };
        chart.draw_series(std::iter::once(Polygon::new(outline.clone(), RGBColor(120, 120, 120).filled())))?;
        chart.draw_series(LineSeries::new(outline, BLACK.stroke_width(2)))?;
    }
    Ok(())
}

/// (b) Each robot's sensor value over time, with the global extremum line or the
/// desired contour and its buffer band.
pub fn plot_values(scenario: &Scenario, trace: &Trace, path: &Path) -> Result<(), RecordError> {
    save_png(path, PICTURE_SIZE, |root| draw_values(scenario, trace, root))
}

fn draw_values(
    scenario: &Scenario,
    trace: &Trace,
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
) -> Result<(), DrawError> {
    register_font();
    root.fill(&WHITE)?;
    let mut lo = trace.values.iter().flatten().copied().fold(f64::INFINITY, f64::min);
    let mut hi = trace.values.iter().flatten().copied().fold(f64::NEG_INFINITY, f64::max);
    let extremum = scenario.goals().find_map(|g| match g {
        Goal::Maximum => Some(("global maximum", scenario.field.global_max().value)),
        Goal::Minimum => Some(("global minimum", scenario.field.global_min().value)),
        _ => None,
    });
    let contour = scenario.contour_goal();
    for v in extremum.map(|e| e.1).into_iter().chain(contour.into_iter().flat_map(|(c, b)| [c - b, c + b])) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    let pad = 0.05 * (hi - lo).max(1e-9);
    let t_end = trace.times.last().copied().unwrap_or(1.0).max(1e-9);
    let mut chart = ChartBuilder::on(root)
        .caption(format!("{}: sensor values", scenario.name), ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
    chart.configure_mesh().x_desc("t (s)").y_desc("sensor value F").label_style(("sans-serif", 16)).draw()?;
    if let Some((c, b)) = contour {
        chart
            .draw_series(std::iter::once(Rectangle::new([(0.0, c - b), (t_end, c + b)], MAGENTA.mix(0.15).filled())))?
            .label(format!("buffer {c} +- {b}"))
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], MAGENTA.mix(0.3).filled()));
        chart
            .draw_series(LineSeries::new([(0.0, c), (t_end, c)], MAGENTA.stroke_width(2)))?
            .label(format!("desired contour {c}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], MAGENTA.stroke_width(2)));
    }
    if let Some((name, v)) = extremum {
        let dashes: Vec<(f64, f64)> = (0..200u32)
            .flat_map(|k| [(t_end * f64::from(k) / 200.0, v), (t_end * (f64::from(k) + 0.5) / 200.0, v)])
            .collect();
        chart
            .draw_series(dashes.chunks(2).map(|seg| PathElement::new(seg.to_vec(), BLACK.stroke_width(2))))?
            .label(format!("{name} F = {v:.4}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    // A mission's changes of phase: a grey line at each, its new phase named at the top.
    for c in &trace.changes {
        let name = scenario.mission.phases.get(c.to).map_or("?", |p| p.name.as_str());
        chart.draw_series(LineSeries::new(
            [(c.time_s, lo - pad), (c.time_s, hi + pad)],
            RGBColor(110, 110, 110).stroke_width(1),
        ))?;
        chart.draw_series(std::iter::once(Text::new(
            name.to_string(),
            (c.time_s, hi + 0.6 * pad),
            ("sans-serif", 13).into_font().color(&RGBColor(60, 60, 60)),
        )))?;
    }
    for i in 0..trace.robots() {
        let rgb = robot_rgb(i);
        let pts = trace.times.iter().zip(&trace.values).map(|(t, v)| (*t, v[i]));
        chart
            .draw_series(LineSeries::new(pts, rgb.stroke_width(2)))?
            .label(format!("robot {i}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], rgb.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

/// (c) An animated GIF of the run over the field: robots with short trails, the
/// desired contour, the time in the caption; at most [`ANIMATION_FRAMES`] frames.
pub fn animate(scenario: &Scenario, trace: &Trace, path: &Path) -> Result<usize, RecordError> {
    register_font();
    let err = draw_err(path);
    let samples = trace.times.len();
    let frames = samples.min(ANIMATION_FRAMES);
    let pick = |f: usize| if frames <= 1 { 0 } else { f * (samples - 1) / (frames - 1) };
    let span = trace.times.last().copied().unwrap_or(0.0);
    // Real-time pacing where it is watchable: the whole run in 2 to 10 seconds.
    let delay_ms = ((span.clamp(2.0, 10.0) * 1000.0) / frames.max(1) as f64).max(20.0) as u32;
    let (w, h) = ANIMATION_SIZE;
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mut encoder =
        gif::Encoder::new(std::io::BufWriter::new(file), w as u16, h as u16, &cube_palette()).map_err(|e| err(&e))?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(|e| err(&e))?;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    let (xr, yr) = view(scenario, trace);
    let n = trace.robots();
    // A field that changes in time is drawn as it is at each frame's time, its colours
    // over the range of every frame (so that the picture does not flicker).
    let cells = HEATMAP_CELLS / 2;
    let layers: Vec<FieldLayer> = if scenario.field.changes_in_time() {
        let fields: Vec<sans_field::Field> = (0..frames).map(|f| scenario.field.at(trace.times[pick(f)])).collect();
        let range = fields.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), field| {
            let (_, a, b) = sample_field(field, xr, yr, cells);
            (lo.min(a), hi.max(b))
        });
        fields.iter().map(|field| FieldLayer::new(scenario, field, (xr, yr), cells, Some(range))).collect()
    } else {
        vec![FieldLayer::new(scenario, &scenario.field, (xr, yr), cells, None)]
    };
    for f in 0..frames {
        let k = pick(f);
        let layer = &layers[f.min(layers.len() - 1)];
        let root = BitMapBackend::with_buffer(&mut rgb, ANIMATION_SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let caption = format!("{}   t = {:.2} s", scenario.name, trace.times[k]);
        let mut chart =
            map_chart(&root, &caption, (xr, yr), Sizes { caption: 20, labels: 13, margin: 10, x_area: 35, y_area: 50 })
                .map_err(|e| err(&e))?;
        layer.draw_background(&mut chart).map_err(|e| err(&e))?;
        layer.draw_desired(&mut chart, false).map_err(|e| err(&e))?;
        let first = k.saturating_sub(samples / 10);
        for i in 0..n {
            let rgb = robot_rgb(i);
            let trail: Vec<(f64, f64)> = trace.positions[first..=k].iter().map(|ps| (ps[i][0], ps[i][1])).collect();
            for piece in unwrapped_pieces(scenario, &trail) {
                chart.draw_series(LineSeries::new(piece, rgb.stroke_width(2))).map_err(|e| err(&e))?;
            }
            let p = trace.positions[k][i];
            chart.draw_series(std::iter::once(Circle::new((p[0], p[1]), 6, rgb.filled()))).map_err(|e| err(&e))?;
            chart
                .draw_series(std::iter::once(Circle::new((p[0], p[1]), 6, BLACK.stroke_width(1))))
                .map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
        drop(chart);
        drop(root);
        let indices: Vec<u8> = rgb.chunks_exact(3).map(cube_index).collect();
        let mut frame = gif::Frame::from_indexed_pixels(w as u16, h as u16, indices, None);
        frame.delay = (delay_ms / 10) as u16;
        encoder.write_frame(&frame).map_err(|e| err(&e))?;
    }
    Ok(frames)
}

/// Levels per channel of the animation's fixed palette (6 x 7 x 6 = 252 colours).
const CUBE: [u16; 3] = [6, 7, 6];

/// One global palette for every frame: a colour cube, so frames need no per-frame
/// quantizing, never flicker, and compress well.
fn cube_palette() -> Vec<u8> {
    let mut p = Vec::with_capacity(256 * 3);
    for r in 0..CUBE[0] {
        for g in 0..CUBE[1] {
            for b in 0..CUBE[2] {
                for (v, n) in [(r, CUBE[0]), (g, CUBE[1]), (b, CUBE[2])] {
                    p.push((u32::from(v) * 255 / u32::from(n - 1)) as u8);
                }
            }
        }
    }
    p.resize(256 * 3, 0);
    p
}

fn cube_index(px: &[u8]) -> u8 {
    let level = |c: u8, n: u16| (u16::from(c) * (n - 1) + 127) / 255;
    let (r, g, b) = (level(px[0], CUBE[0]), level(px[1], CUBE[1]), level(px[2], CUBE[2]));
    (r * CUBE[1] * CUBE[2] + g * CUBE[2] + b) as u8
}

/// `sans plot`: the three pictures of a run folder (its `scenario.toml` and
/// `samples.csv`), written into `out` (default: the run folder).
pub fn plot_run(scenario: &Scenario, run_dir: &Path, out: &Path) -> Result<Vec<PathBuf>, RecordError> {
    let samples = run_dir.join("samples.csv");
    if !samples.exists() {
        return Err(RecordError::reading(
            &samples,
            "the run has no samples to plot (it was run with `--record none`): run it again without it",
        ));
    }
    let mut trace = Trace::read_csv(&samples)?;
    let mission = run_dir.join("mission.csv");
    if !scenario.mission.is_empty() && mission.exists() {
        trace.read_mission_csv(&mission, scenario)?;
    }
    let files = [out.join("trajectories.png"), out.join("values.png"), out.join("run.gif")];
    plot_trajectories(scenario, &trace, &files[0])?;
    plot_values(scenario, &trace, &files[1])?;
    animate(scenario, &trace, &files[2])?;
    Ok(files.to_vec())
}
