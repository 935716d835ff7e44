//! Sphere–triangle contacts of mesh walls: the closest point of a triangle and the feature it lies on (Ericson,
//! Real-Time Collision Detection, 5.1.5), and the rule that keeps one contact per touching region where
//! triangles meet (a point on a shared edge or vertex is claimed once, by the best feature). WGSL twin:
//! `shaders/shared/mesh.wgsl`.
use crate::Vec3;

/// Where on a triangle (a, b, c) the closest point lies: its face, an edge (0: ab, 1: bc, 2: ca) or a
/// vertex (0: a, 1: b, 2: c).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    Face,
    Edge(u8),
    Vertex(u8),
}

impl Feature {
    /// Faces before edges before vertices (the better claim on a shared point).
    pub fn rank(self) -> u8 {
        match self {
            Feature::Face => 0,
            Feature::Edge(_) => 1,
            Feature::Vertex(_) => 2,
        }
    }

    /// The feature as 0 (face), 1..=3 (edges), 4..=6 (vertices): the code the GPU keeps.
    pub fn code(self) -> u32 {
        match self {
            Feature::Face => 0,
            Feature::Edge(k) => 1 + k as u32,
            Feature::Vertex(k) => 4 + k as u32,
        }
    }

    /// The triangle's vertex slots the feature is made of (0..3 of a, b, c).
    pub fn corners(self) -> &'static [usize] {
        match self {
            Feature::Face => &[0, 1, 2],
            Feature::Edge(0) => &[0, 1],
            Feature::Edge(1) => &[1, 2],
            Feature::Edge(_) => &[2, 0],
            Feature::Vertex(0) => &[0],
            Feature::Vertex(1) => &[1],
            Feature::Vertex(_) => &[2],
        }
    }
}

/// The point of triangle (a, b, c) closest to p, and its feature.
pub fn closest_point_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, Feature) {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(0));
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + ab * (d1 / (d1 - d3)), Feature::Edge(0));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + ac * (d2 / (d2 - d6)), Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return (
            b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))),
            Feature::Edge(1),
        );
    }
    let denom = 1.0 / (va + vb + vc);
    (a + ab * (vb * denom) + ac * (vc * denom), Feature::Face)
}

/// A touching triangle: its index, the vertex indices of its corners, and the feature its closest point is on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Touch {
    pub triangle: u32,
    pub corners: [u32; 3],
    pub feature: Feature,
}

/// Whether touch `k` of `touches` is a contact of its own: a face always is; a point on an edge or vertex is
/// not if another touching triangle holds that edge or vertex with a better claim (a lower feature rank, or the
/// same rank and a lower index) — so a sphere on a flat or convex seam has one contact, and one in a concave
/// corner has one per face, as on plane walls.
pub fn claims(touches: &[Touch], k: usize) -> bool {
    let t = touches[k];
    if t.feature == Feature::Face {
        return true;
    }
    let mine: Vec<u32> = t.feature.corners().iter().map(|&c| t.corners[c]).collect();
    !touches.iter().enumerate().any(|(j, o)| {
        j != k
            && mine.iter().all(|v| o.corners.contains(v))
            && (o.feature.rank(), o.triangle) < (t.feature.rank(), t.triangle)
    })
}

/// A uniform grid over a mesh's box (in the mesh's own frame) listing, per cell, the triangles that come within
/// `reach` of any point of it: a sphere of radius up to `reach` whose centre lies in a cell can touch only those.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshGrid {
    pub origin: Vec3,
    pub cell: f64,
    pub dims: [u32; 3],
    /// Cell c's triangles are `ids[offsets[c]..offsets[c + 1]]`; cells in x-fastest order.
    pub offsets: Vec<u32>,
    pub ids: Vec<u32>,
}

/// At most this many cells per mesh grid (the cell grows to fit).
pub const MAX_GRID_CELLS: u64 = 1 << 20;

