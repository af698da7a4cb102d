//! Turns at LSL's discovery port. Every outlet binds UDP 16571 (127.0.0.1 at `machine` scope,
//! shared through `SO_REUSEADDR`), and the kernel hands each unicast query to just one of those
//! sockets, the last bound: while another test's outlet is open, a resolver can ask it for the
//! wrong stream and never hear back. Tests whose outlets (in-process or in a child) only answer
//! on their own ports may overlap; a test that resolves a stream by name through discovery runs
//! alone.

use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};

/// Shared by outlet-only tests, exclusive for a resolving test.
static DISCOVERY: RwLock<()> = RwLock::new(());

/// Hold while a test has outlets open that nobody resolves through discovery.
pub fn outlets_only() -> RwLockReadGuard<'static, ()> {
    DISCOVERY.read().unwrap_or_else(|e| e.into_inner())
}

/// Hold while a test resolves its stream through discovery (no other test's outlet meanwhile).
pub fn resolving() -> RwLockWriteGuard<'static, ()> {
    DISCOVERY.write().unwrap_or_else(|e| e.into_inner())
}
