//! What differs between 2D and 3D, in one place.
//!
//! The solver is generic over the dimension `D`; a case file names it at run time. Two things
//! cannot be written once for every `D`: choosing `D` from the case file, done by [`dispatch`]
//! and nowhere else, and the geometry builders that exist in one dimension only (2D polylines,
//! 3D planar polygons, the box tessellations of `walls::geometry`). The latter are the
//! [`Dimension`] trait, implemented by the marker [`Dim<2>`] and [`Dim<3>`]: generic code
//! names the bound `Dim<D>: Dimension<D>` instead of testing `D == 2` and casting vectors.
//! The trait also names each dimension's analytic periodic vortex (the Taylor–Green vortex
//! exists in 2D, the Beltrami flow in 3D).

use crate::cases::{BeltramiCase, Built, SetupError, TaylorGreenCase};
use crate::config;
use crate::math::Vector;
use crate::walls::{self, Element};

/// The marker type of dimension `D`.
pub struct Dim<const D: usize>;

/// A wall shape asked of a dimension that has no such shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("shape \"{shape}\" is for dimension {needs}")]
pub struct WrongDimension {
    /// The shape's name in the case file.
    pub shape: &'static str,
    /// The dimension that has it.
    pub needs: usize,
}

/// Geometry that exists differently (or only) in one dimension.
pub trait Dimension<const D: usize> {
    /// Wall elements of the axis-aligned box `[lo, hi]`, with the fluid inside
    /// (`fluid_inside`, a tank) or outside (an obstacle).
    fn box_walls(lo: Vector<D>, hi: Vector<D>, fluid_inside: bool, dx: f64) -> Vec<Element<D>>;

    /// Wall elements of a polyline with the fluid on its left (2D only).
    fn polyline_walls(
        vertices: &[Vector<D>],
        closed: bool,
        dx: f64,
    ) -> Result<Vec<Element<D>>, WrongDimension>;

    /// Wall elements of a planar polygon counter-clockwise seen from the fluid (3D only);
    /// `Ok(None)` when its vertices span no area.
    fn polygon_walls(
        vertices: &[Vector<D>],
        dx: f64,
    ) -> Result<Option<Vec<Element<D>>>, WrongDimension>;

    /// Wall elements of a nozzle face through `centre` normal to the unit `direction` (into
    /// the fluid): a slot of `width` in 2D, a disc of diameter `width` in 3D.
    fn nozzle_face(centre: Vector<D>, direction: Vector<D>, width: f64, dx: f64)
        -> Vec<Element<D>>;

    /// Area of that nozzle face: the width per unit depth in 2D, `π width²/4` in 3D (the
    /// area the jet's momentum flux `ρU²A` is taken over).
    fn nozzle_area(width: f64) -> f64;

    /// The analytic periodic vortex case of this dimension (`taylor_green` in 2D,
    /// `beltrami` in 3D; case validation pairs each kind with its dimension).
    fn vortex(spec: &config::Case, file: &str) -> Result<Built<D>, SetupError>;
}

impl Dimension<2> for Dim<2> {
    fn box_walls(lo: Vector<2>, hi: Vector<2>, fluid_inside: bool, dx: f64) -> Vec<Element<2>> {
        walls::box_2d(lo, hi, fluid_inside, dx)
    }

    fn polyline_walls(
        vertices: &[Vector<2>],
        closed: bool,
        dx: f64,
    ) -> Result<Vec<Element<2>>, WrongDimension> {
        Ok(walls::polyline_2d(vertices, closed, dx))
    }

    fn polygon_walls(
        _vertices: &[Vector<2>],
        _dx: f64,
    ) -> Result<Option<Vec<Element<2>>>, WrongDimension> {
        Err(WrongDimension {
            shape: "polygon",
            needs: 3,
        })
    }

    fn nozzle_face(
        centre: Vector<2>,
        direction: Vector<2>,
        width: f64,
        dx: f64,
    ) -> Vec<Element<2>> {
        walls::slot_2d(centre, direction, width, dx)
    }

    fn nozzle_area(width: f64) -> f64 {
        width
    }

    fn vortex(spec: &config::Case, file: &str) -> Result<Built<2>, SetupError> {
        TaylorGreenCase::build(spec, file)
    }
}

impl Dimension<3> for Dim<3> {
    fn box_walls(lo: Vector<3>, hi: Vector<3>, fluid_inside: bool, dx: f64) -> Vec<Element<3>> {
        walls::box_3d(lo, hi, fluid_inside, dx)
    }

    fn polyline_walls(
        _vertices: &[Vector<3>],
        _closed: bool,
        _dx: f64,
    ) -> Result<Vec<Element<3>>, WrongDimension> {
        Err(WrongDimension {
            shape: "polyline",
            needs: 2,
        })
    }

    fn polygon_walls(
        vertices: &[Vector<3>],
        dx: f64,
    ) -> Result<Option<Vec<Element<3>>>, WrongDimension> {
        Ok(walls::planar_polygon(vertices, dx))
    }

    fn nozzle_face(
        centre: Vector<3>,
        direction: Vector<3>,
        width: f64,
        dx: f64,
    ) -> Vec<Element<3>> {
        walls::disc_3d(centre, direction, width, dx)
    }

    fn nozzle_area(width: f64) -> f64 {
        0.25 * std::f64::consts::PI * width * width
    }

    fn vortex(spec: &config::Case, file: &str) -> Result<Built<3>, SetupError> {
        BeltramiCase::build(spec, file)
    }
}

/// Code generic over the dimension, to be run for the dimension a case file names.
pub trait ForDimension {
    /// What the code returns.
    type Output;
    /// Runs it in dimension `D`.
    fn run<const D: usize>(self) -> Self::Output
    where
        Dim<D>: Dimension<D>;
}

/// Runs `f` in dimension `dimension` (2 or 3; `None` for any other, which case validation
/// refuses before this point). The one place where a run-time dimension becomes a type.
pub fn dispatch<F: ForDimension>(dimension: usize, f: F) -> Option<F::Output> {
    match dimension {
        2 => Some(f.run::<2>()),
        3 => Some(f.run::<3>()),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Name;
    impl ForDimension for Name {
        type Output = usize;
        fn run<const D: usize>(self) -> usize
        where
            Dim<D>: Dimension<D>,
        {
            D
        }
    }

    #[test]
    fn dispatch_picks_the_named_dimension() {
        assert_eq!(dispatch(2, Name), Some(2));
        assert_eq!(dispatch(3, Name), Some(3));
        assert_eq!(dispatch(4, Name), None);
    }

    #[test]
    fn shapes_of_the_other_dimension_are_refused() {
        let e = <Dim<3> as Dimension<3>>::polyline_walls(&[], false, 0.1).unwrap_err();
        assert_eq!(e.to_string(), "shape \"polyline\" is for dimension 2");
        let e = <Dim<2> as Dimension<2>>::polygon_walls(&[], 0.1).unwrap_err();
        assert_eq!(e.needs, 3);
    }
}
