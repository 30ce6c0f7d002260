//! Under systemd the processes log to the journal with priorities and fields: a process
//! started with JOURNAL_STREAM set writes the journal's native protocol to its socket.

use std::os::unix::net::UnixDatagram;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// The journal's native-protocol entries of `datagram`: KEY=value lines, or KEY, a newline, a
/// little-endian u64 length and that many bytes for values with newlines.
fn fields(datagram: &[u8]) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = datagram;
    while !rest.is_empty() {
        let line_end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        let line = &rest[..line_end];
        if let Some(eq) = line.iter().position(|&b| b == b'=') {
            out.push((String::from_utf8_lossy(&line[..eq]).into(), String::from_utf8_lossy(&line[eq + 1..]).into()));
            rest = &rest[(line_end + 1).min(rest.len())..];
        } else {
            let key = String::from_utf8_lossy(line).into_owned();
            let after = &rest[line_end + 1..];
            let n = u64::from_le_bytes(after[..8].try_into().unwrap()) as usize;
            out.push((key, String::from_utf8_lossy(&after[8..8 + n]).into()));
            rest = &after[(8 + n + 1).min(after.len())..];
        }
    }
    out
}

#[test]
fn under_systemd_a_process_logs_to_the_journal_with_priorities() {
    let socket = Path::new("/run/systemd/journal/socket");
    if socket.exists() {
        // A real journal is running: ask it instead of standing in for it.
        eprintln!("a journal runs here; this test stands in for one only where none does: not run");
        return;
    }
    std::fs::create_dir_all(socket.parent().unwrap()).expect("/run/systemd/journal (run as root)");
    let journal = UnixDatagram::bind(socket).expect("bind the journal socket");
    journal.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    struct Remove<'a>(&'a Path);
    impl Drop for Remove<'_> {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(self.0);
            let _ = std::fs::remove_dir(self.0.parent().unwrap());
        }
    }
    let _remove = Remove(socket);
    // A camera asked for far more than it can render warns that it is behind its rate.
    let d = ravs_tests::scratch("journald");
    let mut text = rt_config::DEMO.replacen("rate_hz = 60.0", "rate_hz = 1000.0", 1);
    text.push_str(&rt_config::services_under(&format!("j{}", std::process::id())));
    let config = d.join("cell.toml");
    std::fs::write(&config, text).unwrap();
    let o = Command::new(ravs_tests::ravs_binary().with_file_name("ravs-camera"))
        .args(["--count", "300", "--config"])
        .arg(&config)
        .env("JOURNAL_STREAM", "8:1234")
        .env("RAVS_LOG", "info")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.stderr.is_empty(), "logged to stderr as well: {}", String::from_utf8_lossy(&o.stderr));
    let mut entries = Vec::new();
    let mut buf = vec![0u8; 1 << 16];
    while let Ok(n) = journal.recv(&mut buf) {
        let e = fields(&buf[..n]);
        let done = e.iter().any(|(k, v)| k == "MESSAGE" && v.contains("camera stopped"));
        entries.push(e);
        if done {
            break;
        }
    }
    let get = |e: &[(String, String)], key: &str| e.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone());
    let with = |text: &str| {
        entries
            .iter()
            .find(|e| get(e, "MESSAGE").is_some_and(|m| m.contains(text)))
            .unwrap_or_else(|| panic!("no entry with {text:?} in {entries:?}"))
    };
    let behind = with("camera behind its rate");
    assert_eq!(get(behind, "PRIORITY").as_deref(), Some("4"), "a warning: {behind:?}");
    assert_eq!(get(behind, "SYSLOG_IDENTIFIER").as_deref(), Some("ravs-camera"));
    let stopped = with("camera stopped");
    assert_eq!(get(stopped, "PRIORITY").as_deref(), Some("5"), "info is notice: {stopped:?}");
    // The event's fields travel as journal fields.
    assert_eq!(get(stopped, "PUBLISHED").as_deref(), Some("300"), "{stopped:?}");
}