impl MeshGrid {
    /// The grid for triangles `tri` of `vertices`, for spheres up to radius `reach`.
    pub fn new(vertices: &[Vec3], tri: &[[u32; 3]], reach: f64) -> MeshGrid {
        if tri.is_empty() {
            return MeshGrid::default();
        }
        let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
        for v in vertices {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        let reach = reach.max(1e-12);
        lo -= Vec3::repeat(reach);
        hi += Vec3::repeat(reach);
        let size = hi - lo;
        let mut cell = (2.0 * reach).max(size.max() / 256.0);
        let count =
            |cell: f64| -> [u32; 3] { [0, 1, 2].map(|a| ((size[a] / cell).ceil() as u32).max(1)) };
        while count(cell).iter().map(|&d| d as u64).product::<u64>() > MAX_GRID_CELLS {
            cell *= 1.25;
        }
        let dims = count(cell);
        let index =
            |x: f64, a: usize| (((x - lo[a]) / cell).floor().max(0.0) as u32).min(dims[a] - 1);
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); dims.iter().map(|&d| d as usize).product()];
        for (t, c) in tri.iter().enumerate() {
            let (a, b, cc) = (
                vertices[c[0] as usize],
                vertices[c[1] as usize],
                vertices[c[2] as usize],
            );
            let tlo = a.inf(&b).inf(&cc) - Vec3::repeat(reach);
            let thi = a.sup(&b).sup(&cc) + Vec3::repeat(reach);
            let (i0, i1) = (
                [0, 1, 2].map(|k| index(tlo[k], k)),
                [0, 1, 2].map(|k| index(thi[k], k)),
            );
            for z in i0[2]..=i1[2] {
                for y in i0[1]..=i1[1] {
                    for x in i0[0]..=i1[0] {
                        // Only cells the triangle comes within reach of (a cell's centre within reach plus
                        // half its diagonal).
                        let centre =
                            lo + Vec3::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5) * cell;
                        let (q, _) = closest_point_on_triangle(centre, a, b, cc);
                        if (q - centre).norm() <= reach + 0.5 * 3f64.sqrt() * cell {
                            let k = (x + dims[0] * (y + dims[1] * z)) as usize;
                            lists[k].push(t as u32);
                        }
                    }
                }
            }
        }
        let mut offsets = Vec::with_capacity(lists.len() + 1);
        let mut ids = Vec::new();
        offsets.push(0);
        for l in &lists {
            ids.extend_from_slice(l);
            offsets.push(ids.len() as u32);
        }
        MeshGrid {
            origin: lo,
            cell,
            dims,
            offsets,
            ids,
        }
    }

    /// The cell of a point in the mesh's frame, None outside the grid.
    pub fn cell_of(&self, p: Vec3) -> Option<usize> {
        if self.offsets.is_empty() {
            return None;
        }
        let mut k = [0u32; 3];
        for a in 0..3 {
            let x = ((p[a] - self.origin[a]) / self.cell).floor();
            if !(x >= 0.0 && x < self.dims[a] as f64) {
                return None;
            }
            k[a] = x as u32;
        }
        Some((k[0] + self.dims[0] * (k[1] + self.dims[1] * k[2])) as usize)
    }

    /// The triangles a sphere centred at p (mesh frame) may touch.
    pub fn candidates(&self, p: Vec3) -> &[u32] {
        match self.cell_of(p) {
            Some(c) => &self.ids[self.offsets[c] as usize..self.offsets[c + 1] as usize],
            None => &[],
        }
    }
}

