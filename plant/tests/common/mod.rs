//! Shared test rig: a world with the real arm-fw controller in the loop (500 Hz, as the
//! arm-fw daemon runs) for every robot with an active arm.
#![allow(dead_code)]

use palanquin_arm_fw::{
    ArmControlConfig, ArmController, ArmGeometry, ArmMode, ArmReport, ArmSetpoint,
};
use palanquin_plant::config::{EffectorConfig, WorldConfig};
use palanquin_plant::{
    DriveCommand, DropCause, Failure, FailureEvent, RobotInput, StepOutput, World,
};

pub struct Rig {
    pub world: World,
    pub arms: Vec<Option<ArmController>>,
    pub setpoints: Vec<ArmSetpoint>,
    pub drive: Vec<Option<[f64; 3]>>,
    pub lift: Vec<Option<f64>>,
    pub reports: Vec<Option<ArmReport>>,
    /// Whether each arm's firmware runs (false: it sends nothing, as when killed).
    pub arm_alive: Vec<bool>,
    steps: u64,
}

pub fn stiffness_setpoint(k: [[f64; 3]; 3], preload: [f64; 3]) -> ArmSetpoint {
    let home = ArmGeometry::testbed().home;
    ArmSetpoint {
        mode: ArmMode::Stiffness,
        x0: home,
        stiffness: k,
        preload,
        f_des: [0.0; 3],
    }
}

pub fn force_setpoint(f: [f64; 3]) -> ArmSetpoint {
    let home = ArmGeometry::testbed().home;
    ArmSetpoint {
        mode: ArmMode::Force,
        x0: home,
        stiffness: [[0.0; 3]; 3],
        preload: [0.0; 3],
        f_des: f,
    }
}

impl Rig {
    pub fn new(cfg: WorldConfig, sp: ArmSetpoint) -> Self {
        let arms: Vec<Option<ArmController>> = cfg
            .robots
            .iter()
            .map(|r| match &r.effector {
                EffectorConfig::ActiveArm(a) => {
                    Some(ArmController::new(a.geometry, ArmControlConfig::default()))
                }
                _ => None,
            })
            .collect();
        let n = arms.len();
        Rig {
            world: World::new(cfg).expect("valid config"),
            arms,
            setpoints: vec![sp; n],
            drive: vec![None; n],
            lift: vec![None; n],
            reports: vec![None; n],
            arm_alive: vec![true; n],
            steps: 0,
        }
    }

    /// One 1 kHz physics step; the arm controllers run every second step (500 Hz).
    pub fn step(&mut self) -> &StepOutput {
        let dt = self.world.dt();
        let t = self.world.time();
        let run_arm = self.steps.is_multiple_of(2);
        let mut inputs = Vec::with_capacity(self.arms.len());
        for i in 0..self.arms.len() {
            let mut inp = RobotInput {
                drive: self.drive[i].map(|v| DriveCommand {
                    velocity: v,
                    issued_at: t,
                    timeout: None,
                    schedule: Default::default(),
                }),
                lift: self.lift[i],
                ..Default::default()
            };
            if run_arm
                && self.arm_alive[i]
                && let Some(c) = &mut self.arms[i]
            {
                let sensors = self.world.output().robots[i].arm.expect("arm sensors");
                let (cmd, rep) = c.step(2.0 * dt, &sensors, &self.setpoints[i]);
                inp.arm = Some(cmd);
                self.reports[i] = Some(rep);
            }
            inputs.push(inp);
        }
        self.steps += 1;
        self.world.step(dt, &inputs).expect("step")
    }

    pub fn run(&mut self, seconds: f64) {
        let n = (seconds / self.world.dt()).round() as u64;
        for _ in 0..n {
            self.step();
        }
    }
}

/// The rig's drop, which must be a friction cone violated (needed above capacity) during the
/// lift (after it starts, before it ends plus the fall), with the object gone.
pub fn assert_slipped_during_the_lift(rig: &Rig) -> FailureEvent {
    let f = rig.world.failures();
    let drop = f
        .iter()
        .find(|e| matches!(e.failure, Failure::Dropped { .. }))
        .unwrap_or_else(|| panic!("no drop: {f:?}"))
        .clone();
    match &drop.failure {
        Failure::Dropped {
            cause: DropCause::Slipped {
                needed, capacity, ..
            },
            ..
        } => assert!(needed > capacity),
        other => panic!("wrong cause: {other:?}"),
    }
    assert!(
        drop.time > 0.5 && drop.time < 1.5,
        "dropped at {}",
        drop.time
    );
    assert!(rig.world.output().truth.object.gone);
    drop
}
