//! Torque tracking and power of the controller on the simulated prosthesis, in process, with the
//! sensor-triggered cycle's one-period pipeline (`walk::record_in_process`): 20 strides walked
//! after the warm-up, fixed seed, embedded default gait.

use ankled::cli::{Override, load_config};
use ankled::walk::{WalkSummary, record_in_process, score};

fn walk(motor: &str, strides: u64) -> WalkSummary {
    let cfg = load_config(None, &[Override::Motor(motor.into())]).unwrap();
    let rec = record_in_process(&cfg, strides).unwrap();
    score(&rec, &cfg)
}

#[test]
#[ignore]
fn print_figures() {
    let extra = std::env::var("EXTRA").unwrap_or_default().replace("\\n", "\n");
    for m in ["ec4pole30_14", "re30_86"] {
        let c: ankled::config::MotorChoice = m.parse().unwrap();
        let text =
            format!("[motor]\nchoice = \"{m}\"\n{}{extra}\n", ankled::sim::motor_limits_toml(c));
        let cfg = ankled::config::Config::from_toml_str(&text).unwrap();
        let rec = record_in_process(&cfg, 20).unwrap();
        let s = score(&rec, &cfg);
        println!("{s}\n");
    }
}

#[test]
#[ignore]
fn dump() {
    let m = std::env::var("MOTOR").unwrap_or("ec4pole30_14".into());
    let cfg = load_config(None, &[Override::Motor(m)]).unwrap();
    let rec = record_in_process(&cfg, 4).unwrap();
    let mut out =
        String::from("k,phase,ref,tau_et,demand,actual,et_cmd,et_state,wcmd,w,i,phi_sp,phi\n");
    for (k, ((t, st), c)) in rec.truth.iter().zip(&rec.status).zip(&rec.commands).enumerate() {
        out += &format!(
            "{k},{:.4},{:.2},{:.2},{:.2},{:.2},{},{},{:.1},{:.1},{:.2},{:.4},{:.4}\n",
            t.phase,
            t.reference_torque_nm,
            t.ankle_torque_nm - t.actuator_torque_nm,
            st.actuator_torque_nm,
            t.actuator_torque_nm,
            c.et_lock_cmd,
            t.et_lock_state,
            c.motor_velocity_rad_s,
            t.motor_velocity_rad_s,
            t.motor_torque_nm,
            st.moment_arm_setpoint_rad,
            t.moment_arm_angle_rad
        );
    }
    std::fs::write("/tmp/tracking_dump.csv", out).unwrap();
}

#[test]
#[ignore]
fn ideal_dump() {
    let m = std::env::var("MOTOR").unwrap_or("ec4pole30_14".into());
    let cfg = load_config(None, &[Override::Motor(m)]).unwrap();
    let rec = record_in_process(&cfg, 20).unwrap();
    let s = score(&rec, &cfg);
    let t0 = rec.truth.iter().position(|t| t.strides == 1).unwrap();
    let win: Vec<_> = rec.truth[t0..].iter().filter(|t| t.strides < 21).collect();
    let (ideal, traj) = ankled::walk::ideal_stride(&cfg, &win, s.stride_true_mean_s).unwrap();
    let mut out = String::from("b,tau,phi,phidot,power,elec\n");
    for b in 0..ideal.torque_nm.len() {
        out += &format!(
            "{b},{:.2},{:.4},{:.3},{:.1},{:.1}\n",
            ideal.torque_nm[b],
            ideal.phi_rad[b],
            ideal.phi_velocity_rad_s[b],
            ideal.power_w[b],
            traj.samples[b].electrical_power_w
        );
    }
    std::fs::write("/tmp/ideal_dump.csv", out).unwrap();
}

#[test]
#[ignore]
fn per_stride() {
    let m = std::env::var("MOTOR").unwrap_or("ec4pole30_14".into());
    let cfg = load_config(None, &[Override::Motor(m)]).unwrap();
    let rec = record_in_process(&cfg, 20).unwrap();
    let mut peak = vec![(0.0f64, 0.0f64, 0.0f64, 0.0f64); 22];
    for (t, st) in rec.truth.iter().zip(&rec.status) {
        let e = (t.ankle_torque_nm - t.reference_torque_nm).abs();
        let a = (t.actuator_torque_nm - st.actuator_torque_nm).abs();
        let p = &mut peak[t.strides as usize];
        if e > p.0 {
            p.0 = e;
            p.1 = t.phase;
        }
        if a > p.2 {
            p.2 = a;
            p.3 = t.phase;
        }
    }
    for (i, p) in peak.iter().enumerate() {
        println!(
            "stride {i}: ankle peak {:.1} at {:.3}, actuator peak {:.1} at {:.3}",
            p.0, p.1, p.2, p.3
        );
    }
}
