//! Connection strings, spelled as rust-mavlink spells them, and the transports they open.
//!
//! * `udpin:ADDR:PORT` — listen on a UDP port; replies go to the last sender (PX4 SITL's
//!   offboard port 14540 is reached this way from the autopilot's side, MAVSDK's
//!   `udpin://0.0.0.0:14540` the same);
//! * `udpout:ADDR:PORT` — send to a UDP address from an ephemeral port, receive its replies;
//! * `tcpout:ADDR:PORT` — connect to a TCP server (ArduPilot SITL's 5760);
//! * `tcpin:ADDR:PORT` — accept one TCP client;
//! * `serial:PORT:BAUD` — a serial port (a companion computer's UART, a telemetry radio).

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// A parsed connection string.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// `udpin:ADDR:PORT`.
    UdpIn(String),
    /// `udpout:ADDR:PORT`.
    UdpOut(String),
    /// `tcpin:ADDR:PORT`.
    TcpIn(String),
    /// `tcpout:ADDR:PORT`.
    TcpOut(String),
    /// `serial:PORT:BAUD`.
    Serial {
        /// The device.
        port: String,
        /// Baud rate.
        baud: u32,
    },
}

/// A connection string that names no transport.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{0:?}: expected udpin:ADDR:PORT, udpout:ADDR:PORT, tcpin:ADDR:PORT, tcpout:ADDR:PORT or serial:PORT:BAUD"
)]
pub struct BadEndpoint(pub String);

impl std::str::FromStr for Endpoint {
    type Err = BadEndpoint;
    fn from_str(s: &str) -> Result<Self, BadEndpoint> {
        let bad = || BadEndpoint(s.to_string());
        let (kind, rest) = s.split_once(':').ok_or_else(bad)?;
        let host_port = |rest: &str| -> Result<String, BadEndpoint> {
            let (host, port) = rest.rsplit_once(':').ok_or_else(bad)?;
            if host.is_empty() || port.parse::<u16>().is_err() {
                return Err(bad());
            }
            Ok(rest.to_string())
        };
        Ok(match kind {
            "udpin" => Endpoint::UdpIn(host_port(rest)?),
            "udpout" => Endpoint::UdpOut(host_port(rest)?),
            "tcpin" => Endpoint::TcpIn(host_port(rest)?),
            "tcpout" => Endpoint::TcpOut(host_port(rest)?),
            "serial" => {
                let (port, baud) = rest.rsplit_once(':').ok_or_else(bad)?;
                let baud = baud.parse().map_err(|_| bad())?;
                if port.is_empty() {
                    return Err(bad());
                }
                Endpoint::Serial {
                    port: port.to_string(),
                    baud,
                }
            }
            _ => return Err(bad()),
        })
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::UdpIn(a) => write!(f, "udpin:{a}"),
            Endpoint::UdpOut(a) => write!(f, "udpout:{a}"),
            Endpoint::TcpIn(a) => write!(f, "tcpin:{a}"),
            Endpoint::TcpOut(a) => write!(f, "tcpout:{a}"),
            Endpoint::Serial { port, baud } => write!(f, "serial:{port}:{baud}"),
        }
    }
}

fn resolve(a: &str) -> io::Result<SocketAddr> {
    a.to_socket_addrs()?
        .next()
        .ok_or_else(|| io::Error::new(io::ErrorKind::AddrNotAvailable, format!("{a}: no address")))
}

/// Bytes in and out. `recv` waits at most `timeout` and returns `Ok(0)` when nothing came.
pub(crate) trait Transport: Send + Sync {
    fn recv(&self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    fn send(&self, bytes: &[u8]) -> io::Result<()>;
    /// True when each `recv` returns one whole datagram.
    fn is_datagram(&self) -> bool;
    /// The local address, where there is one.
    fn local_addr(&self) -> Option<SocketAddr>;
}

struct Udp {
    socket: UdpSocket,
    /// Where sends go: the fixed peer (`udpout`) or the last sender (`udpin`).
    peer: Mutex<Option<SocketAddr>>,
    follow_sender: bool,
}

impl Transport for Udp {
    fn recv(&self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.socket
            .set_read_timeout(Some(timeout.max(Duration::from_micros(100))))?;
        match self.socket.recv_from(buf) {
            Ok((n, from)) => {
                if self.follow_sender {
                    *self.peer.lock().unwrap_or_else(|e| e.into_inner()) = Some(from);
                }
                Ok(n)
            }
            Err(e) if is_timeout(&e) => Ok(0),
            // A previous send to a closed port reports ECONNREFUSED on the next read.
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(0),
            Err(e) => Err(e),
        }
    }

    fn send(&self, bytes: &[u8]) -> io::Result<()> {
        let peer = *self.peer.lock().unwrap_or_else(|e| e.into_inner());
        match peer {
            Some(p) => match self.socket.send_to(bytes, p) {
                Ok(_) => Ok(()),
                // Nobody listening yet: a datagram lost, as on a radio link.
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(()),
                Err(e) => Err(e),
            },
            None => Ok(()), // udpin before anyone spoke: nowhere to send
        }
    }

    fn is_datagram(&self) -> bool {
        true
    }

    fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }
}

struct Tcp {
    listener: Option<TcpListener>,
    reader: Mutex<Option<TcpStream>>,
    writer: Mutex<Option<TcpStream>>,
}

