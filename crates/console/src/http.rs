//! A small HTTP/1.1 server for the console: one thread per connection (at most
//! [`MAX_CONNECTIONS`]), bounded request heads and bodies, read and write timeouts, one response
//! per connection (`Connection: close`), and streamed replies (Server-Sent Events, MJPEG) that
//! write on their own connection's thread. Nothing a client does reaches the pipeline's thread: a
//! slow or stalled client only ever blocks its own thread, until its write timeout drops it.
//!
//! Hand-rolled on `std::net` with `httparse` for the request line and headers: the console needs
//! GET and a small POST, no TLS, no keep-alive and no async runtime, and a framework would pull in
//! a runtime of a hundred crates for that.

use crate::ConsoleError;
use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::IpAddr;
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::sync::Mutex;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Connections served at once; more are answered 503 at once.
pub const MAX_CONNECTIONS: usize = 64;
/// Connections served at once for one client address; more are answered 503 at once (so that one
/// client cannot hold every slot).
pub const MAX_PER_ADDRESS: usize = 16;
/// The whole request head and body must arrive within this long of the connection (a client
/// sending a byte every few seconds is dropped all the same), answered 408 otherwise.
pub const HEAD_DEADLINE: Duration = Duration::from_secs(10);
/// Largest request head (request line and headers), bytes; larger is answered 431.
pub const MAX_HEAD: usize = 16 * 1024;
/// Largest request body, bytes; larger is answered 413.
pub const MAX_BODY: usize = 64 * 1024;
/// A client that sends nothing for this long is dropped.
pub const READ_TIMEOUT: Duration = Duration::from_secs(10);
/// A client that takes nothing for this long is dropped (a stalled browser).
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(5);

/// One request.
#[derive(Clone, Debug)]
pub struct Request {
    /// `GET`, `POST`…
    pub method: String,
    /// The path, percent-decoded, without the query.
    pub path: String,
    /// Query parameters, percent-decoded.
    pub query: Vec<(String, String)>,
    /// Headers (names lower-case).
    pub headers: Vec<(String, String)>,
    /// The body.
    pub body: Vec<u8>,
    /// Who asked.
    pub peer: SocketAddr,
}

impl Request {
    /// A header's value (name in any case).
    pub fn header(&self, name: &str) -> Option<&str> {
        let name = name.to_ascii_lowercase();
        self.headers.iter().find(|(k, _)| *k == name).map(|(_, v)| v.as_str())
    }

    /// A query parameter's value.
    pub fn param(&self, name: &str) -> Option<&str> {
        self.query.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }
}

/// A streamed reply: writes its own status line and headers, then streams until the client goes
/// or the stream ends.
pub type Streamer = Box<dyn FnOnce(&mut TcpStream) -> std::io::Result<()> + Send>;

/// What a handler answers.
pub enum Reply {
    /// A whole response.
    Full(Response),
    /// A stream written on the connection's thread.
    Stream(Streamer),
}

/// A whole response.
#[derive(Clone, Debug)]
pub struct Response {
    /// Status code.
    pub status: u16,
    /// Content type.
    pub content_type: &'static str,
    /// Extra headers.
    pub headers: Vec<(&'static str, String)>,
    /// Body.
    pub body: Vec<u8>,
}

impl Response {
    /// A response with `body` of `content_type`.
    pub fn new(status: u16, content_type: &'static str, body: impl Into<Vec<u8>>) -> Response {
        Response { status, content_type, headers: Vec::new(), body: body.into() }
    }

    /// JSON.
    pub fn json(status: u16, v: &serde_json::Value) -> Response {
        Response::new(status, "application/json", v.to_string())
    }

    /// An error as JSON `{"error": msg}`.
    pub fn error(status: u16, msg: &str) -> Response {
        Response::json(status, &serde_json::json!({ "error": msg }))
    }

    /// With an extra header.
    pub fn with(mut self, name: &'static str, value: impl Into<String>) -> Response {
        self.headers.push((name, value.into()));
        self
    }
}

impl From<Response> for Reply {
    fn from(r: Response) -> Reply {
        Reply::Full(r)
    }
}

/// Answers requests (called on the connection's thread).
pub trait Handler: Send + Sync + 'static {
    /// The reply to `req`.
    fn handle(&self, req: &Request) -> Reply;
}

/// The reason phrase of a status code.
fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        204 => "No Content",
        400 => "Bad Request",
        401 => "Unauthorized",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        409 => "Conflict",
        411 => "Length Required",
        413 => "Content Too Large",
        415 => "Unsupported Media Type",
        421 => "Misdirected Request",
        431 => "Request Header Fields Too Large",
        500 => "Internal Server Error",
        501 => "Not Implemented",
        503 => "Service Unavailable",
        _ => "",
    }
}

