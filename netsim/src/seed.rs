//! Derivation of independent RNG streams from one master seed.
//!
//! Each (scope, direction, component) gets its own ChaCha8 stream keyed by BLAKE3 of the
//! master seed and the names, so adding duplication to a rule does not change its loss
//! pattern, and two rules never share draws. Same seed and names give bit-identical streams
//! on every platform.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The impairment components that draw random numbers, each from its own stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    /// Loss decisions.
    Loss,
    /// Jitter draws.
    Delay,
    /// Duplication decisions.
    Duplicate,
    /// Corruption decisions and bit positions.
    Corrupt,
    /// Reorder decisions.
    Reorder,
}

impl Component {
    fn tag(self) -> &'static str {
        match self {
            Component::Loss => "loss",
            Component::Delay => "delay",
            Component::Duplicate => "duplicate",
            Component::Corrupt => "corrupt",
            Component::Reorder => "reorder",
        }
    }
}

/// The stream for `component` of direction `direction` of rule or link `scope`.
pub fn stream(master: u64, scope: &str, direction: &str, component: Component) -> ChaCha8Rng {
    let mut h = blake3::Hasher::new_derive_key("palanquin-netsim stream v1");
    h.update(&master.to_le_bytes());
    // Length prefixes keep ("ab","c") and ("a","bc") apart.
    for part in [scope, direction, component.tag()] {
        h.update(&(part.len() as u64).to_le_bytes());
        h.update(part.as_bytes());
    }
    ChaCha8Rng::from_seed(*h.finalize().as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_differ_by_every_name_and_repeat_by_seed() {
        let mut a = stream(1, "link", "a_to_b", Component::Loss);
        let mut b = stream(1, "link", "a_to_b", Component::Loss);
        assert_eq!(a.random::<u64>(), b.random::<u64>());
        let first = |m, s: &str, d: &str, c| stream(m, s, d, c).random::<u64>();
        let base = first(1, "link", "a_to_b", Component::Loss);
        assert_ne!(base, first(2, "link", "a_to_b", Component::Loss));
        assert_ne!(base, first(1, "link2", "a_to_b", Component::Loss));
        assert_ne!(base, first(1, "link", "b_to_a", Component::Loss));
        assert_ne!(base, first(1, "link", "a_to_b", Component::Delay));
        assert_ne!(
            first(1, "ab", "c", Component::Loss),
            first(1, "a", "bc", Component::Loss)
        );
    }
}
