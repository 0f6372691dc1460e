//! A MAVLink 2 link: one transport, our own system and component ids, optional signing; a
//! sender any thread may clone and a receiver that counts every frame it refuses.

use crate::dialect::MavMessage;
use crate::endpoint::{Endpoint, Transport};
use crate::scanner::{Frame, FrameScanner, ScanCounts, encode};
use mavlink::{MavHeader, SigningConfig, SigningData};
use std::io;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::time::Duration;

/// What could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The transport did not open.
    #[error("opening {endpoint}: {source}")]
    Open {
        /// The connection string.
        endpoint: String,
        /// Why.
        source: io::Error,
    },
    /// The signing key file is unreadable or not a key.
    #[error("signing key {path}: {reason}")]
    SigningKey {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
}

/// A MAVLink 2 signing key: 32 bytes, stored in a file as 64 hexadecimal digits (surrounding
/// whitespace ignored) or as the 32 raw bytes.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey(pub [u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(…)")
    }
}

impl SigningKey {
    /// Reads a key file.
    pub fn load(path: &Path) -> Result<Self, LinkError> {
        let err = |reason: String| LinkError::SigningKey {
            path: path.display().to_string(),
            reason,
        };
        let bytes = std::fs::read(path).map_err(|e| err(e.to_string()))?;
        if bytes.len() == 32 && std::str::from_utf8(&bytes).is_err() {
            let mut k = [0u8; 32];
            k.copy_from_slice(&bytes);
            return Ok(Self(k));
        }
        let text = String::from_utf8_lossy(&bytes);
        let hex = text.trim();
        if hex.len() != 64 || !hex.chars().all(|c| c.is_ascii_hexdigit()) {
            return Err(err(
                "expected 64 hexadecimal digits (or 32 raw bytes)".into()
            ));
        }
        let mut k = [0u8; 32];
        for (i, byte) in k.iter_mut().enumerate() {
            *byte =
                u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).map_err(|e| err(e.to_string()))?;
        }
        Ok(Self(k))
    }
}

/// How to open a link.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    /// Where.
    pub endpoint: Endpoint,
    /// Our system id.
    pub system_id: u8,
    /// Our component id.
    pub component_id: u8,
    /// Sign every frame sent and refuse every frame received that is not signed with this key.
    pub signing: Option<SigningKey>,
}

struct Shared {
    transport: Box<dyn Transport>,
    signing: Option<SigningData>,
    system_id: u8,
    component_id: u8,
    sequence: AtomicU8,
    sent: AtomicU64,
    send_errors: AtomicU64,
}

/// The sending half (clone it for other threads).
#[derive(Clone)]
pub struct LinkSender(Arc<Shared>);

/// The receiving half.
pub struct LinkReceiver {
    shared: Arc<Shared>,
    scanner: FrameScanner,
    buf: Vec<u8>,
}

/// Opens a link.
pub fn open(config: &LinkConfig) -> Result<(LinkSender, LinkReceiver), LinkError> {
    let transport = config.endpoint.open().map_err(|source| LinkError::Open {
        endpoint: config.endpoint.to_string(),
        source,
    })?;
    let signing = config
        .signing
        .as_ref()
        .map(|k| SigningData::from_config(SigningConfig::new(k.0, 0, true, false)));
    let shared = Arc::new(Shared {
        transport,
        signing,
        system_id: config.system_id,
        component_id: config.component_id,
        sequence: AtomicU8::new(0),
        sent: AtomicU64::new(0),
        send_errors: AtomicU64::new(0),
    });
    Ok((
        LinkSender(shared.clone()),
        LinkReceiver {
            shared,
            scanner: FrameScanner::new(),
            buf: vec![0; 65_536],
        },
    ))
}

impl LinkSender {
    /// Sends one message from our ids (signed when signing is on).
    pub fn send(&self, message: &MavMessage) -> io::Result<()> {
        let s = &self.0;
        let header = MavHeader {
            system_id: u32::from(s.system_id),
            component_id: s.component_id,
            sequence: s.sequence.fetch_add(1, Ordering::Relaxed),
        };
        let bytes = encode(header, message, s.signing.as_ref());
        match s.transport.send(&bytes) {
            Ok(()) => {
                s.sent.fetch_add(1, Ordering::Relaxed);
                Ok(())
            }
            Err(e) => {
                s.send_errors.fetch_add(1, Ordering::Relaxed);
                Err(e)
            }
        }
    }

