//! The one static file server of the workspace: `cargo xtask demo` serves the
//! trunk bundle with it, and the end-to-end page test (`tests/`) serves the
//! same bundle to headless Chromium with it.
//!
//! Std only. It listens on 127.0.0.1 only, answers `GET` and `HEAD` for files
//! under its root (`/` and directories mean their `index.html`), with the
//! content types a web bundle needs (`application/wasm` among them, which
//! `WebAssembly.instantiateStreaming` requires), `Cache-Control: no-store`
//! and `Connection: close`. What a client can make it do is bounded: a request
//! head of at most [`MAX_REQUEST_BYTES`] read within [`REQUEST_TIMEOUT`], at
//! most [`MAX_CONNECTIONS`] connections served at once, nothing outside the
//! root (no `..`, no symbolic link out of it).

use std::io::{self, Read, Write};
use std::net::{Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The longest request head (request line and headers) read; longer gets 431.
pub const MAX_REQUEST_BYTES: usize = 16 * 1024;
/// The time a client has to send its request head; slower gets 408.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(10);
/// The time a response may take to write (a few-MB wasm file on 127.0.0.1 takes milliseconds).
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(60);
/// Connections served at once; more are closed unanswered.
pub const MAX_CONNECTIONS: usize = 64;

/// A directory served on `127.0.0.1:<port>` from a background thread until
/// dropped (or, with [`StaticServer::wait`], for the rest of the process).
#[derive(Debug)]
pub struct StaticServer {
    /// Where it listens (always 127.0.0.1).
    pub addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl StaticServer {
    /// Serve `root` on 127.0.0.1 on a free port.
    pub fn start(root: &Path) -> io::Result<Self> {
        Self::start_on(root, 0)
    }

    /// Serve `root` on `127.0.0.1:port` (`0`: a free port). Fails if the
    /// port is taken or `root` is not a directory.
    pub fn start_on(root: &Path, port: u16) -> io::Result<Self> {
        let root = root.canonicalize()?;
        if !root.is_dir() {
            return Err(io::Error::new(io::ErrorKind::NotADirectory, format!("{} is not a directory", root.display())));
        }
        let listener = TcpListener::bind((Ipv4Addr::LOCALHOST, port))?;
        let addr = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = Arc::clone(&stop);
            std::thread::Builder::new()
                .name("tawdi-static-server".into())
                .spawn(move || accept_loop(&listener, &root, &stop))?
        };
        Ok(Self { addr, stop, thread: Some(thread) })
    }

    /// `http://127.0.0.1:<port>/<path>`.
    pub fn url(&self, path: &str) -> String {
        format!("http://{}/{}", self.addr, path.trim_start_matches('/'))
    }

    /// Serve in the foreground: block until the process is interrupted.
    pub fn wait(mut self) {
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for StaticServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            // Wake the blocking `accept` so that the loop sees the flag; if
            // that fails the thread is left to end with the process rather
            // than waited for without bound.
            if TcpStream::connect_timeout(&self.addr, Duration::from_secs(1)).is_ok() {
                let _ = thread.join();
            }
        }
    }
}

fn accept_loop(listener: &TcpListener, root: &Path, stop: &AtomicBool) {
    let active = Arc::new(AtomicUsize::new(0));
    for stream in listener.incoming() {
        if stop.load(Ordering::SeqCst) {
            return;
        }
        let Ok(stream) = stream else { continue };
        if active.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
            active.fetch_sub(1, Ordering::SeqCst);
            continue; // dropped: closed unanswered
        }
        let root = root.to_path_buf();
        let guard = Arc::clone(&active);
        let spawned = std::thread::Builder::new().name("tawdi-static-conn".into()).spawn(move || {
            let _ = serve_one(stream, &root);
            guard.fetch_sub(1, Ordering::SeqCst);
        });
        if spawned.is_err() {
            active.fetch_sub(1, Ordering::SeqCst);
        }
    }
}

/// The content type of a file, by its extension.
pub fn content_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("html" | "htm") => "text/html; charset=utf-8",
        Some("js" | "mjs") => "text/javascript",
        Some("wasm") => "application/wasm",
        Some("css") => "text/css",
        Some("json" | "map") => "application/json",
        Some("png") => "image/png",
        Some("svg") => "image/svg+xml",
        Some("ico") => "image/x-icon",
        Some("txt") => "text/plain; charset=utf-8",
        Some("webmanifest") => "application/manifest+json",
        _ => "application/octet-stream",
    }
}

/// Why a request head could not be read.
#[derive(Debug, PartialEq, Eq)]
enum HeadError {
    TooLarge,
    TimedOut,
    Closed,
}

