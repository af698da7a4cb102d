//! Byte sources behind one trait, and the serial-port implementation.
//!
//! Owns opening a port (re-resolving symlinks each time), mapping OS errors to messages an
//! operator can act on, and the read/write contract. Must not decode bytes or keep counters.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// An open byte stream to a device.
pub trait Source: Send {
    /// Read what is available into `buf`. `Ok(0)` means nothing arrived within the read
    /// timeout (not end of stream); `Err` means the link is gone.
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, LinkError>;
    /// Write all of `bytes` to the device.
    fn write(&mut self, bytes: &[u8]) -> Result<(), LinkError>;
    /// What the source took in and dropped before any decoding (a UDP socket), if it keeps
    /// such counters.
    fn intake(&self) -> Option<super::intake::IntakeStats> {
        None
    }
}

/// Opens (and after a loss, reopens) a [`Source`].
pub trait Connector: Send {
    /// Try to open the source once.
    fn connect(&mut self) -> Result<Connection, OpenError>;
    /// What this connector opens, for messages (e.g. the configured path).
    fn describe(&self) -> String;
}

/// A freshly opened source and what was actually opened.
pub struct Connection {
    /// The byte stream.
    pub source: Box<dyn Source>,
    /// Resolved path or description (shown in [`super::LinkState::Connected`]).
    pub path: String,
}

/// Why an open source stopped delivering bytes.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LinkError {
    /// The device went away (unplug: `BrokenPipe`, EIO, end of file) or the OS failed the read.
    #[error("{0}")]
    Disconnected(String),
    /// A finite source (replay) has no more bytes.
    #[error("end of stream")]
    Ended,
    /// The device did not take the bytes in time (it may not be reading); the link stays up.
    #[error("write timed out (is the device reading?)")]
    WriteTimedOut,
}

/// Why a source could not be opened.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum OpenError {
    /// Nothing at the path (unplugged, or a symlink pointing nowhere yet).
    #[error("{path}: no such device (unplugged?)")]
    NotFound {
        /// The configured path.
        path: String,
    },
    /// EACCES: the usual cause on Linux is not being in the `dialout` group.
    #[error(
        "{path}: permission denied; add yourself to the `dialout` group \
         (sudo usermod -aG dialout $USER) and log in again"
    )]
    PermissionDenied {
        /// The configured path.
        path: String,
    },
    /// Another program holds the port (ModemManager, a serial monitor, another armcap).
    #[error("{path}: port is busy (another program has it open?)")]
    Busy {
        /// The configured path.
        path: String,
    },
    /// A finite source cannot be opened again.
    #[error("source has ended")]
    Ended,
    /// The path exists but can never be a serial port (a directory, a regular file, a FIFO, a
    /// character device that is not a terminal): retrying cannot help.
    #[error("{path}: {what}")]
    NotASerialDevice {
        /// The configured path.
        path: String,
        /// What it is instead, e.g. `is a directory, not a serial device`.
        what: &'static str,
    },
    /// Anything else, with the OS message.
    #[error("{path}: {message}")]
    Other {
        /// The configured path.
        path: String,
        /// OS or library message.
        message: String,
    },
}

impl OpenError {
    /// True if opening the same path again cannot succeed without the operator changing
    /// something (see `docs/ACQUISITION.md`, "Which open errors are retried").
    pub fn is_permanent(&self) -> bool {
        matches!(self, OpenError::NotASerialDevice { .. })
    }
}

/// ENOTTY on Linux: the ioctl that configures a terminal does not apply to this file.
const ENOTTY: i32 = 25;

/// What `path` is instead of a serial port, if it exists and can never be one (only a character
/// device can); `None` for a character device or a path that does not exist (yet).
pub fn not_a_port(path: &Path) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt as _;
    let ft = std::fs::metadata(path).ok()?.file_type();
    if ft.is_char_device() {
        None
    } else if ft.is_dir() {
        Some("is a directory, not a serial device")
    } else if ft.is_file() {
        Some("is a regular file, not a serial device")
    } else if ft.is_fifo() {
        Some("is a FIFO, not a serial device")
    } else if ft.is_socket() {
        Some("is a socket, not a serial device")
    } else {
        Some("is a block device, not a serial device")
    }
}

/// Refuse a port path that exists and can never be a serial port; anything else (a character
/// device, a path that does not exist yet, one we may not read yet) is left to the connector,
/// which retries.
pub fn check_port_path(path: &Path) -> Result<(), OpenError> {
    match not_a_port(path) {
        Some(what) => Err(OpenError::NotASerialDevice {
            path: path.display().to_string(),
            what,
        }),
        None => Ok(()),
    }
}

/// Opens a serial device by path with a fixed baud rate and read timeout.
#[derive(Clone, Debug)]
pub struct SerialConnector {
    /// Configured path; a symlink is resolved again on every open.
    pub path: PathBuf,
    /// Baud rate (the caller has already refused 1200).
    pub baud: u32,
    /// Read timeout (> 0).
    pub read_timeout: Duration,
}

