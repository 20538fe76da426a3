//! Geometry from STL: both encodings, areas and volumes of a cube and a sphere through their
//! wall elements, one error per defect (each with its file in `tests/data/stl/`), the
//! orientation repair, the inside test against a sphere, thin sheets, and cases whose walls are
//! STL surfaces (a tank filled from the geometry, a body in the flow).

mod support;

use alesph::config::Case;
use alesph::stl::{self, read, ElementParams, Inside, Mesh, Problem, Transform, P3};
use alesph::walls::{Element, Walls};
use std::path::PathBuf;
use support::repo;

fn data(name: &str) -> PathBuf {
    repo().join("crates/alesph/tests/data/stl").join(name)
}

fn problem(name: &str) -> Problem {
    stl::load(&data(name), &Transform::identity())
        .expect_err(name)
        .problem
}

/// An icosphere of radius `r` about `c`: the icosahedron's faces cut `levels` times in four,
/// the vertices pushed onto the sphere; wound outward.
fn sphere(r: f64, c: P3, levels: usize) -> Vec<[P3; 3]> {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let v: [P3; 12] = [
        [-1.0, g, 0.0],
        [1.0, g, 0.0],
        [-1.0, -g, 0.0],
        [1.0, -g, 0.0],
        [0.0, -1.0, g],
        [0.0, 1.0, g],
        [0.0, -1.0, -g],
        [0.0, 1.0, -g],
        [g, 0.0, -1.0],
        [g, 0.0, 1.0],
        [-g, 0.0, -1.0],
        [-g, 0.0, 1.0],
    ];
    let f = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let unit = |p: P3| {
        let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        p.map(|x| x / l)
    };
    let mid = |a: P3, b: P3| unit([0, 1, 2].map(|k| 0.5 * (a[k] + b[k])));
    let mut t: Vec<[P3; 3]> = f.iter().map(|f| f.map(|i| unit(v[i]))).collect();
    for _ in 0..levels {
        t = t
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
                [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
            })
            .collect();
    }
    t.iter()
        .map(|tri| tri.map(|p| [0, 1, 2].map(|k| c[k] + r * p[k])))
        .collect()
}

fn walls_of(elements: &[Element<3>]) -> Walls<3> {
    let mut w = Walls::default();
    w.add_group(
        alesph::walls::WallGroup {
            name: "solid".into(),
            motion: alesph::walls::Motion::Fixed,
            slip: alesph::walls::Slip::NoSlip,
        },
        elements,
    );
    w
}

/// A scratch file `alesph-stl-NAME-PID` in the temporary folder, removed when dropped.
fn temp(name: &str) -> support::Scratch {
    support::scratch(&format!("stl-{name}"))
}

#[test]
fn binary_and_ascii_files_give_the_same_elements() {
    let s = sphere(0.3, [0.1, -0.2, 0.05], 3);
    let (b, a) = (temp("sphere_b.stl"), temp("sphere_a.stl"));
    std::fs::write(&b, read::write_binary(&s)).unwrap();
    std::fs::write(&a, read::write_ascii(&s)).unwrap();
    let p = ElementParams::new(0.05, true);
    let (mb, ib) = stl::load(&b, &Transform::identity()).unwrap();
    let (ma, ia) = stl::load(&a, &Transform::identity()).unwrap();
    assert_eq!(ib, ia);
    assert_eq!(mb, ma);
    let (eb, ea) = (stl::elements(&mb, &p), stl::elements(&ma, &p));
    assert!(!eb.is_empty());
    assert_eq!(eb, ea);
}

