//! Fields that change in time (docs/fields-in-time.md): a moving term is its still self
//! at the shifted point, a path is followed exactly at its points and linearly between,
//! strengths fade and grow as written, the engine reads the field at each step's time,
//! a field that does not change is the same field, and bad keys are refused by name.

use crate::common;

use std::path::Path;

use sans::Field;
use sans::field::FieldKind;
use sans_config::Source;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn field(text: &str) -> Result<Field, String> {
    let source = Source::from_text(Path::new("fields/test.toml"), text.to_string());
    Field::from_source(&source).map_err(|e| e.to_string())
}

const HEAD: &str = "name = \"t\"\ndomain = [-100.0, 100.0, -100.0, 100.0]\n";

/// Points over the domain and a little past it.
fn points() -> Vec<[f64; 2]> {
    (0..60).map(f64::from).map(|i| [-110.0 + 3.7 * i, 95.0 - 3.1 * i]).collect()
}

#[test]
fn a_moving_term_is_its_still_self_at_the_shifted_point() {
    let v = [3.0, -1.5];
    for term in [
        "kind = \"mound\"\namplitude = 5.0\nrolloff = 1e-3\ncenter = [10.0, -20.0]",
        "kind = \"gaussian\"\namplitude = 5.0\ncenter = [10.0, -20.0]\nsigma_m = [15.0, 30.0]",
        "kind = \"paraboloid\"\na = 0.01\ncenter = [10.0, -20.0]",
        "kind = \"expr\"\nexpr = \"sin(x / 20) * cos(y / 30)\"",
        // A plane's reference point is its origin: `g . (p - t v)`.
        "kind = \"plane\"\ngradient = [0.5, -2.0]",
    ] {
        let still = field(&format!("{HEAD}[[term]]\n{term}\n")).unwrap();
        let moving = field(&format!("{HEAD}[[term]]\n{term}\nvelocity_mps = [{}, {}]\n", v[0], v[1])).unwrap();
        assert!(!still.changes_in_time() && moving.changes_in_time(), "{term}");
        for t in [0.0, 1.5, 10.0, 37.25] {
            let now = moving.at(t);
            for p in points() {
                let want = still.value([p[0] - t * v[0], p[1] - t * v[1]]);
                let got = now.value(p);
                assert!((got - want).abs() <= 1e-9 * (1.0 + want.abs()), "{term} at {p:?}, t {t}: {got} vs {want}");
            }
        }
        // At t = 0 the moving field is the still one, bit for bit.
        for p in points() {
            assert_eq!(moving.at(0.0).value(p).to_bits(), still.value(p).to_bits(), "{term}");
        }
    }
}

#[test]
fn a_moving_ridges_crest_moves_and_its_envelope_stays() {
    // files.md: the crest line's point (or the circle's centre) at time t is `c + t v`;
    // "nothing else of the term changes", so the envelope stays where the file puts it.
    let v = [3.0, -1.5];
    let line = |point: [f64; 2]| {
        format!(
            "kind = \"ridge\"\namplitude = 4.0\ncrest = {{ line = {{ point = [{:?}, {:?}], normal = [-3.0, 1.0] }} }}\nwidth_rolloff = 0.05\nenvelope = {{ axis = \"y\", center = 5.0, rolloff = 0.01 }}",
            point[0], point[1]
        )
    };
    let circle = |center: [f64; 2]| {
        format!(
            "kind = \"ridge\"\namplitude = 4.0\ncrest = {{ circle = {{ center = [{:?}, {:?}], radius_m = 30.0 }} }}\nwidth_rolloff = 0.1\nenvelope = {{ axis = \"radial\", center = [0.0, 10.0], rolloff = 0.01 }}",
            center[0], center[1]
        )
    };
    for (ridge, at) in [(&line as &dyn Fn([f64; 2]) -> String, [0.0, 0.0]), (&circle, [5.0, 5.0])] {
        let moving = field(&format!("{HEAD}[[term]]\n{}\nvelocity_mps = [{}, {}]\n", ridge(at), v[0], v[1])).unwrap();
        for t in [0.0, 1.5, 10.0, 37.25] {
            let to = [at[0] + t * v[0], at[1] + t * v[1]];
            let still = field(&format!("{HEAD}[[term]]\n{}\n", ridge(to))).unwrap();
            let (now, carried) = (moving.at(t), field(&format!("{HEAD}[[term]]\n{}\n", ridge(at))).unwrap());
            let mut apart = 0.0f64;
            for p in points() {
                assert_eq!(now.value(p).to_bits(), still.value(p).to_bits(), "t {t} at {p:?}");
                // Not the ridge carried whole: its envelope would have moved too.
                apart = apart.max((now.value(p) - carried.value([p[0] - t * v[0], p[1] - t * v[1]])).abs());
            }
            assert!(t == 0.0 || apart > 1e-6, "t {t}: the envelope moved with the crest");
        }
    }
}

