//! Test support: the real `armcap` binary in a real pseudo-terminal (portable-pty), its output
//! parsed by a vt100 screen model, with helpers to type keys, wait for text and check that the
//! terminal was restored on exit.

use std::io::{Read, Write};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use portable_pty::{Child, CommandBuilder, ExitStatus, MasterPty, PtySize, native_pty_system};

use super::pty;

/// Pause between two looks at the screen or the process while waiting for something.
const POLL: Duration = Duration::from_millis(20);

/// The screen after the program ended.
pub struct Finished {
    /// Exit status.
    pub status: ExitStatus,
    /// Screen text.
    pub text: String,
    /// Still on the alternate screen (not restored).
    pub alternate_screen: bool,
    /// Cursor still hidden (not restored).
    pub cursor_hidden: bool,
}

/// A running `armcap` in a pty.
pub struct TuiPty {
    child: Box<dyn Child + Send + Sync>,
    master: Box<dyn MasterPty + Send>,
    writer: Box<dyn Write + Send>,
    parser: Arc<Mutex<vt100::Parser>>,
    pump: JoinHandle<()>,
    home: tempfile::TempDir,
}

impl TuiPty {
    /// Start `armcap ARGS` at `cols`×`rows`, with an empty XDG config home as working
    /// directory; `config` text, if any, is written there and passed as `--config`.
    pub fn spawn(cols: u16, rows: u16, args: &[&str], config: Option<&str>) -> TuiPty {
        Self::spawn_with(cols, rows, args, config, None)
    }

    /// [`TuiPty::spawn`] without a config, in working directory `cwd` (which outlives the
    /// program: what it writes there, e.g. `recordings/`, stays for the test to read).
    pub fn spawn_in(cwd: &std::path::Path, cols: u16, rows: u16, args: &[&str]) -> TuiPty {
        Self::spawn_with(cols, rows, args, None, Some(cwd))
    }

    fn spawn_with(
        cols: u16,
        rows: u16,
        args: &[&str],
        config: Option<&str>,
        cwd: Option<&std::path::Path>,
    ) -> TuiPty {
        let size = PtySize {
            rows,
            cols,
            pixel_width: 0,
            pixel_height: 0,
        };
        // Under the fd lock: openpty marks its fds close-on-exec only after making them.
        let pair = {
            let _fds = pty::lock_fds();
            native_pty_system().openpty(size).expect("openpty")
        };
        let home = tempfile::tempdir().expect("tempdir");
        let mut cmd = CommandBuilder::new(env!("CARGO_BIN_EXE_armcap"));
        cmd.args(args);
        if let Some(text) = config {
            let path = home.path().join("test-config.toml");
            std::fs::write(&path, text).expect("config");
            cmd.arg("--config");
            cmd.arg(path);
        }
        cmd.env("XDG_CONFIG_HOME", home.path());
        cmd.env("TERM", "xterm-256color");
        cmd.cwd(cwd.unwrap_or(home.path()));
        let child = pair.slave.spawn_command(cmd).expect("spawn armcap");
        drop(pair.slave);
        let mut reader = pair.master.try_clone_reader().expect("reader");
        let writer = pair.master.take_writer().expect("writer");
        let parser = Arc::new(Mutex::new(vt100::Parser::new(rows, cols, 0)));
        let sink = Arc::clone(&parser);
        let pump = std::thread::spawn(move || {
            let mut buf = [0u8; 8192];
            while let Ok(n) = reader.read(&mut buf) {
                if n == 0 {
                    break;
                }
                sink.lock().expect("parser").process(&buf[..n]);
            }
        });
        TuiPty {
            child,
            master: pair.master,
            writer,
            parser,
            pump,
            home,
        }
    }

    /// The screen text now.
    pub fn text(&self) -> String {
        self.parser.lock().expect("parser").screen().contents()
    }

    /// True while the program draws on the alternate screen.
    pub fn on_alternate_screen(&self) -> bool {
        self.parser
            .lock()
            .expect("parser")
            .screen()
            .alternate_screen()
    }

    /// Wait until the screen shows `what` (and the alternate screen is on); returns the text.
    pub fn wait_for(&self, what: &str, timeout: Duration) -> String {
        self.wait_until(what, timeout, |t| t.contains(what))
    }

    /// Wait until the screen text satisfies `done` (and the alternate screen is on); returns
    /// the text. `what` names the condition in the timeout message.
    pub fn wait_until(&self, what: &str, timeout: Duration, done: impl Fn(&str) -> bool) -> String {
        let start = Instant::now();
        loop {
            let t = self.text();
            if done(&t) && self.on_alternate_screen() {
                return t;
            }
            assert!(
                start.elapsed() < timeout,
                "timed out waiting for {what}; screen:\n{t}"
            );
            std::thread::sleep(POLL);
        }
    }

    /// Type `keys`.
    pub fn press(&mut self, keys: &[u8]) {
        self.writer.write_all(keys).expect("type");
        self.writer.flush().expect("flush");
    }

    /// Send a signal (`TERM`, `HUP`, …) with kill(1).
    pub fn signal(&self, signal: &str) {
        let pid = self.child.process_id().expect("pid").to_string();
        let sent =
            pty::status(std::process::Command::new("kill").args([&format!("-{signal}"), &pid]))
                .expect("kill");
        assert!(sent.success(), "kill -{signal}");
    }

    /// Wait (at most `timeout`) for the program to end; then read the final screen.
    pub fn finish(mut self, timeout: Duration) -> Finished {
        let start = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().expect("wait") {
                break s;
            }
            assert!(
                start.elapsed() < timeout,
                "armcap did not exit; screen:\n{}",
                self.text()
            );
            std::thread::sleep(POLL);
        };
        // The pump ends at end of file, which the pty reports once the program (the only holder
        // of the slave side) has exited and its last bytes (restore sequences, the error line)
        // have been read: only then is the screen final.
        let start = Instant::now();
        while !self.pump.is_finished() {
            assert!(
                start.elapsed() < timeout,
                "the pty never reached end of file after exit; screen:\n{}",
                self.text()
            );
            std::thread::sleep(POLL);
        }
        self.pump.join().expect("pty reader");
        drop(self.writer);
        drop(self.master);
        drop(self.home);
        let p = self.parser.lock().expect("parser");
        let s = p.screen();
        Finished {
            status,
            text: s.contents(),
            alternate_screen: s.alternate_screen(),
            cursor_hidden: s.hide_cursor(),
        }
    }
}
