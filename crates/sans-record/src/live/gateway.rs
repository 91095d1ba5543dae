//! The live server's public port: it hands each connection to the Foxglove SDK's
//! server, and lets clients that ask for the `foxglove.websocket.v1` subprotocol in.
//!
//! The SDK's server accepts `foxglove.sdk.v1` and `foxglove.sdk.v1.1` only, and answers
//! HTTP 400 to Lichtblick (the open-source fork of Foxglove Studio) and older Foxglove
//! Studio, which ask for `foxglove.websocket.v1`. `foxglove.sdk.v1` is that same
//! protocol under a new name (Foxglove's stance, github.com/orgs/foxglove/discussions/1131,
//! and Lichtblick's PR #819), so for such a client the gateway asks the SDK for
//! `foxglove.sdk.v1` and answers with `foxglove.websocket.v1`; after the handshake it
//! copies bytes both ways. Clients that offer an `foxglove.sdk.*` name pass unchanged.

use std::io::{self, Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// The subprotocol older clients ask for.
pub const LEGACY_SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Its name in the Foxglove SDK.
const SDK_SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// The longest HTTP head (request or response) the gateway reads.
const MAX_HEAD_BYTES: usize = 64 << 10;

/// A listening gateway; dropping it stops accepting.
pub struct Gateway {
    port: u16,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Gateway {
    /// Listens on `127.0.0.1:port` (0: any free port), handing connections to the
    /// server on `127.0.0.1:inner`.
    pub fn start(port: u16, inner: u16) -> io::Result<Self> {
        let listener = TcpListener::bind(("127.0.0.1", port))?;
        let port = listener.local_addr()?.port();
        let stop = Arc::new(AtomicBool::new(false));
        let stopping = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            for stream in listener.incoming() {
                if stopping.load(Ordering::SeqCst) {
                    break;
                }
                if let Ok(client) = stream {
                    std::thread::spawn(move || {
                        let _ = serve(client, inner);
                    });
                }
            }
        });
        Ok(Self { port, stop, thread: Some(thread) })
    }

    /// The port clients connect to.
    pub fn port(&self) -> u16 {
        self.port
    }
}

impl Drop for Gateway {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wake the accept loop so it sees the flag.
        let _ = TcpStream::connect(("127.0.0.1", self.port));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Reads an HTTP head (through the blank line); returns it and any bytes read past it.
fn read_head(stream: &mut TcpStream) -> io::Result<(Vec<u8>, Vec<u8>)> {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 4096];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            return Ok((buf, rest));
        }
        if buf.len() > MAX_HEAD_BYTES {
            return Err(io::Error::new(io::ErrorKind::InvalidData, "HTTP head too long"));
        }
        let n = stream.read(&mut chunk)?;
        if n == 0 {
            return Err(io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// The subprotocols a request offers (every `Sec-WebSocket-Protocol` header, split at
/// commas).
fn offered(head: &str) -> Vec<&str> {
    head.lines()
        .filter_map(|line| line.split_once(':'))
        .filter(|(name, _)| name.trim().eq_ignore_ascii_case("sec-websocket-protocol"))
        .flat_map(|(_, value)| value.split(','))
        .map(str::trim)
        .collect()
}

/// `head` with its `Sec-WebSocket-Protocol` headers replaced by one naming `protocol`.
fn with_subprotocol(head: &str, protocol: &str) -> String {
    let mut out = String::with_capacity(head.len());
    for line in head.split_inclusive("\r\n") {
        let is_protocol =
            line.split_once(':').is_some_and(|(name, _)| name.trim().eq_ignore_ascii_case("sec-websocket-protocol"));
        if line == "\r\n" {
            out.push_str("Sec-WebSocket-Protocol: ");
            out.push_str(protocol);
            out.push_str("\r\n\r\n");
        } else if !is_protocol {
            out.push_str(line);
        }
    }
    out
}

/// Whether a request asks for the legacy name only (no `foxglove.sdk.*` name the SDK
/// would prefer).
pub fn wants_legacy(request_head: &str) -> bool {
    let names = offered(request_head);
    names.contains(&LEGACY_SUBPROTOCOL) && !names.iter().any(|n| n.starts_with("foxglove.sdk."))
}

/// One connection: the handshake (renamed for a legacy client), then bytes both ways.
fn serve(mut client: TcpStream, inner: u16) -> io::Result<()> {
    client.set_read_timeout(Some(Duration::from_secs(10)))?;
    let (head, rest) = read_head(&mut client)?;
    let head = String::from_utf8_lossy(&head).into_owned();
    let legacy = wants_legacy(&head);
    let mut server = TcpStream::connect(("127.0.0.1", inner))?;
    let request = if legacy { with_subprotocol(&head, SDK_SUBPROTOCOL) } else { head };
    server.write_all(request.as_bytes())?;
    server.write_all(&rest)?;
    if legacy {
        server.set_read_timeout(Some(Duration::from_secs(10)))?;
        let (response, rest) = read_head(&mut server)?;
        let response = String::from_utf8_lossy(&response).into_owned();
        let accepted = offered(&response).contains(&SDK_SUBPROTOCOL);
        let response = if accepted { with_subprotocol(&response, LEGACY_SUBPROTOCOL) } else { response };
        client.write_all(response.as_bytes())?;
        client.write_all(&rest)?;
        server.set_read_timeout(None)?;
    }
    client.set_read_timeout(None)?;
    let (mut from_client, mut to_server) = (client.try_clone()?, server.try_clone()?);
    let upstream = std::thread::spawn(move || {
        let _ = io::copy(&mut from_client, &mut to_server);
        let _ = to_server.shutdown(Shutdown::Write);
    });
    let _ = io::copy(&mut server, &mut client);
    let _ = client.shutdown(Shutdown::Both);
    let _ = upstream.join();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const REQUEST: &str = "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nsec-websocket-protocol: foxglove.websocket.v1\r\n\r\n";

    #[test]
    fn legacy_requests_are_renamed_and_sdk_ones_left_alone() {
        assert!(wants_legacy(REQUEST));
        let renamed = with_subprotocol(REQUEST, SDK_SUBPROTOCOL);
        assert_eq!(offered(&renamed), vec![SDK_SUBPROTOCOL]);
        assert!(
            renamed.starts_with("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n")
                && renamed.ends_with("\r\n\r\n")
        );
        let both = REQUEST.replace("foxglove.websocket.v1", "foxglove.websocket.v1, foxglove.sdk.v1");
        assert!(!wants_legacy(&both), "an SDK name wins");
        assert!(!wants_legacy(&REQUEST.replace("foxglove.websocket.v1", "other")));
    }
}
