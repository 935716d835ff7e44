//! Resolving the scene file: Plane walls, boxes, their motions and servos, and mesh walls from STL (`[[walls.*]]`, `[[meshes]]`).
use super::*;

impl Resolver<'_> {
    /// The translation part of a wall's motion, validated.
    pub(super) fn motion(
        &self,
        t: &str,
        velocity: [f64; 3],
        ramp_time: f64,
        amplitude: [f64; 3],
        frequency: f64,
        phase: f64,
    ) -> Result<WallMotion, SceneError> {
        let phase_ok = phase.is_finite();
        if !phase_ok {
            return Err(self.invalid(&format!("{t}.phase"), phase, "must be finite"));
        }
        Ok(WallMotion {
            velocity: self.finite3(&format!("{t}.velocity"), velocity)?,
            ramp_time: self.non_negative(&format!("{t}.ramp_time"), ramp_time)?,
            amplitude: self.finite3(&format!("{t}.amplitude"), amplitude)?,
            frequency: self.non_negative(&format!("{t}.frequency"), frequency)?,
            phase,
            ..WallMotion::default()
        })
    }

    /// `[[walls.mesh]]`: each STL file read (ASCII or binary; identical corners shared), scaled, moved, its
    /// degenerate triangles dropped, and its grid built for spheres up to `r_max`.
    pub(super) fn meshes(
        &self,
        f: &SceneFile,
        materials: &[Material],
        planar: bool,
        r_max: f64,
    ) -> Result<Vec<Mesh>, SceneError> {
        let mut out = Vec::new();
        for (i, m) in f.walls.mesh.iter().enumerate() {
            let t = format!("walls.mesh[{i}]");
            if planar {
                return Err(self.invalid(
                    &format!("{t}.file"),
                    format!("\"{}\"", m.file),
                    "dimension = 2: mesh walls are 3D (use plane walls for the lines of a 2D scene)",
                ));
            }
            let material = self.material_index(&format!("{t}.material"), &m.material, materials)?;
            let scale = self.positive(&format!("{t}.scale"), m.scale.unwrap_or(1.0))?;
            let offset = self.finite3(&format!("{t}.offset"), m.offset)?;
            let path = self.path.parent().unwrap_or(Path::new(".")).join(&m.file);
            let bad =
                |why: String| self.invalid(&format!("{t}.file"), format!("\"{}\"", m.file), why);
            let mut file = std::fs::File::open(&path)
                .map_err(|e| bad(format!("cannot open {}: {e}", path.display())))?;
            let stl = stl_io::read_stl(&mut file).map_err(|e| {
                bad(format!(
                    "{} is not a readable STL file: {e}",
                    path.display()
                ))
            })?;
            let vertices: Vec<Vec3> = stl
                .vertices
                .iter()
                .map(|v| Vec3::new(v[0] as f64, v[1] as f64, v[2] as f64) * scale + offset)
                .collect();
            if let Some(v) = vertices.iter().find(|v| !v.iter().all(|x| x.is_finite())) {
                return Err(bad(format!("a vertex is not finite: {v:?}")));
            }
            let size = point_bounds_of(&vertices).map_or(0.0, |(lo, hi)| (hi - lo).norm());
            let triangles: Vec<[u32; 3]> = stl
                .faces
                .iter()
                .map(|f| f.vertices.map(|k| k as u32))
                .filter(|c| {
                    let [a, b, d] = c.map(|k| vertices[k as usize]);
                    (b - a).cross(&(d - a)).norm() > 1e-12 * size * size
                })
                .collect();
            if triangles.is_empty() {
                return Err(bad("has no triangles of non-zero area".into()));
            }
            let mut motion = self.motion(
                &t,
                m.velocity,
                m.ramp_time,
                m.amplitude,
                m.frequency,
                m.phase,
            )?;
            motion.spin = self.finite3(&format!("{t}.spin"), m.spin)?;
            motion.start = self.non_negative(&format!("{t}.start"), m.start)?;
            motion.pivot = match m.pivot {
                Some(q) => self.finite3(&format!("{t}.pivot"), q)?,
                None => vertices.iter().sum::<Vec3>() / vertices.len() as f64,
            };
            let grid = crate::physics::mesh::MeshGrid::new(&vertices, &triangles, r_max);
            let servo = match &m.servo {
                None => None,
                Some(v) => {
                    let ts = format!("{t}.servo");
                    // Named as the table names it (servo_law would call it the stress).
                    self.non_negative(&format!("{ts}.force"), v.force)?;
                    let law = self.servo_law(
                        &ts,
                        v.force,
                        v.gain,
                        v.max_velocity,
                        (v.from, v.until),
                        (v.amplitude, v.frequency),
                    )?;
                    let axis = self.finite3(&format!("{ts}.axis"), v.axis)?;
                    if axis.norm() == 0.0 {
                        return Err(self.invalid(
                            &format!("{ts}.axis"),
                            format!("{:?}", v.axis),
                            "must not be zero",
                        ));
                    }
                    if motion.spin != Vec3::zeros() {
                        return Err(self.invalid(
                            &format!("{t}.spin"),
                            format!("{:?}", m.spin),
                            "a force-controlled mesh keeps its orientation (no spin)",
                        ));
                    }
                    Some(MeshServo {
                        law,
                        axis: axis.normalize(),
                    })
                }
            };
            out.push(Mesh {
                name: format!("{t} ({})", m.file),
                vertices,
                triangles,
                grid,
                motion,
                material,
                deformable: m.deformable,
                servo,
            });
        }
        Ok(out)
    }

    /// A servo table's law, validated (`t` names the table).
    #[allow(
        clippy::too_many_arguments,
        reason = "the servo's table fields, each validated by name"
    )]
    pub(super) fn servo_law(
        &self,
        t: &str,
        stress: f64,
        gain: Option<f64>,
        max_velocity: f64,
        (from, until): (f64, Option<f64>),
        (amplitude, frequency): (f64, f64),
    ) -> Result<crate::physics::servo::Servo, SceneError> {
        let gain = gain.unwrap_or(0.8);
        if !(gain > 0.0 && gain <= 1.0) {
            return Err(self.invalid(
                &format!("{t}.gain"),
                gain,
                "must be in (0, 1] (PFC's alpha; 0.8 by default)",
            ));
        }
        let from = self.non_negative(&format!("{t}.from"), from)?;
        let until = until.unwrap_or(f64::INFINITY);
        if until.is_nan() || until <= from {
            return Err(self.invalid(&format!("{t}.until"), until, "must be later than from"));
        }
        let stress = self.non_negative(&format!("{t}.stress"), stress)?;
        let amplitude = self.non_negative(&format!("{t}.amplitude"), amplitude)?;
        if amplitude > stress {
            return Err(self.invalid(
                &format!("{t}.amplitude"),
                amplitude,
                format!("must not exceed the mean target ({stress}): the target would pull"),
            ));
        }
        Ok(crate::physics::servo::Servo {
            stress,
            gain,
            max_velocity: self.positive(&format!("{t}.max_velocity"), max_velocity)?,
            from,
            until,
            amplitude,
            frequency: self.non_negative(&format!("{t}.frequency"), frequency)?,
        })
    }

    /// The faces a box table names, as indices 0..6 (-x, +x, -y, +y, -z, +z).
    pub(super) fn face_indices(
        &self,
        field: &str,
        names: &[String],
        planar: bool,
    ) -> Result<Vec<usize>, SceneError> {
        const FACES: [&str; 6] = ["-x", "+x", "-y", "+y", "-z", "+z"];
        let mut out = Vec::new();
        for o in names {
            let Some(k) = FACES.iter().position(|f| f == o) else {
                return Err(self.invalid(
                    field,
                    format!("\"{o}\""),
                    "faces are \"-x\", \"+x\", \"-y\", \"+y\", \"-z\", \"+z\"",
                ));
            };
            if planar && k >= 4 {
                return Err(self.invalid(
                    field,
                    format!("\"{o}\""),
                    "dimension = 2: a box has no z faces",
                ));
            }
            out.push(k);
        }
        Ok(out)
    }

    /// Plane walls, then the faces of each box (in 2D a box is the rectangle of its x and y faces).
    pub(super) fn walls(
        &self,
        f: &SceneFile,
        materials: &[Material],
        planar: bool,
    ) -> Result<(Vec<Wall>, Vec<BoxWalls>), SceneError> {
        let mut walls = Vec::new();
        for (i, p) in f.walls.plane.iter().enumerate() {
            let t = format!("walls.plane[{i}]");
            let normal = self.finite3(&format!("{t}.normal"), p.normal)?;
            if normal.norm() == 0.0 {
                return Err(self.invalid(
                    &format!("{t}.normal"),
                    format!("{:?}", p.normal),
                    "must not be zero",
                ));
            }
            let point = self.finite3(&format!("{t}.point"), p.point)?;
            let mut motion = self.motion(
                &t,
                p.velocity,
                p.ramp_time,
                p.amplitude,
                p.frequency,
                p.phase,
            )?;
            motion.spin = self.finite3(&format!("{t}.spin"), p.spin)?;
            motion.pivot = match p.pivot {
                Some(q) => self.finite3(&format!("{t}.pivot"), q)?,
                None => point,
            };
            motion.start = self.non_negative(&format!("{t}.start"), p.start)?;
            let servo = match &p.servo {
                None => None,
                Some(v) => {
                    let ts = format!("{t}.servo");
                    let law = self.servo_law(
                        &ts,
                        v.stress,
                        v.gain,
                        v.max_velocity,
                        (v.from, v.until),
                        (v.amplitude, v.frequency),
                    )?;
                    let Some(area) = v.area else {
                        return Err(self.invalid(
                            &format!("{ts}.area"),
                            "(missing)",
                            "a servo plane needs the area its stress acts on [m^2]",
                        ));
                    };
                    if motion.spin != Vec3::zeros() {
                        return Err(self.invalid(
                            &format!("{t}.spin"),
                            format!("{:?}", p.spin),
                            "a servo-controlled wall keeps its orientation (no spin)",
                        ));
                    }
                    Some(WallServo {
                        law,
                        area: Some(self.positive(&format!("{ts}.area"), area)?),
                    })
                }
            };
            walls.push(Wall {
                name: t.clone(),
                point,
                normal: normal.normalize(),
                motion,
                material: self.material_index(&format!("{t}.material"), &p.material, materials)?,
                deformable: p.deformable,
                bounds: None,
                face: None,
                servo,
            });
        }
        let mut boxes = Vec::new();
        for (i, b) in f.walls.boxes.iter().enumerate() {
            let t = format!("walls.box[{i}]");
            let lo = self.finite3(&format!("{t}.min"), b.min)?;
            let hi = self.finite3(&format!("{t}.max"), b.max)?;
            if (0..3).any(|c| hi[c] <= lo[c]) {
                return Err(self.invalid(
                    &format!("{t}.max"),
                    format!("{:?}", b.max),
                    "must exceed min on every axis",
                ));
            }
            const FACES: [&str; 6] = ["-x", "+x", "-y", "+y", "-z", "+z"];
            let open = self.face_indices(&format!("{t}.open"), &b.open, false)?;
            let material = self.material_index(&format!("{t}.material"), &b.material, materials)?;
            let mut motion = self.motion(
                &t,
                b.velocity,
                b.ramp_time,
                b.amplitude,
                b.frequency,
                b.phase,
            )?;
            motion.start = self.non_negative(&format!("{t}.start"), b.start)?;
            // Per-face servos and moves.
            let mut servo: [Option<WallServo>; 6] = [None; 6];
            for (j, v) in b.servo.iter().enumerate() {
                let ts = format!("{t}.servo[{j}]");
                let law = self.servo_law(
                    &ts,
                    v.stress,
                    v.gain,
                    v.max_velocity,
                    (v.from, v.until),
                    (v.amplitude, v.frequency),
                )?;
                for k in self.face_indices(&format!("{ts}.faces"), &v.faces, planar)? {
                    if servo[k].is_some() || open.contains(&k) {
                        return Err(self.invalid(
                            &format!("{ts}.faces"),
                            format!("\"{}\"", FACES[k]),
                            "names a face that is open or already has a servo",
                        ));
                    }
                    servo[k] = Some(WallServo { law, area: None });
                }
            }
            let mut moved: [Option<WallMotion>; 6] = [None; 6];
            for (j, m) in b.moves.iter().enumerate() {
                let tm = format!("{t}.move[{j}]");
                if !motion.is_rest() {
                    return Err(self.invalid(
                        &format!("{tm}.faces"),
                        format!("{:?}", m.faces),
                        "a box that moves as a whole (velocity, amplitude) cannot also move single faces",
                    ));
                }
                if !m.speed.is_finite() {
                    return Err(self.invalid(&format!("{tm}.speed"), m.speed, "must be finite"));
                }
                let start = self.non_negative(&format!("{tm}.start"), m.start)?;
                let ramp_time = self.non_negative(&format!("{tm}.ramp_time"), m.ramp_time)?;
                for k in self.face_indices(&format!("{tm}.faces"), &m.faces, planar)? {
                    if moved[k].is_some() || open.contains(&k) {
                        return Err(self.invalid(
                            &format!("{tm}.faces"),
                            format!("\"{}\"", FACES[k]),
                            "names a face that is open or already moves",
                        ));
                    }
                    let mut v = Vec3::zeros();
                    v[k / 2] = if k % 2 == 0 { m.speed } else { -m.speed };
                    moved[k] = Some(WallMotion {
                        velocity: v,
                        ramp_time,
                        start,
                        ..WallMotion::default()
                    });
                }
            }
            let mut faces = [None; 6];
            for (k, face) in FACES.iter().enumerate() {
                if open.contains(&k) || (planar && k >= 4) {
                    continue;
                }
                let axis = k / 2;
                let lower = k % 2 == 0;
                let mut normal = Vec3::zeros();
                normal[axis] = if lower { 1.0 } else { -1.0 };
                let point = if lower { lo } else { hi };
                let m = moved[k].unwrap_or(motion);
                faces[k] = Some(walls.len());
                walls.push(Wall {
                    name: format!("{t} {face}"),
                    point,
                    normal,
                    motion: m,
                    material,
                    deformable: b.deformable,
                    bounds: Some((lo, hi)),
                    face: Some((i, k)),
                    servo: servo[k],
                });
            }
            boxes.push(BoxWalls {
                min: lo,
                max: hi,
                faces,
                strain_from: self.non_negative(&format!("{t}.strain_from"), b.strain_from)?,
            });
        }
        Ok((walls, boxes))
    }
}
