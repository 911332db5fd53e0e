//! The arm firmware's runtime over time, in-process and without IO: an arm squeezing a rigid
//! object (palm held at its pose, actuators following their commands) ticked at 500 Hz while
//! robotd and the plant talk or fall silent. Each test asserts what happens over a whole phase,
//! tick by tick, not at one instant.

use palanquin_arm_fw::*;

const PERIOD_NS: u64 = 2_000_000; // 500 Hz
const MS: u64 = 1_000_000;
/// `ArmRuntimeConfig::default()`'s timeouts.
const SETPOINT_TIMEOUT_NS: u64 = 100 * MS;
const PLANT_TIMEOUT_NS: u64 = 50 * MS;

fn paper_k() -> [[f64; 3]; 3] {
    [[350.0, 0.0, 0.0], [0.0, 525.0, 0.0], [0.0, 0.0, 90.0]]
}

/// The world: the palm clamped by a rigid object at home; each actuator sits where it was last
/// commanded (the controller rate-limits its commands), so the spring deflections, and the limb
/// forces, follow from the commands.
struct RigidObject {
    g: ArmGeometry,
    actuators: [f64; 3],
}

impl RigidObject {
    fn sensors(&self) -> ArmSensors {
        let l = self.g.limb_lengths(&self.g.home);
        ArmSensors {
            actuator_pos: self.actuators,
            spring_deflection: core::array::from_fn(|i| {
                l[i] - self.g.spring_free_length - self.actuators[i]
            }),
        }
    }
}

/// One tick as the test saw it.
struct Step {
    /// Time since the phase began (s).
    at: f64,
    /// Age of the newest set point / sensors the runtime was given (ns), if any.
    sp_age: Option<u64>,
    sensors_age: Option<u64>,
    out: ArmTick,
}

/// The runtime between a plant and a robotd the test controls: robotd sends its set point every
/// 10 ms, the plant its sensors every tick; a silent peer leaves its last sample (with its old
/// receive time) in the shell's latest-value store, as the daemon's receiver does.
struct Bench {
    rt: ArmRuntime,
    world: RigidObject,
    t_ns: u64,
    k: u64,
    sensors: Option<Received<ArmSensors>>,
    setpoint: Option<Received<ArmSetpoint>>,
}

