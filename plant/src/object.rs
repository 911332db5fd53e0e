//! The carried object as a planar rigid body: the box, the board (whose bending is in
//! [`crate::board`]), the round table top (a uniform disc held at its rim), or a fixed wall. Its weight acts out of plane and is carried by the
//! contacts' friction (see [`crate::contact`]); in plane it moves under the contact forces.
//!
//! Object frame: origin at the centre of the footprint, x along its length (`size[0]`).
//!
//! A world without object (a team marching in formation) holds an absent one: no weight, no
//! extent, and `gone` from the start, so no contact, failure check or collision ever sees it.

use crate::board::BoardModel;
use crate::config::{Face, ObjectConfig};
use crate::math::{V2, add, advance_sc, cross, dot, omega_cross, rot_sc, scale, sub, wrap_angle};

#[derive(Clone, Debug)]
pub(crate) enum Shape {
    Box,
    Board(BoardModel),
    Wall,
    /// A uniform disc of radius `half[0]`.
    Table,
    /// No object in the world.
    Absent,
}

#[derive(Clone, Debug)]
pub(crate) struct Object {
    pub(crate) shape: Shape,
    pub(crate) pos: V2,
    pub(crate) phi: f64,
    pub(crate) vel: V2,
    pub(crate) omega: f64,
    pub(crate) mass: f64,
    pub(crate) inertia: f64,
    pub(crate) weight: f64,
    pub(crate) friction: f64,
    pub(crate) crush_limit: f64,
    /// Footprint half sizes (m); for a wall, (0, half length).
    pub(crate) half: V2,
    pub(crate) force: V2,
    pub(crate) torque: f64,
    /// Fell to the floor or broke: no more contacts, no more motion.
    pub(crate) gone: bool,
    /// sin and cos of `phi`, kept current.
    pub(crate) sc: [f64; 2],
    /// Updates of `sc` since its last exact evaluation ([`advance_sc`]).
    pub(crate) sc_age: u32,
}

impl Object {
    pub(crate) fn new(cfg: Option<&ObjectConfig>, g: f64) -> Self {
        let base = |shape, pose: [f64; 3], size: [f64; 2], weight: f64, friction, crush_limit| {
            let mass = weight / g;
            Object {
                shape,
                pos: [pose[0], pose[1]],
                phi: pose[2],
                vel: [0.0; 2],
                omega: 0.0,
                mass,
                inertia: mass * (size[0] * size[0] + size[1] * size[1]) / 12.0,
                weight,
                friction,
                crush_limit,
                half: [0.5 * size[0], 0.5 * size[1]],
                force: [0.0; 2],
                torque: 0.0,
                gone: false,
                sc: [pose[2].sin(), pose[2].cos()],
                sc_age: 0,
            }
        };
        match cfg {
            None => Object {
                mass: f64::INFINITY,
                inertia: f64::INFINITY,
                gone: true,
                ..base(Shape::Absent, [0.0; 3], [0.0; 2], 0.0, 0.0, f64::INFINITY)
            },
            Some(ObjectConfig::Box(b)) => base(
                Shape::Box,
                b.initial_pose,
                [b.size[0], b.size[1]],
                b.weight,
                b.friction,
                b.crush_limit,
            ),
            Some(ObjectConfig::Board(b)) => base(
                Shape::Board(BoardModel::new(b)),
                b.initial_pose,
                [b.length, b.width],
                b.weight,
                b.friction,
                b.crush_limit,
            ),
            Some(ObjectConfig::Table(t)) => {
                let mut o = base(
                    Shape::Table,
                    t.initial_pose,
                    [2.0 * t.radius, 2.0 * t.radius],
                    t.weight,
                    t.friction,
                    t.crush_limit,
                );
                // A uniform disc: m r^2 / 2 about its centre.
                o.inertia = 0.5 * o.mass * t.radius * t.radius;
                o
            }
            Some(ObjectConfig::Wall(w)) => Object {
                mass: f64::INFINITY,
                inertia: f64::INFINITY,
                weight: 0.0,
                crush_limit: f64::INFINITY,
                half: [0.0, 0.5 * w.length],
                ..base(
                    Shape::Wall,
                    w.pose,
                    [0.0, w.length],
                    0.0,
                    w.friction,
                    f64::INFINITY,
                )
            },
        }
    }

    pub(crate) fn is_wall(&self) -> bool {
        matches!(self.shape, Shape::Wall)
    }

    /// The table's radius, for a round table top.
    pub(crate) fn radius(&self) -> Option<f64> {
        matches!(self.shape, Shape::Table).then_some(self.half[0])
    }

    /// World centre, outward unit normal and half length of a face.
    pub(crate) fn face(&self, face: Face) -> (V2, V2, f64) {
        let (c, n, hl) = if self.is_wall() {
            ([0.0, 0.0], [1.0, 0.0], self.half[1])
        } else {
            match face {
                Face::PlusX => ([self.half[0], 0.0], [1.0, 0.0], self.half[1]),
                Face::MinusX => ([-self.half[0], 0.0], [-1.0, 0.0], self.half[1]),
                Face::PlusY => ([0.0, self.half[1]], [0.0, 1.0], self.half[0]),
                Face::MinusY => ([0.0, -self.half[1]], [0.0, -1.0], self.half[0]),
            }
        };
        let [s, co] = self.sc;
        (add(self.pos, rot_sc(s, co, c)), rot_sc(s, co, n), hl)
    }

    /// The object's thickness through `face`, from it to the opposite face (m); a wall's is
    /// unbounded.
    pub(crate) fn depth(&self, face: Face) -> f64 {
        match (&self.shape, face) {
            (Shape::Wall, _) => f64::INFINITY,
            (_, Face::PlusX | Face::MinusX) => 2.0 * self.half[0],
            (_, Face::PlusY | Face::MinusY) => 2.0 * self.half[1],
        }
    }

    /// A world point in the object frame.
    pub(crate) fn to_local(&self, p: V2) -> V2 {
        rot_sc(-self.sc[0], self.sc[1], sub(p, self.pos))
    }

    pub(crate) fn point_velocity(&self, p: V2) -> V2 {
        add(self.vel, omega_cross(self.omega, sub(p, self.pos)))
    }

    pub(crate) fn apply(&mut self, f: V2, p: V2) {
        self.force = add(self.force, f);
        self.torque += cross(sub(p, self.pos), f);
    }

    pub(crate) fn integrate(&mut self, h: f64) {
        if !self.is_wall() && !self.gone {
            self.vel = add(self.vel, scale(self.force, h / self.mass));
            self.omega += self.torque * h / self.inertia;
            self.pos = add(self.pos, scale(self.vel, h));
            let d = self.omega * h;
            self.phi = wrap_angle(self.phi + d);
            advance_sc(&mut self.sc, &mut self.sc_age, d, self.phi);
        }
        self.force = [0.0; 2];
        self.torque = 0.0;
    }

    pub(crate) fn kinetic_energy(&self) -> f64 {
        if self.is_wall() || matches!(self.shape, Shape::Absent) {
            0.0
        } else {
            0.5 * self.mass * dot(self.vel, self.vel) + 0.5 * self.inertia * self.omega * self.omega
        }
    }

    pub(crate) fn hash_into(&self, h: &mut blake3::Hasher) {
        for v in [
            self.pos[0],
            self.pos[1],
            self.phi,
            self.vel[0],
            self.vel[1],
            self.omega,
        ] {
            h.update(&v.to_bits().to_le_bytes());
        }
        h.update(&[self.gone as u8]);
    }
}
