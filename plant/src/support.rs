//! The supports an object rests on before it is lifted (stands, the ground) and the object's
//! vertical motion in a world that has them; the model is [`SupportConfig`]'s.
//!
//! Guarantees: while a support is under the object and its grasps carry less than its weight
//! `W`, it rests at the support's top with `R = W - sum Fz_i >= 0` (the vertical balance is
//! exact); it lifts off only when they carry more, and lands (inelastically) back on the
//! support. Its friction on the resting object never exceeds `mu R` (force and yaw moment
//! over the radius of gyration in one cone). Without a support under it, nothing but the
//! grasps holds it up. A fork under a board counts among the grasps (its load is in `sum Fz_i`).

use crate::config::{Footprint, ObjectConfig, SupportConfig, SupportKind, WorldConfig};
use crate::math::wrap_angle;
use crate::object::Object;

/// The supports and the object's vertical state.
#[derive(Clone, Debug)]
pub(crate) struct Supports {
    supports: Vec<SupportConfig>,
    footprint: Footprint,
    /// Stick stiffness (N/m) and damping (N s/m) of the support's friction element.
    k: f64,
    c: f64,
    /// Elevation of the object's underside (m, the supports' heights' frame).
    pub(crate) z: f64,
    /// Its rate (m/s).
    pub(crate) vz: f64,
    /// It rests on a support this substep.
    pub(crate) resting: bool,
    /// The highest support under it now, if any: its height and friction coefficient.
    pub(crate) under: Option<(f64, f64)>,
    /// Height of the support it last rested on (m).
    pub(crate) last_level: f64,
    /// The support's reaction `R` (N).
    pub(crate) reaction: f64,
    /// The grasps' summed vertical load on it this substep (N).
    pub(crate) carried: f64,
    /// The support's friction on it `(Fx, Fy, Mz)` (world; N, N, N m).
    pub(crate) friction: [f64; 3],
    /// The friction element's anchor `(x, y, phi)` while it rests.
    anchor: Option<[f64; 3]>,
    /// How long no grasp pressed on it while it did not rest (s).
    pub(crate) free_for: f64,
    /// Its elevation when the last such time began (m).
    fall_from: f64,
}

/// A fall shorter than this onto a support is a set-down, not a drop (m). Ours: a palm
/// opening a few millimetres above the stands lets the object settle on them.
pub const SET_DOWN_HEIGHT: f64 = 0.005;

impl Supports {
    /// The supports of `cfg` (none: the world has none, or no object to rest on them). The
    /// object starts resting on the highest support under it.
    pub(crate) fn new(cfg: &WorldConfig, obj: &Object) -> Option<Self> {
        if cfg.supports.is_empty() {
            return None;
        }
        let footprint = match cfg.object.as_ref()? {
            ObjectConfig::Box(b) => Footprint::Rect([0.5 * b.size[0], 0.5 * b.size[1]]),
            ObjectConfig::Board(b) => Footprint::Rect([0.5 * b.length, 0.5 * b.width]),
            ObjectConfig::Table(t) => Footprint::Disc(t.radius),
            ObjectConfig::Wall(_) => return None,
        };
        let mut s = Supports {
            supports: cfg.supports.clone(),
            footprint,
            k: cfg.contact.tangential_stiffness,
            c: cfg.contact.tangential_damping,
            z: 0.0,
            vz: 0.0,
            resting: true,
            under: None,
            last_level: 0.0,
            reaction: obj.weight,
            carried: 0.0,
            friction: [0.0; 3],
            anchor: None,
            free_for: 0.0,
            fall_from: 0.0,
        };
        s.under = s.support_under(obj);
        // Validated: every stand is under the object at the start, and ground is everywhere.
        let level = s.under.map_or(0.0, |u| u.0);
        s.z = level;
        s.last_level = level;
        Some(s)
    }

    /// The highest support under the object now: its height and friction coefficient.
    fn support_under(&self, obj: &Object) -> Option<(f64, f64)> {
        let pose = [obj.pos[0], obj.pos[1], obj.phi];
        let mut best: Option<(f64, f64)> = None;
        for s in &self.supports {
            let under = match s.kind {
                SupportKind::Ground => true,
                SupportKind::Stands => s.points.iter().any(|q| self.footprint.covers(pose, *q)),
            };
            if under && best.is_none_or(|b| s.height > b.0) {
                best = Some((s.height, s.friction));
            }
        }
        best
    }

    /// Height of the underside above the support under it, else above the one it last
    /// rested on (m).
    pub(crate) fn height(&self) -> f64 {
        self.z - self.under.map_or(self.last_level, |u| u.0)
    }

    /// One substep: with the grasps' summed vertical load `carried` (N) on the object, find
    /// the support's reaction, apply its friction to the object's planar forces (before the
    /// object integrates), and integrate the vertical motion (semi-implicit Euler).
    pub(crate) fn step(&mut self, obj: &mut Object, carried: f64, h: f64) {
        let w = obj.weight;
        self.carried = carried;
        self.under = self.support_under(obj);
        let level = self.under.map(|u| u.0);
        match level {
            Some(l) if self.z <= l && carried <= w => {
                self.z = l;
                self.vz = 0.0;
                self.resting = true;
            }
            _ => {
                self.vz += (carried - w) / obj.mass * h;
                self.z += self.vz * h;
                self.resting = false;
                if let Some(l) = level
                    && self.z <= l
                {
                    // Lands on the support (inelastic).
                    self.z = l;
                    self.vz = 0.0;
                    self.resting = true;
                }
            }
        }
        if self.resting {
            self.last_level = self.z;
        }
        self.reaction = if self.resting {
            (w - carried).max(0.0)
        } else {
            0.0
        };
        self.apply_friction(obj);
    }

