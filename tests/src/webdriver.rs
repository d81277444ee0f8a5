//! Just enough to drive headless Chromium from a test, with no dependency
//! beyond std, serde_json and the workspace's static file server
//! (`tawdi-static-server`, re-exported as [`StaticServer`]): a chromedriver
//! process and a WebDriver (W3C) client over HTTP/1.1. Everything listens on
//! 127.0.0.1 on ephemeral ports.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

pub type Result<T> = std::result::Result<T, String>;

/// The static file server of the end-to-end test: the workspace's one
/// (`static-server/`, shared with `cargo xtask demo`).
pub use tawdi_static_server::StaticServer;

// ---------------------------------------------------------------------------
// HTTP client.
// ---------------------------------------------------------------------------

fn http(addr: SocketAddr, method: &str, path: &str, body: Option<&Value>) -> Result<Value> {
    let mut stream =
        TcpStream::connect_timeout(&addr, Duration::from_secs(5)).map_err(|e| format!("connect {addr}: {e}"))?;
    stream.set_read_timeout(Some(Duration::from_secs(120))).map_err(|e| e.to_string())?;
    let body = body.map(|b| b.to_string()).unwrap_or_default();
    write!(
        stream,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .map_err(|e| e.to_string())?;
    let body = read_response(&mut stream).map_err(|e| format!("{method} {path}: {e}"))?;
    let value: Value = serde_json::from_str(&body).map_err(|e| format!("{method} {path}: {e}: {body:.200}"))?;
    if let Some(err) = value.get("value").and_then(|v| v.get("error")) {
        let msg = value["value"].get("message").and_then(Value::as_str).unwrap_or("");
        return Err(format!("{method} {path}: WebDriver error {err}: {msg:.500}"));
    }
    Ok(value)
}

/// Read one HTTP/1.1 response body (by Content-Length, chunked, or to EOF):
/// chromedriver keeps connections alive, so reading to EOF would hang.
fn read_response(stream: &mut TcpStream) -> std::io::Result<String> {
    let mut reader = BufReader::new(stream);
    let mut length = None;
    let mut chunked = false;
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line)? == 0 {
            break;
        }
        let line = line.trim_end();
        if line.is_empty() {
            break;
        }
        if let Some((k, v)) = line.split_once(':') {
            let k = k.trim().to_ascii_lowercase();
            if k == "content-length" {
                length = v.trim().parse::<usize>().ok();
            } else if k == "transfer-encoding" && v.to_ascii_lowercase().contains("chunked") {
                chunked = true;
            }
        }
    }
    let mut body = Vec::new();
    if chunked {
        loop {
            let mut size = String::new();
            reader.read_line(&mut size)?;
            let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
            if n == 0 {
                break;
            }
            let mut chunk = vec![0; n + 2];
            reader.read_exact(&mut chunk)?;
            body.extend_from_slice(&chunk[..n]);
        }
    } else if let Some(n) = length {
        body.resize(n, 0);
        reader.read_exact(&mut body)?;
    } else {
        reader.read_to_end(&mut body)?;
    }
    Ok(String::from_utf8_lossy(&body).into_owned())
}

#[cfg(test)]
fn dechunk(body: &str) -> String {
    let mut out = String::new();
    let mut rest = body;
    while let Some((size, tail)) = rest.split_once("\r\n") {
        let Ok(n) = usize::from_str_radix(size.trim(), 16) else { break };
        if n == 0 || tail.len() < n {
            break;
        }
        out.push_str(&tail[..n]);
        rest = tail[n..].trim_start_matches("\r\n");
    }
    out
}

/// A free port on 127.0.0.1 (for programs that cannot take port 0).
pub fn free_port() -> Result<u16> {
    let l = TcpListener::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
    Ok(l.local_addr().map_err(|e| e.to_string())?.port())
}

// ---------------------------------------------------------------------------
// chromedriver and a browser session.
// ---------------------------------------------------------------------------

/// A chromedriver process, killed on drop.
pub struct ChromeDriver {
    child: Child,
    pub addr: SocketAddr,
}