#[test]
fn a_path_is_followed_exactly_at_its_points_and_linearly_between() {
    let text = format!(
        "{HEAD}[[term]]\nkind = \"mound\"\namplitude = 10.0\nrolloff = 1e-2\ncenter = [0.0, 0.0]\npath = [[2.0, 10.0, 0.0], [4.0, 10.0, 20.0], [8.0, -30.0, 20.0]]\n"
    );
    let f = field(&text).unwrap();
    let top = |t: f64| match f.at(t).kind() {
        FieldKind::Terms(terms) => match &terms[0] {
            sans::field::Term::Mound { center, .. } => *center,
            other => panic!("{other:?}"),
        },
        FieldKind::Grid(_) => unreachable!(),
    };
    // Held before the first point and after the last; exact at each point.
    for (t, at) in
        [(0.0, [10.0, 0.0]), (2.0, [10.0, 0.0]), (4.0, [10.0, 20.0]), (8.0, [-30.0, 20.0]), (99.0, [-30.0, 20.0])]
    {
        assert_eq!(top(t), at, "t = {t}");
        assert_eq!(f.at(t).value(at), 10.0, "the peak at t = {t}");
    }
    // Linear between: a quarter of the way from (10, 20) to (-30, 20) at t = 5.
    assert_eq!(top(5.0), [0.0, 20.0]);
    assert_eq!(top(3.0), [10.0, 10.0]);
    // The extrema search finds the moved peak.
    let max = f.at(5.0).global_max();
    assert!((max.at[0] - 0.0).abs() < 1e-3 && (max.at[1] - 20.0).abs() < 1e-3, "{max:?}");
}

#[test]
fn strengths_fade_and_grow_as_written() {
    let mound = "kind = \"mound\"\namplitude = 8.0\nrolloff = 1e-3\ncenter = [0.0, 0.0]";
    let halving = field(&format!("{HEAD}[[term]]\n{mound}\nhalf_life_s = 10.0\n")).unwrap();
    for (t, peak) in [(0.0, 8.0), (10.0, 4.0), (20.0, 2.0), (30.0, 1.0)] {
        assert_eq!(halving.at(t).value([0.0, 0.0]), peak, "half-life at t = {t}");
    }
    let growing = field(&format!("{HEAD}[[term]]\n{mound}\ngrowth_per_s = 0.1\n")).unwrap();
    let e = growing.at(10.0).value([0.0, 0.0]);
    assert!((e - 8.0 * std::f64::consts::E).abs() < 1e-12, "{e}");
    // An expr in t, and an expr carried by a velocity.
    let wave = field(&format!("{HEAD}[[term]]\nkind = \"expr\"\nexpr = \"x + 2 * t\"\n")).unwrap();
    assert!(wave.changes_in_time());
    assert_eq!(wave.at(3.0).value([1.0, 0.0]), 7.0);
    let carried =
        field(&format!("{HEAD}[[term]]\nkind = \"expr\"\nexpr = \"x * t\"\nvelocity_mps = [1.0, 0.0]\n")).unwrap();
    assert_eq!(carried.at(2.0).value([5.0, 0.0]), 6.0, "(5 - 2 * 1) * 2");
}

#[test]
fn a_field_that_does_not_change_is_the_same_field() {
    for name in ["complex", "single_source", "ridge", "saddle", "plume", "hill_grid"] {
        let f = Field::load(&Path::new(ROOT).join("fields").join(format!("{name}.toml"))).unwrap();
        assert!(!f.changes_in_time(), "{name}");
        let at = f.at(123.0);
        for p in points() {
            assert_eq!(at.value(p).to_bits(), f.value(p).to_bits(), "{name} at {p:?}");
        }
    }
}

/// Checks each sample's values against the field as it is at the sample's time.
struct AtItsTime<'a> {
    field: &'a Field,
    samples: usize,
}

