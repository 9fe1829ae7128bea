//! The live-tuning control plane: a Unix socket served off the control thread.
//!
//! # Threads and the hand-off
//! A tokio current-thread runtime on its own std thread (`ankled-ctl`, never the control thread)
//! accepts connections. A `set` is validated here ([`crate::tunables::validate`]: the
//! configuration's own range rules and the cores' checks), then pushed as a fixed-size
//! [`TunableUpdate`] into a bounded wait-free SPSC ring (`ankle_log::queue`). The control thread
//! drains the ring at the start of a cycle, before `Controller::step`, applies the change
//! ([`crate::controller::Controller::apply_tunable`], allocation-free), records a PARAMETER event
//! for the recorder (so a replay re-applies it at the same cycle), and publishes the update's id
//! with release ordering in [`LoopShared`]. The reply is sent only once the loop has applied it,
//! with the sequence number of the first command and status frame computed with the new value
//! (`applied_at_cycle`). Sets are serialised (one in flight).
//!
//! # Permission model
//! The socket file is created with mode 0660 (and chowned to `[control] group` when one is
//! configured), so the filesystem admits only its owner and group. Each accepted connection's
//! peer credentials are read with `SO_PEERCRED` (uid, gid, pid of the connecting process) and
//! checked again: root, the daemon's own uid, or a process whose primary or supplementary
//! group (`/proc/<pid>/status`) is the configured group. Others are refused with one error line
//! and a log message naming uid and pid.
//!
//! # Protocol
//! One JSON object per line each way (UTF-8, at most 4096 bytes per request line):
//!
//! ```text
//! {"op":"get","key":"pid.kp_per_s"}      → {"ok":true,"key":"pid.kp_per_s","value":40.0,"unit":"1/s","limit":"must be in [0, 1e4] 1/s"}
//! {"op":"get"}                            → {"ok":true,"tunables":[{"key":..,"value":..,"unit":..,"limit":..}, ...]}
//! {"op":"set","key":"pid.kp_per_s","value":20}   (value: a number, or a string such as "nan")
//!                                         → {"ok":true,"key":..,"value":20.0,"previous":40.0,"unit":..,"applied_at_cycle":N}
//! {"op":"status"}                         → {"ok":true,"cycles":..,"mode":"running","latched_faults":[..],"gait_state":"MS",
//!                                            "heel_strikes":..,"lateness_p99_us":..,"lateness_max_us":..,"overruns":..,
//!                                            "recorder_dropped":..,"recording":..,"degraded_bits":..}
//! {"op":"record","action":"start"|"stop"} → {"ok":true,"recording":true,"changed":true}
//! any refusal                             → {"ok":false,"error":"<message naming the key, the value and the limit>"}
//! ```

use crate::config::Config;
use crate::daemon::LoopShared;
use crate::tunables::{self, TunableUpdate};
use ankle_log::queue::Producer;
use ankle_msgs::{fault, gait_state};
use serde_json::{Value, json};
use std::io;
use std::os::fd::AsRawFd;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering::{Acquire, Relaxed};
use std::time::Duration;

/// Capacity of the tunable ring (sets are serialised, so one would do).
pub const RING_CAPACITY: usize = 8;
/// How long a `set` waits for the loop to apply it.
pub const APPLY_TIMEOUT: Duration = Duration::from_secs(2);
const MAX_LINE: u64 = 4096;

/// The bounded wait-free SPSC ring from the control plane into the control thread.
pub fn tunable_ring() -> (Producer<TunableUpdate>, ankle_log::queue::Consumer<TunableUpdate>) {
    ankle_log::queue::channel(RING_CAPACITY)
}

/// The peer credentials of a Unix-socket connection (`SO_PEERCRED`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PeerCred {
    pub pid: i32,
    pub uid: u32,
    pub gid: u32,
}

