//! The robots' effectors as light rigid palms with planar dynamics in the world frame:
//!
//! - [`ActiveArm`]: robot B's in-parallel arm. Three ball-screw actuators (first-order position
//!   loop of bandwidth `actuator_bandwidth_hz`, rate limited to `max_speed`, stopped hard at the
//!   stroke ends) in series with linear springs join base points on the platform to points on
//!   the palm; exact planar kinematics (limb length `l_i = |P_i - B_i|` = actuator + free length
//!   + deflection, geometry.rs), viscous damping parallel to each spring.
//! - [`StiffPalm`]: robot C's passive revolute arm and robot A's fork-lift: a palm held at a
//!   rest pose by a 3x3 positive-definite Cartesian spring (the paper's passive stiffness made
//!   positive definite) with damping. The fork's rest pose is fixed on the platform and it
//!   adds a vertical lift joint. The revolute arm's rest pose is the end of a rigid link on a
//!   vertical joint at a base point `J` of the platform ([`RevoluteJoint`]): the link turns
//!   under the spring's moment about `J`, against viscous friction and an optional spring,
//!   with its own inertia (the absolute link angle is the state, so a platform yawing under
//!   a held palm only drags the link through the joint friction).
//!
//! - [`Lift`]: a vertical prismatic axis (first-order position loop, rate limited, inside its
//!   range): the fork-lift's lift joint, or the optional axis under an active or a passive
//!   revolute arm. The palm rides on it: in a world with supports its height against the
//!   object's sets the vertical load the palm's contact carries ([`crate::support`]).
//!
//! A palm's frame: origin at the centre of its contact line, x along the line, y the direction
//! it pushes. Its world orientation `psi` is the angle of its x axis. Contact wrenches are
//! accumulated into `force`/`torque` by the contact module before [`PalmBody::integrate`].

use palanquin_arm_fw::geometry::{ArmGeometry, LIMBS};

use crate::config::{
    ActiveArmConfig, DEFAULT_JOINT_FRICTION, DEFAULT_LINK_INERTIA, LiftConfig, StiffEffectorConfig,
};
use crate::failure::StrokeEnd;
use crate::math::{
    V2, add, advance_sc, arm_to_world, cross, dot, norm, omega_cross, rot, rot_sc, scale, sub,
    wrap_angle,
};
use crate::platform::Platform;

/// Planar rigid body of a palm.
#[derive(Clone, Debug)]
pub(crate) struct PalmBody {
    pub(crate) pos: V2,
    pub(crate) psi: f64,
    pub(crate) vel: V2,
    pub(crate) omega: f64,
    pub(crate) mass: f64,
    pub(crate) inertia: f64,
    /// Half length of the contact line (m).
    pub(crate) half_width: f64,
    pub(crate) force: V2,
    pub(crate) torque: f64,
    /// sin and cos of `psi`, kept current.
    pub(crate) sc: [f64; 2],
    /// Updates of `sc` since it was last evaluated exactly ([`advance_sc`]).
    pub(crate) sc_age: u32,
}

impl PalmBody {
    pub(crate) fn tangent(&self) -> V2 {
        [self.sc[1], self.sc[0]]
    }
    /// Velocity of the material point at world position `p`.
    pub(crate) fn point_velocity(&self, p: V2) -> V2 {
        add(self.vel, omega_cross(self.omega, sub(p, self.pos)))
    }
    /// Apply a world force at world point `p`.
    pub(crate) fn apply(&mut self, f: V2, p: V2) {
        self.force = add(self.force, f);
        self.torque += cross(sub(p, self.pos), f);
    }
    /// Semi-implicit (symplectic) Euler.
    pub(crate) fn integrate(&mut self, h: f64) {
        self.vel = add(self.vel, scale(self.force, h / self.mass));
        self.omega += self.torque * h / self.inertia;
        self.pos = add(self.pos, scale(self.vel, h));
        let d = self.omega * h;
        self.psi = wrap_angle(self.psi + d);
        advance_sc(&mut self.sc, &mut self.sc_age, d, self.psi);
        self.force = [0.0; 2];
        self.torque = 0.0;
    }
    pub(crate) fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * dot(self.vel, self.vel) + 0.5 * self.inertia * self.omega * self.omega
    }
    /// Palm pose `(x, y, theta)` relative to a frame.
    pub(crate) fn relative_pose(&self, f: &Frame) -> [f64; 3] {
        let d = rot_sc(-f.s, f.c, sub(self.pos, f.origin));
        [d[0], d[1], wrap_angle(self.psi - f.angle)]
    }
    pub(crate) fn hash_into(&self, h: &mut blake3::Hasher) {
        for v in [
            self.pos[0],
            self.pos[1],
            self.psi,
            self.vel[0],
            self.vel[1],
            self.omega,
        ] {
            h.update(&v.to_bits().to_le_bytes());
        }
    }
}

