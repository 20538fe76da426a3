//! Pressure on a plate under a plane jet impinging normally (Taylor 1966, *Oblique impact of a
//! jet on a plane surface*, Phil. Trans. R. Soc. A 260; the reference of paper §7.3 and
//! METHOD.md §5): a 2D inviscid jet of width `H` and speed `U`, the plate along `x` with the
//! stagnation point at `x = 0`, `Cp = (p − p_∞)/(½ρU²)`.
//!
//! The solution is parametric in `q ∈ [0, 1)`, the speed along the plate over `U`:
//! `x/H = (2/π)(artanh q + arctan q)` and `Cp = 1 − q²` (Bernoulli along the wall streamline).
//! `Cp(x)` is therefore given only implicitly; [`TaylorJet::cp`] inverts `x(q)` numerically by
//! a safeguarded Newton iteration on `u = ln(1 − q)` (monotone, and well conditioned far from
//! the axis where `q → 1` and `1 − q` would lose its digits as a difference).
//!
//! Momentum balance: the jet's momentum flux `ρU²H` is the plate force, `∫ p dx`, so
//! `∫ Cp dx = 2H`; analytically `(1 − q²) dx/dq = (4H/π)/(1 + q²)`, whose integral over
//! `q ∈ [0, 1)` is `H` on each side.

use std::f64::consts::PI;

/// Taylor's plane jet on a normal plate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaylorJet {
    /// Jet width `H`.
    pub width: f64,
}

impl TaylorJet {
    /// `x/H` at the wall speed ratio `q ∈ [0, 1)` (the parametric form), on the side `x ≥ 0`.
    pub fn x_of_q(&self, q: f64) -> f64 {
        self.width * (2.0 / PI) * (q.atanh() + q.atan())
    }

    /// `Cp = 1 − q²` at the wall speed ratio `q`.
    pub fn cp_of_q(q: f64) -> f64 {
        1.0 - q * q
    }

    /// The position `x ≥ 0` where the plate pressure is `cp ∈ (0, 1]` (the parametric form with
    /// `q = √(1 − Cp)`); infinite at `cp = 0`.
    pub fn x_of_cp(&self, cp: f64) -> f64 {
        self.x_of_q((1.0 - cp).max(0.0).sqrt())
    }

    /// `x/H` as a function of `s = 1 − q ∈ (0, 1]`, written without forming `q` near 1:
    /// `artanh q = ½ ln((2 − s)/s)`.
    fn xi_of_s(s: f64) -> f64 {
        (2.0 / PI) * (0.5 * ((2.0 - s) / s).ln() + (1.0 - s).atan())
    }

    /// `1 − q` at `x` (either side): the root of `ξ(s) = |x|/H`, by Newton on `u = ln s` with
    /// bisection as the safeguard. `dξ/du = −(2/π)(1/(2 − s) + s/(1 + (1 − s)²))` lies in
    /// `[−2/π·1.5, −1/π]`, so `ξ(u)` is monotone and nearly linear; the bracket
    /// `[−π ξ − 1, 0]` holds the root because `ξ ≥ −u/π` for `s ≤ 1` and `ξ(0) = 0`.
    fn one_minus_q(&self, x: f64) -> f64 {
        let xi = (x / self.width).abs();
        if xi == 0.0 {
            return 1.0;
        }
        if !xi.is_finite() {
            return 0.0;
        }
        let (mut lo, mut hi) = (-PI * xi - 1.0, 0.0f64);
        let mut u = 0.5 * (lo + hi);
        for _ in 0..200 {
            let s = u.exp();
            let g = Self::xi_of_s(s) - xi;
            // ξ decreases with u: g > 0 means u is too small.
            if g > 0.0 {
                lo = u;
            } else {
                hi = u;
            }
            let dg = -(2.0 / PI) * (1.0 / (2.0 - s) + s / (1.0 + (1.0 - s) * (1.0 - s)));
            let mut next = u - g / dg;
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            if (next - u).abs() <= 1e-15 * (1.0 + u.abs()) {
                return next.exp();
            }
            u = next;
        }
        u.exp()
    }