/// Reads `SO_PEERCRED` of a connected Unix socket.
pub fn peer_cred(fd: &impl AsRawFd) -> io::Result<PeerCred> {
    let mut c = libc::ucred { pid: 0, uid: 0, gid: 0 };
    let mut len = std::mem::size_of::<libc::ucred>() as libc::socklen_t;
    // SAFETY: `c` is a valid ucred and `len` its size; the fd is a socket owned by the caller.
    let r = unsafe {
        libc::getsockopt(
            fd.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_PEERCRED,
            (&mut c as *mut libc::ucred).cast(),
            &mut len,
        )
    };
    if r != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(PeerCred { pid: c.pid, uid: c.uid, gid: c.gid })
}

/// The supplementary groups of process `pid` (`Groups:` of `/proc/<pid>/status`); empty if
/// unreadable.
pub fn process_groups(pid: i32) -> Vec<u32> {
    let Ok(text) = std::fs::read_to_string(format!("/proc/{pid}/status")) else { return vec![] };
    text.lines()
        .find_map(|l| l.strip_prefix("Groups:"))
        .map(|g| g.split_whitespace().filter_map(|v| v.parse().ok()).collect())
        .unwrap_or_default()
}

/// Who may connect (module docs, "Permission model").
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AccessPolicy {
    /// The daemon's uid.
    pub own_uid: u32,
    /// The configured group (name, gid).
    pub group: Option<(String, u32)>,
}

impl AccessPolicy {
    /// Root, `own_uid`, or a member (primary or supplementary `groups`) of the group.
    pub fn check(&self, peer: &PeerCred, groups: &[u32]) -> Result<(), String> {
        if peer.uid == 0 || peer.uid == self.own_uid {
            return Ok(());
        }
        if let Some((name, gid)) = &self.group {
            if peer.gid == *gid || groups.contains(gid) {
                return Ok(());
            }
            return Err(format!(
                "permission denied: uid {} (pid {}) is neither root, the daemon's uid {} nor a \
                 member of group `{name}` (gid {gid})",
                peer.uid, peer.pid, self.own_uid
            ));
        }
        Err(format!(
            "permission denied: uid {} (pid {}) is neither root nor the daemon's uid {} (no \
             `control.group` configured)",
            peer.uid, peer.pid, self.own_uid
        ))
    }
}

/// The gid of group `name`.
pub fn group_gid(name: &str) -> io::Result<u32> {
    let c = std::ffi::CString::new(name).map_err(|_| io::ErrorKind::InvalidInput)?;
    let mut grp: libc::group = unsafe { std::mem::zeroed() };
    let mut buf = vec![0 as libc::c_char; 16384];
    let mut out: *mut libc::group = std::ptr::null_mut();
    // SAFETY: every pointer is valid for the call; `buf` outlives it.
    let r =
        unsafe { libc::getgrnam_r(c.as_ptr(), &mut grp, buf.as_mut_ptr(), buf.len(), &mut out) };
    if r != 0 {
        return Err(io::Error::from_raw_os_error(r));
    }
    if out.is_null() {
        return Err(io::Error::new(io::ErrorKind::NotFound, format!("no group named `{name}`")));
    }
    Ok(grp.gr_gid)
}

/// The running control plane; dropping it does not stop it (see [`ControlPlane::join`]).
#[derive(Debug)]
pub struct ControlPlane {
    handle: std::thread::JoinHandle<()>,
    path: PathBuf,
}

