//! Mesh walls in the reference engine: each step every sphere's touching triangles (from the mesh's grid, in the
//! mesh's own frame), one contact per touching region (`physics::mesh::claims`), its shear history carried by
//! triangle, or from a neighbouring triangle the sphere slid over from. Each contact then acts as a plane wall
//! through its closest point. GPU twin: `mesh_contacts` in `shaders/shared/mesh.wgsl` (in `forces`).
use super::CpuEngine;
use super::contacts::{WallContact, WallState};
use crate::Vec3;
use crate::physics::contact::ContactState;
use crate::physics::mesh::{Touch, claims, closest_point_on_triangle};
use crate::physics::motion::{WallPose, rotate};

/// A mesh wall at the current step.
#[derive(Clone, Debug)]
pub struct MeshBody {
    pub mesh: std::sync::Arc<crate::scene::Mesh>,
    /// The pose of the mesh (as a wall through its pivot) and the time its spin has turned it.
    pub pose: WallPose,
    pub turned: f64,
    /// A force-controlled mesh's displacement along its axis so far and its velocity this step (`cpu::servo`).
    pub servo_offset: f64,
    pub servo_velocity: f64,
}

impl MeshBody {
    pub fn new(mesh: std::sync::Arc<crate::scene::Mesh>) -> Self {
        let (pose, turned) = mesh.pose(0.0);
        MeshBody {
            mesh,
            pose,
            turned,
            servo_offset: 0.0,
            servo_velocity: 0.0,
        }
    }

    pub fn at(&mut self, t: f64) {
        (self.pose, self.turned) = self.mesh.pose(t);
        if let Some(s) = self.mesh.servo {
            self.pose.centre += s.axis * self.servo_offset;
            self.pose.velocity += s.axis * self.servo_velocity;
        }
    }

    /// A point of the scene in the mesh's frame (where the mesh was at t = 0).
    fn to_mesh(&self, p: Vec3) -> Vec3 {
        self.mesh.motion.pivot + rotate(p - self.pose.centre, self.pose.spin, -self.turned)
    }

    /// A point of the mesh's frame in the scene.
    fn to_scene(&self, q: Vec3) -> Vec3 {
        self.pose.centre + rotate(q - self.mesh.motion.pivot, self.pose.spin, self.turned)
    }
}

/// One touch of a sphere: the mesh, the triangle, its closest point (mesh frame) and distance.
struct Found {
    mesh: u32,
    touch: Touch,
    point: Vec3,
    distance: f64,
}

impl CpuEngine {
    /// The mesh contacts of this step, appended to the wall contacts (each with its plane appended to the walls),
    /// with the history of `old` (last step's mesh contacts, in sphere order) carried over; returns the
    /// shear-spring energy of the old contacts that ended.
    pub(crate) fn detect_mesh_contacts(
        &mut self,
        old: &[WallContact],
        old_rolling: &[Vec3],
    ) -> f64 {
        let s = &self.spheres;
        let mut released = 0.0;
        let mut cursor = 0;
        for i in 0..s.len() {
            let (p, r) = (s.position[i], s.radius[i]);
            let mut found: Vec<Found> = Vec::new();
            for (m, body) in self.meshes.iter().enumerate() {
                let mesh = &body.mesh;
                let local = body.to_mesh(p);
                for &t in mesh.grid.candidates(local) {
                    let corners = mesh.triangles[t as usize];
                    let [a, b, c] = corners.map(|k| mesh.vertices[k as usize]);
                    let (q, feature) = closest_point_on_triangle(local, a, b, c);
                    let d = (local - q).norm();
                    if d < r && d > 0.0 {
                        found.push(Found {
                            mesh: m as u32,
                            touch: Touch {
                                triangle: t,
                                corners,
                                feature,
                            },
                            point: q,
                            distance: d,
                        });
                    }
                }
            }
            // Last step's contacts of this sphere.
            let start = cursor;
            while cursor < old.len() && old[cursor].sphere as usize == i {
                cursor += 1;
            }
            let mine = &old[start..cursor];
            let mut used = vec![false; mine.len()];
            let touches: Vec<Touch> = found.iter().map(|f| f.touch).collect();
            // Each mesh's touches are contiguous (found mesh by mesh): a touch is weighed against its own mesh's.
            let kept: Vec<usize> = (0..found.len())
                .filter(|&k| {
                    let m = found[k].mesh;
                    let start = found[..k]
                        .iter()
                        .rposition(|g| g.mesh != m)
                        .map_or(0, |j| j + 1);
                    let end = found[k..]
                        .iter()
                        .position(|g| g.mesh != m)
                        .map_or(found.len(), |j| k + j);
                    claims(&touches[start..end], k - start)
                })
                .collect();
            // History: the same triangle first, then a neighbour (a shared corner) no kept contact continues.
            let mut history: Vec<Option<usize>> = kept
                .iter()
                .map(|&k| {
                    let f = &found[k];
                    let hit = mine
                        .iter()
                        .position(|o| o.mesh == f.mesh && o.triangle == f.touch.triangle);
                    if let Some(h) = hit {
                        used[h] = true;
                    }
                    hit
                })
                .collect();
            for (slot, &k) in kept.iter().enumerate() {
                if history[slot].is_some() {
                    continue;
                }
                let f = &found[k];
                let tris = &self.meshes[f.mesh as usize].mesh.triangles;
                let near = (0..mine.len()).find(|&h| {
                    !used[h]
                        && mine[h].mesh == f.mesh
                        && tris[mine[h].triangle as usize]
                            .iter()
                            .any(|v| f.touch.corners.contains(v))
                });
                if let Some(h) = near {
                    used[h] = true;
                    history[slot] = Some(h);
                }
            }
            for (h, o) in mine.iter().enumerate() {
                if !used[h] {
                    released += o.shear_strain_energy;
                }
            }
            for (slot, &k) in kept.iter().enumerate() {
                let f = &found[k];
                let body = &self.meshes[f.mesh as usize];
                let local = body.to_mesh(p);
                let normal = rotate((local - f.point) / f.distance, body.pose.spin, body.turned);
                let point = body.to_scene(f.point);
                let pose = WallPose {
                    point,
                    normal,
                    ..body.pose
                };
                let plane = WallState {
                    origin: point,
                    origin_normal: normal,
                    motion: Default::default(),
                    point,
                    normal,
                    pose,
                    servo_offset: 0.0,
                    servo_velocity: 0.0,
                };
                let was = history[slot].map(|h| start + h);
                let state = match (self.friction, was) {
                    (true, Some(h)) => old[h].state,
                    _ => ContactState::default(),
                };
                if self.rolling {
                    self.wall_rolling
                        .push(was.map_or(Vec3::zeros(), |h| old_rolling[h]));
                }
                self.wall_contacts.push(WallContact {
                    sphere: i as u32,
                    wall: self.walls.len() as u32,
                    mesh: f.mesh,
                    triangle: f.touch.triangle,
                    state,
                    shear_strain_energy: 0.0,
                    record: Default::default(),
                });
                self.walls.push(plane);
            }
        }
        released
    }
}
