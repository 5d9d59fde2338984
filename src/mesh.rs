//! Triangle mesh files (STL, OBJ, COLLADA) as the vertices the robot and the map need.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use thiserror::Error;

/// A mesh file that cannot be used.
#[derive(Debug, Error)]
#[error("{path}: {message}")]
pub struct MeshError {
    pub path: PathBuf,
    pub message: String,
}

/// Every vertex of every mesh in the file, in the file's units and frame.
pub fn read_vertices(path: &Path) -> Result<Vec<Point3<f64>>, MeshError> {
    let error = |message: String| MeshError {
        path: path.to_path_buf(),
        message,
    };
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let bytes = std::fs::read(path).map_err(|e| error(format!("cannot read: {e}")))?;
    let loader = mesh_loader::Loader::default();
    let scene = match extension.as_str() {
        "stl" => loader.load_stl_from_slice(&bytes, path),
        "obj" => loader.load_obj_from_slice(&bytes, path),
        "dae" => loader.load_collada_from_slice(&bytes, path),
        _ => {
            return Err(error(format!(
                "unsupported mesh format '.{extension}' (supported: .stl, .obj, .dae)"
            )))
        }
    }
    .map_err(|e| error(format!("not a valid .{extension} mesh: {e}")))?;
    let vertices: Vec<Point3<f64>> = scene
        .meshes
        .iter()
        .flat_map(|mesh| mesh.vertices.iter())
        .map(|v| Point3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])))
        .collect();
    if vertices.is_empty() {
        return Err(error("the mesh has no vertices".into()));
    }
    if let Some(bad) = vertices
        .iter()
        .position(|v| !v.iter().all(|c| c.is_finite()))
    {
        return Err(error(format!(
            "vertex {bad} is not finite: {:?}",
            vertices[bad]
        )));
    }
    Ok(vertices)
}
