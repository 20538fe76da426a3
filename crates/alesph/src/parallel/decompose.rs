//! Domain decomposition by recursive coordinate bisection (Berger & Bokhari 1987): the
//! particles are split into `parts` groups of equal count (±1), each a box of space, by
//! cutting the longest side of the current box at the count that gives each half its share of
//! parts. Deterministic: ties in a coordinate are broken by particle index, so every rank
//! computes the same decomposition from the same positions.

use crate::math::Vector;

/// The part (rank) of every particle, in `0..parts`.
pub fn bisect<const D: usize>(pos: &[Vector<D>], parts: usize) -> Vec<u32> {
    let id: Vec<u32> = (0..pos.len() as u32).collect();
    let cuts = Partition::build(pos, &id, parts);
    pos.iter().zip(&id).map(|(x, &i)| cuts.part(x, i)).collect()
}

/// The cuts of a bisection: which part owns a particle at a position, with its id breaking
/// ties in a coordinate. Between re-balancings the cuts stay fixed and a particle that
/// crossed one migrates to the part on its new side ([`super::migrate`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Partition<const D: usize> {
    nodes: Vec<Node>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Node {
    /// Every point here belongs to this part.
    Part(u32),
    /// Points with `(x[axis], id) < (at, id)` go to node `left`, the others to `right`.
    Cut {
        axis: usize,
        at: f64,
        id: u32,
        left: usize,
        right: usize,
    },
}

impl<const D: usize> Partition<D> {
    /// The bisection of the particles at `pos` with ids `id` into `parts` parts of equal
    /// count (±1): each cut lies on the first particle of its upper half in `(coordinate,
    /// id)` order, so the part of every particle used to build it is its half's.
    pub fn build(pos: &[Vector<D>], id: &[u32], parts: usize) -> Self {
        assert_eq!(pos.len(), id.len(), "one id per position");
        let mut nodes = Vec::new();
        let mut rows: Vec<u32> = (0..pos.len() as u32).collect();
        split(pos, id, &mut rows, 0, parts.max(1), &mut nodes);
        Partition { nodes }
    }

    /// The bisection of every rank's particles (collective): each rank gets the same cuts.
    /// It gathers every position on every rank, which is what a re-balancing costs here; a
    /// run on thousands of ranks would find the cuts by parallel selection instead.
    pub fn balance(pos: &[Vector<D>], id: &[u32], comm: &dyn super::Communicator) -> Self {
        let mine: Vec<f64> = pos
            .iter()
            .zip(id)
            .flat_map(|(x, &i)| x.0.into_iter().chain([i as f64]))
            .collect();
        let mut all = Vec::new();
        comm.all_gather(&mine, &mut all);
        let (pos, id): (Vec<Vector<D>>, Vec<u32>) = all
            .chunks_exact(D + 1)
            .map(|c| {
                let mut x = Vector::ZERO;
                x.0.copy_from_slice(&c[..D]);
                // Ids are exact in an f64.
                (x, c[D] as u32)
            })
            .unzip();
        Self::build(&pos, &id, comm.size())
    }

    /// The part that owns a particle with id `id` at `x`.
    pub fn part(&self, x: &Vector<D>, id: u32) -> u32 {
        let mut k = 0;
        loop {
            match self.nodes[k] {
                Node::Part(p) => return p,
                Node::Cut {
                    axis,
                    at,
                    id: cut,
                    left,
                    right,
                } => {
                    let below = x.0[axis].total_cmp(&at).then(id.cmp(&cut)).is_lt();
                    k = if below { left } else { right };
                }
            }
        }
    }
}

/// Appends the node of `rows` (parts `first..first + parts`) and returns its index.
fn split<const D: usize>(
    pos: &[Vector<D>],
    id: &[u32],
    rows: &mut [u32],
    first: usize,
    parts: usize,
    nodes: &mut Vec<Node>,
) -> usize {
    let me = nodes.len();
    nodes.push(Node::Part(first as u32));
    if parts == 1 || rows.is_empty() {
        return me;
    }
    let mut lo = Vector::<D>::splat(f64::INFINITY);
    let mut hi = Vector::<D>::splat(f64::NEG_INFINITY);
    for &i in rows.iter() {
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
    let key = |i: u32| (pos[i as usize].0[axis], id[i as usize]);
    rows.sort_unstable_by(|&i, &j| {
        let (a, b) = (key(i), key(j));
        a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
    });
    let left = parts / 2;
    let cut = rows.len() * left / parts;
    let (at, cut_id) = key(rows[cut]);
    let (a, b) = rows.split_at_mut(cut);
    let l = split(pos, id, a, first, left, nodes);
    let r = split(pos, id, b, first + left, parts - left, nodes);
    nodes[me] = Node::Cut {
        axis,
        at,
        id: cut_id,
        left: l,
        right: r,
    };
    me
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
