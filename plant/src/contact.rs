//! Palm-to-face line contacts (penalty model) with friction that also carries the weight.
//! A palm on a round table top's rim touches it at one point ([`Contact::press_rim`]); the
//! friction and the weight are the same as on a face, along the rim's arc.
//!
//! Normal: two unilateral spring-dampers at the ends of the palm's contact line (half width
//! `w / 2`): `N_k = max(0, k_n d_k + c_n d_k')` while the end `k` penetrates the face by
//! `d_k > 0` within the face's extent. Their sum is the normal force `N`, their difference the
//! moment, which therefore obeys `|M| <= N w / 2`; beyond it one end lifts off and the palm
//! rolls about the other edge (reported as `edge`).
//!
//! Friction: one elastic-slip element at the palm centre. Its in-plane tangential force
//! `Ft = k_t (s - s0) + c_t s'` (anchor `s0` on the face) and the contact's vertical weight share
//! `Fz` must satisfy `sqrt(Ft^2 + Fz^2) <= mu N`; if not, both are scaled back to the cone
//! (radial return), the anchor slides (in-plane slip) and the unsupported part of the share
//! accelerates the object's end downward: `z'' = g (share - Fz) / share_full` (vertical slip),
//! which kinetic friction decelerates again once the cone has margin. Slip accumulates.

use crate::config::{ContactConfig, Face};
use crate::effector::PalmBody;
use crate::math::{V2, add, cross, dot, norm, scale, sub};
use crate::object::Object;

/// What of the object a contact presses on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Hold {
    Face(Face),
    /// A round table top's rim, wherever the palm meets it.
    Rim,
}

/// The geometry of a contact this substep, for its friction element.
struct Touch {
    /// Unit tangent of the surface under the palm centre (world).
    t: V2,
    /// The palm centre's coordinate along the surface (m).
    s: f64,
    /// The surface point under the palm centre (world).
    q: V2,
    /// The surface's length when it closes on itself (a rim), for wrapping `s`.
    period: Option<f64>,
    /// The normal forces on the object and their moment about the palm centre.
    f_obj: V2,
    moment: f64,
}

#[derive(Clone, Debug, Default)]
pub(crate) struct Contact {
    /// What it presses on; none for a support from below or a robot without effector.
    pub(crate) hold: Option<Hold>,
    anchor: f64,
    anchored: bool,
    pub(crate) slip_t: f64,
    pub(crate) slip_z: f64,
    vz: f64,
    pub(crate) lost_for: f64,
    pub(crate) established: bool,
    pub(crate) ends: [f64; 2],
    pen: [f64; 2],
    stretch: f64,
    pub(crate) ft: f64,
    pub(crate) fz: f64,
    pub(crate) share: f64,
    pub(crate) moment: f64,
    pub(crate) tilt_sc: [f64; 2],
    pub(crate) needed: f64,
    pub(crate) capacity: f64,
    pub(crate) sliding: bool,
    /// Force applied by the palm on the object (world).
    pub(crate) force_on_object: V2,
    /// Vertical stick anchor: the palm's height above the object when it stuck (m).
    z_anchor: f64,
    z_stretch: f64,
}

impl Contact {
    pub(crate) fn new(hold: Option<Hold>) -> Self {
        Contact {
            hold,
            ..Default::default()
        }
    }

    /// Whether it presses on the object (a face or a rim; not a support from below).
    pub(crate) fn presses(&self) -> bool {
        self.hold.is_some()
    }

    pub(crate) fn normal(&self) -> f64 {
        self.ends[0] + self.ends[1]
    }

    /// Palm-to-face angle (rad).
    pub(crate) fn tilt(&self) -> f64 {
        let [s, c] = self.tilt_sc;
        // Both vectors are unit length, so the angle is asin(s) while c > 0; its series to
        // s^5 is exact to double precision below |s| = 0.01 (next term 5 s^7 / 112 < 5e-16)
        // and spares the atan2 in the common, nearly aligned case.
        if c > 0.0 && s.abs() < 0.01 {
            let s2 = s * s;
            s * (1.0 + s2 * (1.0 / 6.0 + s2 * 3.0 / 40.0))
        } else {
            s.atan2(c)
        }
    }

    pub(crate) fn slip(&self) -> f64 {
        self.slip_t + self.slip_z
    }

