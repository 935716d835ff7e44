//! Resolving the scene file: The output plan (`[output]`): intervals, formats, regions, plots and the heap measure.
use super::*;

impl Resolver<'_> {
    pub(super) fn output(
        &self,
        f: &SceneFile,
        steps: u64,
        dt: f64,
    ) -> Result<OutputSpec, SceneError> {
        let o = &f.output;
        let every = match (o.every, o.interval) {
            (Some(_), Some(i)) => {
                return Err(self.invalid("output.interval", i, "give every or interval, not both"));
            }
            (Some(n), None) if n > 0 => n as u64,
            (Some(n), None) => {
                return Err(self.invalid("output.every", n, "must be a positive number of steps"));
            }
            (None, Some(i)) => (self.positive("output.interval", i)? / dt).round().max(1.0) as u64,
            (None, None) => (steps / 100).max(1),
        };
        let (mut snapshots, mut vtk, mut lammps, mut contacts) = (true, false, false, false);
        if let Some(formats) = &o.formats {
            snapshots = false;
            for fmt in formats {
                match fmt.as_str() {
                    "csv" => snapshots = true,
                    "vtk" => vtk = true,
                    "lammps" => lammps = true,
                    "contacts" => contacts = true,
                    other => {
                        return Err(self.invalid(
                            "output.formats",
                            format!("\"{other}\""),
                            "supported formats: \"csv\", \"vtk\", \"lammps\", \"contacts\"",
                        ));
                    }
                }
            }
        }
        let mut regions: Vec<Region> = Vec::new();
        for (k, m) in o.measure.iter().enumerate() {
            let t = format!("output.measure[{k}]");
            let name_ok = !m.name.is_empty()
                && m.name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
            if !name_ok {
                return Err(self.invalid(
                    &format!("{t}.name"),
                    format!("\"{}\"", m.name),
                    "must be letters, digits, '_' or '-' (it names series.csv columns)",
                ));
            }
            if regions.iter().any(|r| r.name == m.name) {
                return Err(self.invalid(
                    &format!("{t}.name"),
                    format!("\"{}\"", m.name),
                    "another measurement region has this name",
                ));
            }
            let shape = match (m.centre, m.radius, m.min, m.max) {
                (Some(c), Some(r), None, None) => Shape::Sphere {
                    centre: self.finite3(&format!("{t}.centre"), c)?,
                    radius: self.positive(&format!("{t}.radius"), r)?,
                },
                (None, None, Some(lo), Some(hi)) => {
                    let (min, max) = (
                        self.finite3(&format!("{t}.min"), lo)?,
                        self.finite3(&format!("{t}.max"), hi)?,
                    );
                    if (0..3).any(|c| max[c] <= min[c]) {
                        return Err(self.invalid(
                            &format!("{t}.max"),
                            format!("{hi:?}"),
                            "must exceed min on every axis",
                        ));
                    }
                    Shape::Box { min, max }
                }
                _ => {
                    return Err(self.invalid(
                        &t,
                        format!("\"{}\"", m.name),
                        "give either centre and radius (a sphere) or min and max (a box)",
                    ));
                }
            };
            regions.push(Region {
                name: m.name.clone(),
                shape,
            });
        }
        let stem = self
            .path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scene");
        let dir = o
            .dir
            .as_ref()
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("out").join(stem));
        let heap = match o.heap {
            Some(p) => Some(self.finite3("output.heap", p)?),
            None => None,
        };
        Ok(OutputSpec {
            dir,
            every,
            snapshots,
            vtk,
            lammps,
            contacts,
            regions,
            heap,
            plots: o
                .plot
                .iter()
                .map(|p| Plot {
                    file: p.file.clone(),
                    x: p.x.clone(),
                    y: p.y.clone(),
                    from: p.from,
                })
                .collect(),
        })
    }
}
