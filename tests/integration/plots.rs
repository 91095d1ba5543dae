//! The pictures: sizes, and the data drawn where it belongs.

use std::path::Path;

use sans::Scenario;
use sans::record::plot::{
    ANIMATION_FRAMES, ANIMATION_SIZE, PICTURE_SIZE, Trace, animate, plot_trajectories, plot_values,
};
use sans::record::scene::robot_color;

fn rgb_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    (info.width, info.height, buf)
}

fn recorded(scenario: &str, name: &str) -> (Scenario, Trace, std::path::PathBuf) {
    let s = Scenario::load(scenario.as_ref()).unwrap();
    let dir = std::env::temp_dir().join(format!("sans-plot-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    sans::run::run(&s, sans::run::RunOptions::new().out(&dir).record(sans::run::Record::Every(5))).unwrap();
    let trace = Trace::read_csv(&dir.join("samples.csv")).unwrap();
    (s, trace, dir)
}

#[test]
fn trajectories_are_drawn_along_the_robots_paths() {
    let (s, trace, dir) = recorded("scenarios/max_complex.toml", "traj");
    let path = dir.join("trajectories.png");
    let map = plot_trajectories(&s, &trace, &path).unwrap();
    let (w, h, px) = rgb_png(&path);
    assert_eq!((w, h), PICTURE_SIZE);
    let at = |u: i32, v: i32| {
        let k = ((v as u32 * w + u as u32) * 3) as usize;
        [px[k], px[k + 1], px[k + 2]]
    };
    let colors: Vec<[u8; 3]> = (0..s.swarm.count)
        .map(|i| {
            let c = robot_color(i);
            [(c[0] * 255.0) as u8, (c[1] * 255.0) as u8, (c[2] * 255.0) as u8]
        })
        .collect();
    // Along the path (away from the start and end markers), some robot's colour is
    // within two pixels of where each recorded position maps.
    let mut hits = 0;
    let mut checked = 0;
    for k in (trace.times.len() / 10..trace.times.len() * 9 / 10).step_by(25) {
        for p in &trace.positions[k] {
            let (u, v) = map.pixel(*p);
            checked += 1;
            let near = (-2..=2).any(|du| (-2..=2).any(|dv| colors.contains(&at(u + du, v + dv))));
            hits += usize::from(near);
        }
    }
    assert!(checked > 20);
    assert!(hits * 10 >= checked * 9, "only {hits} of {checked} path points are drawn");
    // Far from every path (the opposite corner of the field), no robot colour: the heatmap.
    let (u, v) = map.pixel([280.0, -280.0]);
    assert!(!colors.contains(&at(u, v)));
    assert_ne!(at(u, v), [255, 255, 255]);
    // Outside the chart the picture is white.
    assert_eq!(at(2, (h / 2) as i32), [255, 255, 255]);
}

#[test]
fn values_and_animation_have_their_sizes_and_content() {
    let (s, trace, dir) = recorded("scenarios/contour_complex.toml", "values");
    let values = dir.join("values.png");
    plot_values(&s, &trace, &values).unwrap();
    let (w, h, px) = rgb_png(&values);
    assert_eq!((w, h), PICTURE_SIZE);
    // The buffer band (magenta at 15% over white) and the robots' lines are there.
    let count = |rgb: [u8; 3]| px.chunks_exact(3).filter(|p| *p == rgb).count();
    let c0 = robot_color(0);
    let robot0 = [(c0[0] * 255.0) as u8, (c0[1] * 255.0) as u8, (c0[2] * 255.0) as u8];
    assert!(count(robot0) > 500, "robot 0's line");
    assert!(count([255, 0, 255]) > 500, "the desired contour's line");

    let gif_path = dir.join("run.gif");
    let frames = animate(&s, &trace, &gif_path).unwrap();
    assert_eq!(frames, ANIMATION_FRAMES);
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(std::fs::File::open(&gif_path).unwrap()).unwrap();
    assert_eq!((u32::from(decoder.width()), u32::from(decoder.height())), ANIMATION_SIZE);
    let mut n = 0;
    let mut first: Option<Vec<u8>> = None;
    let mut changed = false;
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        n += 1;
        match &first {
            None => first = Some(frame.buffer.to_vec()),
            Some(f) => changed |= *f != frame.buffer.to_vec(),
        }
    }
    assert_eq!(n, ANIMATION_FRAMES);
    assert!(changed, "the robots move between frames");
}

#[test]
fn sans_plot_draws_a_run_folder() {
    let dir = std::env::temp_dir().join(format!("sans-plot-cli-{}", std::process::id()));
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_sans"))
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap()
    };
    assert!(run(&["run", "scenarios/goto.toml", "--out", dir.to_str().unwrap(), "--force", "--plot"]).status.success());
    for f in ["trajectories.png", "values.png", "run.gif"] {
        assert!(dir.join(f).metadata().unwrap().len() > 1000, "{f}");
    }
    let other = dir.join("pictures");
    let o = run(&["plot", dir.to_str().unwrap(), "--out", other.to_str().unwrap()]);
    assert!(o.status.success());
    assert_eq!(std::fs::read(dir.join("values.png")).unwrap(), std::fs::read(other.join("values.png")).unwrap());
    let bad = run(&["plot", "scenarios"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("not a run folder"));
}

#[test]
fn obstacles_are_drawn_and_failures_marked() {
    // max_obstacles with robot 3 failing 2 s in.
    let text = std::fs::read_to_string("scenarios/max_obstacles.toml").unwrap()
        + "\n[failures]\nscheduled = [{ robot = 3, at_s = 2.0, mode = \"static\" }]\n";
    let s = Scenario::from_text("scenarios/max_obstacles.toml".as_ref(), &text, &sans::behavior::Registry::builtin())
        .unwrap();
    let dir = std::env::temp_dir().join(format!("sans-plot-{}-obstacles", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    sans::run::run(&s, sans::run::RunOptions::new().out(&dir).record(sans::run::Record::Every(5))).unwrap();
    let trace = Trace::read_csv(&dir.join("samples.csv")).unwrap();
    let path = dir.join("trajectories.png");
    let map = plot_trajectories(&s, &trace, &path).unwrap();
    let (w, _, px) = rgb_png(&path);
    let at = |p: [f64; 2]| {
        let (u, v) = map.pixel(p);
        let k = ((v as u32 * w + u as u32) * 3) as usize;
        [px[k], px[k + 1], px[k + 2]]
    };
    // Each circle's centre is the obstacles' grey, whatever the field beneath.
    for centre in [[60.0, 30.0], [110.0, 120.0], [160.0, 40.0]] {
        let [r, g, b] = at(centre);
        assert_eq!([r, g, b], [120, 120, 120], "{centre:?}");
    }
    // Where robot 3 failed, the red marker.
    let k = trace.working.iter().position(|w| !w[3]).unwrap();
    assert_eq!(k, 40, "sample 200, the 40th of every fifth");
    let [r, g, b] = at(trace.positions[k][3]);
    assert!(r > 200 && g < 60 && b < 60, "{r} {g} {b}");
}