impl ChromeDriver {
    pub fn start(chromedriver: &str) -> Result<Self> {
        let port = free_port()?;
        let child = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .arg("--allowed-ips=127.0.0.1")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| format!("starting {chromedriver}: {e}"))?;
        let addr: SocketAddr = ([127, 0, 0, 1], port).into();
        let mut driver = Self { child, addr };
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            if let Ok(v) = http(addr, "GET", "/status", None)
                && v["value"]["ready"].as_bool() == Some(true)
            {
                return Ok(driver);
            }
            if Instant::now() > deadline {
                let _ = driver.child.kill();
                return Err("chromedriver did not become ready in 20 s".into());
            }
            if let Ok(Some(status)) = driver.child.try_wait() {
                return Err(format!("chromedriver exited: {status}"));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// A headless Chromium session (as root, no display, software WebGL).
    pub fn session(&self, chromium: &str, width: u32, height: u32, profile_dir: &Path) -> Result<Session> {
        let args = vec![
            "--headless".to_string(),
            "--no-sandbox".into(),
            "--disable-gpu".into(),
            "--enable-unsafe-swiftshader".into(),
            "--use-angle=swiftshader".into(),
            "--disable-quic".into(),
            "--no-first-run".into(),
            "--disable-background-networking".into(),
            "--disable-component-update".into(),
            "--disable-sync".into(),
            "--disable-dev-shm-usage".into(),
            format!("--window-size={width},{height}"),
            format!("--user-data-dir={}", profile_dir.display()),
        ];
        let caps = json!({
            "capabilities": { "alwaysMatch": {
                "browserName": "chrome",
                "goog:chromeOptions": { "binary": chromium, "args": args },
                "goog:loggingPrefs": { "browser": "ALL" }
            }}
        });
        let v = http(self.addr, "POST", "/session", Some(&caps))?;
        let id = v["value"]["sessionId"].as_str().ok_or("no session id")?.to_string();
        Ok(Session { addr: self.addr, id })
    }
}

impl Drop for ChromeDriver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A WebDriver session, deleted (browser closed) on drop.
pub struct Session {
    addr: SocketAddr,
    id: String,
}

impl Session {
    fn path(&self, tail: &str) -> String {
        format!("/session/{}/{tail}", self.id)
    }

    pub fn navigate(&self, url: &str) -> Result<()> {
        http(self.addr, "POST", &self.path("url"), Some(&json!({ "url": url }))).map(|_| ())
    }

    pub fn title(&self) -> Result<String> {
        let v = http(self.addr, "GET", &self.path("title"), None)?;
        Ok(v["value"].as_str().unwrap_or("").to_string())
    }

    /// Run JavaScript in the page and return its value.
    pub fn execute(&self, script: &str) -> Result<Value> {
        let v = http(self.addr, "POST", &self.path("execute/sync"), Some(&json!({ "script": script, "args": [] })))?;
        Ok(v["value"].clone())
    }

    /// A PNG screenshot of the viewport.
    pub fn screenshot(&self) -> Result<Vec<u8>> {
        let v = http(self.addr, "GET", &self.path("screenshot"), None)?;
        base64_decode(v["value"].as_str().ok_or("no screenshot")?)
    }

    /// The browser console (Chromium's `goog:loggingPrefs`).
    pub fn console(&self) -> Result<Vec<String>> {
        let v = http(self.addr, "POST", &self.path("se/log"), Some(&json!({ "type": "browser" })))?;
        Ok(v["value"]
            .as_array()
            .map(|a| a.iter().map(|e| e["message"].as_str().unwrap_or("").to_string()).collect())
            .unwrap_or_default())
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        let _ = http(self.addr, "DELETE", &format!("/session/{}", self.id), None);
    }
}

pub fn base64_decode(s: &str) -> Result<Vec<u8>> {
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0u32);
    for c in s.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            b'=' | b'\n' | b'\r' => continue,
            _ => return Err(format!("bad base64 byte {c}")),
        };
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_decodes() {
        assert_eq!(base64_decode("aGVsbG8gd29ybGQ=").unwrap(), b"hello world");
        assert_eq!(base64_decode("").unwrap(), b"");
        assert!(base64_decode("a$").is_err());
    }

    #[test]
    fn dechunks() {
        assert_eq!(dechunk("4\r\nWiki\r\n5\r\npedia\r\n0\r\n\r\n"), "Wikipedia");
    }
}
