//! `ankled`: the prosthesis controller daemon.
//!
//! ```text
//! ankled run   [--config FILE] [--instance NAME] [--max-cycles N]   # the service (systemd)
//! ankled walk  [--config FILE] [--strides N] [--motor CHOICE]      # the main job: sim + daemon
//! ankled check-config FILE                                         # validate, print nothing else
//! ankled print-default-config                                      # the embedded default TOML
//! ankled ctl [--socket PATH] [--json] get [KEY] | set KEY VALUE | status | record start|stop
//! ```
//! Exit codes: 0 success, 2 bad configuration (nothing started), 1 any other failure.

use ankled::config::{Config, DEFAULT_TOML, MOTOR_CHOICES};
use ankled::controller::Controller;
use ankled::daemon::{RunOptions, run};
use ankled::walk::{WalkOptions, run_and_record, score};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Debug, Parser)]
#[command(name = "ankled", version, about = "1 kHz controller daemon of the ankle-knee prosthesis")]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run the controller (as the systemd service does).
    Run {
        /// Configuration file (TOML); the embedded default when absent.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Override `instance.name` (the iceoryx2 service prefix).
        #[arg(long)]
        instance: Option<String>,
        /// Stop (with the fade-out) after this many cycles.
        #[arg(long)]
        max_cycles: Option<u64>,
    },
    /// The main job: start the simulated prosthesis and the daemon as two processes, walk, score.
    Walk {
        /// Configuration file for both; the embedded default when absent.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Strides to walk (after one warm-up stride).
        #[arg(long, default_value_t = 10)]
        strides: u64,
        /// Motor/gearbox choice (Flynn Fig. 6): re30_86, ec4pole30_86, ec4pole30_14.
        #[arg(long)]
        motor: Option<String>,
        /// Extra argument for ankle-sim, e.g. `--sim-arg=--inject --sim-arg=nan@3`.
        #[arg(long, allow_hyphen_values = true)]
        sim_arg: Vec<String>,
    },
    /// Validate a configuration file.
    CheckConfig { file: PathBuf },
    /// Print the embedded default configuration.
    PrintDefaultConfig,
    /// Live tuning: talk to a running daemon's control plane.
    Ctl {
        /// Control socket; default: `[control] socket_path` of --config / the default config.
        #[arg(long)]
        socket: Option<PathBuf>,
        /// Configuration whose `[control] socket_path` to use.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Instance name substituted for `{instance}` in the socket path.
        #[arg(long)]
        instance: Option<String>,
        /// Print the daemon's raw JSON reply.
        #[arg(long)]
        json: bool,
        #[command(subcommand)]
        op: CtlOp,
    },
}

#[derive(Debug, Subcommand)]
enum CtlOp {
    /// Print one tunable (value, unit, limit) or all of them.
    Get { key: Option<String> },
    /// Change a tunable; prints the cycle it took effect at.
    Set {
        key: String,
        #[arg(allow_hyphen_values = true)]
        value: String,
    },
    /// The loop's live figures.
    Status,
    /// Start or stop recording.
    Record {
        #[arg(value_parser = ["start", "stop"])]
        action: String,
    },
}