impl ControlPlane {
    /// The socket path.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// Waits for the server to stop (it stops once `LoopShared::done` is set) and removes the
    /// socket file.
    pub fn join(self) {
        let _ = self.handle.join();
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Binds the socket (failing on a live socket at that path), sets its mode and group, and starts
/// the server thread.
pub fn start(
    cfg: &Config,
    shared: Arc<LoopShared>,
    tx: Producer<TunableUpdate>,
) -> anyhow::Result<ControlPlane> {
    let path = cfg.control.socket_path_for(&cfg.instance.name);
    let group = match cfg.control.group.as_str() {
        "" => None,
        g => Some((
            g.to_string(),
            group_gid(g).map_err(|e| anyhow::anyhow!("config key `control.group` = {g:?}: {e}"))?,
        )),
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| {
            anyhow::anyhow!(
                "control socket directory {}: {e} (set `control.socket_path`, or \
                 `control.enabled = false`)",
                dir.display()
            )
        })?;
    }
    if path.exists() {
        if std::os::unix::net::UnixStream::connect(&path).is_ok() {
            anyhow::bail!(
                "control socket {} is served by another process (another daemon with the same \
                 instance name?)",
                path.display()
            );
        }
        std::fs::remove_file(&path)
            .map_err(|e| anyhow::anyhow!("stale control socket {}: {e}", path.display()))?;
    }
    let listener = std::os::unix::net::UnixListener::bind(&path).map_err(|e| {
        anyhow::anyhow!(
            "control socket {}: {e} (set `control.socket_path`, or `control.enabled = false`)",
            path.display()
        )
    })?;
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o660))?;
    if let Some((name, gid)) = &group {
        std::os::unix::fs::chown(&path, None, Some(*gid))
            .map_err(|e| anyhow::anyhow!("chown {} to group `{name}`: {e}", path.display()))?;
    }
    listener.set_nonblocking(true)?;
    // SAFETY: getuid has no preconditions.
    let own_uid = unsafe { libc::getuid() };
    let state = Arc::new(State {
        shared,
        policy: AccessPolicy { own_uid, group },
        inner: tokio::sync::Mutex::new(Inner { tx, cfg: cfg.clone(), next_id: 1 }),
    });
    let handle = std::thread::Builder::new().name("ankled-ctl".into()).spawn(move || {
        let rt = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
            Ok(rt) => rt,
            Err(e) => {
                eprintln!("ankled: control plane: cannot start the runtime: {e}");
                return;
            }
        };
        rt.block_on(serve(listener, state));
    })?;
    Ok(ControlPlane { handle, path })
}

struct Inner {
    tx: Producer<TunableUpdate>,
    /// The configuration in force (every applied change included).
    cfg: Config,
    next_id: u64,
}

struct State {
    shared: Arc<LoopShared>,
    policy: AccessPolicy,
    inner: tokio::sync::Mutex<Inner>,
}

async fn serve(listener: std::os::unix::net::UnixListener, state: Arc<State>) {
    let listener = match tokio::net::UnixListener::from_std(listener) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("ankled: control plane: {e}");
            return;
        }
    };
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    loop {
        tokio::select! {
            r = listener.accept() => match r {
                Ok((stream, _)) => {
                    let st = state.clone();
                    tokio::spawn(async move { connection(stream, st).await });
                }
                Err(e) => eprintln!("ankled: control plane: accept: {e}"),
            },
            _ = tick.tick() => {
                if state.shared.done.load(Relaxed) {
                    return;
                }
            }
        }
    }
}

async fn connection(stream: tokio::net::UnixStream, st: Arc<State>) {
    use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt};
    let verdict = match peer_cred(&stream) {
        Ok(p) => st.policy.check(&p, &process_groups(p.pid)),
        Err(e) => Err(format!("permission denied: cannot read the peer's credentials: {e}")),
    };
    let (rd, mut wr) = stream.into_split();
    if let Err(msg) = verdict {
        eprintln!("ankled: control plane: refused a connection: {msg}");
        let _ = wr.write_all(format!("{}\n", json!({"ok": false, "error": msg})).as_bytes()).await;
        return;
    }
    let mut rd = tokio::io::BufReader::new(rd);
    let mut line = Vec::new();
    loop {
        line.clear();
        match (&mut rd).take(MAX_LINE + 1).read_until(b'\n', &mut line).await {
            Ok(0) | Err(_) => return,
            Ok(_) => {}
        }
        let reply = if line.len() as u64 > MAX_LINE {
            refuse(format!("request line longer than {MAX_LINE} bytes"))
        } else {
            match serde_json::from_slice::<Value>(&line) {
                Ok(req) => handle(&st, &req).await,
                Err(e) => refuse(format!("request is not a JSON object: {e}")),
            }
        };
        let too_long = line.len() as u64 > MAX_LINE;
        if wr.write_all(format!("{reply}\n").as_bytes()).await.is_err() || too_long {
            return;
        }
    }
}

