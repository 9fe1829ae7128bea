//! Prints a decimated trace of the in-process closed loop (controller + simulator), for
//! inspection: `cargo run -p ankled --example trace [-- SECONDS]`.
use ankled::config::Config;
use ankled::controller::Controller;
use ankled::sim::Simulator;

fn main() {
    let secs: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(4.0);
    let extra = std::env::var("TRACE_TOML").unwrap_or_default();
    let cfg = Config::from_toml_str(&extra.replace("\\n", "\n")).unwrap();
    let mut ctl = Controller::new(&cfg).unwrap();
    let mut sim = Simulator::new(&cfg).unwrap();
    println!(
        "t_s,true_state,state,mode,fault,latched,phase_true,phase,tau_d,tau_a,tau_true,tau_meas,wa,et,wa_cmd,et_cmd,motor_cmd,omega"
    );
    for k in 1..=(secs * 1000.0) as u64 {
        let t = k * 1_000_000;
        let o = sim.step(t);
        let (c, s) = ctl.step(t, &o.sensor);
        sim.command(&c);
        if s.fault_bits & ankle_msgs::fault::OUT_OF_RANGE != 0 && k % 50 == 0 {
            let sup = ankled::safety::Supervisor::new(&cfg);
            eprintln!(
                "out of range at {:.3}: {:?}",
                t as f64 * 1e-9,
                ankled::safety::first_bad_field(&o.sensor, sup.limits())
            );
        }
        if k % 20 == 0 {
            println!(
                "{:.3},{},{},{},{:#x},{:#x},{:.3},{:.3},{:.1},{:.1},{:.1},{:.1},{},{},{},{},{:.1},{:.1}",
                t as f64 * 1e-9,
                o.truth.gait_state,
                s.gait_state,
                s.mode,
                s.fault_bits,
                s.latched_fault_bits,
                o.truth.phase,
                s.phase,
                s.desired_torque_nm,
                s.actuator_torque_nm,
                o.truth.actuator_torque_nm,
                s.measured_torque_nm,
                o.truth.wa_lock_state,
                o.truth.et_lock_state,
                c.wa_lock_cmd,
                c.et_lock_cmd,
                c.motor_velocity_rad_s,
                o.truth.motor_velocity_rad_s
            );
        }
    }
}