impl sans::engine::Observer for AtItsTime<'_> {
    fn observe(&mut self, s: &sans::engine::Sample<'_>) -> Result<(), sans::engine::OutputError> {
        assert_eq!(s.time_s.to_bits(), (s.k as f64 * 0.01).to_bits(), "t_k = k dt");
        let now = self.field.at(s.time_s);
        for (p, v) in s.positions.iter().zip(s.values) {
            assert_eq!(v.to_bits(), now.value(*p).to_bits(), "sample {}", s.k);
            // Not the field as it was at the start (it has moved by then).
            if s.k > 50 {
                assert_ne!(v.to_bits(), self.field.value(*p).to_bits(), "sample {}", s.k);
            }
        }
        // The gradient the metrics use is the field's at that time too.
        if let Some(g) = s.gradients {
            for (p, g) in s.positions.iter().zip(g) {
                assert_eq!(g.map(f64::to_bits), now.gradient(*p).map(f64::to_bits));
            }
        }
        self.samples += 1;
        Ok(())
    }

    fn wants_gradients(&self) -> bool {
        true
    }
}

#[test]
fn the_engine_reads_the_field_at_each_steps_time() {
    let scenario = common::shipped("drifting_source", &[("duration_s", toml::Value::Float(2.0))]);
    let mut check = AtItsTime { field: &scenario.field, samples: 0 };
    sans::Simulation::new(&scenario).run(&mut check).unwrap();
    assert_eq!(check.samples, 201);
    // The shipped study's field: its top where the velocity has carried it.
    let f = Field::load(&Path::new(ROOT).join("fields/drifting_source.toml")).unwrap();
    // docs/fields-in-time.md: at (167, 114) 30 s in.
    let max = f.at(30.0).global_max();
    assert!((max.at[0] - 167.0).abs() < 1e-3 && (max.at[1] - 114.0).abs() < 1e-3, "{max:?}");
    let max = f.at(60.0).global_max();
    assert!((max.at[0] - (215.0 - 96.0)).abs() < 1e-3 && (max.at[1] - (150.0 - 72.0)).abs() < 1e-3, "{max:?}");
}

#[test]
fn bad_keys_of_change_are_refused_by_name() {
    let mound = "[[term]]\nkind = \"mound\"\namplitude = 1.0\ncenter = [0.0, 0.0]\n";
    for (extra, key, says) in [
        ("velocity_mps = [1.0, 0.0]\npath = [[0.0, 0.0, 0.0]]\n", "path", "not both"),
        ("path = [[1.0, 0.0, 0.0], [1.0, 2.0, 0.0]]\n", "path", "strictly increasing"),
        ("path = []\n", "path", "expected 1 to"),
        ("path = [[1.0, 0.0]]\n", "path[0]", "expected [t, x, y]"),
        ("velocity_mps = [1.0]\n", "velocity_mps", "2 numbers"),
        ("half_life_s = 0.0\n", "half_life_s", "greater than 0"),
        ("half_life_s = 3.0\ngrowth_per_s = 0.1\n", "half_life_s", "not both"),
        ("global_max = { value = 1.0, at = [0.0, 0.0] }\nvelocity_mps = [1.0, 0.0]\n", "", ""),
    ] {
        let text = if extra.starts_with("global_max") {
            format!("{HEAD}global_max = {{ value = 1.0, at = [0.0, 0.0] }}\n{mound}velocity_mps = [1.0, 0.0]\n")
        } else {
            format!("{HEAD}{mound}{extra}")
        };
        let e = field(&text).expect_err(extra);
        let (key, says) = if key.is_empty() { ("global_max", "no fixed extremum") } else { (key, says) };
        assert!(e.contains(key) && e.contains(says), "{extra}: {e}");
        assert!(e.contains("fields/test.toml"), "names the file: {e}");
    }
}

/// The metrics of `scenarios/drifting_source.toml` with its field's velocity set to
/// `v` and the seeded random start `seed` (a box around the circle's centre).
fn chase(v: [f64; 2], seed: Option<u64>) -> sans::Metrics {
    let dir = std::env::temp_dir().join(format!("sans-chase-{}-{}-{seed:?}", v[0], v[1]));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(Path::new(ROOT).join("fields/drifting_source.toml")).unwrap();
    let text = text.replace("velocity_mps = [-1.6, -1.2]", &format!("velocity_mps = [{:?}, {:?}]", v[0], v[1]));
    std::fs::write(dir.join("field.toml"), text).unwrap();
    let scenario = std::fs::read_to_string(Path::new(ROOT).join("scenarios/drifting_source.toml")).unwrap();
    let mut scenario =
        scenario.replace("../fields/drifting_source.toml", &dir.join("field.toml").display().to_string());
    if let Some(seed) = seed {
        scenario = scenario.replace("dt_s = 0.01", &format!("dt_s = 0.01\nseed = {seed}")).replace(
            "[initial]\nkind = \"circle\"\nradius_m = 5.0\ncenter = [5.0, 5.0]",
            "[initial]\nkind = \"random\"\nbox = [-20.0, 20.0, -20.0, 20.0]",
        );
        assert!(scenario.contains("random"), "the start replaced");
    }
    let scenario = common::scenario(&scenario);
    sans::run::metrics_only(&scenario).unwrap()
}

