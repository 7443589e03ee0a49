//! Pairs of nearby points in O(N) per query: a uniform grid rebuilt at every control update.
//!
//! Points are binned into square cells of side `cell` (linked lists through one array, no
//! allocation once warm). Two points closer than `cell` lie in the same or in adjacent
//! cells, so scanning each cell against itself and four of its neighbours (a half stencil:
//! east, north-west, north, north-east) visits every such pair exactly once. The grid covers
//! the points' bounding box; when that box would need more than `4 N + 64` cells the cells
//! are enlarged, which keeps memory and the scan bounded by the number of points whatever
//! their spread (a larger cell only adds candidate pairs, never loses one).

const NONE: u32 = u32::MAX;

/// A uniform grid over a set of points (see the module documentation).
#[derive(Debug, Clone, Default)]
pub struct NeighbourGrid {
    cell: f64,
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    head: Vec<u32>,
    next: Vec<u32>,
    cell_of: Vec<(usize, usize)>,
}

impl NeighbourGrid {
    /// An empty grid.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// The cell side in use after [`NeighbourGrid::build`] \[m\] (at least the one asked for).
    #[must_use]
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// Bin `points` (finite) into cells of side at least `cell` (> 0, finite).
    pub fn build(&mut self, points: &[[f64; 2]], cell: f64) {
        let n = points.len();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if n == 0 {
            lo = [0.0; 2];
            hi = [0.0; 2];
        }
        let max_cells = (4 * n + 64) as f64;
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        let mut c = cell.max(1e-9);
        // (w/c + 1)(h/c + 1) <= max_cells: enlarge c until it holds (a few iterations).
        while (w / c + 1.0) * (h / c + 1.0) > max_cells {
            c *= 1.5;
        }
        self.cell = c;
        self.origin = lo;
        self.nx = (w / c) as usize + 1;
        self.ny = (h / c) as usize + 1;
        self.head.clear();
        self.head.resize(self.nx * self.ny, NONE);
        self.next.clear();
        self.next.resize(n, NONE);
        self.cell_of.clear();
        for (i, p) in points.iter().enumerate() {
            let cx = (((p[0] - lo[0]) / c) as usize).min(self.nx - 1);
            let cy = (((p[1] - lo[1]) / c) as usize).min(self.ny - 1);
            let k = cy * self.nx + cx;
            self.next[i] = self.head[k];
            self.head[k] = i as u32;
            self.cell_of.push((cx, cy));
        }
    }

    /// Call `f(i, j, d²)` (`i ≠ j`, each unordered pair once, in no particular order) for
    /// every pair of the points last built whose squared distance is below `radius²`;
    /// `radius` must not exceed [`NeighbourGrid::cell`].
    pub fn for_each_pair(
        &self,
        points: &[[f64; 2]],
        radius: f64,
        mut f: impl FnMut(usize, usize, f64),
    ) {
        let r2 = radius * radius;
        let (nx, ny) = (self.nx, self.ny);
        for cy in 0..ny {
            for cx in 0..nx {
                let mut i = self.head[cy * nx + cx];
                while i != NONE {
                    let pi = points[i as usize];
                    // The same cell: the points after i in its list.
                    let mut j = self.next[i as usize];
                    while j != NONE {
                        let d2 = dist2(pi, points[j as usize]);
                        if d2 < r2 {
                            f(i as usize, j as usize, d2);
                        }
                        j = self.next[j as usize];
                    }
                    // Four neighbours: east, and the three cells of the row above.
                    for (dx, dy) in [(1isize, 0isize), (-1, 1), (0, 1), (1, 1)] {
                        let (ox, oy) = (cx as isize + dx, cy as isize + dy);
                        if ox < 0 || oy < 0 || ox as usize >= nx || oy as usize >= ny {
                            continue;
                        }
                        let mut j = self.head[oy as usize * nx + ox as usize];
                        while j != NONE {
                            let d2 = dist2(pi, points[j as usize]);
                            if d2 < r2 {
                                f(i as usize, j as usize, d2);
                            }
                            j = self.next[j as usize];
                        }
                    }
                    i = self.next[i as usize];
                }
            }
        }
    }
}

#[inline]
fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    dx * dx + dy * dy
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(n: usize, spread: f64, seed: u64) -> Vec<[f64; 2]> {
        let mut s = seed;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n).map(|_| [spread * rnd(), spread * rnd()]).collect()
    }

    /// Against the O(N²) double loop: the same pairs, each once.
    #[test]
    fn finds_exactly_the_pairs_of_the_double_loop() {
        let mut g = NeighbourGrid::new();
        for (n, spread, radius, seed) in [
            (50, 5.0, 0.7, 1),
            (200, 20.0, 1.5, 2),
            (30, 0.5, 0.7, 3),     // everything in one cell
            (100, 1000.0, 2.0, 4), // sparse: the cells are enlarged
            (1, 1.0, 1.0, 5),
            (0, 1.0, 1.0, 6),
        ] {
            let p = points(n, spread, seed);
            g.build(&p, radius);
            assert!(g.cell() >= radius);
            let mut got = Vec::new();
            g.for_each_pair(&p, radius, |i, j, d2| {
                assert!((d2 - dist2(p[i], p[j])).abs() == 0.0);
                got.push((i.min(j), i.max(j)));
            });
            got.sort_unstable();
            let mut want = Vec::new();
            for i in 0..n {
                for j in i + 1..n {
                    if dist2(p[i], p[j]) < radius * radius {
                        want.push((i, j));
                    }
                }
            }
            assert_eq!(got, want, "n {n} spread {spread}");
            assert!(g.head.len() <= 4 * n + 64 + 4 * (g.nx + g.ny));
        }
    }
}
