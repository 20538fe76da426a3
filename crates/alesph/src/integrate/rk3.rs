//! Three-stage strong-stability-preserving Runge–Kutta (Shu & Osher, J. Comput. Phys. 77,
//! 1988), written as `U ← a U⁰ + b (U + Δt L(U))` per stage:
//! `(a, b) = (0, 1), (3/4, 1/4), (1/3, 2/3)`.

/// Stage coefficients `(a, b)` of SSP-RK3.
pub const SSP_RK3: [(f64, f64); 3] = [(0.0, 1.0), (0.75, 0.25), (1.0 / 3.0, 2.0 / 3.0)];