fn refuse(msg: impl Into<String>) -> Value {
    json!({"ok": false, "error": msg.into()})
}

/// Answers one request.
async fn handle(st: &State, req: &Value) -> Value {
    let op = req.get("op").and_then(Value::as_str).unwrap_or("");
    match op {
        "get" => {
            let inner = st.inner.lock().await;
            match req.get("key") {
                None | Some(Value::Null) => {
                    let all: Vec<Value> =
                        tunables::ALL.iter().map(|&t| describe(&inner.cfg, t)).collect();
                    json!({"ok": true, "tunables": all})
                }
                Some(Value::String(k)) => match tunables::lookup(k) {
                    Ok(t) => {
                        let mut v = describe(&inner.cfg, t);
                        v["ok"] = json!(true);
                        v
                    }
                    Err(e) => refuse(e.to_string()),
                },
                Some(other) => refuse(format!("`key` must be a string, got {other}")),
            }
        }
        "set" => set(st, req).await,
        "status" => status(&st.shared),
        "record" => {
            let on = match req.get("action").and_then(Value::as_str) {
                Some("start") => true,
                Some("stop") => false,
                a => return refuse(format!("`action` = {a:?}: expected \"start\" or \"stop\"")),
            };
            if on && !st.shared.recorder_attached.load(Relaxed) {
                return refuse("no recorder is configured for this daemon: nothing to start");
            }
            let was = st.shared.recording.swap(on, Relaxed);
            json!({"ok": true, "recording": on, "changed": was != on})
        }
        other => refuse(format!(
            "unknown op {other:?}: expected \"get\", \"set\", \"status\" or \"record\""
        )),
    }
}

fn describe(cfg: &Config, t: tunables::Tunable) -> Value {
    json!({
        "key": t.key(),
        "value": t.get(cfg),
        "unit": t.unit(),
        "limit": tunables::limit_of(cfg, t),
    })
}

async fn set(st: &State, req: &Value) -> Value {
    let Some(key) = req.get("key").and_then(Value::as_str) else {
        return refuse("`set` needs a string `key`");
    };
    let value = match req.get("value") {
        Some(Value::Number(n)) => n.as_f64().unwrap_or(f64::NAN),
        Some(Value::String(s)) => match s.trim().parse::<f64>() {
            Ok(v) => v,
            Err(_) => return refuse(format!("tunable `{key}` = {s:?}: not a number")),
        },
        other => {
            return refuse(format!("tunable `{key}`: `value` must be a number, got {other:?}"));
        }
    };
    let mut inner = st.inner.lock().await;
    let (t, next) = match tunables::validate(&inner.cfg, key, value) {
        Ok(v) => v,
        Err(e) => return refuse(e.to_string()),
    };
    let id = inner.next_id;
    inner.next_id += 1;
    if inner.tx.push(TunableUpdate { id, tunable: t, value }).is_err() {
        return refuse("the control loop's tunable queue is full; try again");
    }
    let sh = &st.shared;
    let t0 = tokio::time::Instant::now();
    while sh.applied_id.load(Acquire) < id {
        if t0.elapsed() > APPLY_TIMEOUT || sh.done.load(Relaxed) {
            // Queued: the loop applies it when it next cycles, so the configuration follows.
            inner.cfg = next;
            return refuse(format!(
                "tunable `{key}` = {value} was queued but the control loop did not apply it \
                 within {} s (is it running?)",
                APPLY_TIMEOUT.as_secs()
            ));
        }
        tokio::time::sleep(Duration::from_micros(250)).await;
    }
    if sh.applied_error.load(Relaxed) != 0 {
        return refuse(format!("tunable `{key}` = {value}: refused by the controller"));
    }
    inner.cfg = next;
    json!({
        "ok": true,
        "key": key,
        "value": value,
        "previous": f64::from_bits(sh.applied_previous.load(Relaxed)),
        "unit": t.unit(),
        "applied_at_cycle": sh.applied_seq.load(Relaxed),
    })
}

