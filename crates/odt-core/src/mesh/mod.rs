//! Triangle mesh files (STL, OBJ, COLLADA, PLY): the vertices the robot needs and the triangles
//! the map needs, from one loader.

mod ply;

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use thiserror::Error;

/// A mesh file that cannot be used.
#[derive(Debug, Error)]
#[error("{path}: {message}")]
pub struct MeshError {
    /// The mesh file.
    pub path: PathBuf,
    /// What is wrong.
    pub message: String,
}

/// The triangles of every mesh in a file, in the file's units and frame.
///
/// Sub-meshes are concatenated, their indices offset into the one vertex list. Degenerate
/// (zero-area) triangles are kept: whether they matter is the caller's decision.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleMesh {
    /// Every vertex, in the file's units and frame.
    pub vertices: Vec<Point3<f64>>,
    /// Indices into `vertices`, all in range.
    pub triangles: Vec<[u32; 3]>,
}

/// The extensions `read_mesh` and `read_vertices` understand, for error messages.
const SUPPORTED_EXTENSIONS: &str = ".stl, .obj, .dae, .ply";

/// Every triangle of every mesh in the file; a file without triangles is an error.
pub fn read_mesh(path: &Path) -> Result<TriangleMesh, MeshError> {
    let mesh = load(path)?;
    if mesh.triangles.is_empty() {
        return Err(mesh_error(path, "the mesh has no triangles".into()));
    }
    Ok(mesh)
}

/// Every vertex of every mesh in the file, in the file's units and frame.
pub fn read_vertices(path: &Path) -> Result<Vec<Point3<f64>>, MeshError> {
    let mesh = load(path)?;
    if mesh.vertices.is_empty() {
        return Err(mesh_error(path, "the mesh has no vertices".into()));
    }
    Ok(mesh.vertices)
}

fn mesh_error(path: &Path, message: String) -> MeshError {
    MeshError {
        path: path.to_path_buf(),
        message,
    }
}

/// The mesh formats, told apart by the file's extension.
enum MeshFormat {
    Stl,
    Obj,
    Collada,
    Ply,
}

/// Reads the file with the parser its extension names and checks that every vertex is finite
/// and every index is in range.
fn load(path: &Path) -> Result<TriangleMesh, MeshError> {
    // The format first: a file of another kind is not read at all.
    format_of(path)?;
    let error = |message: String| mesh_error(path, message);
    let metadata = std::fs::metadata(path).map_err(|e| error(format!("cannot read: {e}")))?;
    if !metadata.is_file() {
        // A device or a pipe could be read forever (a URDF may name any path).
        return Err(error("not a regular file".into()));
    }
    let bytes = std::fs::read(path).map_err(|e| error(format!("cannot read: {e}")))?;
    parse_mesh(&bytes, path)
}

/// The mesh in a file's bytes, read with the parser the extension of `path` names (the path
/// names the file in errors); every vertex finite and every index in range, or an error.
pub fn parse_mesh(bytes: &[u8], path: &Path) -> Result<TriangleMesh, MeshError> {
    let error = |message: String| mesh_error(path, message);
    let format = format_of(path)?;
    // Only the geometry is read: an OBJ's material library (`mtllib`, any path, /dev/zero as
    // well) is never opened.
    let loader = mesh_loader::Loader::default().custom_reader(|_| {
        Err(std::io::Error::other(
            "ODT reads a mesh's geometry only, no other file",
        ))
    });
    let from_scene = |load: &dyn Fn() -> std::io::Result<mesh_loader::Scene>| {
        // mesh-loader indexes its inputs unchecked: its panics become this file's error.
        crate::caught::caught(load)
            .and_then(|scene| scene.map_err(|e| e.to_string()))
            .and_then(|scene| concatenate(&scene.meshes))
    };
    let mesh = match format {
        MeshFormat::Stl => from_scene(&|| loader.load_stl_from_slice(bytes, path)),
        MeshFormat::Obj => from_scene(&|| loader.load_obj_from_slice(bytes, path)),
        MeshFormat::Collada => from_scene(&|| loader.load_collada_from_slice(bytes, path)),
        MeshFormat::Ply => ply::parse_ply(bytes),
    }
    .map_err(|message| {
        error(format!(
            "not a valid {} mesh: {message}",
            format.extension()
        ))
    })?;
    if let Some(bad) = mesh
        .vertices
        .iter()
        .position(|v| !v.iter().all(|c| c.is_finite()))
    {
        return Err(error(format!(
            "vertex {bad} is not finite: {:?}",
            mesh.vertices[bad]
        )));
    }
    Ok(mesh)
}