impl Bench {
    fn new() -> Self {
        let g = ArmGeometry::testbed();
        let l = g.limb_lengths(&g.home);
        Bench {
            rt: ArmRuntime::new(
                ArmController::new(g, ArmControlConfig::default()),
                ArmRuntimeConfig::default(),
            ),
            world: RigidObject {
                g,
                actuators: l.map(|l| l - g.spring_free_length),
            },
            t_ns: 1_000 * MS,
            k: 0,
            sensors: None,
            setpoint: None,
        }
    }
    fn g(&self) -> ArmGeometry {
        self.world.g
    }
    /// One 2 ms tick; `robotd` is the set point robotd sends (None: silent).
    fn tick(&mut self, plant_talks: bool, robotd: Option<ArmSetpoint>) -> ArmTick {
        self.t_ns += PERIOD_NS;
        if plant_talks {
            self.sensors = Some(Received::new(self.world.sensors(), self.t_ns));
        }
        if let Some(sp) = robotd
            && self.k.is_multiple_of(5)
        {
            self.setpoint = Some(Received::new(sp, self.t_ns));
        }
        self.k += 1;
        let out = self.rt.tick(&ArmInputs {
            now_ns: self.t_ns,
            dt: StepDt::SinceLastStep(self.t_ns),
            sensors: self.sensors,
            setpoint: self.setpoint,
        });
        // A silent plant receives nothing either.
        if plant_talks && let Some(c) = out.command {
            self.world.actuators = c.actuator_pos;
        }
        out
    }
    /// `n` ticks.
    fn run(&mut self, n: u64, plant_talks: bool, robotd: Option<ArmSetpoint>) -> Vec<Step> {
        (0..n)
            .map(|i| {
                let out = self.tick(plant_talks, robotd);
                Step {
                    at: (i + 1) as f64 * 0.002,
                    sp_age: self.setpoint.map(|s| s.age_ns(self.t_ns)),
                    sensors_age: self.sensors.map(|s| s.age_ns(self.t_ns)),
                    out,
                }
            })
            .collect()
    }
    fn report(&self) -> ArmReport {
        *self.rt.last_report().expect("stepped")
    }
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn passive_before_the_first_set_point_holds_the_actuators_and_reports_every_fifth_tick() {
    let mut b = Bench::new();
    let start = b.world.actuators;
    let steps = b.run(250, true, None);
    for (k, s) in steps.iter().enumerate() {
        let t = &s.out;
        assert_eq!(t.setpoint, ArmSetpoint::passive(&b.g()), "tick {k}");
        assert!(!t.setpoint_timeout && !t.plant_silent, "tick {k}: {t:?}");
        assert_eq!(t.command.unwrap().actuator_pos, start, "tick {k}: holds");
        assert_eq!(t.report.unwrap().mode, ArmMode::Passive, "tick {k}");
        assert_eq!(t.status.is_some(), k % 5 == 0, "tick {k}: 100 Hz status");
        if let Some(st) = t.status {
            assert_eq!(
                st.report, t.report,
                "tick {k}: the status carries this tick's report"
            );
            assert!(!st.setpoint_timeout && !st.plant_silent, "tick {k}");
        }
    }
    assert_eq!(
        b.rt.counters(),
        ArmCounters {
            steps: 250,
            ..ArmCounters::default()
        }
    );
}

#[test]
fn without_sensors_nothing_is_commanded_but_the_status_still_goes_out_flagged() {
    let mut b = Bench::new();
    let sp = ArmSetpoint::stiffness(b.g().home, paper_k(), [0.0, 44.0, 0.0]);
    let steps = b.run(100, false, Some(sp));
    for s in &steps {
        let t = &s.out;
        assert!(
            t.command.is_none() && t.report.is_none() && t.plant_silent,
            "{t:?}"
        );
    }
    let statuses: Vec<ArmStatus> = steps.iter().filter_map(|s| s.out.status).collect();
    assert_eq!(statuses.len(), 20);
    for st in &statuses {
        assert!(st.plant_silent && !st.setpoint_timeout, "{st:?}");
        assert_eq!((st.report, st.home), (None, b.g().home));
    }
    let c = b.rt.counters();
    assert_eq!((c.steps, c.plant_silent_cycles), (0, 100));
}

/// robotd falls silent after a stiffness set point about `x0` 2 cm beyond the object: while it
/// talks the stiffness law squeezes with `preload + K (x0 - x)` = 54.5 N; from the timeout on,
/// for the whole silence, the arm holds the 44 N preload alone under force control, flagged,
/// never releasing the object; a fresh set point restores the stiffness law.
#[test]
fn robotd_silence_holds_the_stiffness_preload_under_force_control_for_the_whole_silence() {
    let mut b = Bench::new();
    let g = b.g();
    let preload = [0.0, 44.0, 0.0];
    let x0 = [g.home[0], g.home[1] + 0.02, g.home[2]];
    let sp = ArmSetpoint::stiffness(x0, paper_k(), preload);
    let law = stiffness_law(&sp, &g.home);
    assert!((law[1] - 54.5).abs() < 1e-9, "{law:?}");

    for s in b.run(500, true, Some(sp)) {
        assert_eq!(
            (s.out.setpoint, s.out.setpoint_timeout),
            (sp, false),
            "at {}",
            s.at
        );
    }
    let r = b.report();
    assert_eq!(r.mode, ArmMode::Stiffness);
    assert!(
        close(r.wrench, law, 1.0),
        "the stiffness law squeezes: {r:?}"
    );

    let silence = b.run(1000, true, None);
    let mut timed_out = 0;
    for s in &silence {
        let (t, at) = (&s.out, s.at);
        let r = t.report.expect("the plant talks: every tick steps");
        let stale = s.sp_age.unwrap() > SETPOINT_TIMEOUT_NS;
        assert_eq!(t.setpoint_timeout, stale, "at {at} s");
        // Never released, never crushed: between the two laws' squeezes throughout.
        assert!((42.0..=56.5).contains(&r.wrench[1]), "at {at} s: {r:?}");
        if let Some(st) = t.status {
            assert_eq!(
                (st.setpoint_timeout, st.plant_silent),
                (stale, false),
                "at {at} s"
            );
        }
        if !stale {
            assert_eq!(t.setpoint, sp, "at {at} s: still in force");
            continue;
        }
        timed_out += 1;
        assert_eq!(t.setpoint, hold_squeeze(&sp), "at {at} s");
        assert_eq!(r.mode, ArmMode::Force, "at {at} s");
        assert_eq!(r.desired_wrench, Some(preload), "at {at} s");
        assert_eq!((r.fault, r.setpoint_error), (None, None), "at {at} s");
        if at > 0.6 {
            assert!(close(r.wrench, preload, 1.0), "at {at} s: {r:?}");
        }
    }
    // The timeout falls 0.1 s after the last set point (at most 10 ms before the silence).
    assert!((945..=955).contains(&timed_out), "{timed_out}");
    assert_eq!(b.rt.counters().setpoint_timeout_cycles, timed_out);

    // robotd is back: the stiffness law from the first tick on.
    let back = b.run(300, true, Some(sp));
    assert!(
        back.iter()
            .all(|s| !s.out.setpoint_timeout && s.out.setpoint == sp)
    );
    let r = b.report();
    assert_eq!(r.mode, ArmMode::Stiffness);
    assert!(close(r.wrench, law, 1.0), "{r:?}");
    assert_eq!(b.rt.counters().setpoint_timeout_cycles, timed_out);
}

#[test]
fn robotd_silence_keeps_a_force_set_points_wrench_and_a_passive_arm_passive() {
    // Force: the same wrench before and throughout the silence, only flagged.
    let mut b = Bench::new();
    let f_des = [2.0, 30.0, 0.1];
    let sp = ArmSetpoint::force(&b.g(), f_des);
    b.run(400, true, Some(sp));
    assert!(close(b.report().wrench, f_des, 0.5), "{:?}", b.report());
    let silence = b.run(750, true, None);
    for s in &silence {
        let r = s.out.report.unwrap();
        assert_eq!(s.out.setpoint, sp, "at {} s", s.at);
        assert_eq!(
            s.out.setpoint_timeout,
            s.sp_age.unwrap() > SETPOINT_TIMEOUT_NS
        );
        assert_eq!((r.mode, r.desired_wrench), (ArmMode::Force, Some(f_des)));
        assert!(close(r.wrench, f_des, 0.5), "at {} s: {r:?}", s.at);
    }
    assert!(silence.last().unwrap().out.setpoint_timeout);

    // Passive: stays passive, the actuators do not move, the timeout is still reported.
    let mut b = Bench::new();
    let sp = ArmSetpoint::passive(&b.g());
    b.run(100, true, Some(sp));
    let held = b.rt.last_command().unwrap();
    let silence = b.run(500, true, None);
    for s in &silence {
        assert_eq!(s.out.setpoint, sp);
        assert_eq!(s.out.command, Some(held), "at {} s", s.at);
        assert_eq!(s.out.report.unwrap().mode, ArmMode::Passive);
    }
    let flagged = silence
        .iter()
        .filter_map(|s| s.out.status)
        .filter(|st| st.setpoint_timeout)
        .count();
    assert!(flagged >= 75, "{flagged}");
}

/// The plant falls silent while the arm squeezes: within the plant timeout the controller still
/// steps on the newest sensors; after it, for the whole silence, it is not stepped, the same
/// command goes out every tick and the status repeats the last report flagged. When the
/// sensors return, the first step sees the whole gap as `dt` and holds once more (the core's
/// `max_dt`); then control resumes and the squeeze is back.
#[test]
fn plant_silence_resends_the_last_command_without_stepping_and_the_first_step_back_holds() {
    let mut b = Bench::new();
    let preload = [0.0, 44.0, 0.0];
    let sp = ArmSetpoint::stiffness(b.g().home, paper_k(), preload);
    b.run(300, true, Some(sp));
    assert!(close(b.report().wrench, preload, 1.0));

    let silence = b.run(500, false, Some(sp));
    let last_step = silence
        .iter()
        .rposition(|s| !s.out.plant_silent)
        .expect("steps within the timeout");
    let held = silence[last_step].out.command.unwrap();
    let held_report = silence[last_step].out.report.unwrap();
    let mut silent = 0;
    for s in &silence {
        let stale = s.sensors_age.unwrap() > PLANT_TIMEOUT_NS;
        assert_eq!(s.out.plant_silent, stale, "at {} s", s.at);
        assert!(!s.out.setpoint_timeout, "robotd talks");
        if !stale {
            assert!(s.out.report.is_some());
            continue;
        }
        silent += 1;
        assert_eq!(s.out.report, None, "at {} s: not stepped", s.at);
        assert_eq!(
            s.out.command,
            Some(held),
            "at {} s: the same command again",
            s.at
        );
        if let Some(st) = s.out.status {
            assert!(st.plant_silent && !st.setpoint_timeout, "at {} s", s.at);
            assert_eq!(
                st.report,
                Some(held_report),
                "at {} s: the last report",
                s.at
            );
        }
    }
    assert_eq!(silent, 500 - 25, "every tick after 50 ms");
    assert_eq!(b.rt.counters().plant_silent_cycles, silent);

    let back = b.run(300, true, Some(sp));
    let first = back[0].out.report.unwrap();
    assert!(
        first.flags.contains(ArmFlags::SAFE_HOLD | ArmFlags::BAD_DT),
        "{first:?}"
    );
    assert!(
        matches!(first.fault, Some(ArmFault::BadDt { dt }) if (dt - 0.002 * 476.0).abs() < 1e-9),
        "the whole gap: {first:?}"
    );
    assert_eq!(back[0].out.command, Some(held));
    for s in &back[1..] {
        let r = s.out.report.unwrap();
        assert!(
            !s.out.plant_silent && r.fault.is_none(),
            "at {} s: {r:?}",
            s.at
        );
    }
    assert!(close(b.report().wrench, preload, 1.0), "{:?}", b.report());
    assert_eq!(b.rt.counters().safe_hold_cycles, 1);
    assert_eq!(b.rt.counters().steps, 300 + 25 + 300);
}

/// `palanquin sim`'s guarantee: with fresh inputs every tick and its schedule's `dt`, the
/// runtime steps the controller exactly as the simulator stepped the bare controller.
#[test]
fn with_fresh_inputs_and_a_given_dt_the_runtime_is_the_bare_controller_bit_for_bit() {
    let g = ArmGeometry::testbed();
    let mut bare = ArmController::new(g, ArmControlConfig::default());
    let mut b = Bench::new();
    let (physics_dt, arm_every) = (1.0 / 1000.0, 2u64);
    let dt = arm_every as f64 * physics_dt;
    let sps = [
        ArmSetpoint::stiffness(
            [g.home[0], g.home[1] + 0.01, 0.0],
            paper_k(),
            [0.0, 44.0, 0.0],
        ),
        ArmSetpoint::force(&g, [5.0, 30.0, -0.2]),
        ArmSetpoint::passive(&g),
        ArmSetpoint::stiffness(g.home, paper_k(), [0.0, 20.0, 0.0]),
    ];
    for k in 0..2000u64 {
        let t_ns = 1_000 * MS + k * PERIOD_NS;
        let sp = sps[(k / 500) as usize];
        let sensors = b.world.sensors();
        let out = b.rt.tick(&ArmInputs {
            now_ns: t_ns,
            dt: StepDt::Given(dt),
            sensors: Some(Received::new(sensors, t_ns)),
            setpoint: Some(Received::new(sp, t_ns)),
        });
        let (cmd, rep) = bare.step(dt, &sensors, &sp);
        let got = out.command.unwrap();
        assert_eq!(
            got.actuator_pos.map(f64::to_bits),
            cmd.actuator_pos.map(f64::to_bits),
            "tick {k}"
        );
        assert_eq!(out.report, Some(rep), "tick {k}");
        assert_eq!(b.rt.last_report(), Some(&rep));
        b.world.actuators = got.actuator_pos;
    }
    assert_eq!(b.rt.counters().steps, 2000);
}
