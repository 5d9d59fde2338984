//! `~/save_map`: the map written to a file off the node's loop (distances go on meanwhile).

use std::path::PathBuf;
use std::sync::Arc;

use crate::map::OccupancyMap;

use super::msg::SaveMapResponse;

/// Writes `map` to `path` (`.bt` or `.ot`, whole or not at all) and says how it went.
pub async fn save(path: String, map: Arc<OccupancyMap>) -> SaveMapResponse {
    let failure = |message: String| SaveMapResponse {
        success: false,
        message,
    };
    let file = match map_file(&path) {
        Ok(file) => file,
        Err(message) => return failure(message),
    };
    let target = file.clone();
    match smol::unblock(move || map.write_file(&target)).await {
        Ok(()) => SaveMapResponse {
            success: true,
            message: format!("map written to {}", file.display()),
        },
        Err(e) => failure(e.to_string()),
    }
}

/// The file a `~/save_map` request names, or why it names none: the path must end in `.bt` or
/// `.ot` (either case).
pub fn map_file(path: &str) -> Result<PathBuf, String> {
    let file = PathBuf::from(path);
    let extension = file
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match extension.as_deref() {
        Some("bt" | "ot") => Ok(file),
        _ => Err(format!(
            "'{path}': the path must end in .bt (occupied/free) or .ot (with log-odds)"
        )),
    }
}