#[test]
fn cube_and_sphere_elements_give_the_area_and_the_enclosed_volume() {
    // The unit cube in millimetres, made metres, turned and moved: the elements keep the
    // area 6 and the volume 1 (×10⁻⁶ m² and m³ here: Δ = 0.1 mm).
    let t = Transform {
        scale: 1e-3,
        rotations: vec![stl::Rotation {
            axis: [1.0, 2.0, 3.0],
            degrees: 37.0,
        }],
        translate: [0.5, 0.0, -0.2],
    };
    let (m, info) = stl::load(&data("cube.stl"), &t).unwrap();
    assert_eq!(
        (info.facets, info.vertices, info.shells, info.flipped),
        (12, 8, 1, 0)
    );
    for outside in [true, false] {
        let w = walls_of(&stl::elements(&m, &ElementParams::new(1e-4, outside)));
        let s = w.summary(0);
        assert!((s.area / 6e-6 - 1.0).abs() < 1e-9, "{s:?}");
        assert!(s.closure < 1e-9 * s.area, "{s:?}");
        assert!((s.volume.unwrap() / 1e-9 - 1.0).abs() < 1e-9, "{s:?}");
    }
    // A sphere of radius 0.5 (5120 facets) with Δ = R/10: area and volume within 1 % of the
    // sphere's (the facets alone are 0.3 % and 0.5 % short of them).
    let r = 0.5;
    let (m, _) = Mesh::from_soup(&sphere(r, [0.0; 3], 4)).unwrap();
    let w = walls_of(&stl::elements(&m, &ElementParams::new(0.05, true)));
    let s = w.summary(0);
    // `--nocapture` shows the figures docs/validation.md quotes.
    eprintln!("sphere R = 0.5, Δ = 0.05: {s:?}");
    let pi = std::f64::consts::PI;
    assert!((s.area / (4.0 * pi * r * r) - 1.0).abs() < 0.01, "{s:?}");
    assert!(
        (s.volume.unwrap() / (4.0 / 3.0 * pi * r * r * r) - 1.0).abs() < 0.01,
        "{s:?}"
    );
    // Elements of about Δ² on the smooth sphere (4πR²/Δ² ≈ 1257; cells cut by the surface
    // hold less), not one per facet (5120).
    assert!((1000..2000).contains(&s.elements), "{s:?}");
    // Normals out of the fluid (outside the sphere): into it.
    for k in 0..w.len() {
        assert!(w.pos[k].dot(&w.normal[k]) < 0.0);
    }
}

#[test]
fn every_defect_has_its_own_error() {
    assert!(matches!(problem("garbage.stl"), Problem::Format(_)));
    assert_eq!(problem("nan.stl"), Problem::NotFinite { facet: 0 });
    assert!(matches!(
        problem("degenerate.stl"),
        Problem::Degenerate { facet: 5, .. }
    ));
    assert_eq!(
        problem("duplicate.stl"),
        Problem::Duplicate {
            facet: 12,
            first: 3
        }
    );
    match problem("open.stl") {
        Problem::OpenEdge { count, .. } => assert_eq!(count, 3),
        p => panic!("{p:?}"),
    }
    match problem("nonmanifold.stl") {
        Problem::NonManifoldEdge { edge, facets } => {
            assert_eq!(facets.len(), 4);
            assert!(edge.iter().all(|p| p[0] == 1.0 && p[1] == 1.0));
        }
        p => panic!("{p:?}"),
    }
    assert!(matches!(
        problem("nonorientable.stl"),
        Problem::NonOrientable { .. }
    ));
    let e = stl::load(&data("missing.stl"), &Transform::identity()).unwrap_err();
    assert!(matches!(e.problem, Problem::Read(_)));
    // The messages name the file and the facet or the edge.
    let e = stl::load(&data("duplicate.stl"), &Transform::identity()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("duplicate.stl") && msg.contains("facet 12") && msg.contains("facet 3"),
        "{msg}"
    );
    let e = stl::load(&data("nonmanifold.stl"), &Transform::identity()).unwrap_err();
    assert!(e.to_string().contains("(1, 1, 0)"), "{e}");
}

#[test]
fn wrong_windings_and_normal_records_are_repaired_and_counted() {
    let (m, info) = stl::load(&data("cube_flipped.stl"), &Transform::identity()).unwrap();
    assert_eq!(info.flipped, 2);
    // The turned facets are wound as the file's others: the elements close the surface and
    // face into the cube (fluid outside) as those of the good file do.
    let (good, _) = stl::load(&data("cube.stl"), &Transform::identity()).unwrap();
    assert_eq!(m.volume(), good.volume());
    let p = ElementParams::new(0.1, true);
    let w = walls_of(&stl::elements(&m, &p));
    let s = w.summary(0);
    assert!((s.area - 6.0).abs() < 1e-12 && (s.volume.unwrap() - 1.0).abs() < 1e-12);
    for k in 0..w.len() {
        let c = w.pos[k].0.map(|x| x - 0.5);
        assert!(c[0] * w.normal[k].0[0] + c[1] * w.normal[k].0[1] + c[2] * w.normal[k].0[2] < 0.0);
    }
}

