//! The little HTTP the studio speaks: a request's head read with `httparse`, a response
//! with its length and closed after, and the WebSocket upgrade (tungstenite's accept key).
//!
//! Only loopback names are accepted as the `Host` (a page on another site cannot reach
//! the studio through a name that resolves to 127.0.0.1), and a request that carries an
//! `Origin` must come from the studio's own page; the socket's upgrade must carry one.

use std::io::{Read, Write};
use std::net::TcpStream;

use tungstenite::WebSocket;
use tungstenite::protocol::Role;

/// The longest request head read.
const MAX_HEAD: usize = 16 * 1024;

/// A request's head.
#[derive(Debug, Clone)]
pub struct Request {
    /// `GET`, `HEAD`...
    pub method: String,
    /// The path, without its query.
    pub path: String,
    /// The headers, names in lower case.
    pub headers: Vec<(String, String)>,
    /// What was read past the head (a WebSocket frame sent early).
    pub rest: Vec<u8>,
}

impl Request {
    /// A header's value.
    #[must_use]
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_str())
    }
}

/// Reads a request's head.
pub fn read_request(stream: &mut TcpStream) -> Result<Request, String> {
    let mut buf = Vec::with_capacity(2048);
    let mut chunk = [0u8; 2048];
    loop {
        let n = stream.read(&mut chunk).map_err(|e| format!("reading the request: {e}"))?;
        if n == 0 {
            return Err("the request ended before its head".to_string());
        }
        buf.extend_from_slice(&chunk[..n]);
        let mut headers = [httparse::EMPTY_HEADER; 64];
        let mut parsed = httparse::Request::new(&mut headers);
        match parsed.parse(&buf) {
            Ok(httparse::Status::Complete(len)) => {
                let target = parsed.path.unwrap_or("/");
                let path = target.split(['?', '#']).next().unwrap_or("/").to_string();
                let headers = parsed
                    .headers
                    .iter()
                    .map(|h| (h.name.to_ascii_lowercase(), String::from_utf8_lossy(h.value).trim().to_string()))
                    .collect();
                return Ok(Request {
                    method: parsed.method.unwrap_or("GET").to_string(),
                    path,
                    headers,
                    rest: buf[len..].to_vec(),
                });
            }
            Ok(httparse::Status::Partial) if buf.len() < MAX_HEAD => {}
            Ok(httparse::Status::Partial) => return Err("the request's head is too long".to_string()),
            Err(e) => return Err(format!("not an HTTP request: {e}")),
        }
    }
}

/// Whether `host` (a `Host` header, or an origin's host and port) names loopback at `port`.
fn is_loopback(host: &str, port: u16) -> bool {
    ["127.0.0.1", "localhost", "[::1]"].iter().any(|name| host == format!("{name}:{port}"))
}

/// Refuses a request for another host name, or from another origin (a page elsewhere
/// that points its requests or its socket at the studio).
pub fn check_origin(request: &Request, port: u16) -> Result<(), String> {
    let host = request.header("host").unwrap_or("");
    if !is_loopback(host, port) {
        return Err(format!("host `{host}` refused: the studio answers 127.0.0.1:{port} and localhost:{port} only"));
    }
    let origin = request.header("origin");
    let upgrade = request.path == "/ws";
    match origin {
        Some(o) if o.strip_prefix("http://").is_some_and(|h| is_loopback(h, port)) => Ok(()),
        Some(o) => Err(format!("origin `{o}` refused: only the studio's own page may use it")),
        None if upgrade => Err("a socket without an origin is refused".to_string()),
        None => Ok(()),
    }
}

/// The reason phrase of a status.
fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        _ => "Error",
    }
}

/// Writes a whole response and ends the connection's use.
pub fn respond(stream: &mut TcpStream, status: u16, mime: &str, body: &[u8]) -> std::io::Result<()> {
    let head = format!(
        "HTTP/1.1 {status} {}\r\nContent-Type: {mime}\r\nContent-Length: {}\r\nConnection: close\r\n\
         Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nX-Frame-Options: DENY\r\n\
         Content-Security-Policy: default-src 'self'; script-src 'self' 'unsafe-eval'; img-src 'self' data: blob:; \
         style-src 'self' 'unsafe-inline'; connect-src 'self'; frame-ancestors 'none'\r\n\r\n",
        reason(status),
        body.len()
    );
    stream.write_all(head.as_bytes())?;
    stream.write_all(body)?;
    stream.flush()
}

/// Answers a WebSocket upgrade (`Sec-WebSocket-Key` to its accept key) and returns the
/// socket; `None` (a 400 sent) when the request is not a valid upgrade.
pub fn upgrade(mut stream: TcpStream, request: &Request) -> Option<WebSocket<TcpStream>> {
    let is_upgrade = request.header("upgrade").is_some_and(|u| u.eq_ignore_ascii_case("websocket"));
    let key = request.header("sec-websocket-key");
    let (true, Some(key), Some("13")) = (is_upgrade, key, request.header("sec-websocket-version")) else {
        let _ = respond(&mut stream, 400, "text/plain; charset=utf-8", b"expected a WebSocket upgrade (version 13)");
        return None;
    };
    let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
    let head = format!(
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n"
    );
    stream.write_all(head.as_bytes()).ok()?;
    let mut config = tungstenite::protocol::WebSocketConfig::default();
    // A page's messages are small: a scenario's text at most.
    config.max_message_size = Some(4 << 20);
    Some(WebSocket::from_partially_read(stream, request.rest.clone(), Role::Server, Some(config)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(path: &str, headers: &[(&str, &str)]) -> Request {
        Request {
            method: "GET".to_string(),
            path: path.to_string(),
            headers: headers.iter().map(|(n, v)| ((*n).to_string(), (*v).to_string())).collect(),
            rest: Vec::new(),
        }
    }

    #[test]
    fn only_loopback_hosts_and_the_pages_own_origin_pass() {
        let ok = request("/", &[("host", "127.0.0.1:8642")]);
        assert!(check_origin(&ok, 8642).is_ok());
        assert!(
            check_origin(&request("/", &[("host", "localhost:8642"), ("origin", "http://localhost:8642")]), 8642)
                .is_ok()
        );
        assert!(check_origin(&request("/", &[("host", "evil.example:8642")]), 8642).is_err(), "DNS rebinding");
        assert!(
            check_origin(&request("/", &[("host", "127.0.0.1:8642"), ("origin", "http://evil.example")]), 8642)
                .is_err()
        );
        assert!(
            check_origin(&request("/ws", &[("host", "127.0.0.1:8642")]), 8642).is_err(),
            "a socket needs an origin"
        );
        assert!(check_origin(&request("/", &[("host", "127.0.0.1:9999")]), 8642).is_err());
    }
}
