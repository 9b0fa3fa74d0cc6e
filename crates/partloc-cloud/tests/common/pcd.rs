//! A tiny binary-PCD reader for tests and benches only (the real reader lives in partloc-io;
//! this crate must not depend on it). Supports `DATA binary` with float32 `x y z` fields among
//! any others; no `ascii` or `binary_compressed`.

use partloc_core::Point3f;

/// Reads the `x y z` fields of a binary PCD file.
pub fn read_binary_pcd_xyz(path: &std::path::Path) -> Result<Vec<Point3f>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut pos = 0usize;
    let mut fields: Vec<String> = vec![];
    let mut sizes: Vec<usize> = vec![];
    let mut counts: Vec<usize> = vec![];
    let mut types: Vec<String> = vec![];
    let mut points = 0usize;
    loop {
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| format!("{}: header without DATA line", path.display()))?;
        let line = std::str::from_utf8(&bytes[pos..pos + end])
            .map_err(|_| format!("{}: non-UTF-8 header", path.display()))?
            .trim()
            .to_string();
        pos += end + 1;
        let mut it = line.split_whitespace();
        let key = it.next().unwrap_or("");
        let rest: Vec<&str> = it.collect();
        let nums = |v: &[&str]| -> Result<Vec<usize>, String> {
            v.iter()
                .map(|s| {
                    s.parse()
                        .map_err(|_| format!("{}: bad header line '{line}'", path.display()))
                })
                .collect()
        };
        match key {
            "FIELDS" => fields = rest.iter().map(|s| s.to_string()).collect(),
            "SIZE" => sizes = nums(&rest)?,
            "COUNT" => counts = nums(&rest)?,
            "TYPE" => types = rest.iter().map(|s| s.to_string()).collect(),
            "POINTS" => points = nums(&rest)?.first().copied().unwrap_or(0),
            "DATA" => {
                if rest.first() != Some(&"binary") {
                    return Err(format!("{}: only DATA binary is supported", path.display()));
                }
                break;
            }
            _ => {}
        }
    }
    if counts.is_empty() {
        counts = vec![1; fields.len()];
    }
    let mut offset = 0usize;
    let mut off = [usize::MAX; 3];
    for (i, f) in fields.iter().enumerate() {
        let k = match f.as_str() {
            "x" => Some(0),
            "y" => Some(1),
            "z" => Some(2),
            _ => None,
        };
        if let Some(k) = k {
            if sizes.get(i) != Some(&4) || types.get(i).map(String::as_str) != Some("F") {
                return Err(format!("{}: field {f} is not float32", path.display()));
            }
            off[k] = offset;
        }
        offset += sizes.get(i).copied().unwrap_or(0) * counts.get(i).copied().unwrap_or(1);
    }
    if off.contains(&usize::MAX) {
        return Err(format!("{}: missing x, y or z field", path.display()));
    }
    let stride = offset;
    if bytes.len() < pos + stride * points {
        return Err(format!("{}: truncated data", path.display()));
    }
    let f =
        |at: usize| f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    Ok((0..points)
        .map(|i| {
            let base = pos + i * stride;
            Point3f::new(f(base + off[0]), f(base + off[1]), f(base + off[2]))
        })
        .collect())
}