/// World origin and x-axis angle of a frame given by `mount = (x, y, theta)` in the platform's
/// arm frame (x right, y forward).
pub(crate) fn mount_frame(platform_pose: [f64; 3], mount: [f64; 3]) -> (V2, f64) {
    (
        arm_to_world(platform_pose, [mount[0], mount[1]]),
        platform_pose[2] - core::f64::consts::FRAC_PI_2 + mount[2],
    )
}

/// A platform-mounted frame in the world, with the sine and cosine of its x-axis angle.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frame {
    pub(crate) origin: V2,
    pub(crate) angle: f64,
    pub(crate) s: f64,
    pub(crate) c: f64,
}

/// A mount on a platform, with the trig of its fixed angle offset precomputed.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Mount {
    pub(crate) pose: [f64; 3],
    /// sin and cos of `pose[2] - pi/2` (arm-frame x axis to platform x axis).
    sc: [f64; 2],
}

impl Mount {
    pub(crate) fn new(pose: [f64; 3]) -> Self {
        let a = pose[2] - core::f64::consts::FRAC_PI_2;
        Mount {
            pose,
            sc: [a.sin(), a.cos()],
        }
    }
    /// The mount's frame on `p` now, without trig calls (angle addition on cached values).
    pub(crate) fn frame(&self, p: &Platform) -> Frame {
        let [ps, pc] = p.sc;
        let [ms, mc] = self.sc;
        let o = rot_sc(ps, pc, [self.pose[1], -self.pose[0]]);
        Frame {
            origin: [p.pose[0] + o[0], p.pose[1] + o[1]],
            angle: p.pose[2] - core::f64::consts::FRAC_PI_2 + self.pose[2],
            s: ps * mc + pc * ms,
            c: pc * mc - ps * ms,
        }
    }
}

/// Velocity of a platform-fixed point at world position `p`.
pub(crate) fn platform_point_velocity(p: &Platform, at: V2) -> V2 {
    add(
        p.world_velocity(),
        omega_cross(p.twist[2], sub(at, [p.pose[0], p.pose[1]])),
    )
}

/// Robot B's active compliant arm.
#[derive(Clone, Debug)]
pub(crate) struct ActiveArm {
    pub(crate) geo: ArmGeometry,
    mount: Mount,
    bandwidth: f64,
    damping: f64,
    pub(crate) actuator: [f64; LIMBS],
    actuator_rate: [f64; LIMBS],
    pub(crate) command: [f64; LIMBS],
    pub(crate) deflection: [f64; LIMBS],
    pub(crate) palm: PalmBody,
    pub(crate) at_end: [Option<StrokeEnd>; LIMBS],
    pub(crate) actuator_noise: f64,
    pub(crate) deflection_noise: f64,
    /// World time of the newest ArmCmd (None: never commanded, the actuators hold).
    commanded_at: Option<f64>,
    command_timeout: f64,
    fallback_stiffness: f64,
    /// Under the drives' fallback: each limb's spring deflection and length when it began.
    hold: Option<[(f64, f64); LIMBS]>,
    /// The optional vertical axis under the arm.
    pub(crate) lift: Option<Lift>,
}

impl ActiveArm {
    pub(crate) fn new(cfg: &ActiveArmConfig, platform: &Platform) -> Self {
        let geo: ArmGeometry = cfg.geometry;
        let mount = Mount::new([0.0; 3]);
        // Start at home with relaxed springs: actuators where the home limb lengths need them.
        let lengths = geo.limb_lengths(&geo.home);
        let actuator = core::array::from_fn(|i| lengths[i] - geo.spring_free_length);
        let (o, f) = mount_frame(platform.pose, mount.pose);
        let psi = f + geo.home[2];
        let palm = PalmBody {
            pos: add(o, rot(f, [geo.home[0], geo.home[1]])),
            psi,
            sc: [psi.sin(), psi.cos()],
            sc_age: 0,
            vel: platform_point_velocity(platform, o),
            omega: platform.twist[2],
            mass: cfg.palm_mass,
            inertia: cfg.palm_inertia,
            half_width: 0.5 * cfg.contact_length,
            force: [0.0; 2],
            torque: 0.0,
        };
        ActiveArm {
            geo,
            mount,
            bandwidth: core::f64::consts::TAU * cfg.actuator_bandwidth_hz,
            damping: cfg.limb_damping,
            actuator,
            actuator_rate: [0.0; LIMBS],
            command: actuator,
            deflection: [0.0; LIMBS],
            palm,
            at_end: [None; LIMBS],
            actuator_noise: cfg.actuator_noise_std,
            deflection_noise: cfg.deflection_noise_std,
            commanded_at: None,
            command_timeout: cfg.command_timeout,
            fallback_stiffness: cfg.fallback_stiffness,
            hold: None,
            lift: cfg.lift.as_ref().map(Lift::new),
        }
    }

