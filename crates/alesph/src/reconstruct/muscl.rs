//! MUSCL reconstruction (van Leer 1979) of the interface states along a particle pair:
//! `φ_L = φ_i + ½ lim(∇φ_i·r_ji, φ_j − φ_i)`, `φ_R = φ_j − ½ lim(∇φ_j·r_ji, φ_j − φ_i)`
//! (METHOD.md §2), with `r_ji = r_j − r_i`.

/// A slope limiter: given the gradient-based increment `a = ∇φ·r_ji` and the pair
/// difference `b = φ_j − φ_i`, the increment used over the full pair distance.
pub trait Limiter: Copy + Send + Sync {
    /// Limited increment; odd in `(a, b)` so that the two sides of a pair reconstruct the
    /// same interface problem.
    fn limit(&self, a: f64, b: f64) -> f64;
}

/// Minmod (Roe 1986), the paper's limiter.
#[derive(Clone, Copy, Debug, Default)]
pub struct Minmod;

impl Limiter for Minmod {
    #[inline(always)]
    fn limit(&self, a: f64, b: f64) -> f64 {
        // Branch-free: ½(sgn a + sgn b)·min(|a|, |b|); the pair loop cannot predict signs.
        let s = if a * b > 0.0 { 1.0 } else { 0.0 };
        s * a.abs().min(b.abs()).copysign(a)
    }
}

/// Van Albada (van Albada, van Leer & Roberts 1982): smooth, less clipping at extrema.
#[derive(Clone, Copy, Debug, Default)]
pub struct VanAlbada;

impl Limiter for VanAlbada {
    #[inline(always)]
    fn limit(&self, a: f64, b: f64) -> f64 {
        let ab = a * b;
        if ab <= 0.0 {
            0.0
        } else {
            ab * (a + b) / (a * a + b * b)
        }
    }
}

/// No limiter: the linear extrapolation with the particle gradient.
#[derive(Clone, Copy, Debug, Default)]
pub struct Unlimited;

impl Limiter for Unlimited {
    #[inline(always)]
    fn limit(&self, a: f64, _b: f64) -> f64 {
        a
    }
}

/// No reconstruction: first-order Godunov states.
#[derive(Clone, Copy, Debug, Default)]
pub struct FirstOrder;

impl Limiter for FirstOrder {
    #[inline(always)]
    fn limit(&self, _a: f64, _b: f64) -> f64 {
        0.0
    }
}

/// Which limiter a case uses (case key `scheme.limiter`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimiterChoice {
    /// Minmod, the paper's choice.
    Minmod,
    /// Van Albada.
    VanAlbada,
    /// Unlimited linear reconstruction.
    None,
    /// First order (no reconstruction).
    FirstOrder,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limiters_are_odd_and_bounded() {
        let cases = [(0.3, 0.5), (0.5, 0.3), (-0.2, 0.4), (1.0, 1.0), (0.0, 2.0)];
        for (a, b) in cases {
            for l in [Minmod.limit(a, b), VanAlbada.limit(a, b)] {
                assert!(l.abs() <= a.abs().max(b.abs()) + 1e-15);
                if a * b <= 0.0 {
                    assert_eq!(l, 0.0);
                }
            }
            assert_eq!(Minmod.limit(a, b), -Minmod.limit(-a, -b));
            assert_eq!(VanAlbada.limit(a, b), -VanAlbada.limit(-a, -b));
        }
        assert_eq!(Minmod.limit(0.3, 0.5), 0.3);
        assert_eq!(Minmod.limit(0.5, 0.3), 0.3);
        assert_eq!(VanAlbada.limit(1.0, 1.0), 1.0);
        assert_eq!(Unlimited.limit(0.7, -1.0), 0.7);
        assert_eq!(FirstOrder.limit(0.7, 1.0), 0.0);
    }
}