/// Writes a response's status line and headers (a body of `len` bytes follows).
pub fn write_head(
    s: &mut impl Write,
    status: u16,
    content_type: &str,
    len: u64,
    headers: &[(&'static str, String)],
) -> std::io::Result<()> {
    let mut head = format!(
        "HTTP/1.1 {status} {}\r\nContent-Type: {content_type}\r\nContent-Length: {len}\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n",
        reason(status),
    );
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str("\r\n");
    s.write_all(head.as_bytes())
}

/// Writes a whole response and flushes.
pub fn write_response(s: &mut impl Write, r: &Response) -> std::io::Result<()> {
    write_head(s, r.status, r.content_type, r.body.len() as u64, &r.headers)?;
    s.write_all(&r.body)?;
    s.flush()
}

/// Decodes `%XX` escapes (and `+` as a space when `plus`); bad escapes stay as they are.
pub fn percent_decode(s: &str, plus: bool) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        match b[i] {
            b'%' if i + 2 < b.len() => match (hex(b[i + 1]), hex(b[i + 2])) {
                (Some(h), Some(l)) => {
                    out.push((h * 16 + l) as u8);
                    i += 3;
                    continue;
                }
                _ => out.push(b'%'),
            },
            b'+' if plus => out.push(b' '),
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Parses a request head (all of it, up to and including the blank line): the request and its
/// body's length, or the error response to send.
pub fn parse_head(head: &[u8], peer: SocketAddr) -> Result<(Request, usize), Response> {
    let mut headers = [httparse::EMPTY_HEADER; 64];
    let mut req = httparse::Request::new(&mut headers);
    match req.parse(head) {
        Ok(httparse::Status::Complete(_)) => {}
        Ok(httparse::Status::Partial) => return Err(Response::error(400, "incomplete request head")),
        Err(httparse::Error::TooManyHeaders) => {
            return Err(Response::error(431, "more than 64 header fields"))
        }
        Err(e) => return Err(Response::error(400, &format!("malformed request: {e}"))),
    }
    let method = req.method.unwrap_or("GET").to_string();
    let target = req.path.unwrap_or("/");
    let (path, q) = target.split_once('?').unwrap_or((target, ""));
    let query = q
        .split('&')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            (percent_decode(k, true), percent_decode(v, true))
        })
        .collect();
    let headers: Vec<(String, String)> = req
        .headers
        .iter()
        .map(|h| (h.name.to_ascii_lowercase(), String::from_utf8_lossy(h.value).trim().to_string()))
        .collect();
    let find = |n: &str| headers.iter().find(|(k, _)| k == n).map(|(_, v)| v.clone());
    if headers.iter().filter(|(k, _)| k == "host" || k == "content-length").count()
        > headers.iter().any(|(k, _)| k == "host") as usize
            + headers.iter().any(|(k, _)| k == "content-length") as usize
    {
        return Err(Response::error(400, "a Host or Content-Length header given twice"));
    }
    if find("transfer-encoding").is_some() {
        return Err(Response::error(411, "chunked bodies are not accepted: send Content-Length"));
    }
    let len = match find("content-length") {
        None => 0,
        Some(v) => match v.parse::<usize>() {
            Ok(n) if n <= MAX_BODY => n,
            Ok(n) => return Err(Response::error(413, &format!("body of {n} bytes: at most {MAX_BODY}"))),
            Err(_) => return Err(Response::error(400, "Content-Length is not a number")),
        },
    };
    let r = Request { method, path: percent_decode(path, false), query, headers, body: Vec::new(), peer };
    Ok((r, len))
}

/// Reads one request from `s` within [`HEAD_DEADLINE`]; `Err` carries the response to send
/// instead (a bad request, one too large or too slow).
fn read_request(s: &mut TcpStream, peer: SocketAddr) -> Result<Option<Request>, Response> {
    let deadline = Instant::now() + HEAD_DEADLINE;
    let too_slow =
        || Response::error(408, &format!("the request was not sent within {} s", HEAD_DEADLINE.as_secs()));
    // Each read waits at most until the deadline.
    let arm = |s: &mut TcpStream| -> Result<(), Response> {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(too_slow());
        }
        let _ = s.set_read_timeout(Some(left.min(READ_TIMEOUT)));
        Ok(())
    };
    let mut buf = Vec::with_capacity(2048);
    let mut chunk = [0u8; 4096];
    let end = loop {
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            break i + 4;
        }
        if buf.len() > MAX_HEAD {
            return Err(Response::error(431, &format!("request head over {MAX_HEAD} bytes")));
        }
        arm(s)?;
        match s.read(&mut chunk) {
            Ok(0) if buf.is_empty() => return Ok(None),
            Ok(0) => return Err(Response::error(400, "connection closed inside the request head")),
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                return if buf.is_empty() && Instant::now() < deadline { Ok(None) } else { Err(too_slow()) };
            }
            Err(_) => return Ok(None),
        }
    };
    if end > MAX_HEAD {
        // The blank line arrived, but past the limit (in the same read as the bytes before it).
        return Err(Response::error(431, &format!("request head over {MAX_HEAD} bytes")));
    }
    let (mut req, len) = parse_head(&buf[..end], peer)?;
    let mut body = buf[end..].to_vec();
    body.truncate(len);
    while body.len() < len {
        arm(s)?;
        match s.read(&mut chunk) {
            Ok(0) | Err(_) => return Err(Response::error(400, "body shorter than its Content-Length")),
            Ok(n) => body.extend_from_slice(&chunk[..n.min(len - body.len())]),
        }
    }
    req.body = body;
    Ok(Some(req))
}

