//! Closed-loop bandwidth of the active arm (plant mechanics + the real arm-fw controller at
//! 500 Hz) in stiffness and force mode, beside the paper's 5 Hz and 24 Hz.
//!
//! Method: a sinusoidal setpoint (stiffness mode: `x0_y = home + A sin(2 pi f t)`, A = 3 mm, so
//! the quasi-static force swing is `K_yy A`; force mode: `f_des_y = 40 N + 5 N sin(2 pi f t)`)
//! against an object; the true contact force's amplitude at `f` is taken by lock-in
//! (correlation with sin and cos over whole periods after a settling second); the bandwidth is
//! where the gain first falls below 1/sqrt(2) (-3 dB), interpolated in log frequency.
//! Objects: a fixed wall (the stiffest object) and Exp. 1's box held by robot A's fork.
//!
//! Run: `cargo run --release -p palanquin-plant --example arm_bandwidth [actuator bandwidth Hz]`

#[path = "../tests/common/mod.rs"]
mod common;

use core::f64::consts::TAU;

use common::{Rig, force_setpoint, stiffness_setpoint};
use palanquin_arm_fw::ArmGeometry;
use palanquin_plant::config::{
    ActiveArmConfig, EffectorConfig, Face, Grasp, ObjectConfig, PlatformConfig, RobotConfig,
    WallConfig, WorldConfig,
};
use palanquin_plant::paper::{EXP1_ARM_STIFFNESS, exp1};

fn wall_world() -> WorldConfig {
    let home = ArmGeometry::testbed().home;
    WorldConfig {
        seed: 3,
        physics_rate_hz: 1000.0,
        gravity: 9.81,
        robots: vec![RobotConfig {
            name: "B".into(),
            initial_pose: [0.0; 3],
            platform: PlatformConfig::labmate(),
            effector: EffectorConfig::ActiveArm(ActiveArmConfig::default()),
            grasp: Grasp::Face(Face::MinusX),
            range_sensor: None,
            station: None,
        }],
        object: Some(ObjectConfig::Wall(WallConfig {
            pose: [home[1] - 0.01, -home[0], core::f64::consts::PI],
            length: 1.0,
            friction: 0.8,
        })),
        contact: Default::default(),
        obstacles: vec![],
        supports: vec![],
    }
}

#[derive(Clone, Copy)]
enum Mode {
    Stiffness,
    Force,
}

/// Gain of the contact force at frequency `f` relative to the quasi-static swing.
fn gain(cfg: &WorldConfig, arm: usize, mode: Mode, f: f64) -> f64 {
    let home = ArmGeometry::testbed().home;
    let k = EXP1_ARM_STIFFNESS;
    // A 40 N bias keeps the squeeze well above what friction needs for the box (25 N).
    let (amp_a, bias, amp_f) = (0.003, 40.0, 5.0);
    let base = match mode {
        Mode::Stiffness => stiffness_setpoint(k, [0.0, bias, 0.0]),
        Mode::Force => force_setpoint([0.0, bias, 0.0]),
    };
    let mut rig = Rig::new(cfg.clone(), base);
    rig.run(1.5);
    let dt = rig.world.dt();
    let periods = (2.0 * f).ceil().max(5.0);
    let n = (periods / f / dt).round() as usize;
    let t0 = rig.world.time();
    let (mut s, mut c) = (0.0, 0.0);
    for _ in 0..n {
        let t = rig.world.time() - t0;
        let phase = (TAU * f * t).sin();
        let mut sp = base;
        match mode {
            Mode::Stiffness => sp.x0[1] = home[1] + amp_a * phase,
            Mode::Force => sp.f_des[1] = bias + amp_f * phase,
        }
        rig.setpoints[arm] = sp;
        let y = rig.step().truth.effectors[arm].wrench[1];
        let tt = rig.world.time() - t0;
        s += y * (TAU * f * tt).sin();
        c += y * (TAU * f * tt).cos();
    }
    let amp = 2.0 * s.hypot(c) / n as f64;
    assert!(
        rig.world.failures().is_empty(),
        "{:?}",
        rig.world.failures()
    );
    amp / match mode {
        Mode::Stiffness => k[1][1] * amp_a,
        Mode::Force => amp_f,
    }
}

