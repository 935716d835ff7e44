//! Particle CSV loader: header `x,y,z,radius` plus optional `vx,vy,vz,wx,wy,wz,material,fixed` columns.
use super::error::{Location, SceneError};
use crate::Vec3;
use crate::physics::Material;
use std::path::Path;

pub struct Row {
    pub position: Vec3,
    pub velocity: Vec3,
    pub spin: Vec3,
    pub radius: f64,
    pub material: usize,
    pub fixed: bool,
    pub line: usize,
}

const COLUMNS: [&str; 12] = [
    "x", "y", "z", "radius", "vx", "vy", "vz", "wx", "wy", "wz", "material", "fixed",
];

pub fn read(
    path: &Path,
    materials: &[Material],
    default_material: Option<usize>,
) -> Result<Vec<Row>, SceneError> {
    let at = |line: Option<usize>| Location {
        file: path.to_path_buf(),
        line,
    };
    let invalid = |line: usize, field: &str, value: &str, reason: &str| SceneError::Invalid {
        at: at(Some(line)),
        field: format!("column {field}"),
        value: format!("\"{value}\""),
        reason: reason.to_string(),
    };
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .map_err(|e| SceneError::Parse {
            at: at(None),
            message: format!("cannot read particle CSV: {e}"),
        })?;
    let headers = reader
        .headers()
        .map_err(|e| SceneError::Parse {
            at: at(Some(1)),
            message: format!("cannot read the header: {e}"),
        })?
        .clone();
    let mut index = [None; 12];
    for (k, h) in headers.iter().enumerate() {
        match COLUMNS.iter().position(|c| *c == h) {
            Some(c) if index[c].is_some() => return Err(invalid(1, h, h, "column appears twice")),
            Some(c) => index[c] = Some(k),
            None => {
                return Err(invalid(
                    1,
                    h,
                    h,
                    &format!("unknown column; known columns: {}", COLUMNS.join(", ")),
                ));
            }
        }
    }
    for required in 0..4 {
        if index[required].is_none() {
            return Err(SceneError::Parse {
                at: at(Some(1)),
                message: format!(
                    "missing column `{}` (the header needs x, y, z, radius)",
                    COLUMNS[required]
                ),
            });
        }
    }
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| SceneError::Parse {
            at: at(e.position().map(|p| p.line() as usize)),
            message: format!("malformed CSV row: {e}"),
        })?;
        let line = record.position().map(|p| p.line() as usize).unwrap_or(0);
        let text = |c: usize| index[c].and_then(|k| record.get(k)).unwrap_or("");
        let number = |c: usize, default: f64| -> Result<f64, SceneError> {
            let t = text(c);
            if t.is_empty() {
                return if c < 4 {
                    Err(invalid(line, COLUMNS[c], t, "missing value"))
                } else {
                    Ok(default)
                };
            }
            match t.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(invalid(line, COLUMNS[c], t, "not a finite number")),
            }
        };
        let v3 = |c: usize| -> Result<Vec3, SceneError> {
            Ok(Vec3::new(
                number(c, 0.0)?,
                number(c + 1, 0.0)?,
                number(c + 2, 0.0)?,
            ))
        };
        let radius = number(3, 0.0)?;
        if radius <= 0.0 {
            return Err(invalid(line, "radius", text(3), "must be positive"));
        }
        let material = match text(10) {
            "" => default_material.ok_or_else(|| {
                invalid(
                    line,
                    "material",
                    "",
                    "no material in the row and none given by the scene's particles.csv table",
                )
            })?,
            name => materials
                .iter()
                .position(|m| m.name == name)
                .ok_or_else(|| invalid(line, "material", name, "no such material in the scene"))?,
        };
        let fixed = match text(11) {
            "" | "0" | "false" => false,
            "1" | "true" => true,
            other => return Err(invalid(line, "fixed", other, "must be true/false or 1/0")),
        };
        rows.push(Row {
            position: v3(0)?,
            velocity: v3(4)?,
            spin: v3(7)?,
            radius,
            material,
            fixed,
            line,
        });
    }
    Ok(rows)
}
