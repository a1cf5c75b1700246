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
                check_csv_line(line, columns).map_err(|e| format!("{name}: line {} {e}", k + 2))?;
            }
        }
        if name.contains(".tmp-") {
            return Err(format!("{name}: a temporary file was left behind"));
        }
    }
    println!("check-reproduce: {} is complete and parses", dir.display());
    Ok(())
}

/// One CSV data line of `columns` fields: the field count (a quoted last
/// field may hold commas), and every unquoted field that reads as a number
/// finite. A quoted field is free text (an error message may name an
/// infinite value in words); it is not read as a number.
fn check_csv_line(line: &str, columns: usize) -> Result<(), String> {
    let unquoted = line.split('"').next().unwrap_or(line);
    let n = unquoted.split(',').count() + usize::from(line.contains('"')) - 1;
    if n != columns && line.split(',').count() != columns {
        return Err(format!("has {n} fields, header has {columns}"));
    }
    let fields = unquoted.split(',');
    for (i, field) in fields.enumerate() {
        let lower = field.trim().to_ascii_lowercase();
        let non_finite = field.trim().parse::<f64>().is_ok_and(|v| !v.is_finite())
            || lower.contains("nan")
            || lower.contains("inf");
        if non_finite {
            return Err(format!(
                "holds a non-finite number in field {}: {field:?}",
                i + 1
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::check_csv_line;

    #[test]
    fn numeric_fields_must_be_finite_and_text_is_free() {
        assert!(check_csv_line("7,2022,0,completed,75,1.5", 6).is_ok());
        // the message names an unbounded condition in words: allowed
        assert!(
            check_csv_line(
                r#"7,2022,0,completed,75,36.5,"singular direct system: condition number infinite""#,
                7
            )
            .is_ok()
        );
        for bad in ["7,NaN,1", "7,inf,1", "7,-inf,1", "7,infinity,1", "7,nan,1"] {
            let e = check_csv_line(bad, 3).expect_err(bad);
            assert!(e.contains("non-finite"), "{bad}: {e}");
        }
        assert!(check_csv_line("1,2", 3).is_err());
    }
}
