//! Domain decomposition by recursive coordinate bisection (Berger & Bokhari 1987): the
//! particles are split into `parts` groups of equal count (±1), each a box of space, by
//! cutting the longest side of the current box at the count that gives each half its share of
//! parts. Deterministic: ties in a coordinate are broken by particle index, so every rank
//! computes the same decomposition from the same positions.

use crate::math::Vector;

/// The part (rank) of every particle, in `0..parts`.
pub fn bisect<const D: usize>(pos: &[Vector<D>], parts: usize) -> Vec<u32> {
    let mut part = vec![0u32; pos.len()];
    let mut ids: Vec<u32> = (0..pos.len() as u32).collect();
    split(pos, &mut ids, 0, parts.max(1), &mut part);
    part
}

fn split<const D: usize>(
    pos: &[Vector<D>],
    ids: &mut [u32],
    first: usize,
    parts: usize,
    part: &mut [u32],
) {
    if parts == 1 || ids.is_empty() {
        for &i in ids.iter() {
            part[i as usize] = first as u32;
        }
        return;
    }
    let mut lo = Vector::<D>::splat(f64::INFINITY);
    let mut hi = Vector::<D>::splat(f64::NEG_INFINITY);
    for &i in ids.iter() {
        for a in 0..D {
            lo.0[a] = lo.0[a].min(pos[i as usize].0[a]);
            hi.0[a] = hi.0[a].max(pos[i as usize].0[a]);
        }
    }
    let axis = (0..D)
        .max_by(|&a, &b| {
            (hi.0[a] - lo.0[a])
                .total_cmp(&(hi.0[b] - lo.0[b]))
                .then(b.cmp(&a))
        })
        .unwrap_or(0);
    ids.sort_unstable_by(|&i, &j| {
        pos[i as usize].0[axis]
            .total_cmp(&pos[j as usize].0[axis])
            .then(i.cmp(&j))
    });
    let left = parts / 2;
    let cut = ids.len() * left / parts;
    let (a, b) = ids.split_at_mut(cut);
    split(pos, a, first, left, part);
    split(pos, b, first + left, parts - left, part);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_are_balanced_and_separated() {
        // A 13 × 7 lattice, longest along x, into 1..6 parts.
        let pos: Vec<Vector<2>> = (0..13 * 7)
            .map(|k| Vector([(k % 13) as f64, (k / 13) as f64 * 0.5]))
            .collect();
        for parts in 1..=6 {
            let p = bisect(&pos, parts);
            let mut count = vec![0usize; parts];
            for &r in &p {
                count[r as usize] += 1;
            }
            let (min, max) = (count.iter().min().unwrap(), count.iter().max().unwrap());
            assert!(max - min <= 1, "{parts} parts: {count:?}");
        }
        // Two parts: cut across x, the lower half of the x-coordinates in part 0.
        let p = bisect(&pos, 2);
        let max0 = pos
            .iter()
            .zip(&p)
            .filter(|(_, &r)| r == 0)
            .map(|(x, _)| x.0[0])
            .fold(f64::MIN, f64::max);
        let min1 = pos
            .iter()
            .zip(&p)
            .filter(|(_, &r)| r == 1)
            .map(|(x, _)| x.0[0])
            .fold(f64::MAX, f64::min);
        assert!(max0 <= min1);
        assert_eq!(bisect(&pos, 4), bisect(&pos, 4), "deterministic");
    }
}