#[test]
fn find_max_keeps_up_with_a_slower_source_and_loses_a_faster_one() {
    // docs/fields-in-time.md: the shipped run.
    let m = chase([-1.6, -1.2], None);
    assert_eq!(m.success, Some(true), "{m:?}");
    assert_eq!(format!("{:.2}", m.time_to_target_s.unwrap()), "10.47");
    assert_eq!(format!("{:.2}", m.tracking_error_m.unwrap()), "3.95");
    // From seeded random starts a source at 2 m/s is caught and held within 5 m (the
    // swarm moves at 45 m/s)...
    for seed in 1..=3 {
        let m = chase([-1.6, -1.2], Some(seed));
        assert!(m.time_to_target_s.is_some_and(|t| t < 20.0), "seed {seed}: {m:?}");
        assert!(m.tracking_error_m.is_some_and(|e| e < 5.0), "seed {seed}: {m:?}");
        assert_eq!(m.success, Some(true), "seed {seed}: {m:?}");
    }
    // ...and one at 60 m/s, faster than the swarm, runs over it and away.
    for seed in 1..=3 {
        let m = chase([-48.0, -36.0], Some(seed));
        assert_eq!(m.success, Some(false), "seed {seed}: {m:?}");
        assert!(m.tracking_error_m.is_none_or(|e| e > 300.0), "seed {seed}: {m:?}");
    }
}

/// A folder with three CSV frames of a 3 by 2 grid and a field file of them.
fn frames_dir(name: &str, field: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sans-frames-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("f0.csv"), "0,1,2\n3,4,5\n").unwrap();
    std::fs::write(dir.join("f1.csv"), "10,11,12\n13,14,15\n").unwrap();
    std::fs::write(dir.join("f2.csv"), "-5,-5,-5\n0.1,0.2,0.3\n").unwrap();
    std::fs::write(dir.join("small.csv"), "1,2\n3,4\n").unwrap();
    std::fs::write(dir.join("field.toml"), field).unwrap();
    dir
}

#[test]
fn grid_frames_are_exact_at_their_times_and_linear_between() {
    let head = "name = \"frames\"\ndomain = [0.0, 20.0, 0.0, 10.0]\n";
    let dir =
        frames_dir("ok", &format!("{head}[grid]\nframes = [\"f0.csv\", \"f1.csv\", \"f2.csv\"]\nframe_dt_s = 0.3\n"));
    let f = Field::load(&dir.join("field.toml")).unwrap();
    assert!(f.changes_in_time());
    let alone = |frame: &str| {
        std::fs::write(dir.join(format!("{frame}.toml")), format!("{head}[grid]\npath = \"{frame}.csv\"\n")).unwrap();
        Field::load(&dir.join(format!("{frame}.toml"))).unwrap()
    };
    let frames = [alone("f0"), alone("f1"), alone("f2")];
    let points: Vec<[f64; 2]> = (0..40).map(|i| [0.5 * f64::from(i), 0.25 * f64::from(i % 37)]).collect();
    // Exactly each frame at its time k * dt (0.3 * 2 / 0.3 is not 2 in floating point),
    // the first before 0 and the last after its time.
    for (t, k) in [(-1.0, 0), (0.0, 0), (0.3, 1), (2.0 * 0.3, 2), (5.0, 2)] {
        for p in &points {
            assert_eq!(f.at(t).value(*p).to_bits(), frames[k].value(*p).to_bits(), "t = {t}, {p:?}");
        }
    }
    // Linear between: a third of the way from frame 1 to frame 2.
    let t = 0.3 + 0.1;
    for p in &points {
        let (a, b) = (frames[1].value(*p), frames[2].value(*p));
        let s = (t - 0.3) / 0.3;
        assert!((f.at(t).value(*p) - ((1.0 - s) * a + s * b)).abs() < 1e-12, "{p:?}");
    }
    // A corner node moves from 3 (frame 0's bottom-left) towards 13.
    assert_eq!(f.at(0.15).value([0.0, 0.0]), 8.0);
}

