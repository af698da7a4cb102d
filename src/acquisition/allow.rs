//! The allow-list of boards: which UDP senders and which ESP-NOW boards a session takes frames
//! from (`[source] allow` in the config), so a neighbour's boards stay out.
//!
//! Owns the entry syntax and the matching rule. An empty list allows every board; a list allows
//! exactly what it names: a UDP sender must match an address entry, a board behind a dongle a
//! MAC entry. Must not do I/O.

use std::net::{Ipv4Addr, SocketAddrV4};

use crate::protocol::frame::{BoardTag, ForwardVia};

/// One entry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Entry {
    /// An IPv4 network (`a.b.c.d`, `a.b.c.d/24`), optionally one port (`a.b.c.d:47800`).
    Ipv4 {
        net: u32,
        prefix: u8,
        port: Option<u16>,
    },
    /// A board's radio MAC (`24:6f:28:aa:bb:cc`).
    Mac([u8; 6]),
}

/// Which boards may send; see the module docs.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AllowList {
    entries: Vec<Entry>,
}

/// Bits of an IPv4 address.
const IPV4_BITS: u8 = 32;

fn parse_mac(s: &str) -> Option<[u8; 6]> {
    let parts: Vec<&str> = s.split([':', '-']).collect();
    let [a, b, c, d, e, f] = parts.as_slice() else {
        return None;
    };
    let mut mac = [0u8; 6];
    for (m, p) in mac.iter_mut().zip([a, b, c, d, e, f]) {
        if p.len() != 2 {
            return None;
        }
        *m = u8::from_str_radix(p, 16).ok()?;
    }
    Some(mac)
}

fn parse_entry(s: &str) -> Result<Entry, String> {
    let t = s.trim();
    if let Some(mac) = parse_mac(t) {
        return Ok(Entry::Mac(mac));
    }
    let (addr, port) = match t.rsplit_once(':') {
        Some((a, p)) => {
            let port = p
                .parse::<u16>()
                .map_err(|_| format!("`{s}`: `{p}` is not a port"))?;
            (a, Some(port))
        }
        None => (t, None),
    };
    let (ip, prefix) = match addr.split_once('/') {
        Some((ip, bits)) => {
            let bits = bits
                .parse::<u8>()
                .ok()
                .filter(|b| *b <= IPV4_BITS)
                .ok_or_else(|| format!("`{s}`: `/{bits}` is not a prefix length 0..32"))?;
            (ip, bits)
        }
        None => (addr, IPV4_BITS),
    };
    let ip: Ipv4Addr = ip.parse().map_err(|_| {
        format!(
            "`{s}` is neither an IPv4 address (a.b.c.d[/bits][:port]) nor a MAC (aa:bb:cc:dd:ee:ff)"
        )
    })?;
    Ok(Entry::Ipv4 {
        net: u32::from(ip) & mask(prefix),
        prefix,
        port,
    })
}

fn mask(prefix: u8) -> u32 {
    if prefix == 0 {
        0
    } else {
        u32::MAX << (IPV4_BITS - prefix.min(IPV4_BITS))
    }
}

impl AllowList {
    /// Parse every entry; the error names the first one that is neither an address nor a MAC.
    pub fn parse<S: AsRef<str>>(list: &[S]) -> Result<AllowList, String> {
        let entries = list
            .iter()
            .map(|s| parse_entry(s.as_ref()))
            .collect::<Result<_, _>>()?;
        Ok(AllowList { entries })
    }

    /// True if the list allows everything (no entry).
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// May this UDP sender send?
    pub fn allows_udp(&self, from: SocketAddrV4) -> bool {
        let ip = u32::from(*from.ip());
        self.is_empty()
            || self.entries.iter().any(|e| match *e {
                Entry::Ipv4 { net, prefix, port } => {
                    ip & mask(prefix) == net && port.is_none_or(|p| p == from.port())
                }
                Entry::Mac(_) => false,
            })
    }

    /// May this board behind a dongle send?
    pub fn allows_mac(&self, board: BoardTag) -> bool {
        self.is_empty()
            || self
                .entries
                .iter()
                .any(|e| matches!(e, Entry::Mac(m) if *m == board.0))
    }

    /// May the board that `tag` names (received via `via`) send? Boards on armcap's own serial
    /// ports are always allowed (they are plugged in).
    pub fn allows(&self, via: ForwardVia, tag: BoardTag) -> bool {
        match via {
            ForwardVia::HostUdp => self.allows_udp(tag.to_ipv4()),
            ForwardVia::HostSerial => true,
            ForwardVia::Radio | ForwardVia::Other(_) => self.allows_mac(tag),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(s: &str) -> SocketAddrV4 {
        s.parse().expect("address")
    }

    #[test]
    fn entries_match_networks_ports_and_macs() {
        let l = AllowList::parse(&["192.168.1.0/24", "10.0.0.7:47800", "24:6f:28:aa:bb:cc"])
            .expect("valid");
        assert!(l.allows_udp(at("192.168.1.23:5000")));
        assert!(!l.allows_udp(at("192.168.2.23:5000")));
        assert!(l.allows_udp(at("10.0.0.7:47800")));
        assert!(!l.allows_udp(at("10.0.0.7:47801")), "another port");
        assert!(l.allows_mac(BoardTag([0x24, 0x6f, 0x28, 0xaa, 0xbb, 0xcc])));
        assert!(!l.allows_mac(BoardTag([0x24, 0x6f, 0x28, 0xaa, 0xbb, 0xcd])));
        assert!(
            AllowList::default().allows_udp(at("1.2.3.4:5")),
            "empty allows all"
        );
        for bad in [
            "10.0.0.300",
            "10.0.0.1/33",
            "host:47800",
            "aa:bb",
            "10.0.0.1:x",
        ] {
            let e = AllowList::parse(&[bad]).expect_err(bad);
            assert!(e.contains(bad), "{e}");
        }
        let any = AllowList::parse(&["0.0.0.0/0"]).expect("valid");
        assert!(any.allows_udp(at("8.8.8.8:53")));
    }
}