impl Tcp {
    fn accept_within(&self, timeout: Duration) -> io::Result<bool> {
        let Some(l) = &self.listener else {
            return Ok(false);
        };
        let deadline = Instant::now() + timeout;
        loop {
            match l.accept() {
                Ok((s, _)) => {
                    s.set_nodelay(true)?;
                    *self.writer.lock().unwrap_or_else(|e| e.into_inner()) = Some(s.try_clone()?);
                    *self.reader.lock().unwrap_or_else(|e| e.into_inner()) = Some(s);
                    return Ok(true);
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    if Instant::now() >= deadline {
                        return Ok(false);
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(e) => return Err(e),
            }
        }
    }
}

impl Transport for Tcp {
    fn recv(&self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let mut guard = self.reader.lock().unwrap_or_else(|e| e.into_inner());
        if guard.is_none() {
            drop(guard);
            if !self.accept_within(timeout)? {
                return Ok(0);
            }
            guard = self.reader.lock().unwrap_or_else(|e| e.into_inner());
        }
        let Some(s) = guard.as_mut() else {
            return Ok(0);
        };
        s.set_read_timeout(Some(timeout.max(Duration::from_micros(100))))?;
        match s.read(buf) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "the TCP peer closed the connection",
            )),
            Ok(n) => Ok(n),
            Err(e) if is_timeout(&e) => Ok(0),
            Err(e) => Err(e),
        }
    }

    fn send(&self, bytes: &[u8]) -> io::Result<()> {
        match self
            .writer
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .as_mut()
        {
            Some(s) => s.write_all(bytes),
            None => Ok(()),
        }
    }

    fn is_datagram(&self) -> bool {
        false
    }

    fn local_addr(&self) -> Option<SocketAddr> {
        match &self.listener {
            Some(l) => l.local_addr().ok(),
            None => self
                .reader
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .as_ref()
                .and_then(|s| s.local_addr().ok()),
        }
    }
}

struct Serial {
    reader: Mutex<Box<dyn serialport::SerialPort>>,
    writer: Mutex<Box<dyn serialport::SerialPort>>,
}

impl Transport for Serial {
    fn recv(&self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let mut port = self.reader.lock().unwrap_or_else(|e| e.into_inner());
        port.set_timeout(timeout.max(Duration::from_millis(1)))
            .map_err(io::Error::other)?;
        match port.read(buf) {
            Ok(n) => Ok(n),
            Err(e) if is_timeout(&e) => Ok(0),
            Err(e) => Err(e),
        }
    }

    fn send(&self, bytes: &[u8]) -> io::Result<()> {
        self.writer
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .write_all(bytes)
    }

    fn is_datagram(&self) -> bool {
        false
    }

    fn local_addr(&self) -> Option<SocketAddr> {
        None
    }
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
    )
}

impl Endpoint {
    /// Opens the transport. `tcpin` returns at once and accepts its client on the first receive.
    pub(crate) fn open(&self) -> io::Result<Box<dyn Transport>> {
        Ok(match self {
            Endpoint::UdpIn(a) => Box::new(Udp {
                socket: UdpSocket::bind(resolve(a)?)?,
                peer: Mutex::new(None),
                follow_sender: true,
            }),
            Endpoint::UdpOut(a) => {
                let peer = resolve(a)?;
                let any: SocketAddr = if peer.is_ipv4() {
                    "0.0.0.0:0"
                } else {
                    "[::]:0"
                }
                .parse()
                .map_err(io::Error::other)?;
                Box::new(Udp {
                    socket: UdpSocket::bind(any)?,
                    peer: Mutex::new(Some(peer)),
                    follow_sender: false,
                })
            }
            Endpoint::TcpOut(a) => {
                let s = TcpStream::connect_timeout(&resolve(a)?, Duration::from_secs(5))?;
                s.set_nodelay(true)?;
                Box::new(Tcp {
                    listener: None,
                    writer: Mutex::new(Some(s.try_clone()?)),
                    reader: Mutex::new(Some(s)),
                })
            }
            Endpoint::TcpIn(a) => {
                let l = TcpListener::bind(resolve(a)?)?;
                l.set_nonblocking(true)?;
                Box::new(Tcp {
                    listener: Some(l),
                    reader: Mutex::new(None),
                    writer: Mutex::new(None),
                })
            }
            Endpoint::Serial { port, baud } => {
                let p = serialport::new(port, *baud)
                    .timeout(Duration::from_millis(10))
                    .open()
                    .map_err(io::Error::other)?;
                Box::new(Serial {
                    writer: Mutex::new(p.try_clone().map_err(io::Error::other)?),
                    reader: Mutex::new(p),
                })
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every string we accept, rust-mavlink accepts too, and it reads back the same.
    #[test]
    fn connection_strings_parse_as_rust_mavlink_spells_them() {
        for s in [
            "udpin:0.0.0.0:14540",
            "udpout:127.0.0.1:14580",
            "tcpout:127.0.0.1:5760",
            "tcpin:0.0.0.0:5760",
            "serial:/dev/ttyUSB0:921600",
        ] {
            let e: Endpoint = s.parse().expect(s);
            assert_eq!(e.to_string(), s);
            assert!(mavlink::ConnectionAddress::parse_address(s).is_ok(), "{s}");
        }
        for bad in [
            "udp:1.2.3.4:5",
            "udpin:14540",
            "serial:/dev/tty:fast",
            "udpin::1",
        ] {
            assert!(bad.parse::<Endpoint>().is_err(), "{bad}");
        }
    }
}