#[test]
fn the_inside_test_matches_the_sphere() {
    let (r, c) = (0.4, [0.05, 0.1, -0.02]);
    let (m, _) = Mesh::from_soup(&sphere(r, c, 3)).unwrap();
    let t = Inside::new(&m);
    let mut rng = support::XorShift64Star::new(7);
    let mut checked = 0;
    for _ in 0..20_000 {
        let p = [0, 1, 2].map(|k| c[k] + 1.2 * r * rng.symmetric());
        let d = (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>().sqrt();
        // Level 3: the facets lie within 0.5 % of R inside the sphere.
        if (d - r).abs() > 0.006 * r {
            assert_eq!(t.contains(p), d < r, "{p:?} at {d}");
            checked += 1;
        }
    }
    assert!(checked > 19_000);
    // Rays along the facets' edges and through vertices: a vertex of the mesh is on the
    // surface; points just inside and outside along x are counted right.
    for v in &m.vertices {
        let inner = [v[0] - (v[0] - c[0]) * 1e-3, v[1], v[2]];
        let d = |p: &P3| (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>().sqrt();
        if d(&inner) < r * (1.0 - 0.006) {
            assert!(t.contains(inner));
        }
    }
}

#[test]
fn a_sheet_thinner_than_the_support_is_found() {
    let (m, _) = stl::load(&data("thin.stl"), &Transform::identity()).unwrap();
    let el = stl::elements(&m, &ElementParams::new(0.05, true));
    let t = stl::thinnest(&m, &el, 0.2).unwrap();
    assert!((t.thickness - 0.01).abs() < 1e-9, "{t:?}");
    // Both faces of the plate, less the rims (whose rays leave through the sides).
    assert!(t.count > 2 * 300, "{t:?}");
    // The cube is 1 thick: nothing under a support of 0.2.
    let (c, _) = stl::load(&data("cube.stl"), &Transform::identity()).unwrap();
    assert!(stl::thinnest(&c, &stl::elements(&c, &ElementParams::new(0.05, true)), 0.2).is_none());
}

const TANK: &str = r#"
case = "tank"
dimension = 3
dx = 0.1
h_over_dx = 1.3
t_end = 0.01
cfl = 0.2
gravity = [0.0, 0.0, -9.81]

[domain]
lo = [0.0, 0.0, 0.0]
hi = [1.0, 1.0, 1.0]
periodic = [false, false, false]

[fluid]
rho0 = 1000.0
u_ref = 3.132
l_ref = 1.0

[[walls]]
name = "tank"
shape = "stl"
file = "cube.stl"
units = "m"
fluid = "inside"
"#;

/// The case `text` parsed as if read from the file `name` in the temporary folder (nothing
/// is written: building a case reads its file's name only, for relative paths and messages),
/// its STL files named by absolute path.
fn case_file(text: &str, name: &str) -> (Case, String) {
    let dir = data("");
    let text = text.replace("file = \"", &format!("file = \"{}/", dir.display()));
    let file = std::env::temp_dir().join(name).display().to_string();
    let case = Case::parse(&text, &file, &[]).unwrap();
    (case, file)
}

#[test]
fn a_tank_from_stl_is_filled_from_the_geometry() {
    let (case, file) = case_file(TANK, "tank_case.toml");
    let sim = alesph::run::build::<3>(&case, &file).unwrap();
    // The lattice points of the box inside the cube: all 10³.
    assert_eq!(sim.particles.len(), 1000);
    let s = sim.walls.summary(0);
    assert!((s.area - 6.0).abs() < 1e-9 && (s.volume.unwrap() - 1.0).abs() < 1e-9);
    // The same cube as a box wall holds as many particles (their positions differ after the
    // tank's relaxation to its walls, whose elements differ).
    let (boxed, bfile) = case_file(
        &TANK.replace(
            "shape = \"stl\"\nfile = \"cube.stl\"\nunits = \"m\"",
            "shape = \"box\"\nlo = [0.0, 0.0, 0.0]\nhi = [1.0, 1.0, 1.0]",
        ),
        "tank_box_case.toml",
    );
    let b = alesph::run::build::<3>(&boxed, &bfile).unwrap();
    assert_eq!(b.particles.len(), sim.particles.len());
    // A body in the flow: a cube half a metre wide inside a bigger box holds no fluid.
    let body = TANK
        .replace("hi = [1.0, 1.0, 1.0]", "hi = [2.0, 2.0, 2.0]")
        .replace("fluid = \"inside\"", "fluid = \"outside\"\nscale = 0.5\ntranslate = [0.7, 0.7, 0.7]")
        .replace("name = \"tank\"", "name = \"tank\"\nshape = \"box\"\nlo = [0.0, 0.0, 0.0]\nhi = [2.0, 2.0, 2.0]\nfluid = \"inside\"\n\n[[walls]]\nname = \"body\"");
    let (bc, bf) = case_file(&body, "body_case.toml");
    let s = alesph::run::build::<3>(&bc, &bf).unwrap();
    // 20³ points less the 5³ inside [0.7, 1.2]³.
    assert_eq!(s.particles.len(), 8000 - 125);
    assert!(s
        .particles
        .pos
        .iter()
        .all(|x| !(0..3).all(|a| x.0[a] > 0.7 && x.0[a] < 1.2)));
    let v = s.walls.summary(1);
    assert!((v.volume.unwrap() - 0.125).abs() < 1e-9, "{v:?}");
}

#[test]
fn still_water_in_a_tank_from_stl_stays_at_rest() {
    // The cube STL tank of 1 m under gravity, hydrostatic start, L-NIIPS + ACS, Δ = 0.1: its
    // faces are cut by the grid into the box wall's elements (the edges finer), so the
    // well-balanced state holds as in the box tank (max speed about 1e-13 m/s there). Facets
    // split into congruent pieces instead, merged by centroid (elements 0.71–1.43 Δ², their
    // centres off the cell centres by up to 0.1 Δ), set this water moving at 2.6e-3 m/s by
    // step 21 and 1e-2 m/s by t = 1 s.
    let text = std::fs::read_to_string(repo().join("cases/tank_hydrostatic3d.toml")).unwrap();
    let i = text.find("[[walls]]").unwrap();
    let text = format!(
        "{}[[walls]]\nname = \"tank\"\nshape = \"stl\"\nfile = \"cube.stl\"\nunits = \"m\"\nfluid = \"inside\"\n",
        &text[..i]
    )
    .replace("dx = 0.05", "dx = 0.1");
    let (case, file) = case_file(&text, "still_tank.toml");
    let mut sim = alesph::run::build::<3>(&case, &file).unwrap();
    for _ in 0..40 {
        let dt = sim.time_step();
        sim.advance(dt).unwrap();
    }
    let p = &sim.particles;
    let vmax = (0..p.len())
        .map(|i| p.mom[i].norm() / p.mass[i])
        .fold(0.0, f64::max);
    // √(gH) = 3.13 m/s.
    assert!(vmax < 1e-10 * 3.13, "max speed {vmax} m/s after 40 steps");
}

#[test]
fn stl_keys_are_checked_and_thin_solids_refused() {
    let e = Case::parse(&TANK.replace("units = \"m\"\n", ""), "t.toml", &[]).unwrap_err();
    assert_eq!(e.problem.key(), Some("walls[0].units (group \"tank\")"));
    let e = Case::parse(TANK, "t.toml", &["walls=[{ name = \"tank\", shape = \"stl\", file = \"cube.stl\", units = \"m\", fluid = \"inside\", edge_refine = 2.0 }]".into()]).unwrap_err();
    assert_eq!(
        e.problem.key(),
        Some("walls[0].edge_refine (group \"tank\")")
    );
    let two = TANK
        .replace("dimension = 3", "dimension = 2")
        .replace("[0.0, 0.0, 0.0]", "[0.0, 0.0]")
        .replace("[1.0, 1.0, 1.0]", "[1.0, 1.0]")
        .replace("[false, false, false]", "[false, false]")
        .replace("[0.0, 0.0, -9.81]", "[0.0, -9.81]");
    let e = Case::parse(&two, "t.toml", &[]).unwrap_err();
    assert!(e.to_string().contains("is for dimension 3"), "{e}");
    // A plate 0.01 thick as a body, Δ = 0.1: refused, naming the file and the key to set.
    let thin = TANK
        .replace("hi = [1.0, 1.0, 1.0]\nperiodic", "hi = [2.0, 2.0, 2.0]\nperiodic")
        .replace("name = \"tank\"\nshape = \"stl\"\nfile = \"cube.stl\"\nunits = \"m\"\nfluid = \"inside\"",
            "name = \"tank\"\nshape = \"box\"\nlo = [0.0, 0.0, 0.0]\nhi = [2.0, 2.0, 2.0]\nfluid = \"inside\"\n\n[[walls]]\nname = \"plate\"\nshape = \"stl\"\nfile = \"thin.stl\"\nunits = \"m\"\nfluid = \"outside\"\ntranslate = [0.5, 0.5, 0.95]");
    let (c, f) = case_file(&thin, "thin_case.toml");
    let e = alesph::run::build::<3>(&c, &f)
        .err()
        .expect("thin plate refused")
        .to_string();
    assert!(
        e.contains("thin.stl")
            && e.contains("thinner than the kernel support")
            && e.contains("thin = \"allow\""),
        "{e}"
    );
    let (c, f) = case_file(
        &thin.replace(
            "translate = [0.5, 0.5, 0.95]",
            "translate = [0.5, 0.5, 0.95]\nthin = \"allow\"",
        ),
        "thin_allowed_case.toml",
    );
    assert!(alesph::run::build::<3>(&c, &f).is_ok());
}
