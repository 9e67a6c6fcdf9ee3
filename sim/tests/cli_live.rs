//! `tvapf run --live`: the run's topics on a Foxglove WebSocket server on
//! loopback while it proceeds, paced against the wall clock; a client sees
//! the channels advertised and receives messages; the run still leaves its
//! recording and audit. Clients that speak the protocol's older name
//! (`foxglove.websocket.v1`: Lichtblick, older Foxglove Studio) connect too,
//! and `--live-hold` keeps serving the run's end after it.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

/// `tvapf run --live` of the Fig. 3 overtake into `out` at `speed`× real
/// time on a free port, and its stderr.
fn live_run(
    out: &std::path::Path,
    speed: f64,
) -> (std::process::Child, BufReader<std::process::ChildStderr>) {
    live_run_with(out, speed, &[])
}

fn live_run_with(
    out: &std::path::Path,
    speed: f64,
    extra: &[&str],
) -> (std::process::Child, BufReader<std::process::ChildStderr>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tvapf"))
        .args(["run"])
        .arg(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../scenarios/fig3_overtake.toml"),
        )
        .args(["--out", out.to_str().unwrap(), "--live", "--live-port", "0"])
        .args(["--live-speed", &speed.to_string()])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = BufReader::new(child.stderr.take().unwrap());
    (child, stderr)
}