impl SerialConnector {
    /// Open the port once: the native handle (for a reader that also writes from another
    /// thread through a clone) and the path actually opened.
    pub fn open_native(&self) -> Result<(serialport::TTYPort, String), OpenError> {
        let shown = self.path.display().to_string();
        let resolved = resolve(&self.path)?;
        check_port_path(&resolved).map_err(|e| match e {
            OpenError::NotASerialDevice { what, .. } => OpenError::NotASerialDevice {
                path: shown.clone(),
                what,
            },
            other => other,
        })?;
        let mut port = serialport::new(resolved.to_string_lossy(), self.baud)
            .timeout(self.read_timeout)
            .open_native()
            .map_err(|e| open_error(&shown, &e))?;
        // The Due's native port sends nothing until DTR is asserted; ptys refuse the ioctl.
        let _ = serialport::SerialPort::write_data_terminal_ready(&mut port, true);
        Ok((port, resolved.display().to_string()))
    }
}

impl Connector for SerialConnector {
    fn connect(&mut self) -> Result<Connection, OpenError> {
        let (port, path) = self.open_native()?;
        Ok(Connection {
            source: Box::new(SerialSource { port }),
            path,
        })
    }

    fn describe(&self) -> String {
        self.path.display().to_string()
    }
}

/// Follow symlinks (e.g. `/dev/serial/by-id/…`) to the device node they point at now.
fn resolve(path: &Path) -> Result<PathBuf, OpenError> {
    std::fs::canonicalize(path).map_err(|e| {
        let path = path.display().to_string();
        match e.kind() {
            std::io::ErrorKind::NotFound => OpenError::NotFound { path },
            std::io::ErrorKind::PermissionDenied => OpenError::PermissionDenied { path },
            _ => OpenError::Other {
                path,
                message: e.to_string(),
            },
        }
    })
}

fn open_error(path: &str, e: &serialport::Error) -> OpenError {
    use serialport::ErrorKind as K;
    let path = path.to_string();
    match e.kind() {
        K::Io(std::io::ErrorKind::NotFound) => OpenError::NotFound { path },
        K::Io(std::io::ErrorKind::PermissionDenied) => OpenError::PermissionDenied { path },
        K::NoDevice => OpenError::Busy { path },
        _ if is_enotty(e) => OpenError::NotASerialDevice {
            path,
            what: "not a serial device (it is not a terminal)",
        },
        _ => OpenError::Other {
            path,
            message: e.to_string(),
        },
    }
}

/// ENOTTY's text in nix's table, which serialport uses (libc says "Inappropriate ioctl…").
const ENOTTY_TEXT: &str = "Not a typewriter";

/// True if serialport's error is ENOTTY (it keeps only the OS text, not the errno).
fn is_enotty(e: &serialport::Error) -> bool {
    let libc_text = std::io::Error::from_raw_os_error(ENOTTY).to_string();
    let bare = libc_text.split(" (os error").next().unwrap_or(&libc_text);
    e.description == ENOTTY_TEXT || e.description == bare
}

/// An open serial port.
struct SerialSource {
    port: serialport::TTYPort,
}

impl Source for SerialSource {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, LinkError> {
        match self.port.read(buf) {
            Ok(0) => Err(LinkError::Disconnected("end of file (device gone?)".into())),
            Ok(n) => Ok(n),
            Err(e) => read_error(&e).map(|()| 0),
        }
    }

    fn write(&mut self, bytes: &[u8]) -> Result<(), LinkError> {
        match self.port.write_all(bytes) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => Err(LinkError::WriteTimedOut),
            Err(e) => Err(LinkError::Disconnected(format!("write failed: {e}"))),
        }
    }
}

/// `Ok(())` for "no data yet" kinds; the link-lost error otherwise.
pub(crate) fn read_error(e: &std::io::Error) -> Result<(), LinkError> {
    use std::io::ErrorKind as K;
    match e.kind() {
        K::TimedOut | K::WouldBlock | K::Interrupted => Ok(()),
        K::BrokenPipe => Err(LinkError::Disconnected(
            "device closed the connection (unplugged?)".into(),
        )),
        _ => Err(LinkError::Disconnected(format!("read failed: {e}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timeouts_are_not_disconnects() {
        for k in [
            std::io::ErrorKind::TimedOut,
            std::io::ErrorKind::WouldBlock,
            std::io::ErrorKind::Interrupted,
        ] {
            assert_eq!(read_error(&std::io::Error::from(k)), Ok(()));
        }
        let e = read_error(&std::io::Error::from(std::io::ErrorKind::BrokenPipe));
        assert!(matches!(e, Err(LinkError::Disconnected(_))));
    }

    #[test]
    fn permission_denied_names_dialout() {
        let e = OpenError::PermissionDenied {
            path: "/dev/ttyACM0".into(),
        };
        let msg = e.to_string();
        assert!(
            msg.contains("dialout") && msg.contains("/dev/ttyACM0"),
            "{msg}"
        );
    }

    #[test]
    fn missing_path_is_not_found() {
        let mut c = SerialConnector {
            path: "/dev/armcap-does-not-exist".into(),
            baud: 115_200,
            read_timeout: Duration::from_millis(10),
        };
        assert!(matches!(c.connect(), Err(OpenError::NotFound { .. })));
    }
}
