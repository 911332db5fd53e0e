//! palanquin-formation: the geometry that leader and follower share.
//!
//! - [`pose`]: planar poses, frames and angle arithmetic (SI: metres, radians).
//! - [`trajectory`]: a time-parameterised trajectory of the formation's reference frame, sampled
//!   at a fixed spacing and interpolated with cubic Hermite polynomials, which is exactly what a
//!   `Plan` datagram carries.
//! - [`member`]: where a team member should be, given the formation frame and the member's pose
//!   relative to the leader (the paper's `r_1i, psi_1i`, generalised to an `(x, y, psi)` offset).
//! - [`obstacle`]: static obstacles as planners know them (circles, rotated boxes).
//! - [`drive`]: feed-forward velocities for omnidirectional and differential-drive platforms and
//!   the look-ahead law of Sugar & Kumar (eqs. 2-10) generalised to an arm home point with a
//!   lateral offset.
//!
//! Frames. The world frame is the leader's planning frame. A platform's body frame has x along
//! its heading and y to its left. The arm frame of PAPER.md (y along the heading, x to the right)
//! appears only at the arm boundary: [`pose::arm_to_body`] converts.
//!
//! Guarantees: pure functions of their inputs (no clock, no IO, no randomness); every function
//! is total on finite inputs and documents its singular cases instead of panicking.

pub mod drive;
pub mod member;
pub mod obstacle;
pub mod pose;
pub mod trajectory;
