//! `armcap ports`: list serial ports with USB VID:PID, product and stable `/dev/serial/by-id`
//! links, and name the Arduino Due's two ports.
//!
//! Owns the listing only. serialport is built without libudev, so USB details come from sysfs
//! (VID:PID, manufacturer, product, serial where the kernel exposes them); by-id links are found
//! by scanning the directory. Must not open any serial port (opening a Due at 1200 baud erases
//! it, and opening the programming port resets the board). With `--udp` it listens on a UDP
//! port instead and lists the wireless boards it hears ([`super::ports_udp`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// Where udev keeps stable per-device links.
pub const BY_ID_DIR: &str = "/dev/serial/by-id";

/// Flags of `armcap ports`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct PortsArgs {
    /// Print one JSON object per port instead of a table.
    #[arg(long)]
    pub json: bool,
    /// List the wireless boards heard on this UDP port instead (e.g. `0.0.0.0:47800`).
    #[arg(long, value_name = "ADDR:PORT")]
    pub udp: Option<String>,
    /// With --udp: listen this long, seconds (default 2).
    #[arg(long, value_name = "SECONDS", value_parser = crate::cli::values::duration_s)]
    pub listen: Option<f64>,
}

/// One listed port.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct PortEntry {
    /// Device node, e.g. `/dev/ttyACM0`.
    pub path: String,
    /// `usb`, `pci`, `bluetooth` or `unknown`.
    pub kind: String,
    /// USB vendor:product id, hex, if known.
    pub vid_pid: Option<String>,
    /// Manufacturer / product strings, if known.
    pub product: Option<String>,
    /// USB serial number, if known.
    pub serial_number: Option<String>,
    /// `/dev/serial/by-id/…` links pointing at this node (use these: they survive re-plugging).
    pub by_id: Vec<String>,
    /// What armcap knows about this VID:PID (e.g. the Due's native port).
    pub note: Option<String>,
}

/// What a known VID:PID is (Arduino LLC 0x2341 and Arduino SRL 0x2a03 Due ports).
pub fn known_device(vid: u16, pid: u16) -> Option<&'static str> {
    match (vid, pid) {
        (0x2341 | 0x2a03, 0x003d) => {
            Some("Arduino Due programming port: 115200-baud UART, resets the board on open")
        }
        (0x2341 | 0x2a03, 0x003e) => {
            Some("Arduino Due native port: fast, ignores baud, sends only once DTR is set")
        }
        _ => None,
    }
}

/// Turn serialport's list and the by-id links (link → resolved target) into entries.
pub fn entries(
    ports: &[serialport::SerialPortInfo],
    by_id: &BTreeMap<PathBuf, PathBuf>,
) -> Vec<PortEntry> {
    ports
        .iter()
        .map(|p| {
            let mut e = PortEntry {
                path: p.port_name.clone(),
                by_id: by_id
                    .iter()
                    .filter(|(_, target)| target.as_path() == Path::new(&p.port_name))
                    .map(|(link, _)| link.display().to_string())
                    .collect(),
                ..PortEntry::default()
            };
            describe_type(&p.port_type, &mut e);
            e
        })
        .collect()
}

fn describe_type(t: &serialport::SerialPortType, e: &mut PortEntry) {
    use serialport::SerialPortType as T;
    e.kind = match t {
        T::UsbPort(u) => {
            e.vid_pid = Some(format!("{:04x}:{:04x}", u.vid, u.pid));
            let words: Vec<&str> = [&u.manufacturer, &u.product]
                .into_iter()
                .flatten()
                .map(String::as_str)
                .collect();
            e.product = (!words.is_empty()).then(|| words.join(" "));
            e.serial_number = u.serial_number.clone();
            e.note = known_device(u.vid, u.pid).map(str::to_string);
            "usb"
        }
        T::PciPort => "pci",
        T::BluetoothPort => "bluetooth",
        T::Unknown => "unknown",
    }
    .into();
}

