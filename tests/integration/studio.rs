//! The studio's socket as a program uses it: what the page is sent for a scenario, a
//! played run's frames against `sans run`'s samples, an edit, and messages it refuses.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use sans::studio::{Opening, Studio};
use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, connect};

type Socket = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

struct Running {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    port: u16,
}

impl Drop for Running {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn start(opening: Opening) -> Running {
    let project = Path::new(env!("CARGO_MANIFEST_DIR"));
    let studio = Studio::bind(project, opening, 0, Box::new(|name: &str| std::env::temp_dir().join(name))).unwrap();
    let port = studio.local_addr().unwrap().port();
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let thread = std::thread::spawn(move || studio.serve(&flag).unwrap());
    Running { stop, thread: Some(thread), port }
}

fn socket(port: u16) -> Socket {
    let mut request = format!("ws://127.0.0.1:{port}/ws").into_client_request().unwrap();
    request.headers_mut().insert("Origin", format!("http://127.0.0.1:{port}").parse().unwrap());
    connect(request).unwrap().0
}

fn send(ws: &mut Socket, v: &Value) {
    ws.send(Message::text(v.to_string())).unwrap();
}

/// Reads until a JSON message of `kind`, counting the frames on the way (each drawn).
fn until(ws: &mut Socket, kind: &str, frames: &mut Vec<Vec<u8>>) -> Value {
    loop {
        match ws.read().unwrap() {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if v["type"] == kind {
                    return v;
                }
            }
            Message::Binary(b) if b[0] == 1 => {
                frames.push(b.to_vec());
                send(ws, &json!({"op": "drawn"}));
            }
            _ => {}
        }
    }
}

fn next_frame(ws: &mut Socket) -> Vec<u8> {
    loop {
        if let Message::Binary(b) = ws.read().unwrap()
            && b[0] == 1
        {
            send(ws, &json!({"op": "drawn"}));
            return b.to_vec();
        }
    }
}

fn robots(frame: &[u8]) -> usize {
    u32::from_le_bytes(frame[4..8].try_into().unwrap()) as usize
}

fn k(frame: &[u8]) -> f64 {
    f64::from_le_bytes(frame[8..16].try_into().unwrap())
}

fn position(frame: &[u8], robot: usize) -> [f32; 2] {
    let n = robots(frame);
    let at = |o: usize| f32::from_le_bytes(frame[o..o + 4].try_into().unwrap());
    [at(64 + 4 * robot), at(64 + 4 * (n + robot))]
}

#[test]
fn a_played_run_draws_sans_runs_samples_and_an_edit_starts_it_over() {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/find_max_source.toml");
    let s = sans::Scenario::load(&scenario).unwrap();
    let mut trace = sans::record::TraceRecorder::new(1);
    sans::run::run(&s, sans::run::RunOptions::new().observer(&mut trace)).unwrap();
    let trace = trace.trace;
    let studio = start(Opening::Scenario(scenario));
    let mut ws = socket(studio.port);
    send(&mut ws, &json!({"op": "hello"}));
    let mut frames = Vec::new();
    let doc = until(&mut ws, "doc", &mut frames);
    assert_eq!(doc["scenario"]["count"], 5);
    assert!(doc["controls"].as_array().unwrap().iter().any(|c| c["key"] == "swarm.count" && c["value"] == "5"));
    let first = next_frame(&mut ws);
    assert_eq!((robots(&first), k(&first)), (5, 0.0));
    for _ in 0..10 {
        send(&mut ws, &json!({"op": "step"}));
    }
    let mut last = first;
    while k(&last) < 10.0 {
        last = next_frame(&mut ws);
    }
    for r in 0..5 {
        let p = trace.positions[10][r];
        assert_eq!(position(&last, r), [p[0] as f32, p[1] as f32], "robot {r} at sample 10, as sans run");
    }
    send(&mut ws, &json!({"op": "set", "key": "swarm.count", "value": "12", "kind": "integer"}));
    let edited = until(&mut ws, "doc", &mut frames);
    assert_eq!(edited["scenario"]["count"], 12);
    assert!(edited["text"].as_str().unwrap().contains("count = 12"));
    let restarted = next_frame(&mut ws);
    assert_eq!((robots(&restarted), k(&restarted)), (12, 0.0));
    send(&mut ws, &json!({"op": "set", "key": "swarm.count", "value": "0", "kind": "integer"}));
    let invalid = until(&mut ws, "invalid", &mut frames);
    assert_eq!(invalid["key"], "swarm.count");
    assert!(invalid["message"].as_str().unwrap().contains("find_max_source.toml"), "{invalid}");
    ws.send(Message::text("{")).unwrap();
    assert!(until(&mut ws, "error", &mut frames)["message"].as_str().unwrap().contains("not JSON"));
    send(&mut ws, &json!({"op": "open", "path": "/etc/passwd"}));
    assert!(until(&mut ws, "error", &mut frames)["message"].as_str().unwrap().contains("outside the project"));
    send(&mut ws, &json!({"op": "step"}));
    let stepped = next_frame(&mut ws);
    assert_eq!((robots(&stepped), k(&stepped)), (12, 1.0), "the session went on");
}
