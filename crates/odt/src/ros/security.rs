//! SROS2's switches, read as rcl reads them: `ROS_SECURITY_ENABLE=true` asks for DDS Security,
//! `ROS_SECURITY_STRATEGY=Enforce` forbids running without it (anything else is permissive),
//! `ROS_SECURITY_KEYSTORE` is the keystore and the enclave is `ROS_SECURITY_ENCLAVE_OVERRIDE`,
//! else `--ros-args --enclave NAME`, else `/`. The enclave's files are
//! `KEYSTORE/enclaves/ENCLAVE/`.
//!
//! This build has no DDS Security, so a node asked for it never runs as if it were secured:
//! enforced, it does not start (naming the missing file, or saying so); permissive, it starts
//! unsecured and warns, as rcl does where an enclave's files are missing.

use std::path::{Path, PathBuf};

use super::NodeError;

/// The files of an enclave that DDS Security needs, as SROS2 lays them out.
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// What the node runs with.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Security {
    /// DDS Security was not asked for.
    Off,
    /// It was asked for permissively and the node runs without it: the warning to log.
    Unsecured(String),
}

/// The security the ROS 2 environment (through `var`) and the `--enclave` argument ask for; an
/// error when it is enforced, since this build cannot give it.
pub fn from_environment(
    var: impl Fn(&str) -> Option<String>,
    enclave_argument: Option<&str>,
) -> Result<Security, NodeError> {
    if var("ROS_SECURITY_ENABLE").as_deref() != Some("true") {
        return Ok(Security::Off);
    }
    let enforce = var("ROS_SECURITY_STRATEGY").as_deref() == Some("Enforce");
    let refuse = |message: String| -> Result<Security, NodeError> {
        if enforce {
            Err(NodeError::Security(format!(
                "{message} (ROS_SECURITY_ENABLE=true, ROS_SECURITY_STRATEGY=Enforce: the node does \
                not run unsecured)"
            )))
        } else {
            Ok(Security::Unsecured(format!(
                "DDS Security: {message}; running UNSECURED (ROS_SECURITY_STRATEGY is not Enforce): \
                any participant on the domain may read the distances and publish joint states"
            )))
        }
    };
    let enclave = var("ROS_SECURITY_ENCLAVE_OVERRIDE")
        .filter(|e| !e.is_empty())
        .or_else(|| enclave_argument.map(str::to_string))
        .unwrap_or_else(|| "/".into());
    if !valid_enclave(&enclave) {
        return refuse(format!(
            "the enclave '{enclave}' is not an absolute name (/, or /NAME/... of letters, digits \
            and _)"
        ));
    }
    let Some(keystore) = var("ROS_SECURITY_KEYSTORE").filter(|k| !k.is_empty()) else {
        return refuse("ROS_SECURITY_KEYSTORE is not set".into());
    };
    let directory = enclave_directory(Path::new(&keystore), &enclave);
    for file in ENCLAVE_FILES {
        let path = directory.join(file);
        if !path.is_file() {
            return refuse(format!(
                "{}: missing (the enclave '{enclave}' of the keystore {keystore})",
                path.display()
            ));
        }
    }
    refuse(format!(
        "the enclave '{enclave}' ({}) is complete, but this build of ODT has no DDS Security yet",
        directory.display()
    ))
}

/// An absolute enclave name, as rcl accepts them: `/`, or `/`-separated tokens of letters,
/// digits and `_`.
fn valid_enclave(enclave: &str) -> bool {
    enclave == "/"
        || enclave.strip_prefix('/').is_some_and(|rest| {
            rest.split('/').all(|token| {
                !token.is_empty() && token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            })
        })
}

/// The enclave's directory of the keystore: `KEYSTORE/enclaves/ENCLAVE`.
fn enclave_directory(keystore: &Path, enclave: &str) -> PathBuf {
    let mut directory = keystore.join("enclaves");
    for token in enclave.split('/').filter(|t| !t.is_empty()) {
        directory.push(token);
    }
    directory
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    fn security(vars: &[(&str, &str)], enclave: Option<&str>) -> Result<Security, String> {
        let vars: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        from_environment(|name| vars.get(name).cloned(), enclave).map_err(|e| e.to_string())
    }

    /// A keystore with the enclave `/cell/odt` complete but for `missing`.
    fn keystore(missing: Option<&str>) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let enclave = dir.path().join("enclaves/cell/odt");
        std::fs::create_dir_all(&enclave).unwrap();
        for file in ENCLAVE_FILES.iter().filter(|f| Some(**f) != missing) {
            std::fs::write(enclave.join(file), "x").unwrap();
        }
        dir
    }

    #[test]
    fn only_true_asks_for_security() {
        for value in ["false", "1", "TRUE", ""] {
            assert_eq!(
                security(&[("ROS_SECURITY_ENABLE", value)], None),
                Ok(Security::Off)
            );
        }
        assert_eq!(security(&[], Some("/x")), Ok(Security::Off));
    }

    #[test]
    fn enforced_it_never_runs_unsecured_permissive_it_warns() {
        let store = keystore(Some("permissions.p7s"));
        let path = store.path().to_string_lossy().to_string();
        let run = |strategy: &str, enclave: Option<&str>| {
            let vars = [
                ("ROS_SECURITY_ENABLE", "true"),
                ("ROS_SECURITY_STRATEGY", strategy),
                ("ROS_SECURITY_KEYSTORE", path.as_str()),
            ];
            security(&vars, enclave)
        };
        // The missing file is named, the enclave from --enclave.
        let error = run("Enforce", Some("/cell/odt")).unwrap_err();
        assert!(
            error.contains("enclaves/cell/odt/permissions.p7s: missing")
                && error.contains("does not run unsecured"),
            "{error}"
        );
        match run("Permissive", Some("/cell/odt")).unwrap() {
            Security::Unsecured(warning) => {
                assert!(warning.contains("permissions.p7s") && warning.contains("UNSECURED"))
            }
            other => panic!("{other:?}"),
        }
        // Without --enclave the enclave is /: its directory is enclaves/ itself.
        let error = run("Enforce", None).unwrap_err();
        assert!(
            error.contains("enclaves/identity_ca.cert.pem: missing"),
            "{error}"
        );
        // A bad enclave name, and no keystore.
        assert!(run("Enforce", Some("cell"))
            .unwrap_err()
            .contains("not an absolute name"));
        let error = security(
            &[
                ("ROS_SECURITY_ENABLE", "true"),
                ("ROS_SECURITY_STRATEGY", "Enforce"),
            ],
            None,
        )
        .unwrap_err();
        assert!(
            error.contains("ROS_SECURITY_KEYSTORE is not set"),
            "{error}"
        );
    }

    #[test]
    fn a_complete_enclave_is_refused_enforced_since_this_build_cannot_secure_the_node() {
        let store = keystore(None);
        let path = store.path().to_string_lossy().to_string();
        let vars = [
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", path.as_str()),
            ("ROS_SECURITY_ENCLAVE_OVERRIDE", "/cell/odt"),
        ];
        // The override wins over --enclave.
        let error = security(&vars, Some("/other")).unwrap_err();
        assert!(error.contains("no DDS Security yet"), "{error}");
    }
}