fn serve_connection(mut s: TcpStream, peer: SocketAddr, handler: &dyn Handler) {
    let _ = s.set_read_timeout(Some(READ_TIMEOUT));
    let _ = s.set_write_timeout(Some(WRITE_TIMEOUT));
    let _ = s.set_nodelay(true);
    let req = match read_request(&mut s, peer) {
        Ok(Some(r)) => r,
        Ok(None) => return,
        Err(resp) => {
            let _ = write_response(&mut s, &resp);
            // Read (and drop) what the client is still sending, a little of it, so that closing
            // does not reset the connection before it has read the answer.
            let _ = s.shutdown(std::net::Shutdown::Write);
            let _ = s.set_read_timeout(Some(Duration::from_secs(1)));
            let _ = std::io::copy(&mut (&mut s).take(4 * MAX_BODY as u64), &mut std::io::sink());
            return;
        }
    };
    match handler.handle(&req) {
        Reply::Full(r) => {
            let _ = write_response(&mut s, &r);
        }
        Reply::Stream(f) => {
            let _ = f(&mut s);
        }
    }
    let _ = s.shutdown(std::net::Shutdown::Both);
}

/// Resolves a listening address: `PORT`, `HOST:PORT`, `IP:PORT` or `[IPv6]:PORT`.
pub fn resolve(addr: &str) -> Result<SocketAddr, ConsoleError> {
    let bad = |why: &str| ConsoleError::Address { addr: crate::shorten(addr), why: why.to_string() };
    let a = addr.trim();
    if a.is_empty() {
        return Err(bad("empty"));
    }
    let full = if a.bytes().all(|c| c.is_ascii_digit()) { format!("127.0.0.1:{a}") } else { a.to_string() };
    let Some((_, port)) = full.rsplit_once(':') else {
        return Err(bad("expected HOST:PORT (or a port)"));
    };
    if port.parse::<u16>().is_err() {
        return Err(bad("the port must be a number in 0..=65535"));
    }
    let mut it = full.to_socket_addrs().map_err(|e| bad(&format!("cannot resolve it: {e}")))?;
    it.next().ok_or_else(|| bad("it resolves to no address"))
}

