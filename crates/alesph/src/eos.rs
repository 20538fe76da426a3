//! Tait equation of state, paper Eq. (2): `p = c0² ρ0/γ [(ρ/ρ0)^γ − 1]`.

/// Barotropic Tait equation of state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tait {
    /// Reference density `ρ0`.
    pub rho0: f64,
    /// Reference speed of sound `c0`.
    pub c0: f64,
    /// Polytropic exponent `γ` (7 for water).
    pub gamma: f64,
    b: f64,
    gamma_int: Option<i32>,
}

impl Tait {
    /// Tait law with reference density, speed of sound and exponent.
    pub fn new(rho0: f64, c0: f64, gamma: f64) -> Self {
        let gi = gamma.round();
        let gamma_int =
            ((gamma - gi).abs() < 1e-15 && (1.0..=15.0).contains(&gi)).then_some(gi as i32);
        Self {
            rho0,
            c0,
            gamma,
            b: c0 * c0 * rho0 / gamma,
            gamma_int,
        }
    }

    /// Pressure at density `rho`.
    #[inline(always)]
    pub fn pressure(&self, rho: f64) -> f64 {
        let x = rho / self.rho0;
        let xg = match self.gamma_int {
            // Water's γ = 7 by explicit products: `powi` compiles to a libgcc call.
            Some(7) => {
                let x3 = x * x * x;
                x3 * x3 * x
            }
            Some(g) => x.powi(g),
            None => x.powf(self.gamma),
        };
        self.b * (xg - 1.0)
    }

    /// Speed of sound `c = c0 (ρ/ρ0)^((γ−1)/2)`.
    #[inline(always)]
    pub fn sound_speed(&self, rho: f64) -> f64 {
        let x = rho / self.rho0;
        match self.gamma_int {
            Some(7) => self.c0 * x * x * x,
            Some(g) if g % 2 == 1 => self.c0 * x.powi((g - 1) / 2),
            _ => self.c0 * x.powf(0.5 * (self.gamma - 1.0)),
        }
    }

    /// Density at pressure `p` (inverse of [`Tait::pressure`]).
    pub fn density(&self, p: f64) -> f64 {
        self.rho0 * (1.0 + p / self.b).powf(1.0 / self.gamma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_sound_speed() {
        for gamma in [7.0, 1.4, 2.0] {
            let eos = Tait::new(1000.0, 30.0, gamma);
            for rho in [990.0, 1000.0, 1013.0] {
                let p = eos.pressure(rho);
                assert!((eos.density(p) - rho).abs() < 1e-9 * rho);
                // c² = dp/dρ
                let d = 1e-4;
                let c2 = (eos.pressure(rho + d) - eos.pressure(rho - d)) / (2.0 * d);
                assert!((eos.sound_speed(rho).powi(2) - c2).abs() < 1e-6 * c2);
            }
            assert_eq!(eos.pressure(1000.0), 0.0);
        }
    }
}
