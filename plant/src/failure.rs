//! Failure events: what went wrong, to whom, when, and the quantity that crossed its limit.
//! Each failure is reported once when it starts (edge triggered); stroke-end and collision
//! events re-arm when the condition clears.

use core::fmt;

/// Which body collided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Body {
    /// Robot `i`'s platform.
    Platform(usize),
    /// The carried object.
    Object,
}

/// Why an object was dropped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DropCause {
    /// The friction cone was violated long enough for the contact to slip `slip` metres.
    Slipped {
        /// Accumulated slip (in plane + vertical) (m).
        slip: f64,
        /// Friction force needed at the moment of failure: |(Ft, Fz share)| (N).
        needed: f64,
        /// Friction capacity mu N at that moment (N).
        capacity: f64,
    },
    /// The palm-to-face angle exceeded what a line contact holds.
    Tilted {
        /// Angle between palm and face (rad).
        angle: f64,
        /// Limit (rad).
        limit: f64,
    },
    /// The contact carried no normal force for `duration` seconds.
    ContactLost {
        /// How long (s).
        duration: f64,
    },
    /// Nothing carried it (a world with supports): no grasp pressed on it and no support was
    /// under it for `contact.lost_time`, so it fell from `height`.
    Fell {
        /// Height of its underside above what it falls onto when it fell: the support under
        /// it, or, having left every support, the support it last rested on (m).
        height: f64,
        /// Whether a support was still under it (released above its support) or not (it left
        /// its support: carried or dragged off the stands).
        support_under: bool,
    },
}

/// Why the board broke.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BoardBreak {
    /// Axial compression reached the buckling load of the current support layout.
    Buckled {
        /// Compression (N).
        compression: f64,
        /// Critical (Euler) load (N).
        critical: f64,
    },
    /// Outer-fibre bending stress (including the compression's amplification) above strength.
    Overstressed {
        /// Stress (Pa).
        stress: f64,
        /// Strength (Pa).
        strength: f64,
    },
}

/// Which end of its stroke an actuator reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StrokeEnd {
    /// The lower end.
    Min,
    /// The upper end.
    Max,
}

/// A failure, naming the robot / contact and the quantity.
#[derive(Clone, Debug, PartialEq)]
pub enum Failure {
    /// The object fell out of robot `robot`'s grasp.
    Dropped {
        /// Robot index.
        robot: usize,
        /// Robot name.
        name: String,
        /// Why.
        cause: DropCause,
    },
    /// Robot `robot`'s contact pressed harder than the object can take.
    Crushed {
        /// Robot index.
        robot: usize,
        /// Robot name.
        name: String,
        /// Normal force (N).
        normal_force: f64,
        /// Limit (N).
        limit: f64,
    },
    /// The board broke.
    BoardBroken(BoardBreak),
    /// An actuator of robot `robot`'s active arm reached a stroke end.
    ArmStrokeEnd {
        /// Robot index.
        robot: usize,
        /// Robot name.
        name: String,
        /// Actuator (limb) index 0..3.
        actuator: usize,
        /// Which end.
        end: StrokeEnd,
        /// Actuator position (m).
        position: f64,
    },
    /// A platform or the object touches obstacle `obstacle`.
    Collision {
        /// What collided.
        body: Body,
        /// Body name ("object" or the robot's name).
        name: String,
        /// Obstacle index in the config.
        obstacle: usize,
    },
}

impl Failure {
    /// True if the object can no longer be carried (dropped or board broken).
    pub fn is_terminal(&self) -> bool {
        matches!(self, Failure::Dropped { .. } | Failure::BoardBroken(_))
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Dropped { robot, name, cause } => match cause {
                DropCause::Slipped {
                    slip,
                    needed,
                    capacity,
                } => write!(
                    f,
                    "dropped at robot {robot} ({name}): friction cone violated, slipped {:.1} mm \
                     (friction needed {needed:.2} N > capacity mu*N = {capacity:.2} N)",
                    slip * 1e3
                ),
                DropCause::Tilted { angle, limit } => write!(
                    f,
                    "dropped at robot {robot} ({name}): palm-to-face angle {:.1} deg beyond the line \
                     contact's {:.1} deg",
                    angle.to_degrees(),
                    limit.to_degrees()
                ),
                DropCause::ContactLost { duration } => write!(
                    f,
                    "dropped at robot {robot} ({name}): contact lost (no normal force for {:.0} ms)",
                    duration * 1e3
                ),
                DropCause::Fell {
                    height,
                    support_under,
                } => write!(
                    f,
                    "the object fell from {:.0} mm (last held by robot {robot} ({name})): no grasp \
                     pressed on it and {}",
                    height * 1e3,
                    if *support_under {
                        "it was lifted above its support"
                    } else {
                        "no support was under it"
                    }
                ),
            },
            Failure::Crushed {
                robot,
                name,
                normal_force,
                limit,
            } => write!(
                f,
                "crushed at robot {robot} ({name}): normal force {normal_force:.1} N above the limit {limit:.1} N"
            ),
            Failure::BoardBroken(BoardBreak::Buckled {
                compression,
                critical,
            }) => write!(
                f,
                "board broken: compression {compression:.2} N reached the buckling load {critical:.2} N"
            ),
            Failure::BoardBroken(BoardBreak::Overstressed { stress, strength }) => write!(
                f,
                "board broken: bending stress {:.3} MPa above the strength {:.3} MPa",
                stress * 1e-6,
                strength * 1e-6
            ),
            Failure::ArmStrokeEnd {
                robot,
                name,
                actuator,
                end,
                position,
            } => write!(
                f,
                "arm of robot {robot} ({name}): actuator {actuator} at its {} stroke end ({:.1} mm)",
                match end {
                    StrokeEnd::Min => "lower",
                    StrokeEnd::Max => "upper",
                },
                position * 1e3
            ),
            Failure::Collision {
                body,
                name,
                obstacle,
            } => match body {
                Body::Platform(i) => write!(
                    f,
                    "collision: platform of robot {i} ({name}) hit obstacle {obstacle}"
                ),
                Body::Object => write!(f, "collision: the object hit obstacle {obstacle}"),
            },
        }
    }
}

/// A failure with the simulated time it started (s).
#[derive(Clone, Debug, PartialEq)]
pub struct FailureEvent {
    /// World time (s).
    pub time: f64,
    /// What.
    pub failure: Failure,
}

impl fmt::Display for FailureEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "t = {:.3} s: {}", self.time, self.failure)
    }
}