    /// An ArmCmd at world time `t`: the actuators' new position targets.
    pub(crate) fn command(&mut self, t: f64, actuator_pos: [f64; LIMBS]) {
        self.command = actuator_pos;
        self.commanded_at = Some(t);
        self.hold = None;
    }

    /// Whether the drives are in their fallback hold (the arm-fw silent).
    pub(crate) fn holding(&self) -> bool {
        self.hold.is_some()
    }

    /// The drives' fallback at world time `t` (see
    /// [`ActiveArmConfig::command_timeout`](crate::config::ActiveArmConfig::command_timeout)):
    /// with the arm-fw silent, each drive moves its actuator so that its spring's deflection
    /// is the one it had plus `fallback_stiffness / spring_k` times the limb's change of length
    /// (both from its own sensors: length = actuator + free length + deflection).
    pub(crate) fn fallback(&mut self, t: f64) {
        if self
            .commanded_at
            .is_none_or(|c| t - c <= self.command_timeout)
        {
            return;
        }
        let l0 = self.geo.spring_free_length;
        let length = |i: usize, a: &Self| a.actuator[i] + l0 + a.deflection[i];
        let hold = match self.hold {
            Some(h) => h,
            None => {
                let h = core::array::from_fn(|i| (self.deflection[i], length(i, self)));
                self.hold = Some(h);
                h
            }
        };
        let ratio = self.fallback_stiffness / self.geo.spring_k;
        for (i, (defl_hold, len_hold)) in hold.into_iter().enumerate() {
            let want = defl_hold + ratio * (length(i, self) - len_hold);
            self.command[i] = self.actuator[i] + self.deflection[i] - want;
        }
    }

    /// Actuators: first-order position loop, rate limit, hard stroke ends.
    pub(crate) fn step_actuators(&mut self, h: f64) {
        let [lo, hi] = self.geo.stroke;
        for i in 0..LIMBS {
            let rate = (self.bandwidth * (self.command[i] - self.actuator[i]))
                .clamp(-self.geo.max_speed, self.geo.max_speed);
            let a = (self.actuator[i] + rate * h).clamp(lo, hi);
            self.actuator_rate[i] = (a - self.actuator[i]) / h;
            self.actuator[i] = a;
            self.at_end[i] = if a <= lo {
                Some(StrokeEnd::Min)
            } else if a >= hi {
                Some(StrokeEnd::Max)
            } else {
                None
            };
        }
    }

    /// Limb spring-damper forces on the palm.
    pub(crate) fn apply_limb_forces(&mut self, platform: &Platform) {
        let fr = self.mount.frame(platform);
        let [ps, pc] = self.palm.sc;
        for i in 0..LIMBS {
            let b = add(fr.origin, rot_sc(fr.s, fr.c, self.geo.base[i]));
            // The palm attachment points are given in the palm frame of geometry.rs, whose
            // axes are the arm frame's at theta_a = 0: the same as our palm frame.
            let p = add(self.palm.pos, rot_sc(ps, pc, self.geo.palm[i]));
            let d = sub(p, b);
            let l = norm(d);
            let u = scale(d, 1.0 / l);
            let defl = l - self.actuator[i] - self.geo.spring_free_length;
            self.deflection[i] = defl;
            let l_rate = dot(
                u,
                sub(
                    self.palm.point_velocity(p),
                    platform_point_velocity(platform, b),
                ),
            );
            let tension =
                self.geo.spring_k * defl + self.damping * (l_rate - self.actuator_rate[i]);
            self.palm.apply(scale(u, -tension), p);
        }
    }

    /// The arm frame in the world now.
    pub(crate) fn frame(&self, platform: &Platform) -> Frame {
        self.mount.frame(platform)
    }