    /// After a substep: whether the object fell. `pressed`: some grasp pressed on it. It
    /// fell when nothing carried it (no support under it at rest, no grasp pressing) for
    /// longer than `lost_time`, or when it landed on a support from higher than
    /// [`SET_DOWN_HEIGHT`] with no grasp pressing.
    pub(crate) fn track_fall(
        &mut self,
        pressed: bool,
        h: f64,
        lost_time: f64,
    ) -> Option<crate::failure::DropCause> {
        let fell = |s: &Self| crate::failure::DropCause::Fell {
            height: s.fall_from - s.under.map_or(s.last_level, |u| u.0),
            support_under: s.under.is_some(),
        };
        if pressed || self.resting {
            let landed = self.resting && !pressed && self.free_for > 0.0;
            let cause = (landed && self.fall_from - self.z > SET_DOWN_HEIGHT).then(|| fell(self));
            self.free_for = 0.0;
            return cause;
        }
        if self.free_for == 0.0 {
            self.fall_from = self.z;
        }
        self.free_for += h;
        (self.free_for > lost_time).then(|| fell(self))
    }

    /// The support's Coulomb friction on the resting object as an elastic-slip element at its
    /// centre: the yaw is a displacement at the radius of gyration, in the same cone.
    fn apply_friction(&mut self, obj: &mut Object) {
        let mu = self.under.map_or(0.0, |u| u.1);
        if !self.resting {
            self.anchor = None;
            self.friction = [0.0; 3];
            return;
        }
        let rho = (obj.inertia / obj.mass).sqrt();
        let a = *self.anchor.get_or_insert([obj.pos[0], obj.pos[1], obj.phi]);
        let d = [
            obj.pos[0] - a[0],
            obj.pos[1] - a[1],
            rho * wrap_angle(obj.phi - a[2]),
        ];
        let v = [obj.vel[0], obj.vel[1], rho * obj.omega];
        let mut f = [0.0; 3];
        for j in 0..3 {
            f[j] = -self.k * d[j] - self.c * v[j];
        }
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        let cap = mu * self.reaction;
        if norm > cap {
            let sc = if norm > 0.0 { cap / norm } else { 0.0 };
            for fj in &mut f {
                *fj *= sc;
            }
            // The anchor slides so that the spring alone holds the capped force.
            self.anchor = Some([
                obj.pos[0] + f[0] / self.k,
                obj.pos[1] + f[1] / self.k,
                obj.phi + f[2] / (self.k * rho),
            ]);
        }
        obj.force = [obj.force[0] + f[0], obj.force[1] + f[1]];
        obj.torque += rho * f[2];
        self.friction = [f[0], f[1], rho * f[2]];
    }

    /// Upper bounds of the friction element's `k / m` and `c / m` (linear and yaw alike: its
    /// yaw stiffness is `k rho^2` over `I = m rho^2`), for the substep estimate.
    pub(crate) fn stability_bounds(&self, obj: &Object) -> (f64, f64) {
        (self.k / obj.mass, self.c / obj.mass)
    }

    pub(crate) fn hash_into(&self, h: &mut blake3::Hasher) {
        for v in [self.z, self.vz, self.free_for, self.fall_from] {
            h.update(&v.to_bits().to_le_bytes());
        }
        if let Some(a) = self.anchor {
            for v in a {
                h.update(&v.to_bits().to_le_bytes());
            }
        }
        h.update(&[u8::from(self.resting)]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{BoxConfig, ObjectConfig};

    fn setup(points: Vec<[f64; 2]>, kind: SupportKind) -> (Supports, Object) {
        let mut cfg = crate::paper::exp1(1);
        cfg.object = Some(ObjectConfig::Box(BoxConfig::paper([0.0; 3])));
        cfg.supports = vec![SupportConfig {
            kind,
            points,
            height: 0.5,
            friction: 0.4,
        }];
        let obj = Object::new(cfg.object.as_ref(), cfg.gravity);
        (Supports::new(&cfg, &obj).expect("supports"), obj)
    }

    #[test]
    fn the_support_takes_what_the_grasps_do_not_and_lets_go_above_the_weight() {
        let (mut s, mut o) = setup(vec![[0.1, 0.1], [-0.1, -0.1]], SupportKind::Stands);
        assert_eq!(s.z, 0.5);
        s.step(&mut o, 10.0, 1e-3);
        assert!(s.resting && (s.reaction - 15.0).abs() < 1e-12);
        s.step(&mut o, 30.0, 1e-3);
        assert!(!s.resting && s.reaction == 0.0 && s.z > 0.5, "{s:?}");
        // Released: it falls back and lands on the stands.
        for _ in 0..100 {
            s.step(&mut o, 0.0, 1e-3);
        }
        assert!(s.resting && s.z == 0.5 && s.reaction == o.weight);
    }

    #[test]
    fn friction_stays_in_the_cone_and_stands_left_behind_carry_nothing() {
        let (mut s, mut o) = setup(vec![[0.1, 0.0]], SupportKind::Stands);
        s.step(&mut o, 0.0, 1e-3);
        // Pulled 1 cm sideways: the stick spring wants 200 N, the cone allows 0.4 W.
        o.pos = [0.01, 0.0];
        o.force = [0.0; 2];
        s.step(&mut o, 0.0, 1e-3);
        let f = s.friction;
        assert!((f[0] + 0.4 * o.weight).abs() < 1e-9 && f[1] == 0.0, "{f:?}");
        // Moved off its only stand: nothing under it, it falls.
        o.pos = [1.0, 0.0];
        s.step(&mut o, 0.0, 1e-3);
        assert!(s.under.is_none() && !s.resting && s.vz < 0.0);
        assert_eq!(s.friction, [0.0; 3]);
    }
}