fn format_of(path: &Path) -> Result<MeshFormat, MeshError> {
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    match extension.as_str() {
        "stl" => Ok(MeshFormat::Stl),
        "obj" => Ok(MeshFormat::Obj),
        "dae" => Ok(MeshFormat::Collada),
        "ply" => Ok(MeshFormat::Ply),
        _ => Err(mesh_error(
            path,
            format!("unsupported mesh format '.{extension}' (supported: {SUPPORTED_EXTENSIONS})"),
        )),
    }
}

impl MeshFormat {
    fn extension(&self) -> &'static str {
        match self {
            MeshFormat::Stl => ".stl",
            MeshFormat::Obj => ".obj",
            MeshFormat::Collada => ".dae",
            MeshFormat::Ply => ".ply",
        }
    }
}

/// One vertex list and one triangle list for all the meshes of a scene.
fn concatenate(meshes: &[mesh_loader::Mesh]) -> Result<TriangleMesh, String> {
    let mut vertices = Vec::with_capacity(meshes.iter().map(|m| m.vertices.len()).sum());
    let mut triangles = Vec::with_capacity(meshes.iter().map(|m| m.faces.len()).sum());
    for mesh in meshes {
        let offset = u32::try_from(vertices.len())
            .map_err(|_| format!("more than {} vertices", u32::MAX))?;
        for face in &mesh.faces {
            let mut triangle = [0u32; 3];
            for (global, &local) in triangle.iter_mut().zip(face) {
                if local as usize >= mesh.vertices.len() {
                    return Err(format!(
                        "face {}: vertex index {local} is out of range: its sub-mesh has {} vertices",
                        triangles.len(),
                        mesh.vertices.len()
                    ));
                }
                *global = offset
                    .checked_add(local)
                    .ok_or_else(|| format!("more than {} vertices", u32::MAX))?;
            }
            triangles.push(triangle);
        }
        vertices.extend(
            mesh.vertices
                .iter()
                .map(|v| Point3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))),
        );
    }
    Ok(TriangleMesh {
        vertices,
        triangles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Writes `contents` to `name` in a fresh directory; the directory lives as long as the guard.
    fn write_file(name: &str, contents: &[u8]) -> (tempfile::TempDir, PathBuf) {
        let directory = match tempfile::tempdir() {
            Ok(directory) => directory,
            Err(e) => panic!("cannot create a temporary directory: {e}"),
        };
        let path = directory.path().join(name);
        if let Err(e) = std::fs::write(&path, contents) {
            panic!("cannot write {}: {e}", path.display());
        }
        (directory, path)
    }

    fn mesh_of(name: &str, contents: &[u8]) -> TriangleMesh {
        let (_directory, path) = write_file(name, contents);
        match read_mesh(&path) {
            Ok(mesh) => mesh,
            Err(e) => panic!("{e}"),
        }
    }

    /// The error message, after checking that it names the file.
    fn error_of(name: &str, contents: &[u8]) -> String {
        let (_directory, path) = write_file(name, contents);
        match read_mesh(&path) {
            Ok(mesh) => panic!("expected an error, got {mesh:?}"),
            Err(e) => {
                let message = e.to_string();
                assert!(
                    message.starts_with(&path.display().to_string()),
                    "{message}"
                );
                message
            }
        }
    }

    fn assert_contains(text: &str, parts: &[&str]) {
        for part in parts {
            assert!(text.contains(part), "'{text}' does not contain '{part}'");
        }
    }

    /// The corners of each triangle, so meshes that duplicate vertices compare by geometry.
    fn corners(mesh: &TriangleMesh) -> Vec<[[f64; 3]; 3]> {
        mesh.triangles
            .iter()
            .map(|triangle| triangle.map(|index| mesh.vertices[index as usize].coords.into()))
            .collect()
    }

    const UNIT_SQUARE: [[[f64; 3]; 3]; 2] = [
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
        [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
    ];

    #[test]
    fn ascii_stl_triangles() {
        let stl = b"solid square\n\
            facet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 1 1 0\n endloop\nendfacet\n\
            facet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 1 0\n  vertex 0 1 0\n endloop\nendfacet\n\
            endsolid square\n";
        assert_eq!(corners(&mesh_of("square.stl", stl)), UNIT_SQUARE);
    }

    #[test]
    fn binary_stl_triangles() {
        let mut stl = vec![0u8; 80];
        stl.extend_from_slice(&2u32.to_le_bytes());
        for triangle in UNIT_SQUARE {
            stl.extend_from_slice(&[0.0f32, 0.0, 1.0].map(f32::to_le_bytes).concat());
            for corner in triangle {
                stl.extend_from_slice(&corner.map(|c| (c as f32).to_le_bytes()).concat());
            }
            stl.extend_from_slice(&[0, 0]);
        }
        let mesh = mesh_of("square.STL", &stl);
        assert_eq!(corners(&mesh), UNIT_SQUARE);
        let (_directory, path) = write_file("square.stl", &stl);
        match read_vertices(&path) {
            Ok(vertices) => assert_eq!(vertices, mesh.vertices),
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn obj_quad_is_two_triangles() {
        let obj = b"# a unit square\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
        assert_eq!(corners(&mesh_of("square.obj", obj)), UNIT_SQUARE);
    }

    #[test]
    fn obj_groups_are_concatenated_with_offset_indices() {
        let obj = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\ng first\nf 1 2 3\ng second\nf 1 3 4\n";
        let mesh = mesh_of("groups.obj", obj);
        assert_eq!(corners(&mesh), UNIT_SQUARE);
        assert!(mesh.triangles.iter().flatten().any(|&i| i >= 3), "{mesh:?}");
    }

    /// A COLLADA geometry holding one triangle or polygon, with the given positions.
    fn collada_geometry(id: &str, positions: &str, primitive: &str) -> String {
        let count = positions.split_ascii_whitespace().count();
        format!(
            r##"<geometry id="{id}"><mesh>
  <source id="{id}-positions">
    <float_array id="{id}-array" count="{count}">{positions}</float_array>
    <technique_common><accessor source="#{id}-array" count="{}" stride="3">
      <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
    </accessor></technique_common>
  </source>
  <vertices id="{id}-vertices"><input semantic="POSITION" source="#{id}-positions"/></vertices>
  {primitive}
</mesh></geometry>"##,
            count / 3
        )
    }

    #[test]
    fn collada_geometries_are_concatenated_with_offset_indices() {
        let triangle = collada_geometry(
            "triangle",
            "0 0 0 1 0 0 1 1 0",
            r##"<triangles count="1"><input semantic="VERTEX" source="#triangle-vertices" offset="0"/><p>0 1 2</p></triangles>"##,
        );
        let quad = collada_geometry(
            "quad",
            "0 0 0 1 1 0 0 1 0 1 0 0",
            r##"<polylist count="1"><input semantic="VERTEX" source="#quad-vertices" offset="0"/><vcount>3</vcount><p>0 1 2</p></polylist>"##,
        );
        let dae = format!(
            r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
<asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
<library_geometries>{triangle}{quad}</library_geometries>
<library_visual_scenes><visual_scene id="scene">
  <node id="a"><instance_geometry url="#triangle"/></node>
  <node id="b"><instance_geometry url="#quad"/></node>
</visual_scene></library_visual_scenes>
<scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>"##
        );
        let mesh = mesh_of("square.dae", dae.as_bytes());
        // The loader does not promise the file's order of geometries.
        let mut found = corners(&mesh);
        found.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        assert_eq!(found, UNIT_SQUARE);
        assert_eq!(mesh.vertices.len(), 6);
        assert!(mesh.triangles.contains(&[3, 4, 5]), "{mesh:?}");
    }

    #[test]
    fn ply_ascii_quad_is_fan_triangulated() {
        let ply = b"ply\nformat ascii 1.0\ncomment a unit square\nelement vertex 4\n\
            property float x\nproperty float y\nproperty float z\n\
            element face 1\nproperty list uchar int vertex_indices\nend_header\n\
            0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
        let mesh = mesh_of("square.ply", ply);
        assert_eq!(mesh.triangles, [[0, 1, 2], [0, 2, 3]]);
        assert_eq!(corners(&mesh), UNIT_SQUARE);
    }

    #[test]
    fn read_vertices_reads_ply_too() {
        let ply = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\n\
            property double y\nproperty double z\nend_header\n0.5 1 2\n-3 4 5e-1\n";
        let (_directory, path) = write_file("points.ply", ply);
        match read_vertices(&path) {
            Ok(vertices) => assert_eq!(
                vertices,
                [Point3::new(0.5, 1.0, 2.0), Point3::new(-3.0, 4.0, 0.5)]
            ),
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn unsupported_extension_lists_the_supported_ones() {
        let message = error_of("robot.3ds", b"");
        assert_contains(&message, &["'.3ds'", ".stl, .obj, .dae, .ply"]);
    }

    #[test]
    fn a_mesh_without_triangles_is_an_error() {
        let ply = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
            property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n";
        assert_contains(&error_of("empty.ply", ply), &["no triangles"]);
        assert_contains(
            &error_of("points.obj", b"v 0 0 0\nv 1 0 0\n"),
            &["no triangles"],
        );
    }

    #[test]
    fn a_collada_file_the_reader_panics_on_is_an_error_naming_it() {
        // Triangles whose vertices are another mesh's: mesh-loader's reader ends in `todo!()`.
        let dae = std::fs::read(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../odt-fuzz/regressions/collada/vertices-of-another-mesh.dae"),
        )
        .unwrap_or_else(|e| panic!("the regression input: {e}"));
        assert_contains(
            &error_of("another.dae", &dae),
            &["not a valid .dae mesh", "the reader failed on it"],
        );
        // And the process goes on: the next file reads as ever.
        let obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        assert_eq!(mesh_of("after.obj", obj).triangles.len(), 1);
    }

    #[test]
    fn an_obj_material_library_is_never_opened() {
        // A material library may name any file; reading /dev/zero would never end.
        let obj = b"mtllib /dev/zero\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n";
        assert_eq!(mesh_of("materials.obj", obj).triangles.len(), 1);
    }

    #[test]
    fn a_mesh_path_that_is_not_a_regular_file_is_refused() {
        // A URDF may name any path: a device would be read forever, a directory is no mesh.
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let device = dir.path().join("zero.stl");
        std::os::unix::fs::symlink("/dev/zero", &device).unwrap_or_else(|e| panic!("{e}"));
        let directory = dir.path().join("dir.stl");
        std::fs::create_dir(&directory).unwrap_or_else(|e| panic!("{e}"));
        for path in [device, directory] {
            match read_mesh(&path) {
                Ok(mesh) => panic!("expected an error, got {mesh:?}"),
                Err(e) => assert!(e.to_string().contains("not a regular file"), "{e}"),
            }
        }
    }

    #[test]
    fn a_non_finite_vertex_is_named() {
        let ply = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
            property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
            0 0 0\n1 0 0\n1 nan 0\n3 0 1 2\n";
        assert_contains(&error_of("nan.ply", ply), &["vertex 2 is not finite"]);
    }

    #[test]
    fn a_face_index_out_of_range_is_named() {
        let ply = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
            property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n\
            0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 3\n";
        assert_contains(
            &error_of("range.ply", ply),
            &["face 1", "vertex index 3 is out of range", "3 vertices"],
        );
        let obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n";
        error_of("range.obj", obj);
    }

    #[test]
    fn truncated_binary_ply_is_an_error() {
        let mut ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
            property float y\nproperty float z\nelement face 1\n\
            property list uchar int vertex_indices\nend_header\n"
            .to_vec();
        for value in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
            ply.extend_from_slice(&value.to_le_bytes());
        }
        ply.push(3);
        ply.extend_from_slice(&[0i32, 1, 2].map(i32::to_le_bytes).concat());
        assert_eq!(mesh_of("whole.ply", &ply).triangles, [[0, 1, 2]]);
        ply.pop();
        assert_contains(&error_of("cut.ply", &ply), &["truncated"]);
    }
}