    pub(crate) fn limb_damping(&self) -> f64 {
        self.damping
    }

    pub(crate) fn spring_energy(&self) -> f64 {
        self.deflection
            .iter()
            .map(|d| 0.5 * self.geo.spring_k * d * d)
            .sum()
    }

    pub(crate) fn hash_into(&self, h: &mut blake3::Hasher) {
        for v in self.actuator.iter().chain(self.command.iter()) {
            h.update(&v.to_bits().to_le_bytes());
        }
        h.update(&[u8::from(self.hold.is_some())]);
        self.palm.hash_into(h);
        if let Some(l) = &self.lift {
            h.update(&l.height.to_bits().to_le_bytes());
        }
    }
}

/// A stiff effector (passive revolute arm, or fork-lift with its lift joint).
#[derive(Clone, Debug)]
pub(crate) struct StiffPalm {
    pub(crate) mount: Mount,
    k: [[f64; 3]; 3],
    c: [f64; 3],
    pub(crate) palm: PalmBody,
    /// Deflection from rest in the rest frame `(x, y, theta)`.
    pub(crate) deflection: [f64; 3],
    pub(crate) joint_noise: f64,
    pub(crate) lift: Option<Lift>,
    pub(crate) joint: Option<RevoluteJoint>,
}

/// Robot C's passive vertical joint and the rigid link from it to the palm's rest pose.
#[derive(Clone, Debug)]
pub(crate) struct RevoluteJoint {
    /// Joint position `J` in the platform's body frame (x forward, y left) (m).
    base: V2,
    /// Rest point minus `J` at `phi = 0`, platform body frame (m).
    link: V2,
    /// Absolute (world) link angle: platform heading plus `phi` (rad).
    angle: f64,
    /// Its rate (rad/s).
    rate: f64,
    /// sin and cos of `angle`.
    sc: [f64; 2],
    sc_age: u32,
    inertia: f64,
    friction: f64,
    stiffness: f64,
    /// Moment about `J` accumulated this substep (N m).
    torque: f64,
    /// Rotational stiffness the palm spring puts on the link at rest, `d^T K d` (N m/rad).
    k_link: f64,
    /// Damping the palm spring's damper puts on the link at rest (N m s/rad).
    c_link: f64,
}

impl RevoluteJoint {
    /// Joint angle `phi` relative to the platform (rad).
    pub(crate) fn phi(&self, platform: &Platform) -> f64 {
        wrap_angle(self.angle - platform.pose[2])
    }

    fn world_base(&self, platform: &Platform) -> V2 {
        let [ps, pc] = platform.sc;
        add(
            [platform.pose[0], platform.pose[1]],
            rot_sc(ps, pc, self.base),
        )
    }

    /// Semi-implicit Euler with the moment accumulated this substep.
    pub(crate) fn integrate(&mut self, h: f64) {
        self.rate += self.torque * h / self.inertia;
        let d = self.rate * h;
        self.angle = wrap_angle(self.angle + d);
        advance_sc(&mut self.sc, &mut self.sc_age, d, self.angle);
        self.torque = 0.0;
    }
}

/// An effector's vertical axis (the fork-lift's lift joint, or an arm's optional axis).
#[derive(Clone, Debug)]
pub(crate) struct Lift {
    pub(crate) cfg: LiftConfig,
    pub(crate) height: f64,
    pub(crate) command: f64,
    /// The axis's rate over the last substep (m/s).
    pub(crate) rate: f64,
}

impl Lift {
    pub(crate) fn new(cfg: &LiftConfig) -> Self {
        Lift {
            cfg: cfg.clone(),
            height: cfg.rest_height,
            command: cfg.rest_height,
            rate: 0.0,
        }
    }

    /// First-order position loop, rate limited (and acceleration limited with a braking
    /// curve, if configured), inside the range.
    pub(crate) fn step(&mut self, h: f64) {
        let bw = core::f64::consts::TAU * self.cfg.bandwidth_hz;
        let target = self.command.clamp(self.cfg.range[0], self.cfg.range[1]);
        let mut rate = (bw * (target - self.height)).clamp(-self.cfg.max_speed, self.cfg.max_speed);
        if let Some(a) = self.cfg.max_accel {
            // The braking curve `sqrt(2 a |err|)` in discrete time: the speed from which
            // decelerating by `a h` a substep stops within `|err|`.
            let err = target - self.height;
            let ah = a * h;
            let brake = ah * ((2.0 * err.abs() / (ah * h) + 0.25).sqrt() - 0.5);
            rate = rate
                .clamp(-brake, brake)
                .clamp(self.rate - a * h, self.rate + a * h);
            // The braking curve is sampled: the last substep lands on the setpoint.
            if err * (err - rate * h) < 0.0 {
                rate = err / h;
            }
        }
        let before = self.height;
        self.height = (self.height + rate * h).clamp(self.cfg.range[0], self.cfg.range[1]);
        self.rate = (self.height - before) / h;
    }
}

