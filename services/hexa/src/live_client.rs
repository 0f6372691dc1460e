//! A client of the Foxglove WebSocket protocol, written from its published specification
//! (github.com/foxglove/ws-protocol, `docs/spec.md`; the SDK's server negotiates it as
//! `foxglove.sdk.v1`, the protocol's `foxglove.websocket.v1` under its new name): enough to see
//! what a Foxglove app would — the server's `serverInfo` and `advertise`, a `subscribe`, and
//! the binary "message data" frames (opcode 1: `u32` subscription id, `u64` time, payload,
//! little-endian). `hexa bench-live` and the live view's tests use it.

use anyhow::{Context, bail};
use std::collections::BTreeMap;
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// The WebSocket subprotocols offered, preferred first: the name the SDK's server negotiates
/// and the protocol's original name (older servers).
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// The `ws://` address in a line (the viewer's `ready` line, as `hexa run --live` echoes it).
pub fn url_in(line: &str) -> Option<&str> {
    line.split_whitespace().find(|w| w.starts_with("ws://"))
}

/// A channel the server advertised.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Advertised {
    /// The server's channel id.
    pub id: u64,
    /// The topic.
    pub topic: String,
    /// The message encoding (`json`, `protobuf`).
    pub encoding: String,
    /// The schema's name.
    pub schema_name: String,
}

/// A message received on a subscription.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveMessage {
    /// Its channel's topic.
    pub topic: String,
    /// The server's time stamp \[ns\].
    pub stamp_ns: u64,
    /// The payload, in the channel's encoding.
    pub payload: Vec<u8>,
}

/// A connected client.
pub struct LiveClient {
    ws: WebSocket<TcpStream>,
    channels: BTreeMap<String, Advertised>,
    subscriptions: BTreeMap<u32, String>,
    next_subscription: u32,
    /// The server's `serverInfo` name.
    pub server_name: String,
}

