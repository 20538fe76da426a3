//! O(N²) reference neighbour search, the oracle for the cell list's tests.

use crate::domain::Domain;
use crate::math::Vector;

/// Sorted neighbour indices of every particle within `radius` (minimum image).
pub fn naive_neighbors<const D: usize>(
    domain: &Domain<D>,
    pos: &[Vector<D>],
    radius: f64,
) -> Vec<Vec<usize>> {
    let r2 = radius * radius;
    (0..pos.len())
        .map(|i| {
            (0..pos.len())
                .filter(|&j| j != i && domain.min_image(pos[i] - pos[j]).norm2() < r2)
                .collect()
        })
        .collect()
}