/// A running server; stops (and frees its port) when dropped.
pub struct Server {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Server {
    /// Listens on `addr` and serves `handler` on a thread of its own.
    pub fn start(addr: SocketAddr, handler: Arc<dyn Handler>) -> Result<Server, ConsoleError> {
        let listener = TcpListener::bind(addr).map_err(|e| ConsoleError::Bind {
            addr: addr.to_string(),
            why: match e.kind() {
                std::io::ErrorKind::AddrInUse => {
                    "the port is in use (another diversign, or another program: pick another port)".into()
                }
                std::io::ErrorKind::AddrNotAvailable => {
                    "no interface of this machine has that address".into()
                }
                std::io::ErrorKind::PermissionDenied => {
                    "permission denied (ports under 1024 need privileges)".into()
                }
                _ => e.to_string(),
            },
        })?;
        let addr = listener
            .local_addr()
            .map_err(|e| ConsoleError::Bind { addr: addr.to_string(), why: e.to_string() })?;
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = Arc::clone(&stop);
        let busy = Arc::new(AtomicUsize::new(0));
        let per_ip: Arc<Mutex<HashMap<IpAddr, usize>>> = Arc::default();
        let thread = std::thread::Builder::new()
            .name("console-http".into())
            .spawn(move || {
                for conn in listener.incoming() {
                    if stop2.load(Ordering::SeqCst) {
                        break;
                    }
                    let Ok(mut s) = conn else { continue };
                    let peer = s.peer_addr().unwrap_or(addr);
                    let refuse = |s: &mut TcpStream, why: &str| {
                        let _ = s.set_write_timeout(Some(WRITE_TIMEOUT));
                        let _ = write_response(s, &Response::error(503, why));
                        // Take what the client already sent (without waiting for more), so that
                        // closing does not reset the connection before it reads the answer.
                        let _ = s.shutdown(std::net::Shutdown::Write);
                        if s.set_nonblocking(true).is_ok() {
                            let mut sink = [0u8; 4096];
                            for _ in 0..16 {
                                if !matches!(s.read(&mut sink), Ok(n) if n > 0) {
                                    break;
                                }
                            }
                        }
                    };
                    if busy.load(Ordering::SeqCst) >= MAX_CONNECTIONS {
                        refuse(&mut s, "too many connections");
                        continue;
                    }
                    {
                        let mut m = per_ip.lock().unwrap_or_else(|e| e.into_inner());
                        let n = m.entry(peer.ip()).or_insert(0);
                        if *n >= MAX_PER_ADDRESS {
                            drop(m);
                            refuse(&mut s, "too many connections from your address");
                            continue;
                        }
                        *n += 1;
                    }
                    busy.fetch_add(1, Ordering::SeqCst);
                    let (h, b, ips) = (Arc::clone(&handler), Arc::clone(&busy), Arc::clone(&per_ip));
                    let done = move |ips: &Mutex<HashMap<IpAddr, usize>>| {
                        let mut m = ips.lock().unwrap_or_else(|e| e.into_inner());
                        if let Some(n) = m.get_mut(&peer.ip()) {
                            *n = n.saturating_sub(1);
                            if *n == 0 {
                                m.remove(&peer.ip());
                            }
                        }
                    };
                    let spawned = std::thread::Builder::new().name("console-conn".into()).spawn(move || {
                        serve_connection(s, peer, &*h);
                        b.fetch_sub(1, Ordering::SeqCst);
                        done(&ips);
                    });
                    if spawned.is_err() {
                        busy.fetch_sub(1, Ordering::SeqCst);
                        done(&per_ip);
                    }
                }
            })
            .map_err(|e| ConsoleError::Bind { addr: addr.to_string(), why: e.to_string() })?;
        Ok(Server { addr, stop, thread: Some(thread) })
    }

    /// The address it listens on (with the port chosen when asked for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wake the accept loop so that it sees the flag.
        let wake = if self.addr.ip().is_unspecified() {
            SocketAddr::new(std::net::Ipv4Addr::LOCALHOST.into(), self.addr.port())
        } else {
            self.addr
        };
        let _ = TcpStream::connect_timeout(&wake, Duration::from_millis(500));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("a%20b+c", true), "a b c");
        assert_eq!(percent_decode("a+b", false), "a+b");
        assert_eq!(percent_decode("100%", true), "100%");
        assert_eq!(percent_decode("%zz%4", true), "%zz%4");
        assert_eq!(percent_decode("%C3%A9", false), "é");
    }

    #[test]
    fn addresses() {
        assert_eq!(resolve("8080").map(|a| a.to_string()).ok().as_deref(), Some("127.0.0.1:8080"));
        assert_eq!(resolve("0.0.0.0:1").map(|a| a.to_string()).ok().as_deref(), Some("0.0.0.0:1"));
        assert!(resolve("[::1]:80").is_ok());
        for bad in ["", "host", "127.0.0.1:99999", "127.0.0.1:x", "no-such-host.invalid:80"] {
            assert!(resolve(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn heads() {
        let peer: SocketAddr = "127.0.0.1:1".parse().unwrap_or_else(|_| unreachable!());
        let (r, n) = parse_head(
            b"POST /api/control?x=1&y=a%20b HTTP/1.1\r\nHost: h\r\nContent-Length: 5\r\n\r\n",
            peer,
        )
        .unwrap_or_else(|_| panic!("parses"));
        assert_eq!((r.method.as_str(), r.path.as_str(), n), ("POST", "/api/control", 5));
        assert_eq!(r.param("y"), Some("a b"));
        assert_eq!(r.header("HOST"), Some("h"));
        let big = format!("POST / HTTP/1.1\r\nContent-Length: {}\r\n\r\n", MAX_BODY + 1);
        assert_eq!(parse_head(big.as_bytes(), peer).err().map(|r| r.status), Some(413));
        let chunked = b"POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n";
        assert_eq!(parse_head(chunked, peer).err().map(|r| r.status), Some(411));
        assert_eq!(parse_head(b"GARBAGE\r\n\r\n", peer).err().map(|r| r.status), Some(400));
    }
}
