//! Gridded fields: values on the nodes of a regular grid, read from CSV or PNG.

use std::path::Path;

use crate::FieldError;
use crate::field::Domain;

/// Values on a regular `nx` by `ny` grid whose nodes lie on the domain's edges.
///
/// Stored row-major from `y = ymin` up (row 0 is the bottom), although files are read
/// like an image, top row first. Bilinear inside the domain; outside, the point is
/// clamped onto the domain, which gives the nearest edge value.
#[derive(Debug, Clone)]
pub struct Grid {
    nx: usize,
    ny: usize,
    values: Vec<f64>,
}

/// Where time `t` falls among frames `dt` apart (frame `k` at `k * dt`, the first at
/// `t = 0`, the last `last` when there is one): the frame at or before `t`, by the
/// times `k * dt` themselves, and the fraction `s` of the way to the next (0 exactly at
/// a frame's time, before the first and after the last).
pub(crate) fn frame_time(t: f64, dt: f64, last: Option<usize>) -> (usize, f64) {
    if t <= 0.0 || t.is_nan() {
        return (0, 0.0);
    }
    let end = last.unwrap_or(usize::MAX);
    let mut k = ((t / dt).floor() as usize).min(end);
    while k > 0 && k as f64 * dt > t {
        k -= 1;
    }
    while k < end && (k + 1) as f64 * dt <= t {
        k += 1;
    }
    if k == end { (k, 0.0) } else { (k, (t - k as f64 * dt) / dt) }
}

/// Where `x` falls along an axis of `nodes` nodes from `min` to `max` (clamped onto
/// it): the cell, the fraction of the way across it, and the cells' size.
fn locate_axis(x: f64, min: f64, max: f64, nodes: usize) -> (usize, f64, f64) {
    let h = (max - min) / (nodes - 1) as f64;
    let g = ((x.clamp(min, max) - min) / h).clamp(0.0, (nodes - 1) as f64);
    let i = (g.floor() as usize).min(nodes - 2);
    (i, g - i as f64, h)
}

/// `a` to `b` by the fraction `t`, as every bilinear value here is made (one expression,
/// so `Grid::values_on` and `Grid::value` agree bit for bit).
fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

/// The largest grid file SANS reads: 256 MiB (a CSV of some 10^7 nodes).
pub const MAX_GRID_FILE_BYTES: u64 = 256 << 20;

/// Opens a grid file for reading: a regular file of at most [`MAX_GRID_FILE_BYTES`]
/// (not a folder, a device such as `/dev/zero` or a pipe), read no further than that.
fn open_bounded(path: &Path) -> Result<std::io::Take<std::fs::File>, FieldError> {
    use std::io::Read as _;
    let err = |message: String| FieldError::Grid { path: path.to_path_buf(), message };
    let meta = std::fs::metadata(path).map_err(|e| err(format!("cannot read grid: {e}")))?;
    if !meta.is_file() {
        return Err(err("expected a grid file (CSV or PNG), found a folder, a device or a pipe".to_string()));
    }
    if meta.len() > MAX_GRID_FILE_BYTES {
        return Err(err(format!(
            "the grid file is {} bytes, more than the {MAX_GRID_FILE_BYTES} SANS reads",
            meta.len()
        )));
    }
    let file = std::fs::File::open(path).map_err(|e| err(format!("cannot read grid: {e}")))?;
    Ok(file.take(MAX_GRID_FILE_BYTES))
}

impl Grid {
    /// A grid from rows listed top (`y = ymax`) first, as files and images are.
    pub fn from_rows_top_first(rows: &[Vec<f64>]) -> Result<Self, String> {
        let ny = rows.len();
        let nx = rows.first().map_or(0, Vec::len);
        if nx < 2 || ny < 2 {
            return Err(format!("a grid needs at least 2 by 2 values, found {nx} by {ny}"));
        }
        let mut values = Vec::with_capacity(nx * ny);
        for (r, row) in rows.iter().enumerate().rev() {
            if row.len() != nx {
                return Err(format!("row {} has {} values, expected {nx} like the first row", r + 1, row.len()));
            }
            if let Some(c) = row.iter().position(|v| !v.is_finite()) {
                return Err(format!("row {}, column {}: value {} is not finite", r + 1, c + 1, row[c]));
            }
            let max = crate::load::MAX_ABS_VALUE;
            if let Some(c) = row.iter().position(|v| v.abs() > max) {
                return Err(format!("row {}, column {}: value {} is beyond +-{max:e}", r + 1, c + 1, row[c]));
            }
            values.extend_from_slice(row);
        }
        Ok(Self { nx, ny, values })
    }