#[cfg(test)]
fn v3(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

/// The 8 corners and 12 triangles (outward-facing, each face's diagonal a seam) of the cube [0, a]^3: the
/// tests' mesh box.
pub fn cube(a: f64) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let v = (0..8)
        .map(|k| {
            Vec3::new(
                (k & 1) as f64 * a,
                ((k >> 1) & 1) as f64 * a,
                ((k >> 2) & 1) as f64 * a,
            )
        })
        .collect();
    let t = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    (v, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }

    #[test]
    fn the_closest_point_is_found_on_every_feature() {
        let (a, b, c) = (v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0));
        let cases = [
            (v(0.2, 0.2, 1.0), v(0.2, 0.2, 0.0), Feature::Face),
            (v(-1.0, -1.0, 0.5), a, Feature::Vertex(0)),
            (v(2.0, -0.5, 0.0), b, Feature::Vertex(1)),
            (v(-0.1, 3.0, 0.0), c, Feature::Vertex(2)),
            (v(0.5, -2.0, 1.0), v(0.5, 0.0, 0.0), Feature::Edge(0)),
            (v(1.0, 1.0, 0.0), v(0.5, 0.5, 0.0), Feature::Edge(1)),
            (v(-3.0, 0.25, -1.0), v(0.0, 0.25, 0.0), Feature::Edge(2)),
        ];
        for (p, q, f) in cases {
            let (got, feature) = closest_point_on_triangle(p, a, b, c);
            assert!((got - q).norm() < 1e-15, "{p:?}: {got:?}");
            assert_eq!(feature, f, "{p:?}");
        }
        // Against a brute-force search over a fine grid of the triangle.
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
        };
        for _ in 0..200 {
            let p = v(rnd(), rnd(), rnd());
            let (q, _) = closest_point_on_triangle(p, a, b, c);
            let m = 200;
            let best = (0..=m)
                .flat_map(|i| (0..=m - i).map(move |j| (i, j)))
                .map(|(i, j)| {
                    (p - (a + (b - a) * (i as f64 / m as f64) + (c - a) * (j as f64 / m as f64)))
                        .norm()
                })
                .fold(f64::INFINITY, f64::min);
            assert!((p - q).norm() <= best + 1e-12 && best - (p - q).norm() < 1e-2);
        }
    }

    #[test]
    fn a_shared_seam_is_claimed_once_and_a_corner_once_per_face() {
        let t = |triangle, corners, feature| Touch {
            triangle,
            corners,
            feature,
        };
        // Two triangles of a square sharing the edge (1, 2): a point on it is claimed by the lower index only.
        let seam = [
            t(0, [0, 1, 2], Feature::Edge(1)),
            t(1, [2, 1, 3], Feature::Edge(0)),
        ];
        assert!(claims(&seam, 0) && !claims(&seam, 1));
        // The face contact of one shadows an edge point of the other.
        let near = [
            t(0, [0, 1, 2], Feature::Face),
            t(1, [2, 1, 3], Feature::Edge(0)),
        ];
        assert!(claims(&near, 0) && !claims(&near, 1));
        // A vertex shared by several triangles: one claim; an edge holding it beats the vertices.
        let fan = [
            t(3, [9, 1, 2], Feature::Vertex(0)),
            t(5, [3, 9, 4], Feature::Vertex(1)),
            t(7, [9, 4, 5], Feature::Edge(0)),
        ];
        assert!(!claims(&fan, 0) && !claims(&fan, 1) && claims(&fan, 2));
        // Faces of a concave corner never shadow each other; unrelated edges neither.
        let corner = [
            t(0, [0, 1, 2], Feature::Face),
            t(4, [0, 2, 5], Feature::Face),
        ];
        assert!(claims(&corner, 0) && claims(&corner, 1));
        let apart = [
            t(0, [0, 1, 2], Feature::Edge(0)),
            t(1, [5, 6, 7], Feature::Edge(0)),
        ];
        assert!(claims(&apart, 0) && claims(&apart, 1));
    }

    #[test]
    fn the_grid_lists_every_triangle_a_sphere_can_touch() {
        // A unit cube's 12 triangles; spheres of radius 0.05 anywhere near it.
        let (v, t) = cube(1.0);
        let g = MeshGrid::new(&v, &t, 0.05);
        let mut seed = 99u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 1.2 - 0.1
        };
        for _ in 0..5000 {
            let p = v3(rnd(), rnd(), rnd());
            let near = g.candidates(p);
            for (k, c) in t.iter().enumerate() {
                let (q, _) = closest_point_on_triangle(
                    p,
                    v[c[0] as usize],
                    v[c[1] as usize],
                    v[c[2] as usize],
                );
                if (q - p).norm() < 0.05 {
                    assert!(near.contains(&(k as u32)), "{p:?} misses triangle {k}");
                }
            }
        }
        assert!(
            g.ids.len() < 12 * g.offsets.len(),
            "cells list only nearby triangles"
        );
    }
}