#[test]
fn bad_grid_frames_are_refused_by_name() {
    let head = "name = \"frames\"\ndomain = [0.0, 20.0, 0.0, 10.0]\n[grid]\n";
    for (grid, says) in [
        ("frames = [\"f0.csv\", \"small.csv\"]\nframe_dt_s = 1.0\n", "frames[1]"),
        ("frames = [\"f0.csv\", \"f1.csv\"]\n", "frame_dt_s"),
        ("frames = [\"f0.csv\"]\nframe_dt_s = -1.0\n", "frame_dt_s"),
        ("frames = []\nframe_dt_s = 1.0\n", "expected 1 to"),
        ("frames = [\"f0.csv\", 3]\nframe_dt_s = 1.0\n", "frames[1]"),
        ("frames = [\"f0.csv\", \"gone.csv\"]\nframe_dt_s = 1.0\n", "does not exist"),
        ("path = \"f0.csv\"\nframes = [\"f0.csv\"]\nframe_dt_s = 1.0\n", "not both"),
    ] {
        let dir = frames_dir("bad", &format!("{head}{grid}"));
        let e = Field::load(&dir.join("field.toml")).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains(says) && e.contains("field.toml"), "{grid}: {e}");
    }
}

/// A `NetCDF` classic file of `sst(time, y, x)`: 3 frames of 2 by 3, stored as `f32`
/// packed with `scale_factor` 0.5 and `add_offset` 10, and a fill value.
fn netcdf(path: &Path, fill_at: Option<usize>) {
    use netcdf3::{DataSet, FileWriter, Version};
    let mut d = DataSet::new();
    d.add_fixed_dim("time", 3).unwrap();
    d.add_fixed_dim("y", 2).unwrap();
    d.add_fixed_dim("x", 3).unwrap();
    d.add_var_f32("sst", &["time", "y", "x"]).unwrap();
    d.add_var_attr_f64("sst", "scale_factor", vec![0.5]).unwrap();
    d.add_var_attr_f64("sst", "add_offset", vec![10.0]).unwrap();
    d.add_var_attr_f32("sst", "_FillValue", vec![-999.0]).unwrap();
    // Frame k, row j (from y = ymin up), column i: 100 k + 10 j + i.
    let mut data: Vec<f32> =
        (0..3).flat_map(|k| (0..2).flat_map(move |j| (0..3).map(move |i| (100 * k + 10 * j + i) as f32))).collect();
    if let Some(at) = fill_at {
        data[at] = -999.0;
    }
    let _ = std::fs::remove_file(path);
    let mut w = FileWriter::create_new(path).unwrap();
    w.set_def(&d, Version::Classic, 0).unwrap();
    w.write_var_f32("sst", &data).unwrap();
    w.close().unwrap();
}

#[test]
fn grid_frames_read_from_netcdf_are_unpacked_bottom_row_first() {
    let dir = std::env::temp_dir().join("sans-netcdf");
    std::fs::create_dir_all(&dir).unwrap();
    netcdf(&dir.join("sst.nc"), None);
    let head = "name = \"sst\"\ndomain = [0.0, 20.0, 0.0, 10.0]\n[grid]\n";
    std::fs::write(
        dir.join("field.toml"),
        format!("{head}netcdf = \"sst.nc\"\nvariable = \"sst\"\nframe_dt_s = 60.0\n"),
    )
    .unwrap();
    let f = Field::load(&dir.join("field.toml")).unwrap();
    assert!(f.changes_in_time());
    assert_eq!(f.frames().0.len(), 3);
    // Node (i, j) of frame k is 0.5 (100 k + 10 j + i) + 10; (0, 0) is the bottom-left.
    for (t, k) in [(0.0, 0.0), (60.0, 1.0), (120.0, 2.0)] {
        for (p, j, i) in
            [([0.0, 0.0], 0.0, 0.0), ([20.0, 0.0], 0.0, 2.0), ([0.0, 10.0], 1.0, 0.0), ([20.0, 10.0], 1.0, 2.0)]
        {
            let want = 0.5 * (100.0 * k + 10.0 * j + i) + 10.0;
            assert_eq!(f.at(t).value(p), want, "t {t} at {p:?}");
        }
    }
    // Halfway between frames 0 and 1 at the bottom-left: 10 and 60.
    assert_eq!(f.at(30.0).value([0.0, 0.0]), 35.0);
    // A missing value, an unknown variable and a missing key are refused by name.
    netcdf(&dir.join("holes.nc"), Some(7));
    std::fs::write(
        dir.join("holes.toml"),
        format!("{head}netcdf = \"holes.nc\"\nvariable = \"sst\"\nframe_dt_s = 60.0\n"),
    )
    .unwrap();
    let e = Field::load(&dir.join("holes.toml")).unwrap_err().to_string();
    assert!(e.contains("holes.nc") && e.contains("frame 1") && e.contains("not finite"), "{e}");
    std::fs::write(
        dir.join("other.toml"),
        format!("{head}netcdf = \"sst.nc\"\nvariable = \"sea\"\nframe_dt_s = 1.0\n"),
    )
    .unwrap();
    let e = Field::load(&dir.join("other.toml")).unwrap_err().to_string();
    assert!(e.contains("no variable `sea`") && e.contains("sst"), "{e}");
    std::fs::write(dir.join("nodt.toml"), format!("{head}netcdf = \"sst.nc\"\nvariable = \"sst\"\n")).unwrap();
    let e = Field::load(&dir.join("nodt.toml")).unwrap_err().to_string();
    assert!(e.contains("frame_dt_s") && e.contains("nodt.toml"), "{e}");
}