    /// The wall speed ratio `q` at `x` (symmetric in `x`).
    pub fn q(&self, x: f64) -> f64 {
        1.0 - self.one_minus_q(x)
    }

    /// Plate pressure coefficient `Cp(x)` (symmetric; 1 at the stagnation point, decaying as
    /// `4 exp(π/2 − π|x|/H)` far from it). Computed as `s(2 − s)`, `s = 1 − q`, so that it keeps
    /// its relative precision in the tail.
    pub fn cp(&self, x: f64) -> f64 {
        let s = self.one_minus_q(x);
        s * (2.0 - s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const JET: TaylorJet = TaylorJet { width: 0.04 };

    #[test]
    fn stagnation_and_symmetry() {
        assert_eq!(JET.cp(0.0), 1.0);
        for xi in [0.01, 0.3, 1.0, 2.5, 7.0] {
            let x = xi * JET.width;
            assert_eq!(JET.cp(x), JET.cp(-x));
            // Decreasing away from the axis.
            assert!(JET.cp(x) < JET.cp(0.99 * x));
        }
    }

    /// The parametric form and its inverse agree to rounding, and METHOD.md §5's table (four
    /// decimals) is reproduced to its last digit.
    #[test]
    fn inverse_of_the_parametric_form_and_tabulated_values() {
        for q in [0.0, 0.1, 0.5, 0.9, 0.999, 0.999_999] {
            let x = JET.x_of_q(q);
            assert!((JET.q(x) - q).abs() < 1e-12, "q = {q}: {}", JET.q(x));
            assert!((JET.cp(x) - TaylorJet::cp_of_q(q)).abs() < 1e-12);
        }
        for (cp, xi) in [
            (0.9, 0.4034),
            (0.75, 0.6449),
            (0.5, 0.9529),
            (0.25, 1.2928),
            (0.1, 1.6409),
        ] {
            let x = JET.x_of_cp(cp) / JET.width;
            assert!((x - xi).abs() < 5e-5, "Cp = {cp}: x/H = {x}, table {xi}");
            assert!((JET.cp(xi * JET.width) - cp).abs() < 2e-4);
        }
    }

    /// Far away `Cp → 4 exp(π/2 − π x/H)`: the relative correction is of order `s = 1 − q`
    /// (1.5e-6 at x/H = 5), and `Cp` vanishes to round-off by x/H = 12.
    #[test]
    fn pressure_vanishes_far_from_the_axis() {
        let tail = |xi: f64| 4.0 * (PI / 2.0 - PI * xi).exp();
        for xi in [5.0, 8.0] {
            let cp = JET.cp(xi * JET.width);
            assert!((cp / tail(xi) - 1.0).abs() < 1e-5, "x/H = {xi}: {cp}");
        }
        assert!(JET.cp(12.0 * JET.width) < 1e-15);
        assert_eq!(JET.cp(f64::INFINITY), 0.0);
    }

    /// `∫ Cp dx = 2H` (momentum flux), by composite Simpson on `[−L, L]`, L = 15H: the tail
    /// beyond is `2·(4H/π) e^(π/2 − 15π) < 1e-19 H`, and Simpson's error with 6000 panels on the
    /// smooth, even `Cp` is far below it — the measured relative error is below 1e-13, and
    /// the tolerance 1e-10 leaves room for rounding on other platforms.
    #[test]
    fn pressure_integrates_to_the_momentum_flux() {
        let (l, m) = (15.0 * JET.width, 6000);
        let dx = 2.0 * l / m as f64;
        let mut sum = JET.cp(-l) + JET.cp(l);
        for k in 1..m {
            let w = if k % 2 == 1 { 4.0 } else { 2.0 };
            sum += w * JET.cp(-l + k as f64 * dx);
        }
        let integral = sum * dx / 3.0;
        let err = (integral / (2.0 * JET.width) - 1.0).abs();
        assert!(err < 1e-10, "∫Cp dx / 2H − 1 = {err:e}");
    }
}
