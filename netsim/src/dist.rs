//! Delay distributions as quantile functions, with netem's exact shapes.
//!
//! netem draws a jitter value `x` from a table of a *standardised* distribution (values in
//! units of the jitter sigma) and adds `mu + sigma * x`. We implement the same shapes as
//! closed-form quantile functions `Q(u)`, `u` in (0, 1), so that correlation can be applied on
//! a latent normal and mapped through the exact target CDF (a Gaussian copula): the marginal
//! distribution of the delay is then the configured one whatever the correlation.
//!
//! - uniform: `Q(u) = 2u - 1` (netem: uniform on `[mu - sigma, mu + sigma)`).
//! - normal: `Q(u) = Phi^-1(u)`.
//! - pareto: netem's `pareto.c` table: `Q(u) = min(4/3 ((1 - u)^(-1/3) - 1.5), 32767/8192)`,
//!   a Pareto with shape 3 shifted to mean 0, clipped where netem's 16-bit table saturates.
//! - paretonormal: netem's `paretonormal.c`: the comonotone mix
//!   `Q(u) = (Phi^-1(u) + 3 Q_pareto(u)) / 4`, clipped to the 16-bit table range.
//! - custom: an empirical table of standardised values; `Q(u) = sorted[floor(u n)]`.

/// netem's table scale (`NETEM_DIST_SCALE`): table entries are `x * 8192` in 16 bits.
pub const NETEM_DIST_SCALE: f64 = 8192.0;
const TABLE_MAX: f64 = 32767.0 / NETEM_DIST_SCALE;
const TABLE_MIN: f64 = -32768.0 / NETEM_DIST_SCALE;

/// Standard normal CDF `Phi(x)`.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / core::f64::consts::SQRT_2)
}

