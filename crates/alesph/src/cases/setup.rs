//! Set-up steps shared by the cases: the box, the flow parameters, the fluid lattice (minus
//! the solids) and initial fields from a solution.

use super::{build_walls, lattice, SetupError};
use crate::config::Case;
use crate::dim::{Dim, Dimension};
use crate::domain::Domain;
use crate::eos::Tait;
use crate::math::Vector;
use crate::population::{Ledger, RemoveInside, RemoveOutside};
use crate::solver::{FlowParams, Simulation};
use crate::walls::Walls;

/// The box of the case file.
pub fn domain_of<const D: usize>(case: &Case) -> Domain<D> {
    let mut d = Domain {
        lo: Vector::ZERO,
        hi: Vector::ZERO,
        periodic: [false; D],
    };
    for a in 0..D {
        d.lo.0[a] = case.domain.lo[a];
        d.hi.0[a] = case.domain.hi[a];
        d.periodic[a] = case.domain.periodic[a];
    }
    d
}

/// The solver's constants of the case file.
pub fn params_of<const D: usize>(case: &Case) -> FlowParams<D> {
    let mut g = Vector::ZERO;
    if let Some(gv) = &case.gravity {
        g.0.copy_from_slice(gv);
    }
    FlowParams {
        eos: Tait::new(case.fluid.rho0, case.c0(), case.fluid.gamma),
        nu: case.nu(),
        gravity: g,
        h: case.h_over_dx * case.dx,
        h_over_dx: case.h_over_dx,
        shifting: case.shifting_params(),
        cfl: case.cfl,
        scheme: case.scheme(),
        density_band: (case.guard.density_band[0], case.guard.density_band[1]),
        skin: 0.1,
        acs_walls: case.acs.walls,
    }
}

/// The box, its lattice at spacing `dx` with the volume per particle, and the constants.
pub struct Base<const D: usize> {
    /// The box.
    pub domain: Domain<D>,
    /// Lattice points.
    pub pos: Vec<Vector<D>>,
    /// Volume of one lattice cell.
    pub vol: f64,
    /// The solver's constants.
    pub params: FlowParams<D>,
}

/// The lattice filling the whole box.
pub fn base<const D: usize>(case: &Case, file: &str) -> Result<Base<D>, SetupError> {
    let domain = domain_of::<D>(case);
    let (pos, vol) = lattice(&domain, case.dx).map_err(|source| SetupError::Lattice {
        file: file.to_string(),
        source,
    })?;
    Ok(Base {
        domain,
        pos,
        vol,
        params: params_of(case),
    })
}

/// The lattice of the box minus the solids, with the walls.
pub fn fluid_in_walls<const D: usize>(
    case: &Case,
    file: &str,
) -> Result<(Base<D>, Walls<D>), SetupError>
where
    Dim<D>: Dimension<D>,
{
    let mut b = base::<D>(case, file)?;
    let (walls, fluid) = build_walls::<D>(case, file)?;
    b.pos.retain(|x| fluid(x));
    Ok((b, walls))
}

/// Densities (through the equation of state) and velocities of `(velocity, pressure) = f(x)`.
pub fn initial_fields<const D: usize>(
    pos: &[Vector<D>],
    eos: &Tait,
    f: impl Fn(Vector<D>) -> (Vector<D>, f64),
) -> (Vec<f64>, Vec<Vector<D>>) {
    pos.iter()
        .map(|x| {
            let (v, p) = f(*x);
            (eos.density(p), v)
        })
        .unzip()
}

/// The simulation with the case's open boundaries: removal of what leaves the box through a
/// non-periodic face (`domain.outflow`) and of what enters an outlet box (`[[outlets]]`). The
/// mass ledger starts here, from the state the first step starts from (after a case's own
/// preparation, such as a hydrostatic start, has set the masses).
pub fn open_boundaries<const D: usize>(case: &Case, mut sim: Simulation<D>) -> Simulation<D> {
    if case.domain.outflow {
        let a = RemoveOutside::domain(&sim.domain);
        sim = sim.with_action(a);
    }
    for o in &case.outlets {
        let mut lo = Vector::<D>::ZERO;
        let mut hi = Vector::<D>::ZERO;
        lo.0.copy_from_slice(&o.lo);
        hi.0.copy_from_slice(&o.hi);
        sim = sim.with_action(RemoveInside { lo, hi });
    }
    sim.ledger = Ledger::start(&sim.particles);
    sim
}
