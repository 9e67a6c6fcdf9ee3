//! A bounding-box tree over the pieces of Π's arc-length table, so that
//! T_cf's global search (the nearest foot point, [`crate::frenet`]) visits
//! O(log n) pieces instead of all n: a 100 km road has 50 000 of them.
//!
//! A piece of arc length ℓ between nodes a and b lies inside the ellipse
//! with foci a, b and major axis ℓ, hence inside the disk of radius ℓ/2
//! about their midpoint; each leaf box bounds those disks, so the distance
//! from a point to a box is a lower bound on its distance to every point of
//! the pieces inside.

use crate::path::PathSample;

/// Pieces per leaf: a leaf's pieces are tested one by one.
const LEAF_PIECES: usize = 8;

/// An axis-aligned box [m].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Aabb {
    lo: [f64; 2],
    hi: [f64; 2],
}

impl Aabb {
    const EMPTY: Self = Self {
        lo: [f64::INFINITY; 2],
        hi: [f64::NEG_INFINITY; 2],
    };

    /// The box around the disk that holds the piece from `a` to `b`.
    fn of_piece(a: &PathSample, b: &PathSample) -> Self {
        let r = 0.5 * (b.s - a.s) * (1.0 + 1e-9) + 1e-9;
        let (cx, cy) = (0.5 * (a.x + b.x), 0.5 * (a.y + b.y));
        Self {
            lo: [cx - r, cy - r],
            hi: [cx + r, cy + r],
        }
    }

    fn union(self, o: Self) -> Self {
        Self {
            lo: [self.lo[0].min(o.lo[0]), self.lo[1].min(o.lo[1])],
            hi: [self.hi[0].max(o.hi[0]), self.hi[1].max(o.hi[1])],
        }
    }

    /// Distance from `p` to the box (0 inside) [m].
    fn distance(&self, p: [f64; 2]) -> f64 {
        let dx = (self.lo[0] - p[0]).max(p[0] - self.hi[0]).max(0.0);
        let dy = (self.lo[1] - p[1]).max(p[1] - self.hi[1]).max(0.0);
        (dx * dx + dy * dy).sqrt()
    }
}

/// One node of the tree: the pieces `first..end` and their box; an inner
/// node's children are the two halves of its range.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    bounds: Aabb,
    first: usize,
    end: usize,
    children: Option<[usize; 2]>,
}

/// The tree over the pieces between consecutive `nodes` of Π's table.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct PathIndex {
    tree: Vec<Node>,
    piece_bounds: Vec<Aabb>,
}

impl PathIndex {
    /// The tree over the pieces `nodes[k]`–`nodes[k + 1]`.
    pub(crate) fn new(nodes: &[PathSample]) -> Self {
        let piece_bounds: Vec<Aabb> = nodes
            .windows(2)
            .map(|w| Aabb::of_piece(&w[0], &w[1]))
            .collect();
        let mut index = Self {
            tree: Vec::new(),
            piece_bounds,
        };
        if !index.piece_bounds.is_empty() {
            index.build(0, index.piece_bounds.len());
        }
        index
    }

    /// Adds the subtree over pieces `first..end`; returns its node's slot.
    fn build(&mut self, first: usize, end: usize) -> usize {
        let slot = self.tree.len();
        self.tree.push(Node {
            bounds: Aabb::EMPTY,
            first,
            end,
            children: None,
        });
        let bounds = if end - first <= LEAF_PIECES {
            self.piece_bounds[first..end]
                .iter()
                .fold(Aabb::EMPTY, |b, p| b.union(*p))
        } else {
            let mid = first + (end - first) / 2;
            let (l, r) = (self.build(first, mid), self.build(mid, end));
            self.tree[slot].children = Some([l, r]);
            self.tree[l].bounds.union(self.tree[r].bounds)
        };
        self.tree[slot].bounds = bounds;
        slot
    }

    /// Calls `visit(k, bound)` for every piece k that may hold a point of Π
    /// within `bound` of `p`, nearer boxes first. `visit` returns the bound
    /// for the rest of the search (the distance to the nearest point of Π
    /// found so far, or anything larger), which prunes the boxes beyond it.
    pub(crate) fn search(
        &self,
        p: [f64; 2],
        mut bound: f64,
        mut visit: impl FnMut(usize, f64) -> f64,
    ) {
        let Some(root) = self.tree.first() else {
            return;
        };
        // Depth-first, nearer child on top: the stack never holds more than
        // one entry per level plus one, and the tree is ~log2(n) deep.
        let mut stack = [(0usize, 0.0f64); 2 * usize::BITS as usize];
        stack[0] = (0, root.bounds.distance(p));
        let mut len = 1;
        while len > 0 {
            len -= 1;
            let (slot, dist) = stack[len];
            if dist > bound {
                continue;
            }
            let node = &self.tree[slot];
            match node.children {
                Some([l, r]) => {
                    let (dl, dr) = (
                        self.tree[l].bounds.distance(p),
                        self.tree[r].bounds.distance(p),
                    );
                    // The nearer child is popped first.
                    let pair = if dl <= dr {
                        [(r, dr), (l, dl)]
                    } else {
                        [(l, dl), (r, dr)]
                    };
                    stack[len..len + 2].copy_from_slice(&pair);
                    len += 2;
                }
                None => {
                    for k in node.first..node.end {
                        if self.piece_bounds[k].distance(p) <= bound {
                            bound = visit(k, bound);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(s: f64, x: f64, y: f64) -> PathSample {
        PathSample {
            s,
            x,
            y,
            heading: 0.0,
            curvature: 0.0,
            dcurvature: 0.0,
        }
    }

    #[test]
    fn visits_only_pieces_within_the_bound() {
        // A straight line of 100 pieces, 1 m each, along +x.
        let nodes: Vec<PathSample> = (0..=100).map(|k| sample(k as f64, k as f64, 0.0)).collect();
        let index = PathIndex::new(&nodes);
        let mut seen = Vec::new();
        index.search([50.2, 0.5], 1.0, |k, b| {
            seen.push(k);
            b
        });
        seen.sort();
        assert_eq!(seen, vec![49, 50, 51], "{seen:?}");
    }

    #[test]
    fn a_shrinking_bound_prunes_the_rest() {
        let nodes: Vec<PathSample> = (0..=1000)
            .map(|k| sample(k as f64, k as f64, 0.0))
            .collect();
        let index = PathIndex::new(&nodes);
        let mut visits = 0;
        index.search([700.5, 3.0], f64::INFINITY, |k, b| {
            visits += 1;
            b.min((k as f64 + 0.5 - 700.5).abs() + 3.0)
        });
        assert!(visits < 40, "{visits} visits");
    }
}