/// Standard normal quantile `Phi^-1(p)` (Acklam's rational approximation refined by one
/// Halley step; relative error below 1e-13 over (1e-300, 1 - 1e-16)).
pub fn normal_quantile(p: f64) -> f64 {
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;
    let x = if p < P_LOW {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    // One Halley step against the accurate erfc-based CDF.
    let e = normal_cdf(x) - p;
    let u = e * (2.0 * core::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x - u / (1.0 + x * u / 2.0)
}

/// A standardised jitter distribution (values are multiples of the jitter sigma).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Uniform on [-1, 1).
    Uniform,
    /// Standard normal.
    Normal,
    /// netem's Pareto (shape 3, mean 0, clipped at 32767/8192).
    Pareto,
    /// netem's Pareto-normal mix.
    ParetoNormal,
    /// Empirical distribution; values sorted ascending, at least one.
    Custom(std::sync::Arc<[f64]>),
}

impl Shape {
    /// Builds a custom shape from standardised values (any order); `None` if empty or any
    /// value is not finite.
    pub fn custom(mut values: Vec<f64>) -> Option<Self> {
        if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        values.sort_by(f64::total_cmp);
        Some(Shape::Custom(values.into()))
    }

    /// Quantile function `Q(u)` for `u` in (0, 1) (values outside are clamped).
    pub fn quantile(&self, u: f64) -> f64 {
        let u = u.clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON / 2.0);
        match self {
            Shape::Uniform => 2.0 * u - 1.0,
            Shape::Normal => normal_quantile(u),
            Shape::Pareto => pareto_quantile(u),
            Shape::ParetoNormal => {
                let n = normal_quantile(u).clamp(TABLE_MIN, TABLE_MAX);
                ((n + 3.0 * pareto_quantile(u)) / 4.0).clamp(TABLE_MIN, TABLE_MAX)
            }
            Shape::Custom(sorted) => {
                let n = sorted.len();
                let i = ((u * n as f64) as usize).min(n - 1);
                sorted[i]
            }
        }
    }

    /// CDF `F(x)` of the standardised distribution (used by validation tests and docs).
    pub fn cdf(&self, x: f64) -> f64 {
        match self {
            Shape::Uniform => ((x + 1.0) / 2.0).clamp(0.0, 1.0),
            Shape::Normal => normal_cdf(x),
            Shape::Pareto => {
                if x >= TABLE_MAX {
                    return 1.0;
                }
                // x = 4/3 (y - 1.5), y = (1-u)^(-1/3) >= 1  =>  u = 1 - y^-3.
                let y = 0.75 * x + 1.5;
                if y <= 1.0 { 0.0 } else { 1.0 - y.powi(-3) }
            }
            Shape::ParetoNormal => {
                // Q is monotone: invert by bisection on u.
                if x >= TABLE_MAX {
                    return 1.0;
                }
                let (mut lo, mut hi) = (0.0f64, 1.0f64);
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if self.quantile(mid) <= x {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                lo
            }
            Shape::Custom(sorted) => {
                let k = sorted.partition_point(|v| *v <= x);
                k as f64 / sorted.len() as f64
            }
        }
    }
}

fn pareto_quantile(u: f64) -> f64 {
    let y = (1.0 - u).powf(-1.0 / 3.0);
    ((4.0 / 3.0) * (y - 1.5)).min(TABLE_MAX)
}

/// Parses an iproute2 netem distribution table (`.dist` file: whitespace-separated integers
/// `x * 8192`, `#` comments) into standardised values.
pub fn parse_netem_dist(text: &str) -> Result<Vec<f64>, String> {
    let mut out = Vec::new();
    for (lineno, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("");
        for tok in line.split_whitespace() {
            let v: i32 = tok
                .parse()
                .map_err(|_| format!("line {}: `{tok}` is not an integer", lineno + 1))?;
            if !(-32768..=32767).contains(&v) {
                return Err(format!(
                    "line {}: {v} is outside netem's 16-bit table range",
                    lineno + 1
                ));
            }
            out.push(f64::from(v) / NETEM_DIST_SCALE);
        }
    }
    if out.is_empty() {
        return Err("the table has no values".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_quantile_inverts_cdf() {
        for &p in &[1e-10, 1e-4, 0.01, 0.3, 0.5, 0.77, 0.99, 1.0 - 1e-9] {
            let x = normal_quantile(p);
            assert!(
                (normal_cdf(x) - p).abs() < 1e-12 * p.max(1e-3),
                "p={p} x={x}"
            );
        }
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-12);
    }

    #[test]
    fn shapes_are_monotone_and_cdf_inverts_quantile() {
        let shapes = [
            Shape::Uniform,
            Shape::Normal,
            Shape::Pareto,
            Shape::ParetoNormal,
            Shape::custom(vec![3.0, -1.0, 0.5, 2.0]).unwrap(),
        ];
        for s in &shapes {
            let mut prev = f64::NEG_INFINITY;
            for i in 1..1000 {
                let u = i as f64 / 1000.0;
                let q = s.quantile(u);
                assert!(q >= prev, "{s:?} not monotone at {u}");
                prev = q;
                if !matches!(s, Shape::Custom(_)) && q < TABLE_MAX - 1e-9 {
                    assert!((s.cdf(q) - u).abs() < 1e-9, "{s:?} u={u} cdf={}", s.cdf(q));
                }
            }
        }
    }

    #[test]
    fn pareto_matches_netem_table_formula() {
        // netem's pareto.c entry for table index i (of 4096): i' = 65536 - 16 i,
        // value = rint(4/3 (65536/i')^(1/3) - 1.5) * 8192), i.e. our quantile at u = 16 i / 65536.
        for i in [0usize, 100, 2000, 4000] {
            let frac = (65536 - 16 * i) as f64 / 65536.0;
            let netem = ((1.0 / frac.powf(1.0 / 3.0) - 1.5) * (4.0 / 3.0) * 8192.0).min(32767.0);
            let ours = pareto_quantile(1.0 - frac) * 8192.0;
            assert!(
                (netem - ours).abs() < 1e-6,
                "i={i} netem={netem} ours={ours}"
            );
        }
    }

    #[test]
    fn parses_netem_dist_and_rejects_garbage() {
        let t = parse_netem_dist("# normal\n -8192 0 8192\n16384").unwrap();
        assert_eq!(t, vec![-1.0, 0.0, 1.0, 2.0]);
        assert!(parse_netem_dist("1 2 x").unwrap_err().contains("line 1"));
        assert!(parse_netem_dist("40000").unwrap_err().contains("16-bit"));
        assert!(parse_netem_dist("# only a comment").is_err());
    }
}
