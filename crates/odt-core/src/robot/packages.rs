//! `package://NAME/...` URIs resolved through a map from package names to directories.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Package name -> the package's own directory, which `package://NAME` stands for.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PackageMap {
    packages: BTreeMap<String, PathBuf>,
}

impl PackageMap {
    /// Adds or replaces a package's directory.
    pub fn insert(&mut self, name: impl Into<String>, directory: impl Into<PathBuf>) {
        self.packages.insert(name.into(), directory.into());
    }

    /// Parses `NAME=DIR`, the form of `--package` and of the `robot.packages` parameter.
    pub fn parse_entry(entry: &str) -> Result<(String, PathBuf), String> {
        match entry.split_once('=') {
            Some((name, dir)) if !name.trim().is_empty() && !dir.trim().is_empty() => {
                Ok((name.trim().to_string(), PathBuf::from(dir.trim())))
            }
            _ => Err(format!("'{entry}' is not of the form NAME=DIR")),
        }
    }

    /// Every package name with its directory, in name order.
    pub fn iter(&self) -> impl Iterator<Item = (&String, &PathBuf)> {
        self.packages.iter()
    }

    /// The file a mesh URI names: `package://NAME/rest` through the map, `file://` as an absolute
    /// path, and a plain path relative to `base_dir` (the URDF's directory). The file must exist.
    pub fn resolve(&self, uri: &str, base_dir: &Path) -> Result<PathBuf, String> {
        let path = if let Some(rest) = uri.strip_prefix("package://") {
            let (name, relative) = rest.split_once('/').unwrap_or((rest, ""));
            let directory = self.packages.get(name).ok_or_else(|| {
                let known: Vec<&str> = self.packages.keys().map(String::as_str).collect();
                format!(
                    "package '{name}' is not in the package map (known: [{}]); add --package {name}=DIR or robot.packages",
                    known.join(", ")
                )
            })?;
            directory.join(relative)
        } else if let Some(rest) = uri.strip_prefix("file://") {
            PathBuf::from(rest)
        } else if uri.contains("://") {
            return Err("only package:// and file:// URIs and plain paths are supported".into());
        } else {
            base_dir.join(uri)
        };
        if path.is_file() {
            Ok(path)
        } else {
            Err(format!(
                "resolves to {}, which is not a file",
                path.display()
            ))
        }
    }
}