    /// Compute and apply this substep's contact forces. `share`: the weight share (N) this
    /// contact must hold now; `share_full`: the same at full lift (sets the end's mass).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn compute(
        &mut self,
        palm: &mut PalmBody,
        obj: &mut Object,
        cfg: &ContactConfig,
        share: f64,
        share_full: f64,
        g: f64,
        h: f64,
    ) {
        let Some(touch) = self.touch(palm, obj, cfg) else {
            return;
        };
        let Touch {
            t,
            s,
            q,
            period,
            mut f_obj,
            mut moment,
        } = touch;
        let normal = self.normal();
        self.share = share;
        self.sliding = false;
        if normal > 0.0 {
            if !self.anchored {
                self.anchor = s;
                self.anchored = true;
            }
            // On a rim the coordinate is an arc length: differences wrap with the angle.
            let wrap = |d: f64| match period {
                Some(p) => d - p * (d / p).round(),
                None => d,
            };
            let vt = dot(sub(palm.point_velocity(palm.pos), obj.point_velocity(q)), t);
            let trial =
                cfg.tangential_stiffness * wrap(s - self.anchor) + cfg.tangential_damping * vt;
            let cap = obj.friction * normal;
            let needed = (trial * trial + share * share).sqrt();
            let mut ft = trial;
            if needed > cap {
                let sc = cap / needed;
                ft = trial * sc;
                let new_anchor = s - ft / cfg.tangential_stiffness;
                self.slip_t += wrap(new_anchor - self.anchor).abs();
                self.anchor = new_anchor;
                self.sliding = true;
            }
            self.stretch = wrap(s - self.anchor);
            self.needed = needed;
            self.capacity = cap;
            self.ft = ft;
            let f = scale(t, ft);
            obj.apply(f, q);
            palm.apply(scale(f, -1.0), q);
            f_obj = add(f_obj, f);
            moment += cross(sub(q, palm.pos), f);
            let available = (cap * cap - ft * ft).max(0.0).sqrt();
            self.vertical(share.abs(), share_full.abs(), available, g, h);
        } else {
            self.anchored = false;
            self.stretch = 0.0;
            self.ft = 0.0;
            self.needed = share.abs();
            self.capacity = 0.0;
            self.vertical(share.abs(), share_full.abs(), 0.0, g, h);
        }
        self.moment = moment;
        self.force_on_object = f_obj;
    }

    /// [`compute`](Self::compute) in a world with supports: the vertical load is not a share
    /// of the weight but a stiff vertical spring-damper between the palm and the object
    /// (`Fz = k_t (dz - dz0) + c_v dz'`, `dz` the palm's axis height `lift` over the object's
    /// underside `obj_z`, `dz0` its value when the contact closed; the tangential element's
    /// stiffness, `vertical_damping`), in the same friction cone as the in-plane force (radial return:
    /// both anchors slide). Returns `Fz`, the vertical force on the object (up positive).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn compute_carrying(
        &mut self,
        palm: &mut PalmBody,
        obj: &mut Object,
        cfg: &ContactConfig,
        lift: f64,
        lift_rate: f64,
        obj_z: f64,
        obj_vz: f64,
    ) -> f64 {
        let Some(touch) = self.touch(palm, obj, cfg) else {
            return 0.0;
        };
        let Touch {
            t,
            s,
            q,
            period,
            mut f_obj,
            mut moment,
        } = touch;
        let normal = self.normal();
        let dz = lift - obj_z;
        self.sliding = false;
        if normal > 0.0 {
            if !self.anchored {
                self.anchor = s;
                self.z_anchor = dz;
                self.anchored = true;
            }
            let wrap = |d: f64| match period {
                Some(p) => d - p * (d / p).round(),
                None => d,
            };
            let vt = dot(sub(palm.point_velocity(palm.pos), obj.point_velocity(q)), t);
            let (k, c) = (cfg.tangential_stiffness, cfg.tangential_damping);
            let trial = k * wrap(s - self.anchor) + c * vt;
            let trial_z = k * (dz - self.z_anchor) + cfg.vertical_damping * (lift_rate - obj_vz);
            let cap = obj.friction * normal;
            let needed = trial.hypot(trial_z);
            let (mut ft, mut fz) = (trial, trial_z);
            if needed > cap {
                let sc = cap / needed;
                ft *= sc;
                fz *= sc;
                let new_anchor = s - ft / k;
                self.slip_t += wrap(new_anchor - self.anchor).abs();
                self.anchor = new_anchor;
                let new_z = dz - fz / k;
                self.slip_z += (new_z - self.z_anchor).abs();
                self.z_anchor = new_z;
                self.sliding = true;
            }
            self.stretch = wrap(s - self.anchor);
            self.z_stretch = dz - self.z_anchor;
            self.needed = needed;
            self.capacity = cap;
            self.ft = ft;
            self.fz = fz;
            let f = scale(t, ft);
            obj.apply(f, q);
            palm.apply(scale(f, -1.0), q);
            f_obj = add(f_obj, f);
            moment += cross(sub(q, palm.pos), f);
        } else {
            self.anchored = false;
            self.stretch = 0.0;
            self.z_stretch = 0.0;
            self.ft = 0.0;
            self.fz = 0.0;
            self.needed = 0.0;
            self.capacity = 0.0;
        }
        self.share = self.fz;
        self.moment = moment;
        self.force_on_object = f_obj;
        self.fz
    }

    /// A fork-lift's palm under a board in a world with supports: a stiff unilateral
    /// vertical spring-damper (`contact.tangential_stiffness`, `contact.vertical_damping`)
    /// between its top, at the axis height `lift` (m, the supports' frame), and the board's
    /// underside above it, in series with the board's own bending there. `beam`: the board's
    /// stiffness at the fork (N/m) and its sag there on its ends alone under the weight the
    /// grasps and the fork carry (m, down positive), [`crate::board`]'s beam; `obj_z` is the
    /// underside at the
    /// ends (the rigid vertical state). Penetration `d = lift - obj_z + sag`;
    /// `Fz = max(0, k d + c d')` while `d > 0`, else nothing (it pushes up, never pulls; no
    /// anchor: the fork has no friction, in plane or vertical), with `k` and `c` the series
    /// of the contact's and the beam's (the damper scaled with the stiffness, so its time
    /// constant is the contact's). Statically `Fz` is the beam's middle reaction for the
    /// support's displacement `lift - obj_z`. None for `beam`: the palm is not under the
    /// board. Returns `Fz` (up positive).
    pub(crate) fn support_from_below(
        &mut self,
        cfg: &ContactConfig,
        beam: Option<(f64, f64)>,
        lift: f64,
        lift_rate: f64,
        obj_z: f64,
        obj_vz: f64,
    ) -> f64 {
        self.fz = 0.0;
        self.z_stretch = 0.0;
        if let Some((kb, sag)) = beam {
            let kt = cfg.tangential_stiffness;
            let d = lift - obj_z + sag;
            if d > 0.0 {
                let k = kt * kb / (kt + kb);
                let c = cfg.vertical_damping * k / kt;
                self.fz = (k * d + c * (lift_rate - obj_vz)).max(0.0);
                // The contact's own compression (its share of the series spring's energy).
                self.z_stretch = self.fz / kt;
            }
        }
        self.share = self.fz;
        self.fz
    }

    /// The palm's press on what it holds (its face or the rim), none when it holds nothing.
    fn touch(
        &mut self,
        palm: &mut PalmBody,
        obj: &mut Object,
        cfg: &ContactConfig,
    ) -> Option<Touch> {
        Some(match self.hold? {
            Hold::Face(face) => self.press_face(palm, obj, cfg, face),
            Hold::Rim => {
                let r = obj.radius().expect("a rim grasp holds a table (validated)");
                self.press_rim(palm, obj, cfg, r)
            }
        })
    }

    /// A flat face: the palm line's two ends press where they penetrate it.
    fn press_face(
        &mut self,
        palm: &mut PalmBody,
        obj: &mut Object,
        cfg: &ContactConfig,
        face: Face,
    ) -> Touch {
        let (fc, n, hl) = obj.face(face);
        // A palm deeper in than the object is thick is beyond its far face (a palm that
        // started away from it): no contact.
        let depth = obj.depth(face);
        let t = [-n[1], n[0]];
        let tp = palm.tangent();
        let np = [-tp[1], tp[0]];
        let into = scale(n, -1.0);
        // Sine and cosine of the palm-to-face angle; the angle itself only when reported.
        self.tilt_sc = [cross(np, into), dot(np, into)];
        let mut moment = 0.0;
        let mut f_obj = [0.0; 2];
        for (k, sgn) in [-1.0f64, 1.0].into_iter().enumerate() {
            let e = add(palm.pos, scale(tp, sgn * palm.half_width));
            let rel = sub(e, fc);
            let pen = -dot(rel, n);
            let on_face = pen > 0.0 && pen < depth && dot(rel, t).abs() <= hl;
            let nk = if on_face {
                let v_rel = sub(palm.point_velocity(e), obj.point_velocity(e));
                (cfg.normal_stiffness * pen - cfg.normal_damping * dot(v_rel, n)).max(0.0)
            } else {
                0.0
            };
            self.pen[k] = if on_face { pen } else { 0.0 };
            self.ends[k] = nk;
            if nk > 0.0 {
                let f = scale(n, -nk);
                obj.apply(f, e);
                palm.apply(scale(f, -1.0), e);
                f_obj = add(f_obj, f);
                moment += cross(sub(e, palm.pos), f);
            }
        }
        let s = dot(sub(palm.pos, fc), t);
        Touch {
            t,
            s,
            q: add(fc, scale(t, s)),
            period: None,
            f_obj,
            moment,
        }
    }

    /// A disc's rim: the palm line touches it at one point, the palm's point nearest the
    /// centre, with one spring-damper; `ends` splits its force onto the line's ends as a beam
    /// would (so `|M| <= N w / 2` holds as on a face, and the contact is at an edge when the
    /// point reaches one end). The friction element ties the palm centre to the rim under it
    /// by arc length.
    fn press_rim(
        &mut self,
        palm: &mut PalmBody,
        obj: &mut Object,
        cfg: &ContactConfig,
        r: f64,
    ) -> Touch {
        let c = obj.pos;
        let tp = palm.tangent();
        let np = [-tp[1], tp[0]];
        let hw = palm.half_width;
        let to_c = sub(c, palm.pos);
        let u = dot(to_c, tp).clamp(-hw, hw);
        let e = add(palm.pos, scale(tp, u));
        let rel = sub(e, c);
        let d = norm(rel);
        // Outward normal at the contact (the palm's own when it sits on the centre).
        let n = if d > 0.0 {
            scale(rel, 1.0 / d)
        } else {
            scale(np, -1.0)
        };
        let into = scale(n, -1.0);
        self.tilt_sc = [cross(np, into), dot(np, into)];
        let pen = r - d;
        // Only the palm's front presses: a centre behind the palm line is no contact.
        let on_rim = pen > 0.0 && dot(to_c, np) > 0.0;
        let nk = if on_rim {
            let v_rel = sub(palm.point_velocity(e), obj.point_velocity(e));
            (cfg.normal_stiffness * pen - cfg.normal_damping * dot(v_rel, n)).max(0.0)
        } else {
            0.0
        };
        self.pen = [if on_rim { pen } else { 0.0 }, 0.0];
        let lever = if hw > 0.0 { 0.5 * u / hw } else { 0.0 };
        self.ends = [nk * (0.5 - lever), nk * (0.5 + lever)];
        let mut moment = 0.0;
        let mut f_obj = [0.0; 2];
        if nk > 0.0 {
            let f = scale(n, -nk);
            obj.apply(f, e);
            palm.apply(scale(f, -1.0), e);
            f_obj = f;
            moment = cross(sub(e, palm.pos), f);
        }
        // Arc-length coordinate of the palm centre on the rim, in the table's frame.
        let m = {
            let v = sub(palm.pos, c);
            let l = norm(v);
            if l > 0.0 { scale(v, 1.0 / l) } else { n }
        };
        let local = obj.to_local(add(c, m));
        Touch {
            t: [-m[1], m[0]],
            s: r * local[1].atan2(local[0]),
            q: add(c, scale(m, r)),
            period: Some(core::f64::consts::TAU * r),
            f_obj,
            moment,
        }
    }

    /// Vertical slip of the object's end at this contact.
    fn vertical(&mut self, share: f64, share_full: f64, available: f64, g: f64, h: f64) {
        if share <= 0.0 || share_full <= 0.0 {
            self.fz = 0.0;
            self.vz = 0.0;
            return;
        }
        if self.vz > 0.0 || available < share {
            // Kinetic friction at its capacity: net downward force share - available.
            self.vz = (self.vz + g * (share - available) / share_full * h).max(0.0);
            self.fz = available.min(share);
            self.sliding = true;
        } else {
            self.fz = share;
        }
        self.slip_z += self.vz * h;
    }

    pub(crate) fn spring_energy(&self, cfg: &ContactConfig) -> f64 {
        0.5 * cfg.normal_stiffness * (self.pen[0] * self.pen[0] + self.pen[1] * self.pen[1])
            + 0.5 * cfg.tangential_stiffness * self.stretch * self.stretch
            + 0.5 * cfg.tangential_stiffness * self.z_stretch * self.z_stretch
    }

    /// Drop all contact state (object gone).
    pub(crate) fn release(&mut self) {
        self.anchored = false;
        self.ends = [0.0; 2];
        self.pen = [0.0; 2];
        self.stretch = 0.0;
        self.z_stretch = 0.0;
        self.ft = 0.0;
        self.fz = 0.0;
        self.moment = 0.0;
        self.force_on_object = [0.0; 2];
    }

    pub(crate) fn hash_into(&self, h: &mut blake3::Hasher) {
        for v in [
            self.anchor,
            self.slip_t,
            self.slip_z,
            self.vz,
            self.lost_for,
        ] {
            h.update(&v.to_bits().to_le_bytes());
        }
    }

    /// The vertical element's state, hashed in worlds with supports only (it does not exist
    /// in the others).
    pub(crate) fn hash_vertical_into(&self, h: &mut blake3::Hasher) {
        h.update(&self.z_anchor.to_bits().to_le_bytes());
        h.update(&[u8::from(self.anchored), u8::from(self.established)]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{ObjectConfig, TableConfig};

    const R: f64 = 0.5;

    fn table() -> Object {
        Object::new(
            Some(&ObjectConfig::Table(TableConfig {
                radius: R,
                thickness: 0.02,
                weight: 30.0,
                friction: 0.5,
                crush_limit: 150.0,
                initial_pose: [0.0; 3],
            })),
            9.81,
        )
    }

    /// A resting palm whose line is tangent to the circle of radius `dist` at angle `a`,
    /// pushing towards the centre, shifted by `along` along its line.
    fn palm(a: f64, dist: f64, along: f64) -> PalmBody {
        let push = a + core::f64::consts::PI;
        // Tangent = push rotated by -90 degrees (the palm pushes along its frame's y).
        let psi = push - core::f64::consts::FRAC_PI_2;
        let (s, c) = psi.sin_cos();
        PalmBody {
            pos: [dist * a.cos() + along * c, dist * a.sin() + along * s],
            psi,
            vel: [0.0; 2],
            omega: 0.0,
            mass: 0.5,
            inertia: 0.008,
            half_width: 0.125,
            force: [0.0; 2],
            torque: 0.0,
            sc: [s, c],
            sc_age: 0,
        }
    }

    fn press(c: &mut Contact, p: &mut PalmBody, o: &mut Object) {
        c.compute(p, o, &ContactConfig::default(), 5.0, 5.0, 9.81, 1e-3);
    }

    #[test]
    fn a_palm_beyond_the_far_face_is_no_contact_and_one_at_the_face_carries_by_its_spring() {
        use crate::config::BoxConfig;
        let mut o = Object::new(Some(&ObjectConfig::Box(BoxConfig::paper([0.0; 3]))), 9.81);
        let cfg = ContactConfig::default();
        // A palm for the -x face (pushing +x), 1 mm into it: it presses.
        let mut c = Contact::new(Some(Hold::Face(Face::MinusX)));
        let mut p = palm(core::f64::consts::PI, 0.285 - 1e-3, 0.0);
        c.compute_carrying(&mut p, &mut o, &cfg, 0.7, 0.0, 0.5, 0.0);
        assert!(c.normal() > 0.0 && c.fz == 0.0, "closed, no load yet");
        // Its axis 0.5 mm up: the vertical spring carries k_t * 0.5 mm.
        let fz = c.compute_carrying(&mut p, &mut o, &cfg, 0.7005, 0.0, 0.5, 0.0);
        assert!((fz - cfg.tangential_stiffness * 5e-4).abs() < 1e-9, "{fz}");
        // The same palm past the +x face (deeper than the box is long): nothing.
        let mut c = Contact::new(Some(Hold::Face(Face::MinusX)));
        let mut p = palm(0.0, 0.3, 0.0);
        p.psi -= core::f64::consts::PI;
        p.sc = [p.psi.sin(), p.psi.cos()];
        c.compute_carrying(&mut p, &mut o, &cfg, 0.7, 0.0, 0.5, 0.0);
        assert_eq!(c.normal(), 0.0);
    }

    #[test]
    fn a_palm_on_the_rim_presses_towards_the_centre_with_the_penalty_force() {
        let cfg = ContactConfig::default();
        let (mut o, mut c) = (table(), Contact::new(Some(Hold::Rim)));
        let mut p = palm(0.7, R - 1e-3, 0.0);
        press(&mut c, &mut p, &mut o);
        assert!(
            (c.normal() - cfg.normal_stiffness * 1e-3).abs() < 1e-6,
            "{}",
            c.normal()
        );
        // Radial: the force on the table points from the contact to the centre, no moment.
        let f = c.force_on_object;
        let radial = [-(0.7f64).cos(), -(0.7f64).sin()];
        assert!(
            cross(f, radial).abs() < 1e-9 && dot(f, radial) > 0.0,
            "{f:?}"
        );
        assert!(o.torque.abs() < 1e-9, "{}", o.torque);
        assert!(c.tilt().abs() < 1e-9 && (c.ends[0] - c.ends[1]).abs() < 1e-9);
        // The friction carries the weight share.
        assert!((c.fz - 5.0).abs() < 1e-12);
    }

    #[test]
    fn only_the_palms_front_touches_the_rim() {
        let (mut o, mut c) = (table(), Contact::new(Some(Hold::Rim)));
        // Clear of the rim.
        let mut p = palm(0.3, R + 1e-3, 0.0);
        press(&mut c, &mut p, &mut o);
        assert_eq!(c.normal(), 0.0);
        // Inside the disc but facing away from its centre (pushing outwards).
        let mut p = palm(0.3 + core::f64::consts::PI, R - 1e-3, 0.0);
        p.pos = [(R - 1e-3) * 0.3f64.cos(), (R - 1e-3) * 0.3f64.sin()];
        press(&mut c, &mut p, &mut o);
        assert_eq!(c.normal(), 0.0);
    }

    #[test]
    fn a_palm_shifted_along_its_line_touches_at_its_end_and_rolls_on_the_edge() {
        let (mut o, mut c) = (table(), Contact::new(Some(Hold::Rim)));
        // Shifted by more than its half width: the line's end is the nearest point, 25 mm
        // beyond the tangent point and 4.4 mm inside the rim.
        let mut p = palm(0.0, R - 5e-3, 0.15);
        press(&mut c, &mut p, &mut o);
        assert!(c.normal() > 0.0);
        assert!(
            (c.ends[0] > 0.0) != (c.ends[1] > 0.0),
            "one end carries it: {:?}",
            c.ends
        );
        // The palm meets the rim at the angle of its end seen from the centre.
        let expect = (0.025f64).atan2(R - 5e-3);
        assert!((c.tilt().abs() - expect).abs() < 1e-6, "{}", c.tilt());
        // Within its half width, the point splits onto both ends by the lever rule.
        let mut p = palm(0.0, R - 2e-3, 0.0625);
        press(&mut c, &mut p, &mut o);
        assert!((c.ends[0] - 3.0 * c.ends[1]).abs() < 1e-9, "{:?}", c.ends);
    }

    #[test]
    fn the_friction_element_is_continuous_across_the_rims_angle_wrap() {
        use core::f64::consts::PI;
        let (mut o, mut c) = (table(), Contact::new(Some(Hold::Rim)));
        // Anchored just below +pi, then the palm moves 0.2 mm along the rim across -pi (less
        // than friction lets it: 4 N of spring against 10 N of capacity).
        let mut p = palm(PI - 2e-4, R - 1e-3, 0.0);
        press(&mut c, &mut p, &mut o);
        assert!(c.stretch.abs() < 1e-12);
        let mut p = palm(-PI + 2e-4, R - 1e-3, 0.0);
        press(&mut c, &mut p, &mut o);
        // The stretch is the arc on the rim, R * 4e-4, not a turn less.
        assert!((c.stretch - R * 4e-4).abs() < 1e-9, "{}", c.stretch);
        assert!(!c.sliding && c.slip_t == 0.0, "no false slip: {}", c.slip_t);
        assert!((c.ft - 2e4 * R * 4e-4).abs() < 0.1, "{}", c.ft);
    }
}
