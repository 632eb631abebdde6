//! A minimal HTTP/1.1 server side: read one request, write one response, close. The GUI serves
//! one page, a few JSON answers and one event stream per page, so a thread per connection and
//! no keep-alive are enough, and std alone keeps the build small (no async runtime).

use std::io::{BufRead, Read, Write};

/// Limits on what a client may send: a browser's request head is well under 8 KiB.
pub const MAX_HEAD: usize = 16 * 1024;
pub const MAX_BODY: usize = 64 * 1024;

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    pub method: String,
    /// The path without the query.
    pub path: String,
    pub query: String,
    /// Header names in lower case.
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Request {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }
}

/// Why a request could not be read; `status` is what the client is told.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{status} {reason}: {detail}")]
pub struct HttpError {
    pub status: u16,
    pub reason: &'static str,
    pub detail: String,
}

fn bad(detail: impl Into<String>) -> HttpError {
    HttpError {
        status: 400,
        reason: "Bad Request",
        detail: detail.into(),
    }
}

/// Reads one line of the head, counting it against `budget`.
fn line(r: &mut impl BufRead, budget: &mut usize) -> Result<String, HttpError> {
    let mut buf = Vec::new();
    let mut limited = r.take(*budget as u64 + 1);
    limited
        .read_until(b'\n', &mut buf)
        .map_err(|e| bad(format!("reading the request: {e}")))?;
    if buf.len() > *budget {
        return Err(HttpError {
            status: 431,
            reason: "Request Header Fields Too Large",
            detail: format!("request head over {MAX_HEAD} bytes"),
        });
    }
    if !buf.ends_with(b"\n") {
        return Err(bad("request ended inside the head"));
    }
    *budget -= buf.len();
    buf.pop();
    if buf.ends_with(b"\r") {
        buf.pop();
    }
    String::from_utf8(buf).map_err(|_| bad("request head is not UTF-8"))
}

/// Reads a request head and its body (Content-Length only; chunked uploads are refused).
pub fn read_request(r: &mut impl BufRead) -> Result<Request, HttpError> {
    let mut budget = MAX_HEAD;
    let first = line(r, &mut budget)?;
    let mut it = first.split(' ');
    let (Some(method), Some(target), Some(version), None) =
        (it.next(), it.next(), it.next(), it.next())
    else {
        return Err(bad(format!("malformed request line '{first}'")));
    };
    if !version.starts_with("HTTP/1.") {
        return Err(bad(format!("unsupported protocol '{version}'")));
    }
    if method.is_empty() || !method.bytes().all(|b| b.is_ascii_uppercase()) {
        return Err(bad(format!("malformed method '{method}'")));
    }
    if !target.starts_with('/') {
        return Err(bad(format!("request target '{target}' is not a path")));
    }
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    let mut headers = Vec::new();
    loop {
        let l = line(r, &mut budget)?;
        if l.is_empty() {
            break;
        }
        let Some((n, v)) = l.split_once(':') else {
            return Err(bad(format!("malformed header line '{l}'")));
        };
        if n.is_empty() || n.contains(char::is_whitespace) {
            return Err(bad(format!("malformed header name '{n}'")));
        }
        headers.push((n.to_ascii_lowercase(), v.trim().to_string()));
    }
    let mut req = Request {
        method: method.to_string(),
        path: path.to_string(),
        query: query.to_string(),
        headers,
        body: Vec::new(),
    };
    if req.header("transfer-encoding").is_some() {
        return Err(HttpError {
            status: 411,
            reason: "Length Required",
            detail: "send a Content-Length body".into(),
        });
    }
    if let Some(len) = req.header("content-length") {
        let len: usize = len
            .parse()
            .map_err(|_| bad(format!("bad Content-Length '{len}'")))?;
        if len > MAX_BODY {
            return Err(HttpError {
                status: 413,
                reason: "Payload Too Large",
                detail: format!("body of {len} bytes, at most {MAX_BODY}"),
            });
        }
        let mut body = vec![0; len];
        r.read_exact(&mut body)
            .map_err(|e| bad(format!("reading the body: {e}")))?;
        req.body = body;
    }
    Ok(req)
}

pub fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        421 => "Misdirected Request",
        502 => "Bad Gateway",
        503 => "Service Unavailable",
        _ => "Error",
    }
}

