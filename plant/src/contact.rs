//! Palm-to-face line contacts (penalty model) with friction that also carries the weight.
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
use crate::math::{V2, add, cross, dot, scale, sub};
use crate::object::Object;

#[derive(Clone, Debug, Default)]
pub(crate) struct Contact {
    pub(crate) face: Option<Face>,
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
}

impl Contact {
    pub(crate) fn new(face: Option<Face>) -> Self {
        Contact {
            face,
            ..Default::default()
        }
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
        let Some(face) = self.face else { return };
        let (fc, n, hl) = obj.face(face);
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
            let on_face = pen > 0.0 && dot(rel, t).abs() <= hl;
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
        let normal = self.normal();
        let s = dot(sub(palm.pos, fc), t);
        self.share = share;
        self.sliding = false;
        if normal > 0.0 {
            if !self.anchored {
                self.anchor = s;
                self.anchored = true;
            }
            let q = add(fc, scale(t, s));
            let vt = dot(sub(palm.point_velocity(palm.pos), obj.point_velocity(q)), t);
            let trial = cfg.tangential_stiffness * (s - self.anchor) + cfg.tangential_damping * vt;
            let cap = obj.friction * normal;
            let needed = (trial * trial + share * share).sqrt();
            let mut ft = trial;
            if needed > cap {
                let sc = cap / needed;
                ft = trial * sc;
                let new_anchor = s - ft / cfg.tangential_stiffness;
                self.slip_t += (new_anchor - self.anchor).abs();
                self.anchor = new_anchor;
                self.sliding = true;
            }
            self.stretch = s - self.anchor;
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
    }

    /// Drop all contact state (object gone).
    pub(crate) fn release(&mut self) {
        self.anchored = false;
        self.ends = [0.0; 2];
        self.pen = [0.0; 2];
        self.stretch = 0.0;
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
}