    /// Sends bytes as they are (tests and fault injection only: no ids, no signing).
    pub fn send_raw(&self, bytes: &[u8]) -> io::Result<()> {
        self.0.transport.send(bytes)
    }

    /// Frames sent.
    pub fn sent(&self) -> u64 {
        self.0.sent.load(Ordering::Relaxed)
    }

    /// Sends that failed.
    pub fn send_errors(&self) -> u64 {
        self.0.send_errors.load(Ordering::Relaxed)
    }

    /// Our system id.
    pub fn system_id(&self) -> u8 {
        self.0.system_id
    }

    /// Our component id.
    pub fn component_id(&self) -> u8 {
        self.0.component_id
    }

    /// The local socket address (UDP and TCP).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.0.transport.local_addr()
    }
}

impl LinkReceiver {
    /// Waits up to `timeout` for bytes and returns the frames they complete (none on a timeout
    /// or when every frame was refused; the refusals are counted).
    pub fn recv(&mut self, timeout: Duration) -> io::Result<Vec<Frame>> {
        let n = self.shared.transport.recv(&mut self.buf, timeout)?;
        if n == 0 {
            return Ok(Vec::new());
        }
        let datagram = self.shared.transport.is_datagram();
        Ok(self
            .scanner
            .feed(&self.buf[..n], datagram, self.shared.signing.as_ref()))
    }

    /// What the scan has seen.
    pub fn counts(&self) -> ScanCounts {
        self.scanner.counts()
    }

    /// Moves the receiver to a thread of its own that forwards every frame to the returned
    /// channel, whose `recv_timeout` wakes within microseconds of a frame's arrival (a socket's
    /// own read timeout is rounded to the kernel's tick, milliseconds).
    pub fn spawn(mut self) -> io::Result<FrameChannel> {
        let (send, frames) = std::sync::mpsc::channel();
        let counts = Arc::new(std::sync::Mutex::new(ScanCounts::default()));
        let error = Arc::new(std::sync::Mutex::new(None));
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (c, e, st) = (counts.clone(), error.clone(), stop.clone());
        std::thread::Builder::new()
            .name("mavlink-rx".into())
            .spawn(move || {
                while !st.load(Ordering::Relaxed) {
                    match self.recv(Duration::from_millis(50)) {
                        Ok(frames) => {
                            *c.lock().unwrap_or_else(|e| e.into_inner()) = self.counts();
                            for f in frames {
                                if send.send(f).is_err() {
                                    return;
                                }
                            }
                        }
                        Err(err) => {
                            *e.lock().unwrap_or_else(|e| e.into_inner()) = Some(err);
                            return;
                        }
                    }
                }
            })?;
        Ok(FrameChannel {
            frames,
            counts,
            error,
            stop,
        })
    }
}

/// Frames from a receiver running on its own thread ([`LinkReceiver::spawn`]).
pub struct FrameChannel {
    frames: std::sync::mpsc::Receiver<Frame>,
    counts: Arc<std::sync::Mutex<ScanCounts>>,
    error: Arc<std::sync::Mutex<Option<io::Error>>>,
    stop: Arc<std::sync::atomic::AtomicBool>,
}

impl FrameChannel {
    /// The next frame, waiting at most `timeout`; an error when the transport failed.
    pub fn recv_timeout(&self, timeout: Duration) -> io::Result<Option<Frame>> {
        match self.frames.recv_timeout(timeout) {
            Ok(f) => Ok(Some(f)),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Ok(None),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => Err(self
                .error
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .take()
                .unwrap_or_else(|| io::Error::other("the MAVLink receiver stopped"))),
        }
    }

    /// What the scan has seen.
    pub fn counts(&self) -> ScanCounts {
        *self.counts.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Drop for FrameChannel {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}