    /// Reads a CSV of numbers (no header, every row the same length).
    pub fn read_csv(path: &Path) -> Result<Self, FieldError> {
        let err = |message: String| FieldError::Grid { path: path.to_path_buf(), message };
        let file = open_bounded(path)?;
        let mut reader =
            csv::ReaderBuilder::new().has_headers(false).flexible(true).trim(csv::Trim::All).from_reader(file);
        let mut rows = Vec::new();
        for (r, record) in reader.records().enumerate() {
            let record = record.map_err(|e| err(format!("cannot read grid: {e}")))?;
            let row = record
                .iter()
                .enumerate()
                .map(|(c, cell)| {
                    cell.parse::<f64>()
                        .map_err(|_| err(format!("row {}, column {}: expected a number, found `{cell}`", r + 1, c + 1)))
                })
                .collect::<Result<Vec<f64>, _>>()?;
            rows.push(row);
        }
        Self::from_rows_top_first(&rows).map_err(err)
    }

    /// Reads an 8- or 16-bit grayscale PNG; black is `min`, white is `max`.
    pub fn read_png(path: &Path, min: f64, max: f64) -> Result<Self, FieldError> {
        let err = |message: String| FieldError::Grid { path: path.to_path_buf(), message };
        let file = open_bounded(path)?;
        let decoder = png::Decoder::new(std::io::BufReader::new(file));
        let mut reader = decoder.read_info().map_err(|e| err(format!("not a readable PNG: {e}")))?;
        let size = reader.output_buffer_size().ok_or_else(|| err("PNG is too large".to_string()))?;
        let mut buf = vec![0; size];
        let info = reader.next_frame(&mut buf).map_err(|e| err(format!("corrupt PNG: {e}")))?;
        if info.color_type != png::ColorType::Grayscale {
            return Err(err(format!("expected a grayscale PNG, found {:?}", info.color_type)));
        }
        let (w, h) = (info.width as usize, info.height as usize);
        let full = match info.bit_depth {
            png::BitDepth::Eight => 255.0,
            png::BitDepth::Sixteen => 65535.0,
            other => return Err(err(format!("expected an 8- or 16-bit PNG, found {other:?}"))),
        };
        let rows: Vec<Vec<f64>> = (0..h)
            .map(|r| {
                let line = &buf[r * info.line_size..(r + 1) * info.line_size];
                (0..w)
                    .map(|c| {
                        let level = if full > 255.0 {
                            f64::from(u16::from_be_bytes([line[2 * c], line[2 * c + 1]]))
                        } else {
                            f64::from(line[c])
                        };
                        min + (max - min) * level / full
                    })
                    .collect()
            })
            .collect();
        Self::from_rows_top_first(&rows).map_err(err)
    }

    /// A grid of `nx` by `ny` nodes from its values, row-major from `y = ymin` up.
    pub(crate) fn from_nodes(nx: usize, ny: usize, values: Vec<f64>) -> Self {
        debug_assert_eq!(values.len(), nx * ny);
        Grid { nx, ny, values }
    }

    /// `(1 - s) a + s b` node by node (`a` itself at `s = 0`, `b` at `s = 1`): a frame
    /// between two of a grid's frames in time. The grids have the same nodes.
    #[must_use]
    pub fn between(a: &Grid, b: &Grid, s: f64) -> Grid {
        debug_assert_eq!((a.nx, a.ny), (b.nx, b.ny));
        let values = a.values.iter().zip(&b.values).map(|(a, b)| (1.0 - s) * a + s * b).collect();
        Grid { nx: a.nx, ny: a.ny, values }
    }

