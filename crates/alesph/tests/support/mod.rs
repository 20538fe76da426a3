//! Set-up shared by the integration tests of `alesph`: boxes and lattices, the flow
//! parameters the tests run with, the inviscid Taylor–Green vortex, neighbour lists, two small
//! deterministic random-number generators, case files and scratch folders.
//!
//! Each test file includes it with `mod support;` and uses part of it (hence the
//! `dead_code` allowance: every test binary compiles the whole module).
#![allow(dead_code)]

use alesph::cases::{lattice, TaylorGreen};
use alesph::config::Case;
use alesph::domain::Domain;
use alesph::eos::Tait;
use alesph::math::Vector;
use alesph::neighbors::{CellGrid, NeighborList};
use alesph::particles::Particles;
use alesph::solver::{FlowParams, Scheme, Simulation};
use alesph::walls::{self, Motion, Slip, WallGroup, Walls};
use std::path::{Path, PathBuf};

/// Verlet skin (fraction of the support), as the CLI uses: candidate lists are then reused
/// over several stages, and reordered at rebuilds, which the checks must survive.
pub const SKIN: f64 = 0.1;

/// The equation of state of the test flows: ρ0 = 1, c0 = 10 (Ma = 0.1 at U = 1), γ = 7.
pub fn tait() -> Tait {
    Tait::new(1.0, 10.0, 7.0)
}

/// The unit square (cube), periodic on every axis or on none.
pub fn unit_box<const D: usize>(periodic: bool) -> Domain<D> {
    Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(1.0),
        periodic: [periodic; D],
    }
}

/// Inviscid flow parameters without shifting: `h = 2dx`, CFL 0.2, density band [0.5, 2],
/// Verlet skin [`SKIN`].
pub fn flow_params<const D: usize>(eos: Tait, dx: f64, scheme: Scheme) -> FlowParams<D> {
    FlowParams {
        eos,
        nu: 0.0,
        gravity: Vector::ZERO,
        h: 2.0 * dx,
        h_over_dx: 2.0,
        shifting: None,
        cfl: 0.2,
        scheme,
        density_band: (0.5, 2.0),
        skin: SKIN,
        acs_walls: alesph::shifting::AcsWalls::Paper,
    }
}

/// An inviscid flow on the lattice of spacing `dx` filling the periodic unit square (cube),
/// with [`tait`] and [`flow_params`]; `solution` gives the velocity and pressure at `x`.
pub fn periodic_flow<const D: usize>(
    dx: f64,
    scheme: Scheme,
    solution: impl Fn(Vector<D>) -> (Vector<D>, f64),
) -> Simulation<D> {
    let domain = unit_box::<D>(true);
    let (pos, vol) = lattice(&domain, dx).expect("lattice");
    let eos = tait();
    let (vel, rho): (Vec<_>, Vec<_>) = pos
        .iter()
        .map(|x| {
            let (v, p) = solution(*x);
            (v, eos.density(p))
        })
        .unzip();
    let particles = Particles::new(pos, vec![vol; rho.len()], &rho, &vel);
    Simulation::new(domain, particles, flow_params(eos, dx, scheme))
}

/// Inviscid Taylor–Green vortex on the periodic unit square (U = ρ0 = 1, c0 = 10, Ma = 0.1).
pub fn taylor_green(dx: f64, scheme: Scheme) -> Simulation<2> {
    let tg = TaylorGreen {
        l: 1.0,
        u: 1.0,
        rho0: 1.0,
        c0: 10.0,
        nu: 0.0,
    };
    periodic_flow(dx, scheme, |x| tg.solution(x, 0.0))
}

/// Advances `steps` steps of the CFL time step.
pub fn advance<const D: usize>(sim: &mut Simulation<D>, steps: usize) {
    for _ in 0..steps {
        let dt = sim.time_step();
        sim.advance(dt).expect("stable step");
    }
}

/// The pairs within `radius`, through a cell grid of that size.
pub fn neighbours<const D: usize>(
    domain: &Domain<D>,
    pos: &[Vector<D>],
    radius: f64,
) -> NeighborList<D> {
    let grid = CellGrid::build(domain, pos, radius).expect("cell grid");
    NeighborList::build(&grid, domain, pos, radius)
}

/// Moves every component of every position by `offset()` (called in position, then axis
/// order) and wraps the result back into `domain`.
pub fn perturb<const D: usize>(
    domain: &Domain<D>,
    pos: &mut [Vector<D>],
    mut offset: impl FnMut() -> f64,
) {
    for x in pos.iter_mut() {
        for a in 0..D {
            x.0[a] += offset();
        }
        *x = domain.wrap(*x);
    }
}