const PLUME: &str =
    "[plume]\nsource = [0.0, 0.0]\nrate = 100.0\ncurrent_mps = [1.0, 0.0]\ndiffusivity_m2ps = 2.0\nnodes = [21, 21]\n";

#[test]
fn bad_plume_keys_are_refused_by_name() {
    let mound = "[[term]]\nkind = \"mound\"\namplitude = 1.0\ncenter = [0.0, 0.0]\n";
    for (text, key, says) in [
        (format!("{HEAD}{mound}{PLUME}"), "plume", "one of"),
        (format!("{HEAD}{}", PLUME.replace("[0.0, 0.0]", "[0.0, 300.0]")), "plume.source", "inside the domain"),
        (format!("{HEAD}{}", PLUME.replace("[21, 21]", "[2, 21]")), "plume.nodes", "at least 3"),
        (format!("{HEAD}{}", PLUME.replace("[21, 21]", "[20.5, 21]")), "plume.nodes", "whole numbers"),
        (format!("{HEAD}{}", PLUME.replace("rate = 100.0", "rate = -1.0")), "plume.rate", "greater than 0"),
        (
            format!("{HEAD}{}current_u = \"u.csv\"\n", PLUME.replace("current_mps = [1.0, 0.0]\n", "")),
            "plume.current_v",
            "both",
        ),
        (format!("{HEAD}{PLUME}current_u = \"u.csv\"\ncurrent_v = \"v.csv\"\n"), "current_mps", "not both"),
        (
            format!(
                "{HEAD}{}current_u = \"no_u.csv\"\ncurrent_v = \"no_v.csv\"\n",
                PLUME.replace("current_mps = [1.0, 0.0]\n", "")
            ),
            "plume.current_u",
            "does not exist",
        ),
        (
            format!("{HEAD}{}", PLUME.replace("diffusivity_m2ps = 2.0", "diffusivity_m2ps = 1e9")),
            "plume.frame_dt_s",
            "substeps",
        ),
        (format!("{HEAD}{PLUME}colour = 3\n"), "plume.colour", "unknown"),
    ] {
        let e = field(&text).expect_err(key);
        assert!(e.contains(key) && e.contains(says), "{key}: {e}");
        assert!(e.contains("fields/test.toml"), "names the file: {e}");
    }
}