/// Links in `dir` and the device nodes they resolve to (empty if the directory is absent).
pub fn scan_links(dir: &Path) -> BTreeMap<PathBuf, PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return BTreeMap::new();
    };
    rd.flatten()
        .filter_map(|d| {
            let link = d.path();
            std::fs::canonicalize(&link).ok().map(|t| (link, t))
        })
        .collect()
}

/// Run `armcap ports`.
pub fn run(args: PortsArgs) -> anyhow::Result<()> {
    match (&args.udp, args.listen) {
        (Some(addr), listen) => return super::ports_udp::run(addr, listen, args.json),
        (None, Some(_)) => anyhow::bail!("--listen is how long --udp listens"),
        (None, None) => {}
    }
    let ports = serialport::available_ports().context("listing serial ports")?;
    let list = entries(&ports, &scan_links(Path::new(BY_ID_DIR)));
    if args.json {
        for e in &list {
            println!("{}", serde_json::to_string(e).context("encoding JSON")?);
        }
        return Ok(());
    }
    if list.is_empty() {
        println!("no serial ports found (is the board plugged in? try `armcap simulate --pty`)");
    }
    for e in &list {
        println!("{}", format_entry(e));
    }
    Ok(())
}

/// A human-readable block for one port.
pub fn format_entry(e: &PortEntry) -> String {
    let mut s = format!("{}  [{}]", e.path, e.kind);
    if let Some(v) = &e.vid_pid {
        s += &format!("  {v}");
    }
    if let Some(p) = &e.product {
        s += &format!("  {p}");
    }
    if let Some(n) = &e.serial_number {
        s += &format!("  serial {n}");
    }
    for l in &e.by_id {
        s += &format!("\n    by-id: {l}");
    }
    if let Some(n) = &e.note {
        s += &format!("\n    {n}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use serialport::{SerialPortInfo, SerialPortType, UsbPortInfo};

    #[test]
    fn due_native_port_is_named_with_its_by_id_link() {
        let ports = vec![
            SerialPortInfo {
                port_name: "/dev/ttyACM0".into(),
                port_type: SerialPortType::UsbPort(UsbPortInfo {
                    vid: 0x2341,
                    pid: 0x003e,
                    serial_number: Some("7543".into()),
                    manufacturer: Some("Arduino LLC".into()),
                    product: Some("Arduino Due".into()),
                }),
            },
            SerialPortInfo {
                port_name: "/dev/ttyS0".into(),
                port_type: SerialPortType::Unknown,
            },
        ];
        let link = PathBuf::from("/dev/serial/by-id/usb-Arduino_LLC_Arduino_Due-if00");
        let by_id = BTreeMap::from([(link.clone(), PathBuf::from("/dev/ttyACM0"))]);
        let e = entries(&ports, &by_id);
        assert_eq!(e[0].vid_pid.as_deref(), Some("2341:003e"));
        assert_eq!(e[0].by_id, vec![link.display().to_string()]);
        assert!(e[0].note.as_deref().is_some_and(|n| n.contains("native")));
        assert_eq!(e[0].product.as_deref(), Some("Arduino LLC Arduino Due"));
        assert!(e[1].by_id.is_empty() && e[1].vid_pid.is_none() && e[1].kind == "unknown");
        assert!(format_entry(&e[0]).contains("by-id: /dev/serial/by-id/usb-Arduino_LLC"));
    }

    #[test]
    fn scan_resolves_links_and_tolerates_a_missing_dir() {
        assert!(scan_links(Path::new("/nonexistent/armcap")).is_empty());
        let dir = tempfile::tempdir().expect("tempdir");
        let target = dir.path().join("ttyFAKE0");
        std::fs::write(&target, b"").expect("write");
        std::os::unix::fs::symlink(&target, dir.path().join("usb-x-if00")).expect("link");
        std::os::unix::fs::symlink(dir.path().join("gone"), dir.path().join("dangling"))
            .expect("link");
        let links = scan_links(dir.path());
        let canon = std::fs::canonicalize(&target).expect("canon");
        assert!(links.values().any(|t| *t == canon));
        assert!(!links.keys().any(|l| l.ends_with("dangling")));
    }
}
