//! The live server's front door: a TCP relay on the user's address that
//! lets clients of either name of the Foxglove WebSocket protocol connect.
//!
//! The SDK's server accepts only the subprotocols `foxglove.sdk.v1` and
//! `foxglove.sdk.v1.1`, and answers HTTP 400 to Lichtblick and to Foxglove
//! Studio before 2025, which offer `foxglove.websocket.v1`: the same
//! protocol (JSON control messages, binary message frames, inline schemas
//! in `advertise`) under its earlier name. The relay reads a client's
//! upgrade request; when it offers only the old name, it asks the SDK's
//! server (on a loopback port of its own) for `foxglove.sdk.v1` and writes
//! the old name back into the 101 response, so the client sees the
//! subprotocol it asked for. After the handshake it copies bytes both ways
//! untouched. Clients that offer an SDK name pass through unchanged.

use std::io::{self, Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// The name Lichtblick and older Foxglove Studio offer.
pub const LEGACY_SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// What the relay asks the SDK's server for in their stead.
const SDK_SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// The longest HTTP head the relay reads [bytes].
const MAX_HEAD: usize = 16 * 1024;

/// The relay: its listener thread and the port it listens on.
pub struct Front {
    port: u16,
    stop: Arc<AtomicBool>,
    wake: std::net::SocketAddr,
    accept: Option<JoinHandle<()>>,
}

impl Front {
    /// Listens on `host:port` (0: any free port) and relays every
    /// connection to the SDK's server on loopback port `backend`.
    pub fn start(host: &str, port: u16, backend: u16) -> io::Result<Self> {
        let addr = (host, port)
            .to_socket_addrs()?
            .next()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no address"))?;
        let listener = TcpListener::bind(addr)?;
        let local = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let accept = std::thread::Builder::new()
            .name("tvapf-live-front".into())
            .spawn(move || {
                for conn in listener.incoming() {
                    if flag.load(Ordering::Relaxed) {
                        break;
                    }
                    if let Ok(client) = conn {
                        std::thread::spawn(move || {
                            let _ = relay(client, backend);
                        });
                    }
                }
            })?;
        let wake = if local.ip().is_unspecified() {
            std::net::SocketAddr::from(([127, 0, 0, 1], local.port()))
        } else {
            local
        };
        Ok(Self {
            port: local.port(),
            stop,
            wake,
            accept: Some(accept),
        })
    }

    pub fn port(&self) -> u16 {
        self.port
    }

    /// Stops accepting; open connections end when the server closes them.
    pub fn stop(mut self) {
        self.stop_accepting();
    }

    fn stop_accepting(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // Wake the blocking accept.
        let _ = TcpStream::connect_timeout(&self.wake, Duration::from_secs(1));
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Front {
    fn drop(&mut self) {
        if self.accept.is_some() {
            self.stop_accepting();
        }
    }
}

/// Reads an HTTP head (through the blank line); returns it and any bytes
/// read past it.
fn read_head(s: &mut TcpStream) -> io::Result<(String, Vec<u8>)> {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 2048];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            return Ok((String::from_utf8_lossy(&buf).into_owned(), rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "HTTP head too long",
            ));
        }
        let n = s.read(&mut chunk)?;
        if n == 0 {
            return Err(io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// The head with the value of its `Sec-WebSocket-Protocol` lines passed
/// through `f`.
fn map_protocol_header(head: &str, mut f: impl FnMut(&str) -> String) -> String {
    head.split_inclusive("\r\n")
        .map(|line| match line.split_once(':') {
            Some((name, value)) if name.trim().eq_ignore_ascii_case("sec-websocket-protocol") => {
                format!("{name}: {}\r\n", f(value.trim()))
            }
            _ => line.to_string(),
        })
        .collect()
}

/// The request as the SDK's server should get it, and whether the client
/// asked for the legacy name only.
pub fn rewrite_request(head: &str) -> (String, bool) {
    let mut legacy = false;
    let out = map_protocol_header(head, |value| {
        let offered: Vec<&str> = value.split(',').map(str::trim).collect();
        if offered.iter().any(|p| p.starts_with("foxglove.sdk.")) {
            value.to_string()
        } else if offered.contains(&LEGACY_SUBPROTOCOL) {
            legacy = true;
            SDK_SUBPROTOCOL.to_string()
        } else {
            value.to_string()
        }
    });
    (out, legacy)
}

/// The server's response as a legacy client should get it.
pub fn rewrite_response(head: &str) -> String {
    map_protocol_header(head, |value| {
        if value == SDK_SUBPROTOCOL {
            LEGACY_SUBPROTOCOL.to_string()
        } else {
            value.to_string()
        }
    })
}

fn relay(mut client: TcpStream, backend: u16) -> io::Result<()> {
    client.set_read_timeout(Some(Duration::from_secs(10)))?;
    let (head, early) = read_head(&mut client)?;
    let (request, legacy) = rewrite_request(&head);
    let mut server = TcpStream::connect(("127.0.0.1", backend))?;
    server.write_all(request.as_bytes())?;
    server.write_all(&early)?;
    let (response, rest) = read_head(&mut server)?;
    let response = if legacy {
        rewrite_response(&response)
    } else {
        response
    };
    client.write_all(response.as_bytes())?;
    client.write_all(&rest)?;
    client.set_read_timeout(None)?;
    let (mut c_in, mut s_out) = (client.try_clone()?, server.try_clone()?);
    let up = std::thread::spawn(move || {
        let _ = io::copy(&mut c_in, &mut s_out);
        let _ = s_out.shutdown(Shutdown::Write);
    });
    let _ = io::copy(&mut server, &mut client);
    let _ = client.shutdown(Shutdown::Both);
    let _ = server.shutdown(Shutdown::Both);
    let _ = up.join();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const REQUEST: &str = "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";

    #[test]
    fn a_legacy_offer_is_asked_as_the_sdks_and_answered_as_its_own() {
        let (req, legacy) = rewrite_request(REQUEST);
        assert!(legacy);
        assert!(req.contains("Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n"));
        assert!(req.ends_with("\r\n\r\n") && req.starts_with("GET / HTTP/1.1\r\n"));
        let resp =
            "HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n";
        assert!(
            rewrite_response(resp).contains("sec-websocket-protocol: foxglove.websocket.v1\r\n")
        );
    }

    #[test]
    fn sdk_and_unknown_offers_pass_unchanged() {
        for offer in [
            "foxglove.sdk.v1",
            "foxglove.websocket.v1, foxglove.sdk.v1.1",
            "mqtt",
        ] {
            let head = REQUEST.replace("foxglove.websocket.v1", offer);
            let (req, legacy) = rewrite_request(&head);
            assert!(!legacy, "{offer}");
            assert_eq!(req, head);
        }
    }
}