fn bad_config(e: impl std::fmt::Display) -> ExitCode {
    eprintln!("ankled: configuration rejected: {e}");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command.unwrap_or(Cmd::Walk {
        config: None,
        strides: 10,
        motor: None,
        sim_arg: vec![],
    }) {
        Cmd::Run { config, instance, max_cycles } => {
            let cfg = match ankled::load_config(config.as_deref(), instance.as_deref()) {
                Ok(c) => c,
                Err(e) => return bad_config(e),
            };
            let ctl = match Controller::new(&cfg) {
                Ok(c) => c,
                Err(e) => return bad_config(e),
            };
            match run(cfg, ctl, RunOptions { max_cycles, recorder: None }) {
                Ok(r) => {
                    eprintln!(
                        "ankled: stopped after {} cycles; lateness {}; compute {}; overruns {}",
                        r.cycles, r.lateness, r.compute, r.overruns
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("ankled: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Cmd::Walk { config, strides, motor, sim_arg } => {
            let mut cfg = match ankled::load_config(config.as_deref(), None) {
                Ok(c) => c,
                Err(e) => return bad_config(e),
            };
            let mut config_path = config;
            if let Some(m) = motor {
                if !MOTOR_CHOICES.contains(&m.as_str()) {
                    return bad_config(format!("--motor {m:?}: expected one of {MOTOR_CHOICES:?}"));
                }
                // Both processes must see the same motor: write a derived config file.
                let text = match &config_path {
                    Some(p) => std::fs::read_to_string(p).unwrap_or_default(),
                    None => String::new(),
                };
                let derived = format!("{}\n", override_motor(&text, &m));
                let path =
                    std::env::temp_dir().join(format!("ankled-walk-{}.toml", std::process::id()));
                if let Err(e) = std::fs::write(&path, derived) {
                    eprintln!("ankled: cannot write {}: {e}", path.display());
                    return ExitCode::FAILURE;
                }
                cfg.motor.choice = m;
                config_path = Some(path);
            }
            cfg.instance.name = format!("walk{}", std::process::id());
            let (ankled_bin, sim_bin) = match WalkOptions::sibling_binaries() {
                Ok(b) => b,
                Err(e) => {
                    eprintln!("ankled: cannot locate the binaries: {e}");
                    return ExitCode::FAILURE;
                }
            };
            let timeout = Duration::from_secs_f64(30.0 + 3.0 * strides as f64 * cfg.sim.stride_s);
            let opts = WalkOptions {
                ankled: ankled_bin,
                sim: sim_bin,
                config_path,
                config: cfg.clone(),
                strides,
                sim_args: sim_arg,
                timeout,
            };
            match run_and_record(&opts) {
                Ok(rec) => {
                    println!("{}", score(&rec, &cfg));
                    if rec.daemon_exit == Some(0) { ExitCode::SUCCESS } else { ExitCode::FAILURE }
                }
                Err(e) => {
                    eprintln!("ankled walk: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Cmd::CheckConfig { file } => match Config::from_file(&file)
            .map_err(|e| e.to_string())
            .and_then(|c| Controller::new(&c).map(|_| ()).map_err(|e| e.to_string()))
        {
            Ok(()) => {
                println!("{}: ok", file.display());
                ExitCode::SUCCESS
            }
            Err(e) => bad_config(e),
        },
        Cmd::Ctl { socket, config, instance, json, op } => {
            let path = match socket {
                Some(p) => p,
                None => match ankled::load_config(config.as_deref(), instance.as_deref()) {
                    Ok(c) => c.control.socket_path_for(&c.instance.name),
                    Err(e) => return bad_config(e),
                },
            };
            let req = match op {
                CtlOp::Get { key } => serde_json::json!({"op": "get", "key": key}),
                CtlOp::Set { key, value } => {
                    // Numbers go as numbers; anything else (e.g. "nan") as text for the daemon
                    // to refuse with its own message.
                    let v = match value.parse::<f64>() {
                        Ok(x) if x.is_finite() => serde_json::json!(x),
                        _ => serde_json::json!(value),
                    };
                    serde_json::json!({"op": "set", "key": key, "value": v})
                }
                CtlOp::Status => serde_json::json!({"op": "status"}),
                CtlOp::Record { action } => serde_json::json!({"op": "record", "action": action}),
            };
            ankled::control::cli(&path, &req, json)
        }
        Cmd::PrintDefaultConfig => {
            print!("{DEFAULT_TOML}");
            ExitCode::SUCCESS
        }
    }
}

/// `text` with `[motor] choice` set to `m` (and the safety current limit sized for its driver).
fn override_motor(text: &str, m: &str) -> String {
    let mut table: toml::Table = text.parse().unwrap_or_default();
    let motor = table.entry("motor").or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let toml::Value::Table(t) = motor {
        t.insert("choice".into(), toml::Value::String(m.into()));
    }
    // The current check must sit above this motor's driver limit (the 200 W options draw up to
    // ≈ 90 A), unless the file sets its own.
    let safety = table.entry("safety").or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let toml::Value::Table(t) = safety {
        let limit = 1.2 * ankled::sim::motor_spec(m).current_max_a;
        t.entry("motor_current_max_a").or_insert(toml::Value::Float(limit));
    }
    toml::to_string(&table).unwrap_or_default()
}