/// Writes a whole response and closes the exchange.
pub fn respond(
    w: &mut impl Write,
    status: u16,
    content_type: &str,
    body: &[u8],
) -> std::io::Result<()> {
    write!(
        w,
        "HTTP/1.1 {status} {}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n\
         Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        reason(status),
        body.len()
    )?;
    w.write_all(body)?;
    w.flush()
}

/// Starts a server-sent event stream; events follow with [`event`].
pub fn start_events(w: &mut impl Write) -> std::io::Result<()> {
    w.write_all(
        b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n\
          Connection: close\r\n\r\n",
    )?;
    w.flush()
}

/// One server-sent event (`data` must be one line, as our JSON is).
pub fn event(w: &mut impl Write, name: &str, data: &str) -> std::io::Result<()> {
    write!(w, "event: {name}\ndata: {data}\n\n")?;
    w.flush()
}

/// The value of `key` in a query string (no percent-decoding: our keys and tokens are plain).
pub fn query_value<'a>(query: &'a str, key: &str) -> Option<&'a str> {
    query
        .split('&')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == key)
        .map(|(_, v)| v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn parse(text: &[u8]) -> Result<Request, HttpError> {
        read_request(&mut std::io::BufReader::new(text))
    }

    #[test]
    fn a_post_with_body() {
        let r = parse(b"POST /api/control?x=1 HTTP/1.1\r\nHost: a\r\nContent-Length: 5\r\nX-MCA-GUI: 1\r\n\r\nhello");
        let Ok(r) = r else { panic!("{r:?}") };
        assert_eq!(
            (r.method.as_str(), r.path.as_str(), r.query.as_str()),
            ("POST", "/api/control", "x=1")
        );
        assert_eq!(r.header("x-mca-gui"), Some("1"));
        assert_eq!(r.body, b"hello");
    }

    #[test]
    fn bad_requests_get_their_status() {
        let status = |t: &[u8]| parse(t).map(|_| 200).unwrap_or_else(|e| e.status);
        assert_eq!(status(b"GET / HTTP/1.1\r\n\r\n"), 200);
        assert_eq!(status(b"GET / HTTP/1.1\n\n"), 200);
        assert_eq!(status(b"GET /\r\n\r\n"), 400);
        assert_eq!(status(b"GET http://x/ HTTP/1.1\r\n\r\n"), 400);
        assert_eq!(status(b"GET / HTTP/1.1\r\nbroken\r\n\r\n"), 400);
        assert_eq!(status(b"GET / HTTP/1.1\r\nHost: a\r\n"), 400);
        assert_eq!(
            status(b"POST / HTTP/1.1\r\nContent-Length: 99999999\r\n\r\n"),
            413
        );
        assert_eq!(
            status(b"POST / HTTP/1.1\r\nContent-Length: 4\r\n\r\nab"),
            400
        );
        assert_eq!(
            status(b"POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n"),
            411
        );
        let mut long = b"GET / HTTP/1.1\r\nX: ".to_vec();
        long.extend(std::iter::repeat_n(b'a', MAX_HEAD));
        long.extend(b"\r\n\r\n");
        assert_eq!(status(&long), 431);
    }

    #[test]
    fn query_values() {
        assert_eq!(query_value("a=1&token=xy", "token"), Some("xy"));
        assert_eq!(query_value("", "token"), None);
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = parse(&bytes);
        }

        #[test]
        fn well_formed_requests_round_trip(
            path in "/[a-z0-9/._-]{0,30}",
            names in proptest::collection::vec("[a-z][a-z0-9-]{0,10}", 0..5),
            body in proptest::collection::vec(any::<u8>(), 0..100),
        ) {
            let mut text = format!("POST {path} HTTP/1.1\r\n");
            for (i, n) in names.iter().enumerate() {
                text.push_str(&format!("X-{n}: v{i}\r\n"));
            }
            text.push_str(&format!("Content-Length: {}\r\n\r\n", body.len()));
            let mut bytes = text.into_bytes();
            bytes.extend(&body);
            let r = parse(&bytes);
            prop_assert!(r.is_ok(), "{:?}", r);
            let r = r.unwrap_or_else(|_| unreachable!());
            prop_assert_eq!(&r.path, &path);
            prop_assert_eq!(&r.body, &body);
            prop_assert_eq!(r.headers.len(), names.len() + 1);
        }
    }
}