    /// The frames of `variable` in a `NetCDF` classic file (docs/fields-in-time.md): its
    /// dimensions `(time, y, x)`, or `(y, x)` for one frame, rows from `y = ymin` up (as
    /// CF files list latitudes, south first); `scale_factor` and `add_offset` applied as
    /// the CF conventions say, and a `_FillValue` refused as a missing value.
    pub fn read_netcdf(path: &Path, variable: &str) -> Result<Vec<Self>, FieldError> {
        let err = |message: String| FieldError::Grid { path: path.to_path_buf(), message };
        drop(open_bounded(path)?);
        let mut reader = netcdf3::FileReader::open(path).map_err(|e| err(format!("cannot read NetCDF: {e:?}")))?;
        let var = reader.data_set().get_var(variable).ok_or_else(|| {
            let names = reader.data_set().get_var_names().join(", ");
            err(format!("no variable `{variable}` (the file has: {names})"))
        })?;
        let dims: Vec<usize> = var.get_dims().iter().map(|d| d.size()).collect();
        let (frames, ny, nx) = match dims[..] {
            [t, y, x] => (t, y, x),
            [y, x] => (1, y, x),
            _ => {
                return Err(err(format!(
                    "variable `{variable}` has {} dimensions ({}): expected (time, y, x) or (y, x)",
                    dims.len(),
                    var.dim_names().join(", ")
                )));
            }
        };
        let attr = |name: &str| {
            var.get_attr_f64(name)
                .map(|a| a.first().copied())
                .or_else(|| var.get_attr_f32(name).map(|a| a.first().map(|v| f64::from(*v))))
                .flatten()
        };
        let (scale, offset, fill) =
            (attr("scale_factor").unwrap_or(1.0), attr("add_offset").unwrap_or(0.0), attr("_FillValue"));
        let values: Vec<f64> =
            match reader.read_var(variable).map_err(|e| err(format!("cannot read `{variable}`: {e:?}")))? {
                netcdf3::DataVector::I8(v) => v.into_iter().map(f64::from).collect(),
                netcdf3::DataVector::U8(v) => v.into_iter().map(f64::from).collect(),
                netcdf3::DataVector::I16(v) => v.into_iter().map(f64::from).collect(),
                netcdf3::DataVector::I32(v) => v.into_iter().map(f64::from).collect(),
                netcdf3::DataVector::F32(v) => v.into_iter().map(f64::from).collect(),
                netcdf3::DataVector::F64(v) => v,
            };
        if frames == 0 || values.len() != frames * nx * ny {
            return Err(err(format!(
                "variable `{variable}` holds {} values for {frames} frames of {ny} by {nx}: expected at least one whole frame",
                values.len()
            )));
        }
        let unpack = |raw: f64| if fill == Some(raw) { f64::NAN } else { raw * scale + offset };
        (0..frames)
            .map(|k| {
                // The file's rows run from y = ymin up; a grid is built top row first.
                let frame = &values[k * nx * ny..(k + 1) * nx * ny];
                let rows: Vec<Vec<f64>> =
                    (0..ny).rev().map(|j| frame[j * nx..(j + 1) * nx].iter().map(|v| unpack(*v)).collect()).collect();
                Self::from_rows_top_first(&rows).map_err(|m| err(format!("`{variable}`, frame {k}: {m}")))
            })
            .collect()
    }

