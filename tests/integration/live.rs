//! `sans run --live`: a WebSocket client on loopback subscribes to `/robots`, decodes
//! the scene updates, and finds the positions the run computed.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use foxglove::messages::SceneUpdate;
use prost::Message as _;
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, connect};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

type Socket = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

/// `sans run scenarios/goto.toml --live` on a free port, recording as `record` says,
/// and a client connected to it asking for `protocol`; and the run's folder.
fn live(
    record: &str,
    protocol: &str,
    name: &str,
) -> (std::process::Child, Socket, tungstenite::handshake::client::Response, std::path::PathBuf) {
    live_run("scenarios/goto.toml", "15", record, protocol, name)
}

/// `sans run SCENARIO --live` at `speed` times real time, and a client connected to it.
fn live_run(
    scenario: &str,
    speed: &str,
    record: &str,
    protocol: &str,
    name: &str,
) -> (std::process::Child, Socket, tungstenite::handshake::client::Response, std::path::PathBuf) {
    let port = free_port();
    let out = std::env::temp_dir().join(format!("sans-live-{name}-{}", std::process::id()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_sans"))
        .args(["run", scenario, "--out", out.to_str().unwrap(), "--force", "--record", record])
        .args(["--live", "--live-port", &port.to_string(), "--live-speed", speed])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    assert!(first.contains(&format!("ws://127.0.0.1:{port}")), "{first}");
    // The rest of its output is read (and dropped), so its pipe stays open.
    std::thread::spawn(move || lines.for_each(drop));
    let mut request = format!("ws://127.0.0.1:{port}").into_client_request().unwrap();
    request.headers_mut().insert("Sec-WebSocket-Protocol", protocol.parse().unwrap());
    let (socket, response) = connect(request).unwrap();
    (child, socket, response, out)
}

/// The messages a client receives until the run ends, `enough` is true or 60 s pass:
/// it subscribes to each of `topics` (topic, schema name) as it is advertised, the
/// schema checked, subscription `k + 1` for `topics[k]`; each message comes as
/// (subscription, log time, payload).
fn receive(
    child: &mut std::process::Child,
    socket: &mut Socket,
    topics: &[(&str, &str)],
    enough: impl Fn(&[(u32, u64, Vec<u8>)]) -> bool,
) -> Vec<(u32, u64, Vec<u8>)> {
    let mut received = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline && !enough(&received) {
        let Ok(message) = socket.read() else { break };
        match message {
            Message::Text(text) => {
                let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                if v["op"] == "advertise" {
                    for ch in v["channels"].as_array().unwrap() {
                        let Some(k) = topics.iter().position(|(t, _)| ch["topic"] == *t) else { continue };
                        assert_eq!(ch["schemaName"], topics[k].1, "{}", topics[k].0);
                        let id = ch["id"].as_u64().unwrap();
                        let sub =
                            serde_json::json!({"op": "subscribe", "subscriptions": [{"id": k + 1, "channelId": id}]});
                        socket.send(Message::Text(sub.to_string().into())).unwrap();
                    }
                }
            }
            Message::Binary(bytes) if bytes.first() == Some(&1) => {
                let subscription = u32::from_le_bytes(bytes[1..5].try_into().unwrap());
                let log_time = u64::from_le_bytes(bytes[5..13].try_into().unwrap());
                received.push((subscription, log_time, bytes[13..].to_vec()));
            }
            Message::Close(_) => break,
            _ => {}
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
    }
    received
}

#[test]
fn a_websocket_client_sees_the_robots_move() {
    let (mut child, mut socket, _, out) = live("every=10", "foxglove.sdk.v1", "sdk");
    let received: Vec<(u64, SceneUpdate)> =
        receive(&mut child, &mut socket, &[("/robots", "foxglove.SceneUpdate")], |_| false)
            .into_iter()
            .map(|(sub, t, data)| {
                assert_eq!(sub, 1);
                (t, SceneUpdate::decode(&data[..]).unwrap())
            })
            .collect();
    let status = child.wait().unwrap();
    assert!(status.success());
    assert!(received.len() >= 10, "only {} scene updates arrived", received.len());

    // Every update received is a sample the run computed and wrote to samples.csv.
    let mut reader = csv::Reader::from_path(out.join("samples.csv")).unwrap();
    let rows: Vec<(u64, usize, f64, f64)> = reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            let t: f64 = r[0].parse().unwrap();
            ((t * 1e9).round() as u64, r[1].parse().unwrap(), r[2].parse().unwrap(), r[3].parse().unwrap())
        })
        .collect();
    for (log_time, scene) in &received {
        let bodies: Vec<_> = scene.entities.iter().filter(|e| !e.id.ends_with("/trail")).collect();
        assert_eq!(bodies.len(), 3);
        for (i, e) in bodies.iter().enumerate() {
            let p = e.spheres[0].pose.unwrap().position.unwrap();
            let row = rows.iter().find(|r| r.0 == *log_time && r.1 == i).expect("a served time is a recorded sample");
            assert_eq!((p.x, p.y), (row.2, row.3));
        }
    }
    // The robots moved between the first and the last update the client saw.
    let first = received[0].1.entities[0].spheres[0].pose.unwrap().position.unwrap();
    let last = received[received.len() - 1].1.entities[0].spheres[0].pose.unwrap().position.unwrap();
    assert!((first.x - last.x).hypot(first.y - last.y) > 0.5);
}

/// Lichtblick and older Foxglove Studio ask for `foxglove.websocket.v1`: they connect,
/// and see every robot in the `/swarm` point cloud.
#[test]
fn a_client_asking_for_foxglove_websocket_v1_connects_and_sees_the_swarm() {
    use foxglove::messages::PointCloud;
    let (mut child, mut socket, response, _) = live("none", "foxglove.websocket.v1", "legacy");
    assert_eq!(response.headers()["sec-websocket-protocol"], "foxglove.websocket.v1");
    let clouds: Vec<PointCloud> =
        receive(&mut child, &mut socket, &[("/swarm", "foxglove.PointCloud")], |r| r.len() >= 5)
            .into_iter()
            .map(|(sub, _, data)| {
                assert_eq!(sub, 1);
                PointCloud::decode(&data[..]).unwrap()
            })
            .collect();
    drop(socket);
    assert!(child.wait().unwrap().success());
    assert!(clouds.len() >= 5, "only {} point clouds arrived", clouds.len());
    for cloud in &clouds {
        assert_eq!(cloud.point_stride, 32);
        assert_eq!(cloud.data.len(), 3 * 32, "one point per robot");
        let names: Vec<&str> = cloud.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["x", "y", "z", "value", "heading_rad", "bearing_rad", "robot", "working"]);
        let robots: Vec<u32> =
            (0..3).map(|r| u32::from_le_bytes(cloud.data[r * 32 + 24..r * 32 + 28].try_into().unwrap())).collect();
        assert_eq!(robots, [0, 1, 2]);
    }
}