impl LiveClient {
    /// Connects to `url` (`ws://HOST:PORT`; no TLS) and waits up to `timeout` for the TCP
    /// connection, the handshake, the server's `serverInfo` and its first `advertise`.
    pub fn connect(url: &str, timeout: Duration) -> anyhow::Result<Self> {
        let mut request = url
            .into_client_request()
            .with_context(|| format!("{url}: not a WebSocket URL"))?;
        request
            .headers_mut()
            .insert("Sec-WebSocket-Protocol", SUBPROTOCOLS.join(", ").parse()?);
        let uri = request.uri();
        if uri.scheme_str() != Some("ws") {
            bail!("{url}: only ws:// URLs are supported");
        }
        let host = uri.host().with_context(|| format!("{url}: no host"))?;
        let addr = (
            host.trim_start_matches('[').trim_end_matches(']'),
            uri.port_u16().unwrap_or(80),
        )
            .to_socket_addrs()
            .with_context(|| format!("{url}: cannot resolve {host}"))?
            .next()
            .with_context(|| format!("{url}: {host} has no address"))?;
        let tcp = TcpStream::connect_timeout(&addr, timeout)
            .with_context(|| format!("connecting to {url}"))?;
        tcp.set_read_timeout(Some(timeout))?;
        tcp.set_write_timeout(Some(timeout))?;
        let (ws, response) = tungstenite::client(request, tcp)
            .map_err(|e| anyhow::anyhow!("{url}: WebSocket handshake: {e}"))?;
        let agreed = response
            .headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok());
        if !agreed.is_some_and(|p| SUBPROTOCOLS.contains(&p)) {
            bail!("{url}: the server agreed to none of {SUBPROTOCOLS:?} (got {agreed:?})");
        }
        let mut client = Self {
            ws,
            channels: BTreeMap::new(),
            subscriptions: BTreeMap::new(),
            next_subscription: 1,
            server_name: String::new(),
        };
        let until = Instant::now() + timeout;
        while client.channels.is_empty() || client.server_name.is_empty() {
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                bail!("{url}: no serverInfo and advertise within {timeout:?}");
            }
            client.read(left)?;
        }
        Ok(client)
    }

    /// The channels advertised so far, by topic.
    pub fn channels(&self) -> &BTreeMap<String, Advertised> {
        &self.channels
    }

    /// Subscribes to `topics` (each must have been advertised).
    pub fn subscribe(&mut self, topics: &[&str]) -> anyhow::Result<()> {
        if let Some(missing) = topics.iter().find(|t| !self.channels.contains_key(**t)) {
            bail!("topic {missing} was not advertised");
        }
        let mut subscriptions = Vec::new();
        for topic in topics {
            let ch = &self.channels[*topic];
            let id = self.next_subscription;
            self.next_subscription += 1;
            self.subscriptions.insert(id, topic.to_string());
            subscriptions.push(serde_json::json!({ "id": id, "channelId": ch.id }));
        }
        let msg = serde_json::json!({ "op": "subscribe", "subscriptions": subscriptions });
        self.ws
            .send(Message::text(msg.to_string()))
            .context("sending subscribe")?;
        Ok(())
    }

    /// The next message on a subscription, waiting up to `timeout` (`None`: none came).
    pub fn next(&mut self, timeout: Duration) -> anyhow::Result<Option<LiveMessage>> {
        let until = Instant::now() + timeout;
        loop {
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            if let Some(m) = self.read(left)? {
                return Ok(Some(m));
            }
        }
    }

    /// Reads one frame (waiting up to `timeout`): control messages update the client's view of
    /// the server; a message-data frame is returned.
    fn read(&mut self, timeout: Duration) -> anyhow::Result<Option<LiveMessage>> {
        self.ws
            .get_ref()
            .set_read_timeout(Some(timeout.max(Duration::from_millis(1))))?;
        let frame = match self.ws.read() {
            Ok(f) => f,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return Ok(None);
            }
            Err(e) => return Err(e).context("reading from the server"),
        };
        match frame {
            Message::Text(text) => {
                self.control(text.as_str())?;
                Ok(None)
            }
            Message::Binary(data) => Ok(self.data(&data)),
            _ => Ok(None),
        }
    }

    fn control(&mut self, text: &str) -> anyhow::Result<()> {
        let v: serde_json::Value = serde_json::from_str(text)
            .with_context(|| format!("a non-JSON text frame {text:?}"))?;
        match v["op"].as_str() {
            Some("serverInfo") => {
                self.server_name = v["name"].as_str().unwrap_or("?").to_string();
            }
            Some("advertise") => {
                for c in v["channels"].as_array().into_iter().flatten() {
                    let text = |k: &str| c[k].as_str().unwrap_or_default().to_string();
                    let Some(id) = c["id"].as_u64() else { continue };
                    let ch = Advertised {
                        id,
                        topic: text("topic"),
                        encoding: text("encoding"),
                        schema_name: text("schemaName"),
                    };
                    self.channels.insert(ch.topic.clone(), ch);
                }
            }
            Some("unadvertise") => {
                let gone: Vec<u64> = v["channelIds"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(|x| x.as_u64())
                    .collect();
                self.channels.retain(|_, c| !gone.contains(&c.id));
            }
            _ => {}
        }
        Ok(())
    }

    fn data(&self, data: &[u8]) -> Option<LiveMessage> {
        // Opcode 1, message data: u8 opcode, u32 subscription id, u64 time, payload.
        if data.len() < 13 || data[0] != 1 {
            return None;
        }
        let id = u32::from_le_bytes(data[1..5].try_into().ok()?);
        let stamp_ns = u64::from_le_bytes(data[5..13].try_into().ok()?);
        Some(LiveMessage {
            topic: self.subscriptions.get(&id)?.clone(),
            stamp_ns,
            payload: data[13..].to_vec(),
        })
    }
}