#[test]
fn a_plume_field_is_the_plume_as_it_grows() {
    let f = field(&format!("{HEAD}offset = 3.0\n{PLUME}frame_dt_s = 2.0\n")).unwrap();
    assert!(f.changes_in_time());
    let plume = f.plume().expect("a plume");
    // At t = 0 nothing is released yet: the offset everywhere.
    assert_eq!(f.at(0.0).value([10.0, 0.0]), 3.0);
    // Later, the offset plus the plume's frame, downstream more than upstream.
    let now = f.at(10.0);
    let frame = plume.frame(5);
    assert_eq!(now.value([10.0, 0.0]), 3.0 + frame.value(f.domain(), [10.0, 0.0]));
    assert!(now.value([20.0, 0.0]) > now.value([-20.0, 0.0]) + 0.1, "carried downstream");
    assert!(f.at(40.0).value([50.0, 0.0]) > now.value([50.0, 0.0]), "its head advances");
    // A gridded current: a uniform one written as grids is the same plume.
    let dir = std::env::temp_dir().join(format!("sans-plume-current-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("u.csv"), "1.0, 1.0\n1.0, 1.0\n").unwrap();
    std::fs::write(dir.join("v.csv"), "0.0, 0.0\n0.0, 0.0\n").unwrap();
    let gridded = PLUME.replace("current_mps = [1.0, 0.0]\n", "current_u = \"u.csv\"\ncurrent_v = \"v.csv\"\n");
    let source = Source::from_text(dir.join("f.toml"), format!("{HEAD}offset = 3.0\n{gridded}frame_dt_s = 2.0\n"));
    let g = Field::from_source(&source).unwrap();
    for p in points() {
        assert_eq!(g.at(10.0).value(p).to_bits(), now.value(p).to_bits(), "{p:?}");
    }
}

/// The shipped plume scenarios' metrics, as docs/fields-in-time.md states them.
#[test]
fn the_shipped_plume_is_followed_along_its_contour_and_its_edge() {
    let contour = sans::run::metrics_only(&common::shipped("plume_contour", &[])).unwrap();
    common::assert_printed(contour.time_to_contour_s.unwrap(), "3.30", "time to the 20 contour");
    common::assert_printed(contour.percent_time_in_buffer.unwrap(), "63.4", "percent of time in its band");
    assert_eq!(contour.success, Some(true));
    let front = sans::run::metrics_only(&common::shipped("plume_front", &[])).unwrap();
    common::assert_printed(front.time_to_feature_s.unwrap(), "15.70", "time to the plume's edge");
    common::assert_printed(front.mean_distance_to_feature_m.unwrap(), "22.4", "mean distance to its edge");
    common::assert_printed(front.percent_time_on_feature.unwrap(), "25.8", "percent of time on it");
    // The contour the metrics measure against moves: the plume's head advances.
    let f = Field::load(&Path::new(ROOT).join("fields/current_plume.toml")).unwrap();
    let length = |t: f64| f.at(t).contours(20.0).components.iter().map(|l| l.length).sum::<f64>();
    assert!(length(120.0) > length(0.0) + 20.0, "{} then {}", length(0.0), length(120.0));
}

#[test]
fn a_plume_run_is_the_same_on_one_and_many_threads() {
    let on = |n: usize| {
        // A fresh scenario each time: its own plume, solved on this pool.
        let s = common::shipped("plume_front", &[("duration_s", toml::Value::Float(20.0))]);
        let m = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap().install(|| sans::run::metrics_only(&s));
        format!("{:?}", m.unwrap())
    };
    assert_eq!(on(1), on(4));
}

/// docs/fields-in-time.md's chase study, over the sweep's own starts: how many of ten
/// runs hold the source at the end, by size, source speed and swarm speed.
#[test]
fn the_chase_study_holds_what_the_doc_says() {
    let runs = common::sweep_runs("chase_speed.toml");
    assert_eq!(runs.len(), 630);
    let speed = |run: &common::SweepRun, key: &str| -> f64 {
        match &run.grid[key] {
            toml::Value::Array(v) => v.iter().map(|x| x.as_float().unwrap().powi(2)).sum::<f64>().sqrt(),
            v => v.as_float().unwrap(),
        }
    };
    let held = |count: i64, source: f64, swarm: f64| {
        let ms = common::sweep_metrics("chase_speed.toml", "drifting_source", |run| {
            run.grid["swarm.count"].as_integer() == Some(count)
                && (speed(run, "field.set.term[0].velocity_mps") - source).abs() < 1e-9
                && speed(run, "swarm.speed_mps") == swarm
        });
        assert_eq!(ms.len(), 10);
        common::successes(&ms)
    };
    // Ten robots: a source at 1 m/s held from a ratio of 0.5, lost at 1...
    assert_eq!((held(10, 1.0, 2.0), held(10, 1.0, 1.0)), (10, 7));
    // ...at 2 m/s 7 of 10 at 0.4, 9 of 10 at 0.2, 4 of 10 at 0.67...
    assert_eq!((held(10, 2.0, 5.0), held(10, 2.0, 10.0), held(10, 2.0, 3.0)), (7, 9, 4));
    // ...and at 5 m/s only at 0.11 (9 of 10; 4 of 10 at 0.25).
    assert_eq!((held(10, 5.0, 45.0), held(10, 5.0, 20.0)), (9, 4));
    // Five hold the 1 and 2 m/s sources at 45 m/s.
    assert_eq!((held(5, 1.0, 45.0), held(5, 2.0, 45.0)), (10, 9));
    for count in [3, 5, 10] {
        // Slower than the source: never held.
        for (source, swarm) in [(2.0, 1.0), (5.0, 1.0), (5.0, 2.0), (5.0, 3.0)] {
            assert_eq!(held(count, source, swarm), 0, "{count} robots, source {source}, swarm {swarm}");
        }
    }
    // Three hold any source at most half the time.
    for source in [1.0, 2.0, 5.0] {
        for swarm in [1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 45.0] {
            assert!(held(3, source, swarm) <= 5, "3 robots, source {source}, swarm {swarm}");
        }
    }
}

#[test]
fn a_scenario_sets_keys_of_its_field_file() {
    let faster = common::shipped("drifting_source", &[]);
    let text = std::fs::read_to_string(Path::new(ROOT).join("scenarios/drifting_source.toml")).unwrap();
    let field = Path::new(ROOT).join("fields/drifting_source.toml").display().to_string();
    let with = |set: &str| {
        let t = text
            .replace("path = \"../fields/drifting_source.toml\"", &format!("path = \"{field}\"\nset = {{ {set} }}"));
        assert!(t.contains("set = "), "the field table replaced");
        sans::Scenario::from_text("scenarios/set.toml".as_ref(), &t, &sans::behavior::Registry::builtin())
            .map_err(|e| e.to_string())
    };
    // The source twice as fast: at 30 s its top is twice as far along.
    let s = with("\"term[0].velocity_mps\" = [-3.2, -2.4]").unwrap();
    let top = s.field.at(30.0).global_max().at;
    assert!((top[0] - (215.0 - 96.0)).abs() < 1e-3 && (top[1] - (150.0 - 72.0)).abs() < 1e-3, "{top:?}");
    let top = faster.field.at(30.0).global_max().at;
    assert!((top[0] - 167.0).abs() < 1e-3, "the shipped field is untouched: {top:?}");
    // Bad keys are refused, naming the field file's key and where it was set.
    for (set, says) in [
        ("\"term[0].velocity_mpz\" = [1.0, 0.0]", "did you mean `velocity_mps`?"),
        ("\"term[2].velocity_mps\" = [1.0, 0.0]", "`term[2]` does not exist"),
        ("\"term[0].half_life_s\" = -1.0", "half_life_s"),
    ] {
        let e = with(set).unwrap_err();
        assert!(e.contains(says) && e.contains("set by") && e.contains("scenarios/set.toml"), "{set}: {e}");
    }
    // A cache holds one field per set of keys.
    let cache = sans::engine::FieldCache::default();
    let path = Path::new(&field);
    let a = cache.get(path).unwrap();
    let set = [("term[0].velocity_mps".to_string(), toml::Value::Array(vec![1.0.into(), 0.0.into()]))];
    let b = cache.get_with(path, &set, "a test").unwrap();
    assert!(!std::sync::Arc::ptr_eq(&a, &b));
    assert!(std::sync::Arc::ptr_eq(&b, &cache.get_with(path, &set, "a test").unwrap()));
}

#[test]
fn a_moment_is_found_once_for_every_run() {
    let f = Field::load(&Path::new(ROOT).join("fields/drifting_source.toml")).unwrap();
    let (a, b) = (f.moment(2.5), f.moment(2.5));
    assert!(std::sync::Arc::ptr_eq(&a, &b), "the same time is the same moment");
    assert!(!std::sync::Arc::ptr_eq(&a, &f.moment(2.55)));
    // Its lines are those of the field as it is then, found on first use.
    let now = f.at(2.5);
    let lines = a.contours(&now, 25.0);
    assert!(std::sync::Arc::ptr_eq(&lines, &b.contours(&f.at(2.5), 25.0)), "found once");
    let want = now.contours(25.0);
    assert_eq!(lines.components.len(), want.components.len());
    assert_eq!(lines.components[0].points, want.components[0].points);
    // At most MAX_MOMENTS are kept: the oldest goes first.
    for k in 0..sans::field::MAX_MOMENTS {
        drop(f.moment(100.0 + k as f64));
    }
    assert!(!std::sync::Arc::ptr_eq(&a, &f.moment(2.5)), "2.5 s was the oldest");
}