/// Log-interpolated frequency where the gain crosses 1/sqrt(2) downwards between grid points
/// `i - 1` and `i`.
fn crossing(freqs: &[f64], gains: &[f64], i: usize) -> f64 {
    let lim = core::f64::consts::FRAC_1_SQRT_2;
    let (f0, f1, g0, g1) = (freqs[i - 1].ln(), freqs[i].ln(), gains[i - 1], gains[i]);
    (f0 + (g0 - lim) / (g0 - g1) * (f1 - f0)).exp()
}

/// First and last downward -3 dB crossings (they differ when an anti-resonance of the object
/// dips the gain before the final roll-off).
fn bandwidth(freqs: &[f64], gains: &[f64]) -> Option<(f64, f64)> {
    let lim = core::f64::consts::FRAC_1_SQRT_2;
    let down: Vec<usize> = (1..freqs.len())
        .filter(|&i| gains[i] < lim && gains[i - 1] >= lim)
        .collect();
    Some((
        crossing(freqs, gains, *down.first()?),
        crossing(freqs, gains, *down.last()?),
    ))
}

fn main() {
    let freqs: Vec<f64> = (0..=28)
        .map(|i| 0.5 * 10f64.powf(i as f64 / 12.0))
        .collect();
    // Optional argument: the actuators' position bandwidth (Hz) to try instead of the default.
    let actuator_hz: Option<f64> = std::env::args().nth(1).and_then(|a| a.parse().ok());
    let mut cases = [
        ("wall", wall_world(), 0usize),
        ("box (Exp. 1)", exp1(3), 1usize),
    ];
    for (_, cfg, arm) in &mut cases {
        if let (Some(hz), EffectorConfig::ActiveArm(a)) =
            (actuator_hz, &mut cfg.robots[*arm].effector)
        {
            a.actuator_bandwidth_hz = hz;
        }
    }
    let shown = match &cases[0].1.robots[0].effector {
        EffectorConfig::ActiveArm(a) => a.actuator_bandwidth_hz,
        _ => unreachable!("the wall world's robot has the active arm"),
    };
    println!(
        "closed-loop force gain |F(f)| / quasi-static swing (arm-fw controller at 500 Hz, plant at 1 kHz, actuator bandwidth {shown} Hz)"
    );
    let mut results = vec![];
    for (name, cfg, arm) in &cases {
        for (mname, mode) in [("stiffness", Mode::Stiffness), ("force", Mode::Force)] {
            let gains: Vec<f64> = freqs.iter().map(|&f| gain(cfg, *arm, mode, f)).collect();
            results.push((format!("{mname:9} on {name}"), gains));
        }
    }
    print!("{:>8}", "f (Hz)");
    for (n, _) in &results {
        print!(" | {n:>24}");
    }
    println!();
    for (i, f) in freqs.iter().enumerate() {
        print!("{f:8.2}");
        for (_, g) in &results {
            print!(" | {:>24.3}", g[i]);
        }
        println!();
    }
    let peak = |g: &Vec<f64>| g.iter().cloned().fold(0.0, f64::max);
    println!();
    for (n, g) in &results {
        println!(
            "{n}: peak gain {:.2} ({:+.1} dB)",
            peak(g),
            20.0 * peak(g).log10()
        );
    }
    for (n, g) in &results {
        let paper = if n.starts_with("stiffness") {
            "5 Hz"
        } else {
            "24 Hz"
        };
        match bandwidth(&freqs, g) {
            Some((first, last)) if (last - first).abs() < 1e-9 => {
                println!("{n}: -3 dB bandwidth {first:6.1} Hz   (paper: {paper})")
            }
            Some((first, last)) => {
                println!(
                    "{n}: first -3 dB dip at {first:5.1} Hz (object mode), final roll-off at {last:5.1} Hz   (paper: {paper})"
                )
            }
            None => println!(
                "{n}: gain stays above -3 dB up to {:.0} Hz   (paper: {paper})",
                freqs.last().unwrap()
            ),
        }
    }
}
