//! The free floor of a storey on a 10 cm grid, and the shortest walk over it: how the
//! procedural houses and the ProcTHOR importer join viewpoints that straight edges leave cut
//! off, as a capture crew walking the floor would.

/// The grid's cell side in metres.
pub(crate) const CELL: f64 = 0.1;

/// Cells of a box on the floor plane, each free or blocked.
pub(crate) struct FreeGrid {
    x0: f64,
    y0: f64,
    nx: usize,
    ny: usize,
    free: Vec<bool>,
}

impl FreeGrid {
    /// The grid over `[lo, hi]` whose free cells are those whose centre `is_free`.
    pub(crate) fn from_fn(lo: [f64; 2], hi: [f64; 2], is_free: impl Fn([f64; 2]) -> bool) -> Self {
        let nx = ((hi[0] - lo[0]) / CELL).ceil().max(0.0) as usize;
        let ny = ((hi[1] - lo[1]) / CELL).ceil().max(0.0) as usize;
        let mut grid = Self {
            x0: lo[0],
            y0: lo[1],
            nx,
            ny,
            free: vec![false; nx * ny],
        };
        for c in 0..grid.free.len() {
            grid.free[c] = is_free(grid.centre(c));
        }
        grid
    }

    /// The grid over `[lo, lo + size]`, free but for cells whose centre lies in one of
    /// `rects` (`[x0, y0, x1, y1]`) grown by `clearance` on every side.
    pub(crate) fn outside_rects(
        lo: [f64; 2],
        size: [f64; 2],
        rects: &[[f64; 4]],
        clearance: f64,
    ) -> Self {
        let (x0, y0) = (lo[0], lo[1]);
        let nx = (size[0] / CELL).ceil() as usize;
        let ny = (size[1] / CELL).ceil() as usize;
        let mut free = vec![true; nx * ny];
        for r in rects {
            let i0 = (((r[0] - clearance - x0) / CELL - 0.5).ceil().max(0.0)) as usize;
            let j0 = (((r[1] - clearance - y0) / CELL - 0.5).ceil().max(0.0)) as usize;
            let i1 = (((r[2] + clearance - x0) / CELL - 0.5).floor()).min(nx as f64 - 1.0);
            let j1 = (((r[3] + clearance - y0) / CELL - 0.5).floor()).min(ny as f64 - 1.0);
            if i1 < 0.0 || j1 < 0.0 {
                continue;
            }
            for j in j0..=j1 as usize {
                for i in i0..=i1 as usize {
                    free[j * nx + i] = false;
                }
            }
        }
        Self {
            x0,
            y0,
            nx,
            ny,
            free,
        }
    }

    fn cell_of(&self, p: [f64; 2]) -> Option<usize> {
        let i = ((p[0] - self.x0) / CELL).floor();
        let j = ((p[1] - self.y0) / CELL).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.nx && (j as usize) < self.ny)
            .then(|| j as usize * self.nx + i as usize)
    }

    fn centre(&self, c: usize) -> [f64; 2] {
        [
            self.x0 + ((c % self.nx) as f64 + 0.5) * CELL,
            self.y0 + ((c / self.nx) as f64 + 0.5) * CELL,
        ]
    }

    /// The shortest free walk (8-connected, breadth first) from any source to the cell of any
    /// target (`(id, point)`), as points from a source's cell to the target itself, and the
    /// target's id.
    pub(crate) fn path(
        &self,
        sources: &[[f64; 2]],
        targets: &[(usize, [f64; 2])],
    ) -> Option<(Vec<[f64; 2]>, usize)> {
        let mut goal = vec![usize::MAX; self.free.len()];
        for &(t, p) in targets {
            if let Some(c) = self.cell_of(p) {
                goal[c] = t;
            }
        }
        let mut prev = vec![usize::MAX; self.free.len()];
        let mut queue = std::collections::VecDeque::new();
        for c in sources.iter().filter_map(|&p| self.cell_of(p)) {
            if prev[c] == usize::MAX {
                prev[c] = c;
                queue.push_back(c);
            }
        }
        while let Some(c) = queue.pop_front() {
            if goal[c] != usize::MAX {
                let mut cells = vec![c];
                let mut k = c;
                while prev[k] != k {
                    k = prev[k];
                    cells.push(k);
                }
                cells.reverse();
                let mut points: Vec<[f64; 2]> = cells.iter().map(|&k| self.centre(k)).collect();
                let target = goal[c];
                let tp = targets.iter().find(|t| t.0 == target)?.1;
                *points.last_mut()? = tp;
                return Some((points, target));
            }
            let (i, j) = ((c % self.nx) as i64, (c / self.nx) as i64);
            for (di, dj) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
                let (a, b) = (i + di, j + dj);
                if a < 0 || b < 0 || a >= self.nx as i64 || b >= self.ny as i64 {
                    continue;
                }
                let n = b as usize * self.nx + a as usize;
                // Diagonal steps must not cut a blocked corner.
                let corner_ok = di == 0
                    || dj == 0
                    || (self.free[j as usize * self.nx + a as usize]
                        && self.free[b as usize * self.nx + i as usize]);
                if prev[n] == usize::MAX && (self.free[n] || goal[n] != usize::MAX) && corner_ok {
                    prev[n] = c;
                    queue.push_back(n);
                }
            }
        }
        None
    }
}

/// Component labels of an undirected graph, dense from 0 (0 = the component of node 0).
pub(crate) fn components(n: usize, edges: &[(usize, usize)]) -> Vec<usize> {
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut parent: Vec<usize> = (0..n).collect();
    for &(a, b) in edges {
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut label = vec![usize::MAX; n];
    let mut next = 0;
    (0..n)
        .map(|i| {
            let r = find(&mut parent, i);
            if label[r] == usize::MAX {
                label[r] = next;
                next += 1;
            }
            label[r]
        })
        .collect()
}
