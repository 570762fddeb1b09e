//! Points hashed into cubic cells, for "is there a point within `d` of this one" queries.

use nalgebra::Point3;
use std::collections::HashMap;

/// The integer cell of edge `cell` (metres) holding `p`.
pub fn cell_key(p: &Point3<f64>, cell: f64) -> (i64, i64, i64) {
    (
        (p.x / cell).floor() as i64,
        (p.y / cell).floor() as i64,
        (p.z / cell).floor() as i64,
    )
}

/// Points bucketed by [`cell_key`].
#[derive(Clone, Debug)]
pub struct PointGrid {
    cell: f64,
    cells: HashMap<(i64, i64, i64), Vec<Point3<f64>>>,
}

impl PointGrid {
    /// A grid of edge `cell` metres (> 0) over `points`; queries are fastest for `d <= cell`.
    pub fn new(points: impl IntoIterator<Item = Point3<f64>>, cell: f64) -> Self {
        let mut cells: HashMap<_, Vec<_>> = HashMap::new();
        for p in points {
            cells.entry(cell_key(&p, cell)).or_default().push(p);
        }
        PointGrid { cell, cells }
    }

    /// Whether some point of the grid is within `d` metres of `p`.
    pub fn near(&self, p: &Point3<f64>, d: f64) -> bool {
        // Cells this many steps away can hold a point within `d` (1 for d <= cell).
        let r = ((d / self.cell).ceil() as i64).max(1);
        let (a, b, c) = cell_key(p, self.cell);
        (-r..=r).any(|i| {
            (-r..=r).any(|j| {
                (-r..=r).any(|k| {
                    self.cells
                        .get(&(a + i, b + j, c + k))
                        .is_some_and(|q| q.iter().any(|q| (q - p).norm() <= d))
                })
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_finds_points_across_cells_and_only_within_the_distance() {
        let grid = PointGrid::new(
            [Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 1.0, 1.0)],
            0.03,
        );
        // Just across a cell boundary from the origin's cell.
        assert!(grid.near(&Point3::new(-0.029, 0.0, 0.0), 0.03));
        assert!(!grid.near(&Point3::new(-0.031, 0.0, 0.0), 0.03));
        // Farther than one cell: the search widens.
        assert!(grid.near(&Point3::new(1.0, 1.0, 1.09), 0.1));
        assert!(!grid.near(&Point3::new(1.0, 1.0, 1.11), 0.1));
        assert!(!PointGrid::new([], 0.03).near(&Point3::origin(), 0.03));
    }
}
