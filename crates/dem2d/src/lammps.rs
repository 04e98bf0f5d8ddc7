//! Reader for the LAMMPS `atom_style sphere` data files of the peer benchmarks (../shared/bench/data).
//!
//! Columns of the Atoms section: id type diameter density x y z. Only what the 2D benchmark needs is read.

use crate::error::{invalid, Result};

/// Discs of a LAMMPS data file: ids, x, y, radius, and the box [xlo, xhi, ylo, yhi].
pub struct DataFile {
    pub id: Vec<u64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub r: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub bbox: [f64; 4],
}

pub fn read_data(text: &str) -> Result<DataFile> {
    let mut d = DataFile { id: vec![], x: vec![], y: vec![], r: vec![], vx: vec![], vy: vec![], bbox: [0.0; 4] };
    let mut section = "";
    let mut vel: std::collections::HashMap<u64, (f64, f64)> = Default::default();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if line.ends_with("xlo xhi") {
            d.bbox[0] = f[0].parse().map_err(|_| invalid("xlo", f[0], "a number"))?;
            d.bbox[1] = f[1].parse().map_err(|_| invalid("xhi", f[1], "a number"))?;
            continue;
        }
        if line.ends_with("ylo yhi") {
            d.bbox[2] = f[0].parse().map_err(|_| invalid("ylo", f[0], "a number"))?;
            d.bbox[3] = f[1].parse().map_err(|_| invalid("yhi", f[1], "a number"))?;
            continue;
        }
        if f[0].chars().next().unwrap().is_alphabetic() {
            section = match f[0] {
                "Atoms" => "atoms",
                "Velocities" => "vel",
                _ => "other",
            };
            continue;
        }
        let num = |k: usize| -> Result<f64> {
            f.get(k).and_then(|s| s.parse().ok()).ok_or_else(|| invalid("data file column", line, "numeric columns"))
        };
        match section {
            "atoms" => {
                d.id.push(num(0)? as u64);
                d.r.push(0.5 * num(2)?);
                d.x.push(num(4)?);
                d.y.push(num(5)?);
            }
            "vel" => {
                vel.insert(num(0)? as u64, (num(1)?, num(2)?));
            }
            _ => {}
        }
    }
    d.vx = d.id.iter().map(|i| vel.get(i).map(|v| v.0).unwrap_or(0.0)).collect();
    d.vy = d.id.iter().map(|i| vel.get(i).map(|v| v.1).unwrap_or(0.0)).collect();
    if d.id.is_empty() {
        return Err(invalid("data file", "no atoms", "an Atoms section with at least one disc"));
    }
    Ok(d)
}