/// The `status` reply.
pub fn status(sh: &LoopShared) -> Value {
    let latched = sh.latched.load(Relaxed);
    let faults: Vec<&str> =
        fault::NAMES.iter().filter(|(b, _)| latched & b != 0).map(|(_, n)| *n).collect();
    let modes = ["starting", "running", "safe", "fade_out", "stopped"];
    let m = sh.mode.load(Relaxed);
    let g = sh.gait_state.load(Relaxed);
    let l = sh.lateness.summary();
    json!({
        "ok": true,
        "cycles": sh.heartbeat.load(Relaxed),
        "mode": modes.get(m as usize).copied().unwrap_or("?"),
        "latched_faults": faults,
        "latched_fault_bits": latched,
        "gait_state": gait_state::NAMES.get(g as usize).copied().unwrap_or("?"),
        "heel_strikes": sh.heel_strikes.load(Relaxed),
        "lateness_p99_us": l.p99_ns as f64 / 1e3,
        "lateness_max_us": l.max_ns as f64 / 1e3,
        "overruns": sh.overruns.load(Relaxed),
        "recorder_dropped": sh.recorder_dropped.load(Relaxed),
        "recording": sh.recording.load(Relaxed),
        "degraded_bits": sh.degraded.load(Relaxed),
    })
}

/// A blocking client: sends one request, returns the reply (for `ankled ctl` and tests).
pub fn request(path: &Path, req: &Value) -> io::Result<Value> {
    use std::io::{BufRead, Write};
    let mut s = std::os::unix::net::UnixStream::connect(path)?;
    s.set_read_timeout(Some(APPLY_TIMEOUT + Duration::from_secs(3)))?;
    // A refused peer gets its error line and the connection closed, possibly before the request
    // is written: a failed write is then no error of its own, the reply still waits to be read.
    let wrote = s.write_all(format!("{req}\n").as_bytes());
    let mut line = String::new();
    std::io::BufReader::new(s).read_line(&mut line)?;
    if line.is_empty() {
        wrote?;
    }
    serde_json::from_str(&line).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))
}

/// `ankled ctl`: sends `req` to the daemon at `path`, prints the reply (human-readable, or the raw
/// JSON with `json`); exit 0 on `"ok":true`, 1 with the daemon's message on a refusal or when
/// the daemon cannot be reached.
pub fn cli(path: &Path, req: &Value, json: bool) -> std::process::ExitCode {
    use std::process::ExitCode;
    let reply = match request(path, req) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("ankled ctl: cannot reach the daemon at {}: {e}", path.display());
            return ExitCode::FAILURE;
        }
    };
    if reply.get("ok") != Some(&Value::Bool(true)) {
        let msg = reply.get("error").and_then(Value::as_str).unwrap_or("malformed reply");
        if json {
            println!("{reply}");
        }
        eprintln!("ankled ctl: {msg}");
        return ExitCode::FAILURE;
    }
    if json {
        println!("{reply}");
        return ExitCode::SUCCESS;
    }
    println!("{}", human(req, &reply));
    ExitCode::SUCCESS
}