#[test]
fn a_live_run_serves_its_topics_paced_at_the_given_speed() {
    let out = std::env::temp_dir().join(format!("tvapf-live-{}", std::process::id()));
    let speed = 20.0;
    let start = Instant::now();
    let (mut child, mut stderr) = live_run(&out, speed);
    let mut url = None;
    let mut line = String::new();
    while stderr.read_line(&mut line).unwrap() > 0 {
        if let Some(k) = line.find("ws://") {
            url = Some(line[k..].split_whitespace().next().unwrap().to_string());
            break;
        }
        line.clear();
    }
    let url = url.expect("the server's address on stderr");
    assert!(url.starts_with("ws://127.0.0.1:"), "{url}");

    let mut req = url.as_str().into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(req).unwrap();
    // Wait for /ego/state to be advertised, subscribe, receive data.
    let mut ego_channel = None;
    let mut binary = 0;
    let mut time_frames = 0;
    let deadline = Instant::now() + Duration::from_secs(30);
    while Instant::now() < deadline && binary < 5 {
        match ws.read() {
            Ok(Message::Text(t)) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                if v["op"] == "advertise" && ego_channel.is_none() {
                    for c in v["channels"].as_array().unwrap() {
                        if c["topic"] == "/ego/state" {
                            let id = c["id"].as_u64().unwrap();
                            ego_channel = Some(id);
                            let sub = serde_json::json!({
                                "op": "subscribe",
                                "subscriptions": [{"id": 1, "channelId": id}]
                            });
                            ws.send(Message::Text(sub.to_string().into())).unwrap();
                        }
                    }
                }
            }
            Ok(Message::Binary(b)) => {
                // Opcode 1: a message data frame for our subscription;
                // opcode 2: the server's (simulation) time.
                match b.first() {
                    Some(&1) => binary += 1,
                    Some(&2) => time_frames += 1,
                    _ => {}
                }
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    drop(ws);
    let status = child.wait().unwrap();
    let wall = start.elapsed().as_secs_f64();
    // What the run said, for a failure below.
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).ok();
    let said = format!("{status:?} after {wall:.2} s; stderr:\n{line}{rest}");
    assert!(ego_channel.is_some(), "/ego/state never advertised; {said}");
    assert!(binary >= 5, "only {binary} messages received; {said}");
    assert!(time_frames > 0, "no time broadcast; {said}");
    assert_eq!(status.code(), Some(0));
    // Paced: 40 s simulated at 20x takes at least 2 s of wall time.
    assert!(wall >= 0.95 * 40.0 / speed, "ran in {wall:.2} s");
    assert!(out.join("run.mcap").exists() && out.join("audit.json").exists());
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn ctrl_c_stops_a_run_and_closes_its_recording() {
    let out = std::env::temp_dir().join(format!("tvapf-sigint-{}", std::process::id()));
    // Paced (--live at 4x), so the run is still going when the signal comes.
    let (mut child, mut stderr) = live_run(&out, 4.0);
    let mut line = String::new();
    while stderr.read_line(&mut line).unwrap() > 0 && !line.contains("10.0 s of") {
        line.clear();
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let rec = sim::record::read::Recording::read(&out.join("run.mcap")).unwrap();
    assert_eq!(rec.metadata["outcome"]["status"], "interrupted");
    let simulated: f64 = rec.metadata["outcome"]["simulated_s"].parse().unwrap();
    assert!((10.0..40.0).contains(&simulated), "{simulated}");
    assert!(!out.join("run.mcap.part").exists() && !out.join("audit.json").exists());
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn a_viewer_that_joins_late_gets_the_road_at_once() {
    let out = std::env::temp_dir().join(format!("tvapf-late-{}", std::process::id()));
    // Slow enough that the run outlasts the connection on a loaded machine.
    let (child, mut stderr) = live_run(&out, 2.0);
    let url = url_until(&mut stderr, "10.0 s of");
    // Between two of the road's periodic sends (every 5 s simulated).
    std::thread::sleep(Duration::from_millis(400));
    let (mut ws, _) = connect(&url, "foxglove.sdk.v1");
    // The SDK subscribes the viewer before it calls the latch, so a frame
    // logged in between may come first; the road must come within a few
    // frames (25 ms of wall time apart here), long before its next
    // periodic send (2.5 s of wall time away at most).
    let seen = std::cell::Cell::new(0);
    let has_road = |p: &[u8]| p.windows(4).any(|w| w == b"road");
    let (_, scene) = first_message_on(&mut ws, "/scene", |p| {
        seen.set(seen.get() + 1);
        has_road(p) || seen.get() >= 5
    });
    drop(ws);
    interrupt(child);
    std::fs::remove_dir_all(&out).ok();
    let payload = scene.expect("a /scene message");
    assert!(
        has_road(&payload),
        "none of the first {} /scene messages a late viewer gets has the road",
        seen.get()
    );
}

/// The stderr lines up to the one containing `until`; the live URL in them.
fn url_until(stderr: &mut BufReader<std::process::ChildStderr>, until: &str) -> String {
    let (mut line, mut url) = (String::new(), None);
    while stderr.read_line(&mut line).unwrap() > 0 {
        if let Some(k) = line.find("ws://") {
            url = Some(line[k..].split_whitespace().next().unwrap().to_string());
        }
        if line.contains(until) {
            break;
        }
        line.clear();
    }
    url.expect("the run printed its live URL")
}

/// Connects offering `subprotocol`; returns the socket and the one the
/// server chose.
fn connect(
    url: &str,
    subprotocol: &str,
) -> (
    tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>,
    String,
) {
    let mut req = url.into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", subprotocol.parse().unwrap());
    let (ws, resp) = tungstenite::connect(req).unwrap();
    let chosen = resp
        .headers()
        .get("sec-websocket-protocol")
        .map_or(String::new(), |v| v.to_str().unwrap().to_string());
    (ws, chosen)
}

/// Reads until a message on `topic` that `wanted` accepts arrives
/// (subscribing when the topic is advertised); returns the serverInfo's
/// name and the message's payload.
fn first_message_on(
    ws: &mut tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>,
    topic: &str,
    wanted: impl Fn(&[u8]) -> bool,
) -> (Option<String>, Option<Vec<u8>>) {
    let (mut server_name, mut payload) = (None, None);
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline && payload.is_none() {
        match ws.read() {
            Ok(Message::Text(t)) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                if v["op"] == "serverInfo" {
                    server_name = v["name"].as_str().map(str::to_string);
                }
                let ch = v["channels"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .find(|c| c["topic"] == topic);
                if let (true, Some(c)) = (v["op"] == "advertise", ch) {
                    let sub = serde_json::json!({
                        "op": "subscribe",
                        "subscriptions": [{"id": 9, "channelId": c["id"]}]
                    });
                    ws.send(Message::Text(sub.to_string().into())).unwrap();
                }
            }
            Ok(Message::Binary(b))
                if b.first() == Some(&1) && b[1..5] == 9u32.to_le_bytes() && wanted(&b[13..]) =>
            {
                payload = Some(b[13..].to_vec());
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    (server_name, payload)
}

#[test]
fn a_client_of_the_older_protocol_name_connects_and_receives() {
    let out = std::env::temp_dir().join(format!("tvapf-legacy-{}", std::process::id()));
    let (child, mut stderr) = live_run(&out, 2.0);
    let url = url_until(&mut stderr, "10.0 s of");
    let (mut ws, chosen) = connect(&url, "foxglove.websocket.v1");
    assert_eq!(chosen, "foxglove.websocket.v1");
    let (name, payload) = first_message_on(&mut ws, "/ego/state", |_| true);
    drop(ws);
    interrupt(child);
    std::fs::remove_dir_all(&out).ok();
    assert_eq!(name.as_deref(), Some("tvapf"));
    assert!(payload.is_some_and(|p| !p.is_empty()));
}

#[test]
fn live_hold_serves_the_end_of_the_run_until_ctrl_c() {
    let out = std::env::temp_dir().join(format!("tvapf-hold-{}", std::process::id()));
    let (child, mut stderr) = live_run_with(&out, 40.0, &["--live-hold"]);
    let url = url_until(&mut stderr, "serving its end");
    // The run is over and its outputs are written.
    assert!(out.join("run.mcap").exists() && out.join("report.html").exists());
    let (mut ws, chosen) = connect(&url, "foxglove.sdk.v1");
    assert_eq!(chosen, "foxglove.sdk.v1");
    // The road comes at once on subscribing, then the whole final scene.
    let has = |p: &[u8], id: &[u8]| p.windows(id.len()).any(|w| w == id);
    let (_, payload) = first_message_on(&mut ws, "/scene", |p| has(p, b"vehicle/"));
    drop(ws);
    let status = interrupt(child);
    std::fs::remove_dir_all(&out).ok();
    // The final scene: the road, the vehicles and the plan.
    let payload = payload.expect("a /scene message with the vehicles after the run");
    for id in [&b"road"[..], b"vehicle/", b"plan"] {
        assert!(has(&payload, id), "{}", String::from_utf8_lossy(id));
    }
    assert_eq!(status.code(), Some(0), "the run's verdict, not the signal");
}

/// SIGINT, then the exit status.
fn interrupt(mut child: std::process::Child) -> std::process::ExitStatus {
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    child.wait().unwrap()
}