impl StiffPalm {
    /// A stiff effector; `revolute` makes it robot C's arm (joint fields resolved to their
    /// defaults), else its rest pose is fixed on the platform.
    pub(crate) fn new(
        cfg: &StiffEffectorConfig,
        lift: Option<&LiftConfig>,
        revolute: bool,
        platform: &Platform,
    ) -> Self {
        let (o, f) = mount_frame(platform.pose, cfg.mount);
        let joint = revolute.then(|| {
            let j = cfg.joint.unwrap_or([0.0; 2]);
            // Arm frame (x right, y forward) to body frame (x forward, y left).
            let base = [j[1], -j[0]];
            let link = [cfg.mount[1] - j[1], -(cfg.mount[0] - j[0])];
            // Lever of the rest pose about J in the rest frame, per radian of link turn:
            // d = (R_rest^T (z x link), 1); the palm spring then resists with d^T K d.
            let zl = [-link[1], link[0]];
            let a = cfg.mount[2] - core::f64::consts::FRAC_PI_2;
            let d = [rot(-a, zl)[0], rot(-a, zl)[1], 1.0];
            let mut k_link = 0.0;
            for r in 0..3 {
                for c in 0..3 {
                    k_link += d[r] * cfg.stiffness[r][c] * d[c];
                }
            }
            let c_link = (0..3).map(|r| cfg.damping[r] * d[r] * d[r]).sum();
            RevoluteJoint {
                base,
                link,
                angle: platform.pose[2],
                rate: platform.twist[2],
                sc: platform.sc,
                sc_age: 0,
                inertia: cfg.link_inertia.unwrap_or(DEFAULT_LINK_INERTIA),
                friction: cfg.joint_friction.unwrap_or(DEFAULT_JOINT_FRICTION),
                stiffness: cfg.joint_stiffness.unwrap_or(0.0),
                torque: 0.0,
                k_link,
                c_link,
            }
        });
        StiffPalm {
            joint,
            mount: Mount::new(cfg.mount),
            k: cfg.stiffness,
            c: cfg.damping,
            palm: PalmBody {
                pos: o,
                psi: f,
                sc: [f.sin(), f.cos()],
                sc_age: 0,
                vel: platform_point_velocity(platform, o),
                omega: platform.twist[2],
                mass: cfg.palm_mass,
                inertia: cfg.palm_inertia,
                half_width: 0.5 * cfg.contact_length,
                force: [0.0; 2],
                torque: 0.0,
            },
            deflection: [0.0; 3],
            joint_noise: cfg.joint_noise_std,
            lift: lift.or(cfg.lift.as_ref()).map(Lift::new),
        }
    }

    /// The rest frame in the world now: the mount on the platform, or the link's end.
    pub(crate) fn rest_frame(&self, platform: &Platform) -> Frame {
        match &self.joint {
            None => self.mount.frame(platform),
            Some(j) => {
                let jw = j.world_base(platform);
                let [ls, lc] = j.sc;
                let [ms, mc] = self.mount.sc;
                Frame {
                    origin: add(jw, rot_sc(ls, lc, j.link)),
                    angle: j.angle - core::f64::consts::FRAC_PI_2 + self.mount.pose[2],
                    s: ls * mc + lc * ms,
                    c: lc * mc - ls * ms,
                }
            }
        }
    }