/// The human-readable form of a successful reply.
pub fn human(req: &Value, r: &Value) -> String {
    let s = |v: &Value, k: &str| v.get(k).map(|x| x.to_string()).unwrap_or_default();
    let line = |t: &Value| {
        format!(
            "{:<28} = {:>10} {:<5}  ({})",
            t["key"].as_str().unwrap_or(""),
            s(t, "value"),
            t["unit"].as_str().unwrap_or(""),
            t["limit"].as_str().unwrap_or("")
        )
    };
    match req["op"].as_str().unwrap_or("") {
        "get" => match r.get("tunables").and_then(Value::as_array) {
            Some(all) => all.iter().map(line).collect::<Vec<_>>().join("\n"),
            None => line(r),
        },
        "set" => format!(
            "{} = {} {} (was {}), applied at cycle {}",
            r["key"].as_str().unwrap_or(""),
            s(r, "value"),
            r["unit"].as_str().unwrap_or(""),
            s(r, "previous"),
            s(r, "applied_at_cycle")
        ),
        "record" => format!(
            "recording {}{}",
            if r["recording"] == Value::Bool(true) { "on" } else { "off" },
            if r["changed"] == Value::Bool(true) { "" } else { " (unchanged)" }
        ),
        _ => {
            let faults: Vec<&str> = r["latched_faults"]
                .as_array()
                .map(|a| a.iter().filter_map(Value::as_str).collect())
                .unwrap_or_default();
            format!(
                "mode {}  gait {}  cycles {}  heel strikes {}\nlateness p99 {:.1} µs  max {:.1} µs  \
                 overruns {}\nrecording {}  recorder drops {}\nlatched faults: {}",
                r["mode"].as_str().unwrap_or("?"),
                r["gait_state"].as_str().unwrap_or("?"),
                s(r, "cycles"),
                s(r, "heel_strikes"),
                r["lateness_p99_us"].as_f64().unwrap_or(f64::NAN),
                r["lateness_max_us"].as_f64().unwrap_or(f64::NAN),
                s(r, "overruns"),
                s(r, "recording"),
                s(r, "recorder_dropped"),
                if faults.is_empty() { "none".to_string() } else { faults.join(" ") }
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peer_cred_of_a_socketpair_is_this_process() {
        let (a, _b) = std::os::unix::net::UnixStream::pair().unwrap();
        let p = peer_cred(&a).unwrap();
        // SAFETY: no preconditions.
        let (uid, gid, pid) = unsafe { (libc::getuid(), libc::getgid(), libc::getpid()) };
        assert_eq!(p, PeerCred { pid, uid, gid });
    }

    #[test]
    fn policy_admits_root_own_uid_and_group_members_only() {
        let pol = AccessPolicy { own_uid: 1000, group: Some(("ankle".into(), 500)) };
        let peer = |uid, gid| PeerCred { pid: 42, uid, gid };
        assert!(pol.check(&peer(0, 0), &[]).is_ok());
        assert!(pol.check(&peer(1000, 1000), &[]).is_ok());
        assert!(pol.check(&peer(2000, 500), &[]).is_ok(), "primary group");
        assert!(pol.check(&peer(2000, 2000), &[7, 500]).is_ok(), "supplementary group");
        let e = pol.check(&peer(2000, 2000), &[7]).unwrap_err();
        assert!(e.contains("uid 2000") && e.contains("pid 42") && e.contains("`ankle`"), "{e}");
        let no_group = AccessPolicy { own_uid: 1000, group: None };
        assert!(no_group.check(&peer(2000, 500), &[500]).is_err());
    }

    #[test]
    fn a_socketpair_peer_fails_a_policy_for_another_uid() {
        let (a, _b) = std::os::unix::net::UnixStream::pair().unwrap();
        let p = peer_cred(&a).unwrap();
        if p.uid == 0 {
            // Root is always admitted: check the refusal with a fake non-root peer uid instead.
            let fake = PeerCred { uid: 65534, gid: 65534, ..p };
            let pol = AccessPolicy { own_uid: 1, group: None };
            assert!(pol.check(&fake, &process_groups(p.pid)).is_err());
        } else {
            let pol = AccessPolicy { own_uid: p.uid + 1, group: None };
            assert!(pol.check(&p, &process_groups(p.pid)).is_err());
        }
    }

    #[test]
    fn process_groups_reads_this_process() {
        // SAFETY: no preconditions.
        let pid = unsafe { libc::getpid() };
        let n = unsafe { libc::getgroups(0, std::ptr::null_mut()) };
        assert_eq!(process_groups(pid).len(), n as usize);
    }
}