/// Marsaglia's xorshift64* with a mixed seed: deterministic, good enough for test points and
/// perturbations.
pub struct XorShift64Star(u64);

impl XorShift64Star {
    pub fn new(seed: u64) -> Self {
        XorShift64Star(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[-1, 1)`.
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }
}

/// xorshift64 (Marsaglia 2003), seeded with the raw state (which must not be zero).
pub struct XorShift64(pub u64);

impl XorShift64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// The repository root (case files are named relative to it).
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Loads `case_file` (relative to the repository root) with `--set` overrides.
pub fn load_case(case_file: &str, sets: &[&str]) -> Case {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Case::load(&repo().join(case_file), &sets).unwrap()
}

/// An empty scratch folder (not created) `alesph-NAME-PID` in the temporary directory,
/// removed when the guard is dropped unless the thread is panicking: a passing test leaves
/// nothing behind, a failing one leaves its outputs to look at.
pub fn scratch(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("alesph-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    Scratch(d)
}

/// A scratch folder's path that removes the folder (or file) when dropped ([`scratch`]).
#[derive(Debug)]
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = PathBuf;
    fn deref(&self) -> &PathBuf {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0).or_else(|_| std::fs::remove_file(&self.0));
        }
    }
}

/// The unit box (not periodic) filled with a cell-centred lattice of `n^D` particles and
/// closed by fixed no-slip walls (group "tank") at spacing `1/n`: the domain, the positions,
/// the volume per particle and the walls.
pub fn unit_tank<const D: usize>(n: usize) -> (Domain<D>, Vec<Vector<D>>, f64, Walls<D>) {
    let domain = Domain {
        lo: Vector::ZERO,
        hi: Vector::splat(1.0),
        periodic: [false; D],
    };
    let dx = 1.0 / n as f64;
    let (pos, vol) = alesph::cases::lattice(&domain, dx).unwrap();
    let mut w = Walls::default();
    let elements: Vec<walls::Element<D>> = if D == 2 {
        walls::box_2d(Vector([0.0, 0.0]), Vector([1.0, 1.0]), true, dx)
            .into_iter()
            .map(|e| lift(&e.pos.0, &e.normal.0, e.area))
            .collect()
    } else {
        walls::box_3d(Vector::splat(0.0), Vector::splat(1.0), true, dx)
            .into_iter()
            .map(|e| lift(&e.pos.0, &e.normal.0, e.area))
            .collect()
    };
    w.add_group(
        WallGroup {
            name: "tank".into(),
            motion: Motion::Fixed,
            slip: Slip::NoSlip,
        },
        &elements,
    );
    (domain, pos, vol, w)
}

/// A 2D or 3D element as an element of dimension `D` (the first `D` components).
pub fn lift<const D: usize>(p: &[f64], n: &[f64], area: f64) -> walls::Element<D> {
    let (mut a, mut b) = (Vector::ZERO, Vector::ZERO);
    a.0.copy_from_slice(&p[..D]);
    b.0.copy_from_slice(&n[..D]);
    walls::Element {
        pos: a,
        normal: b,
        area,
    }
}

/// What one rank returns from [`shift_walled_cube`]: the L∞(∇C) history, the global index
/// and final position of each particle it owns, and every rank's load (empty on one rank).
pub struct CubeShift {
    pub history: Vec<f64>,
    pub ids: Vec<usize>,
    pub pos: Vec<Vector<3>>,
    pub halo: usize,
    pub newton: usize,
    pub load: Vec<alesph::shifting::RankLoad>,
    /// Fluid pairs of this rank's rows at the start.
    pub pairs: usize,
}

/// The walled cube of paper §5 (`n³` particles, perturbed by ±0.1Δ per component), shifted by
/// `iterations` Newton–Raphson iterations of L-NIIPS on the ranks of `comm`: every rank builds
/// the same lattice, keeps its part by [`alesph::parallel::bisect`] and adds the halo, a
/// kernel support and the shift limit deep, with lists for its owned rows only (as
/// `Simulation` builds them). One rank is the serial reference.
pub fn shift_walled_cube(
    comm: &dyn alesph::parallel::Communicator,
    n: usize,
    iterations: usize,
) -> CubeShift {
    shift_walled_cube_with(comm, n, iterations, alesph::shifting::Product::Stored)
}

/// [`shift_walled_cube`] with the system's product `product`.
#[allow(dead_code)]
pub fn shift_walled_cube_with(
    comm: &dyn alesph::parallel::Communicator,
    n: usize,
    iterations: usize,
    product: alesph::shifting::Product,
) -> CubeShift {
    use alesph::kernel::{Kernel, WendlandC6};
    use alesph::neighbors::WallList;
    use alesph::parallel::{bisect, Halo};
    use alesph::shifting::{lniips_on_ranks, Pairs, Params};

    let (domain, mut pos, vol, walls) = unit_tank::<3>(n);
    let dx = 1.0 / n as f64;
    let mut rng = XorShift64(5);
    perturb(&domain, &mut pos, || (2.0 * rng.uniform() - 1.0) * 0.1 * dx);
    let part = bisect(&pos, comm.size());
    let ids: Vec<usize> = (0..pos.len())
        .filter(|&i| part[i] as usize == comm.rank())
        .collect();
    let mut ext: Vec<Vector<3>> = ids.iter().map(|&i| pos[i]).collect();
    let k = WendlandC6::<3>::new(2.0 * dx);
    let params = Params {
        threshold: 0.0,
        max_newton: iterations,
        min_decrease: 0.0,
        // Room to undo the ±0.1Δ perturbation; the halo covers it.
        max_shift: Some(0.3),
        product,
        ..Params::default()
    };
    let depth = k.support() + 2.0 * params.max_shift.unwrap_or(0.0) * dx + 1e-9;
    let halo = Halo::build(&domain, &ext, depth, comm);
    ext.resize(ids.len() + halo.len(), Vector::ZERO);
    halo.fill_vectors(comm, &mut ext);
    let vol = vec![vol; ext.len()];
    let support = k.support();
    let owned = ids.len();
    let mut refresh = |p: &[Vector<3>], out: &mut NeighborList<3>, w: &mut WallList<3>| {
        let grid = alesph::neighbors::CellGrid::build(&domain, p, support)?;
        *out = NeighborList::build_rows(&grid, &domain, p, owned, support);
        *w = WallList::build(&domain, &p[..owned], &walls.pos, support)?;
        Ok(())
    };
    let (mut before, mut scratch) = (Pairs::default(), Pairs::default());
    let (info, _) = lniips_on_ranks(
        &k,
        &domain,
        dx,
        &mut ext,
        &vol,
        &walls,
        &mut refresh,
        &params,
        comm,
        &mut before,
        &mut scratch,
        &halo,
        None,
    )
    .expect("L-NIIPS on the ranks");
    assert_eq!(info.failed_solves, 0, "{:?}", info.last_failure);
    ext.truncate(ids.len());
    CubeShift {
        history: info.history,
        ids,
        pos: ext,
        halo: halo.len(),
        newton: info.newton_iterations,
        load: info.load,
        pairs: before.fluid.pairs(),
    }
}

/// Largest relative difference between two L∞ histories of equal length, and the largest
/// distance (in units of the spacing `dx`) between the ranks' final positions and the
/// reference's.
pub fn cube_difference(reference: &CubeShift, ranks: &[CubeShift], dx: f64) -> (f64, f64) {
    let mut dh: f64 = 0.0;
    let mut dp: f64 = 0.0;
    for r in ranks {
        assert_eq!(
            r.history.len(),
            reference.history.len(),
            "same number of iterations"
        );
        for (a, b) in r.history.iter().zip(&reference.history) {
            dh = dh.max((a - b).abs() / b.abs());
        }
        for (&id, p) in r.ids.iter().zip(&r.pos) {
            dp = dp.max((*p - reference.pos[id]).norm() / dx);
        }
    }
    (dh, dp)
}

/// The `Float64` point data and points of a `.vtu` file as `io::write_vtu` writes it (base64
/// binary blocks behind a `UInt64` byte count), by array name, each component flat.
pub fn read_vtu(path: &Path) -> std::collections::HashMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = std::collections::HashMap::new();
    for chunk in text.split("<DataArray ").skip(1) {
        let (head, rest) = chunk.split_once('>').unwrap();
        if !head.contains("type=\"Float64\"") {
            continue;
        }
        let name = head
            .split("Name=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        let data = base64_decode(rest.split('<').next().unwrap());
        let n = u64::from_le_bytes(data[..8].try_into().unwrap()) as usize;
        assert_eq!(n, data.len() - 8, "{}: {name}: byte count", path.display());
        let v = data[8..]
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
            .collect();
        out.insert(name.to_string(), v);
    }
    out
}

fn base64_decode(s: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("base64: {c}"),
    };
    let mut out = Vec::new();
    for q in s.trim().as_bytes().chunks(4) {
        let pad = q.iter().filter(|&&c| c == b'=').count();
        let v = q
            .iter()
            .map(|&c| if c == b'=' { 0 } else { value(c) as u32 })
            .fold(0u32, |a, x| a << 6 | x);
        out.extend_from_slice(&v.to_be_bytes()[1..4 - pad]);
    }
    out
}