    /// Nodes along x.
    #[must_use]
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// The largest magnitude on any node.
    #[must_use]
    pub fn max_abs(&self) -> f64 {
        self.values.iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    /// Nodes along y.
    #[must_use]
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// The value at node `(i, j)`, `j = 0` the bottom row.
    #[must_use]
    pub fn node(&self, i: usize, j: usize) -> f64 {
        self.values[j * self.nx + i]
    }

    /// Where node `(i, j)` lies.
    #[must_use]
    pub fn node_position(&self, domain: &Domain, i: usize, j: usize) -> [f64; 2] {
        [
            domain.xmin + (domain.xmax - domain.xmin) * i as f64 / (self.nx - 1) as f64,
            domain.ymin + (domain.ymax - domain.ymin) * j as f64 / (self.ny - 1) as f64,
        ]
    }

    /// Cell indices, fractional offsets and cell sizes for a point (clamped onto the domain).
    fn locate(&self, domain: &Domain, p: [f64; 2]) -> (usize, usize, f64, f64, f64, f64) {
        let (i, fx, hx) = locate_axis(p[0], domain.xmin, domain.xmax, self.nx);
        let (j, fy, hy) = locate_axis(p[1], domain.ymin, domain.ymax, self.ny);
        (i, j, fx, fy, hx, hy)
    }

    /// The bilinear interpolant in cell `(i, j)`, `(fx, fy)` of the way across it.
    fn bilinear(&self, i: usize, j: usize, fx: f64, fy: f64) -> f64 {
        let (v00, v10, v01, v11) = (self.node(i, j), self.node(i + 1, j), self.node(i, j + 1), self.node(i + 1, j + 1));
        lerp(lerp(v00, v10, fx), lerp(v01, v11, fx), fy)
    }

    /// Bilinear value (nearest edge value outside the domain).
    #[must_use]
    pub fn value(&self, domain: &Domain, p: [f64; 2]) -> f64 {
        let (i, j, fx, fy, _, _) = self.locate(domain, p);
        self.bilinear(i, j, fx, fy)
    }

    /// `offset + self.value(domain, [x, y])` at every `x` of `xs` and `y` of `ys`, row
    /// by row (`y` the outer loop): bit for bit those values, with each column's and
    /// each row's cell found once instead of at every point, and the interpolation along
    /// `x` done once for all the `y` in one row of cells.
    #[must_use]
    pub fn values_on(&self, domain: &Domain, offset: f64, xs: &[f64], ys: &[f64]) -> Vec<f64> {
        let columns: Vec<(usize, f64)> = xs
            .iter()
            .map(|&x| {
                let (i, fx, _) = locate_axis(x, domain.xmin, domain.xmax, self.nx);
                (i, fx)
            })
            .collect();
        let mut values = Vec::with_capacity(xs.len() * ys.len());
        // `bilinear`'s two values along x, at every column, for the row of cells `cells`:
        // the same for every `y` in that row, found once for all of them.
        let (mut bottom, mut top) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
        let mut cells = usize::MAX;
        for &y in ys {
            let (j, fy, _) = locate_axis(y, domain.ymin, domain.ymax, self.ny);
            if j != cells {
                let (low, high) =
                    (&self.values[j * self.nx..][..self.nx], &self.values[(j + 1) * self.nx..][..self.nx]);
                for ((b, t), &(i, fx)) in bottom.iter_mut().zip(&mut top).zip(&columns) {
                    (*b, *t) = (lerp(low[i], low[i + 1], fx), lerp(high[i], high[i + 1], fx));
                }
                cells = j;
            }
            values.extend(bottom.iter().zip(&top).map(|(&b, &t)| offset + lerp(b, t, fy)));
        }
        values
    }

    /// The bilinear interpolant's gradient; zero across an edge the point lies beyond.
    #[must_use]
    pub fn gradient(&self, domain: &Domain, p: [f64; 2]) -> [f64; 2] {
        let (i, j, fx, fy, hx, hy) = self.locate(domain, p);
        let (v00, v10, v01, v11) = (self.node(i, j), self.node(i + 1, j), self.node(i, j + 1), self.node(i + 1, j + 1));
        let outside_x = p[0] < domain.xmin || p[0] > domain.xmax;
        let outside_y = p[1] < domain.ymin || p[1] > domain.ymax;
        let gx = if outside_x { 0.0 } else { ((v10 - v00) * (1.0 - fy) + (v11 - v01) * fy) / hx };
        let gy = if outside_y { 0.0 } else { ((v01 - v00) * (1.0 - fx) + (v11 - v10) * fx) / hy };
        [gx, gy]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_inside_edge_outside() {
        // Top row first: y = 1 is [2, 3], y = 0 is [0, 1].
        let g = Grid::from_rows_top_first(&[vec![2.0, 3.0], vec![0.0, 1.0]]).unwrap();
        let d = Domain { xmin: 0.0, xmax: 1.0, ymin: 0.0, ymax: 1.0 };
        assert_eq!(g.value(&d, [0.0, 0.0]), 0.0);
        assert_eq!(g.value(&d, [1.0, 1.0]), 3.0);
        assert!((g.value(&d, [0.5, 0.5]) - 1.5).abs() < 1e-15);
        assert_eq!(g.value(&d, [5.0, -3.0]), 1.0);
        assert_eq!(g.gradient(&d, [0.25, 0.5]), [1.0, 2.0]);
        assert_eq!(g.gradient(&d, [0.25, 9.0]), [1.0, 0.0]);
    }

    #[test]
    fn values_on_a_lattice_are_the_values_point_by_point() {
        // An uneven 7 x 5 grid over an odd domain, sampled on lattices finer and coarser
        // than it, nodes and cell edges included, and beyond the domain on every side.
        let (nx, ny) = (7, 5);
        let nodes: Vec<f64> = (0..nx * ny).map(|k| ((k * 37 % 11) as f64 - 4.3) * 1.7e-3 + (k as f64).sqrt()).collect();
        let g = Grid::from_nodes(nx, ny, nodes);
        let d = Domain { xmin: -300.0, xmax: 300.0, ymin: -0.1, ymax: 1e3 / 3.0 };
        for n in [2_usize, 5, 7, 13, 129, 257] {
            let lattice = |min: f64, max: f64| -> Vec<f64> {
                let h = (max - min) / (n - 1) as f64;
                let mut v: Vec<f64> = (0..n).map(|i| min + h * i as f64).collect();
                v.extend([min - 1.0, max + 1e-9, f64::MAX, -f64::MAX, min, max]);
                v
            };
            let (xs, ys) = (lattice(d.xmin, d.xmax), lattice(d.ymin, d.ymax));
            let got = g.values_on(&d, 0.25, &xs, &ys);
            assert_eq!(got.len(), xs.len() * ys.len());
            for (j, &y) in ys.iter().enumerate() {
                for (i, &x) in xs.iter().enumerate() {
                    let want = 0.25 + g.value(&d, [x, y]);
                    assert_eq!(got[j * xs.len() + i].to_bits(), want.to_bits(), "n = {n}, ({x}, {y})");
                }
            }
        }
    }

    fn write_png(path: &Path, width: u32, height: u32, depth: png::BitDepth, data: &[u8]) {
        let file = std::fs::File::create(path).unwrap();
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(depth);
        enc.write_header().unwrap().write_image_data(data).unwrap();
    }

    #[test]
    fn png_grids_map_black_to_min_and_white_to_max_top_row_first() {
        let dir = std::env::temp_dir().join(format!("sans-png-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let d = Domain { xmin: 0.0, xmax: 1.0, ymin: 0.0, ymax: 1.0 };
        // 8-bit, 2 by 2: top row black, white; bottom row white, black.
        let p8 = dir.join("g8.png");
        write_png(&p8, 2, 2, png::BitDepth::Eight, &[0, 255, 255, 0]);
        let g = Grid::read_png(&p8, -25.0, 70.0).unwrap();
        assert_eq!(g.value(&d, [0.0, 1.0]), -25.0);
        assert_eq!(g.value(&d, [1.0, 1.0]), 70.0);
        assert_eq!(g.value(&d, [0.0, 0.0]), 70.0);
        // 16-bit, big-endian samples: 0x8000 of 0xFFFF.
        let p16 = dir.join("g16.png");
        write_png(&p16, 2, 2, png::BitDepth::Sixteen, &[0x80, 0x00, 0x80, 0x00, 0x00, 0x00, 0xFF, 0xFF]);
        let g = Grid::read_png(&p16, 0.0, 1.0).unwrap();
        assert!((g.value(&d, [0.0, 1.0]) - 32768.0 / 65535.0).abs() < 1e-15);
        assert_eq!(g.value(&d, [1.0, 0.0]), 1.0);
        // A colour image is refused with the reason.
        let rgb = dir.join("rgb.png");
        let file = std::fs::File::create(&rgb).unwrap();
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), 1, 1);
        enc.set_color(png::ColorType::Rgb);
        enc.write_header().unwrap().write_image_data(&[1, 2, 3]).unwrap();
        let err = Grid::read_png(&rgb, 0.0, 1.0).unwrap_err().to_string();
        assert!(err.contains("rgb.png") && err.contains("grayscale"), "{err}");
    }

    #[test]
    fn ragged_or_tiny_grids_are_refused() {
        assert!(Grid::from_rows_top_first(&[vec![1.0, 2.0], vec![1.0]]).unwrap_err().contains("row 2"));
        assert!(Grid::from_rows_top_first(&[vec![1.0, 2.0]]).is_err());
        assert!(Grid::from_rows_top_first(&[vec![1.0, f64::NAN], vec![1.0, 2.0]]).unwrap_err().contains("not finite"));
    }
}
