//! `cargo xtask check-reproduce DIR`: the outputs of `reproduce` exist and
//! parse (CI runs it after `reproduce --quick`).

use std::fs;
use std::path::Path;

/// Files every reproduce run writes.
const REQUIRED: [&str; 11] = [
    "table1.md",
    "results.json",
    "trajectory-cei.csv",
    "trajectory-iei.csv",
    "runs-cei.csv",
    "runs-iei.csv",
    "runs-identity.csv",
    "figure1-entropy-images.png",
    "figure2-trajectories.png",
    "figure3-errors.png",
    "figure4-monte-carlo.png",
];

fn read(dir: &Path, name: &str) -> Result<Vec<u8>, String> {
    fs::read(dir.join(name)).map_err(|e| format!("{}: {e}", dir.join(name).display()))
}

/// Check `dir`.
pub fn run(dir: &Path) -> Result<(), String> {
    for name in REQUIRED {
        let bytes = read(dir, name)?;
        if bytes.is_empty() {
            return Err(format!("{name} is empty"));
        }
        if name.ends_with(".png") {
            image::load_from_memory(&bytes).map_err(|e| format!("{name}: not a PNG: {e}"))?;
            let svg_name = name.replace(".png", ".svg");
            let svg = String::from_utf8(read(dir, &svg_name)?)
                .map_err(|_| format!("{svg_name}: not UTF-8"))?;
            if !(svg.contains("<svg") && svg.trim_end().ends_with("</svg>")) {
                return Err(format!("{svg_name}: not a complete SVG"));
            }
        }
    }
    let json: serde_json::Value = serde_json::from_slice(&read(dir, "results.json")?)
        .map_err(|e| format!("results.json: {e}"))?;
    let table1 = json
        .get("table1")
        .and_then(|t| t.as_object())
        .ok_or("results.json: no table1 object")?;
    for name in ["cei", "iei", "identity"] {
        let row = table1
            .get(name)
            .ok_or(format!("results.json: table1 has no {name} row"))?;
        for key in ["x_m", "y_m", "z_km"] {
            row.get(key)
                .and_then(serde_json::Value::as_f64)
                .filter(|v| v.is_finite())
                .ok_or(format!(
                    "results.json: table1.{name}.{key} is not a finite number"
                ))?;
        }
    }
    let variants = json
        .get("variants")
        .and_then(|v| v.as_array())
        .ok_or("results.json: no variants array")?;
    if variants.is_empty() {
        return Err("results.json: no variants".into());
    }
    for entry in fs::read_dir(dir).map_err(|e| e.to_string())? {
        let path = entry.map_err(|e| e.to_string())?.path();
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if name.ends_with(".csv") {
            let text = fs::read_to_string(&path).map_err(|e| format!("{name}: {e}"))?;
            let mut lines = text.lines();
            let header = lines.next().ok_or(format!("{name}: empty"))?;
            let columns = header.split(',').count();
            for (k, line) in lines.enumerate() {
                // quoted last fields may hold commas; count the unquoted part
                let unquoted = line.split('"').next().unwrap_or(line);
                let n = unquoted.split(',').count() + usize::from(line.contains('"')) - 1;
                if n != columns && line.split(',').count() != columns {
                    return Err(format!(
                        "{name}: line {} has {n} fields, header has {columns}",
                        k + 2
                    ));
                }
                if line.contains("NaN") || line.contains("inf") {
                    return Err(format!("{name}: line {} holds a non-finite number", k + 2));
                }
            }
        }
        if name.contains(".tmp-") {
            return Err(format!("{name}: a temporary file was left behind"));
        }
    }
    println!("check-reproduce: {} is complete and parses", dir.display());
    Ok(())
}