/// Read up to the blank line ending the request head, within the size and time bounds.
fn read_head(stream: &mut TcpStream) -> io::Result<Result<Vec<u8>, HeadError>> {
    let deadline = Instant::now() + REQUEST_TIMEOUT;
    let mut head = Vec::new();
    let mut chunk = [0u8; 2048];
    loop {
        if let Some(end) = head.windows(4).position(|w| w == b"\r\n\r\n") {
            head.truncate(end);
            return Ok(Ok(head));
        }
        if let Some(end) = head.windows(2).position(|w| w == b"\n\n") {
            head.truncate(end);
            return Ok(Ok(head));
        }
        if head.len() > MAX_REQUEST_BYTES {
            return Ok(Err(HeadError::TooLarge));
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(Err(HeadError::TimedOut));
        }
        stream.set_read_timeout(Some(left))?;
        match stream.read(&mut chunk) {
            Ok(0) => return Ok(Err(HeadError::Closed)),
            Ok(n) => head.extend_from_slice(&chunk[..n]),
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {
                return Ok(Err(HeadError::TimedOut));
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
}

/// What a request asks for.
#[derive(Debug, PartialEq, Eq)]
enum Route {
    /// A file under the root (`HEAD`: without the body).
    File {
        path: PathBuf,
        head_only: bool,
    },
    NotFound,
    MethodNotAllowed,
    BadRequest,
}

/// The file a request line names under `root` (already canonical), if any.
fn route(request_line: &str, root: &Path) -> Route {
    let mut parts = request_line.split_whitespace();
    let (Some(method), Some(target)) = (parts.next(), parts.next()) else {
        return Route::BadRequest;
    };
    let head_only = match method {
        "GET" => false,
        "HEAD" => true,
        _ => return Route::MethodNotAllowed,
    };
    if !target.starts_with('/') {
        return Route::BadRequest;
    }
    let path = target.split(['?', '#']).next().unwrap_or("/");
    let rel = path.trim_start_matches('/');
    if rel.split('/').any(|c| c == ".." || c == ".") || rel.contains(['\\', '\0', ':']) {
        return Route::NotFound;
    }
    let mut file = root.join(rel);
    if file.is_dir() {
        file.push("index.html");
    }
    // No symbolic link out of the root either.
    match file.canonicalize() {
        Ok(real) if real.starts_with(root) && real.is_file() => Route::File { path: real, head_only },
        _ => Route::NotFound,
    }
}

fn respond(stream: &mut TcpStream, status: &str) -> io::Result<()> {
    write!(stream, "HTTP/1.1 {status}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
}

fn serve_one(mut stream: TcpStream, root: &Path) -> io::Result<()> {
    stream.set_write_timeout(Some(WRITE_TIMEOUT))?;
    let head = match read_head(&mut stream)? {
        Ok(head) => head,
        Err(HeadError::TooLarge) => return respond(&mut stream, "431 Request Header Fields Too Large"),
        Err(HeadError::TimedOut) => return respond(&mut stream, "408 Request Timeout"),
        Err(HeadError::Closed) => return Ok(()),
    };
    let head = String::from_utf8_lossy(&head);
    let request_line = head.lines().next().unwrap_or("");
    match route(request_line, root) {
        Route::File { path, head_only } => match std::fs::read(&path) {
            Ok(body) => {
                write!(
                    stream,
                    "HTTP/1.1 200 OK\r\nContent-Type: {}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
                    content_type(&path),
                    body.len()
                )?;
                if !head_only {
                    stream.write_all(&body)?;
                }
                stream.flush()
            }
            Err(_) => respond(&mut stream, "404 Not Found"),
        },
        Route::NotFound => respond(&mut stream, "404 Not Found"),
        Route::MethodNotAllowed => respond(&mut stream, "405 Method Not Allowed"),
        Route::BadRequest => respond(&mut stream, "400 Bad Request"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh directory with an index, a wasm file, a sub-directory and a
    /// secret next to (outside) the served root.
    fn site(name: &str) -> (PathBuf, PathBuf) {
        let base = std::env::temp_dir().join(format!("tawdi-static-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let root = base.join("dist");
        std::fs::create_dir_all(root.join("sub")).unwrap();
        std::fs::write(root.join("index.html"), "<p>hi</p>").unwrap();
        std::fs::write(root.join("app_bg.wasm"), b"\0asm\x01\0\0\0").unwrap();
        std::fs::write(root.join("sub").join("index.html"), "sub").unwrap();
        std::fs::write(base.join("secret.txt"), "secret").unwrap();
        (base, root)
    }

    fn get(server: &StaticServer, request: &[u8]) -> String {
        let mut s = TcpStream::connect(server.addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
        s.write_all(request).unwrap();
        let mut text = Vec::new();
        let _ = s.read_to_end(&mut text);
        String::from_utf8_lossy(&text).into_owned()
    }

    #[test]
    fn serves_a_file_with_its_type_and_length() {
        let (_base, root) = site("file");
        let server = StaticServer::start(&root).unwrap();
        let text = get(&server, b"GET /index.html HTTP/1.1\r\nHost: x\r\n\r\n");
        assert!(text.starts_with("HTTP/1.1 200 OK\r\n"), "{text}");
        assert!(text.contains("Content-Type: text/html; charset=utf-8\r\n"), "{text}");
        assert!(text.contains("Content-Length: 9\r\n") && text.contains("Cache-Control: no-store\r\n"), "{text}");
        assert!(text.ends_with("\r\n\r\n<p>hi</p>"), "{text}");
        let text = get(&server, b"GET /app_bg.wasm?v=1 HTTP/1.1\r\n\r\n");
        assert!(text.contains("Content-Type: application/wasm\r\n") && text.ends_with("\0asm\x01\0\0\0"), "{text}");
    }

    #[test]
    fn the_root_and_directories_mean_their_index() {
        let (_base, root) = site("index");
        let server = StaticServer::start(&root).unwrap();
        assert!(get(&server, b"GET / HTTP/1.1\r\n\r\n").ends_with("<p>hi</p>"));
        assert!(get(&server, b"GET /sub/ HTTP/1.1\r\n\r\n").ends_with("\r\n\r\nsub"));
    }

    #[test]
    fn a_missing_file_is_404() {
        let (_base, root) = site("missing");
        let server = StaticServer::start(&root).unwrap();
        assert!(get(&server, b"GET /nope.js HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 404 "));
    }

    #[test]
    fn nothing_outside_the_root_is_served() {
        let (base, root) = site("traversal");
        let server = StaticServer::start(&root).unwrap();
        for target in ["/../secret.txt", "/sub/../../secret.txt", "/..", "/./index.html", "/..\\secret.txt"] {
            let text = get(&server, format!("GET {target} HTTP/1.1\r\n\r\n").as_bytes());
            assert!(text.starts_with("HTTP/1.1 404 "), "{target}: {text}");
            assert!(!text.contains("secret"), "{target}: {text}");
        }
        assert!(get(&server, b"GET http://x/index.html HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 400 "));
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(base.join("secret.txt"), root.join("link.txt")).unwrap();
            assert!(get(&server, b"GET /link.txt HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 404 "));
        }
    }

    #[test]
    fn head_has_no_body_and_other_methods_are_refused() {
        let (_base, root) = site("methods");
        let server = StaticServer::start(&root).unwrap();
        let text = get(&server, b"HEAD /index.html HTTP/1.1\r\n\r\n");
        assert!(text.starts_with("HTTP/1.1 200 ") && text.contains("Content-Length: 9\r\n"), "{text}");
        assert!(text.ends_with("\r\n\r\n"), "{text}");
        assert!(get(&server, b"POST /index.html HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 405 "));
        assert!(get(&server, b"\r\n\r\n").starts_with("HTTP/1.1 400 "));
    }

    #[test]
    fn an_oversized_request_is_refused() {
        let (_base, root) = site("oversized");
        let server = StaticServer::start(&root).unwrap();
        let mut request = b"GET /index.html HTTP/1.1\r\nX-Pad: ".to_vec();
        // Exactly one byte too many, so that the server has read all of it when it answers.
        request.resize(MAX_REQUEST_BYTES + 1, b'a');
        let text = get(&server, &request);
        assert!(text.starts_with("HTTP/1.1 431 "), "{text:.100}");
    }

    #[test]
    fn listens_on_loopback_only_and_stops_when_dropped() {
        let (_base, root) = site("loopback");
        let server = StaticServer::start(&root).unwrap();
        assert_eq!(server.addr.ip(), std::net::IpAddr::from(Ipv4Addr::LOCALHOST));
        assert_eq!(server.url("/index.html"), format!("http://{}/index.html", server.addr));
        let addr = server.addr;
        drop(server);
        // The port is free again: the accept loop has ended.
        assert!(TcpListener::bind(addr).is_ok());
    }

    #[test]
    fn a_root_that_is_not_a_directory_is_an_error() {
        let (base, _root) = site("notdir");
        assert!(StaticServer::start(&base.join("secret.txt")).is_err());
        assert!(StaticServer::start(&base.join("absent")).is_err());
    }

    #[test]
    fn content_types_cover_a_web_bundle() {
        assert_eq!(content_type(Path::new("a.wasm")), "application/wasm");
        assert_eq!(content_type(Path::new("a.JS")), "text/javascript");
        assert_eq!(content_type(Path::new("a.svg")), "image/svg+xml");
        assert_eq!(content_type(Path::new("a.bin")), "application/octet-stream");
    }
}