/// A field that changes in time is served as it changes: `/field` again every
/// `[field] record_every_s` (1 s by default), each grid the field as it is then.
#[test]
fn a_client_sees_a_drifting_field_move() {
    let (mut child, mut socket, _, _) =
        live_run("scenarios/drifting_source.toml", "20", "none", "foxglove.sdk.v1", "field");
    // The run starts once a client subscribes to the swarm.
    let topics = [("/field", "foxglove.Grid"), ("/swarm", "foxglove.PointCloud")];
    let grids: Vec<(u64, foxglove::messages::Grid)> = receive(&mut child, &mut socket, &topics, |_| false)
        .into_iter()
        .filter(|(sub, _, _)| *sub == 1)
        .map(|(_, t, data)| (t, foxglove::messages::Grid::decode(&data[..]).unwrap()))
        .collect();
    assert!(child.wait().unwrap().success());
    // A 60 s run: the field about every second, not once every 5 s.
    assert!(grids.len() >= 30, "only {} field grids arrived", grids.len());
    let gaps: Vec<u64> = grids.windows(2).map(|w| w[1].0 - w[0].0).collect();
    assert!(gaps.iter().all(|g| (990_000_000..=1_010_000_000).contains(g)), "{gaps:?}");
    // Each is stamped with its time, and the source has moved between the first and last.
    let (t, last) = grids.last().unwrap();
    let stamp = last.timestamp.unwrap();
    assert_eq!(stamp.total_nanos(), *t);
    assert_ne!(grids[0].1.data, last.data);
}