    /// Spring-damper wrench from the rest frame on the palm, and its reaction on the link.
    pub(crate) fn apply_spring(&mut self, platform: &Platform) {
        let fr = self.rest_frame(platform);
        let e = self.palm.relative_pose(&fr);
        self.deflection = e;
        let (v_rest, w_rest, jw) = match &self.joint {
            None => (
                platform_point_velocity(platform, fr.origin),
                platform.twist[2],
                [0.0; 2],
            ),
            Some(j) => {
                let jw = j.world_base(platform);
                let v = add(
                    platform_point_velocity(platform, jw),
                    omega_cross(j.rate, sub(fr.origin, jw)),
                );
                (v, j.rate, jw)
            }
        };
        let v_rel = rot_sc(-fr.s, fr.c, sub(self.palm.vel, v_rest));
        let w_rel = self.palm.omega - w_rest;
        let rate = [v_rel[0], v_rel[1], w_rel];
        let mut w = [0.0; 3];
        for (r, wr) in w.iter_mut().enumerate() {
            *wr = -(self.k[r][0] * e[0] + self.k[r][1] * e[1] + self.k[r][2] * e[2])
                - self.c[r] * rate[r];
        }
        let fw = rot_sc(fr.s, fr.c, [w[0], w[1]]);
        self.palm.force = add(self.palm.force, fw);
        self.palm.torque += w[2];
        if let Some(j) = &mut self.joint {
            // Reaction on the link: -fw at the palm centre and -w[2]; plus the joint's
            // friction and spring against the platform.
            let phi = wrap_angle(j.angle - platform.pose[2]);
            j.torque += -cross(sub(self.palm.pos, jw), fw)
                - w[2]
                - j.friction * (j.rate - platform.twist[2])
                - j.stiffness * phi;
        }
    }

    pub(crate) fn step_lift(&mut self, h: f64) {
        if let Some(l) = &mut self.lift {
            l.step(h);
        }
    }

    /// Spring energy of the palm's deflection, plus the link's kinetic energy and the joint
    /// spring's energy for the revolute arm (J).
    pub(crate) fn spring_energy(&self) -> f64 {
        let e = self.deflection;
        let mut s = 0.0;
        for r in 0..3 {
            for c in 0..3 {
                s += e[r] * self.k[r][c] * e[c];
            }
        }
        let link = self
            .joint
            .as_ref()
            .map_or(0.0, |j| 0.5 * j.inertia * j.rate * j.rate);
        0.5 * s + link
    }

    /// Per-DOF bounds of `M^-1 K` and `M^-1 C` from the rest spring (see world.rs).
    pub(crate) fn stiffness_trace(&self) -> (f64, f64) {
        // Gershgorin on M^-1/2 K M^-1/2 (mass m for x, y; inertia I for theta).
        let mass = [self.palm.mass, self.palm.mass, self.palm.inertia];
        let row = |r: usize| {
            (0..3)
                .map(|j| self.k[r][j].abs() / (mass[r] * mass[j]).sqrt())
                .sum::<f64>()
        };
        let (m, i) = (self.palm.mass, self.palm.inertia);
        // The link is a further body on the same spring: add its rotational bound (a sum of
        // bounds stays an upper bound of the coupled pair).
        let (kl, cl) = self.joint.as_ref().map_or((0.0, 0.0), |j| {
            (
                (j.k_link + j.stiffness) / j.inertia,
                (j.c_link + j.friction) / j.inertia,
            )
        });
        (
            row(0).max(row(1)).max(row(2)) + kl,
            (self.c[0] / m).max(self.c[1] / m).max(self.c[2] / i) + cl,
        )
    }

    pub(crate) fn hash_into(&self, h: &mut blake3::Hasher) {
        self.palm.hash_into(h);
        if let Some(l) = &self.lift {
            h.update(&l.height.to_bits().to_le_bytes());
        }
        if let Some(j) = &self.joint {
            h.update(&j.angle.to_bits().to_le_bytes());
            h.update(&j.rate.to_bits().to_le_bytes());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_acceleration_limited_axis_ramps_its_speed_and_stops_at_its_setpoint() {
        let cfg = LiftConfig {
            max_accel: Some(0.5),
            ..LiftConfig::default()
        };
        let mut l = Lift::new(&cfg);
        l.command = 0.75;
        let h = 1e-3;
        let (mut prev, mut top) = (0.0f64, 0.0f64);
        for _ in 0..3000 {
            l.step(h);
            assert!(
                (l.rate - prev).abs() <= 0.5 * h * (1.0 + 1e-4),
                "{} -> {}",
                prev,
                l.rate
            );
            assert!(l.height <= 0.75 + 1e-9, "overshoot {}", l.height);
            prev = l.rate;
            top = top.max(l.rate);
        }
        assert!((l.height - 0.75).abs() < 1e-4, "{}", l.height);
        assert!(top > 0.09 && top <= 0.1, "{top}");
        // Without the limit the speed steps to its maximum at once (the fork's model).
        let mut l = Lift::new(&LiftConfig::default());
        l.command = 0.75;
        l.step(h);
        assert!((l.rate - 0.1).abs() < 1e-9, "{}", l.rate);
    }
}
