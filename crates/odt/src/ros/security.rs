//! SROS2's switches, read as rcl reads them: `ROS_SECURITY_ENABLE=true` asks for DDS Security,
//! `ROS_SECURITY_STRATEGY=Enforce` forbids running without it (anything else is permissive),
//! `ROS_SECURITY_KEYSTORE` is the keystore and the enclave is `ROS_SECURITY_ENCLAVE_OVERRIDE`,
//! else `--ros-args --enclave NAME`, else `/`. The enclave's files are
//! `KEYSTORE/enclaves/ENCLAVE/`.
//!
//! A node asked for security never runs as if it were secured when it is not: enforced, it does
//! not start without it (naming the missing or unreadable file, or saying why); permissive, it
//! starts unsecured and warns, as rcl does where an enclave's files are missing. DDS Security
//! itself is RustDDS's builtin plugins, in builds with the cargo feature `security`.

use std::path::{Path, PathBuf};

use super::NodeError;

/// The files of an enclave that DDS Security needs, as SROS2 lays them out: each with the PEM or
/// S/MIME header it must have, and what that makes it.
pub const ENCLAVE_FILES: [(&str, &str, &str); 6] = [
    ("identity_ca.cert.pem", CERTIFICATE, "a PEM certificate"),
    ("cert.pem", CERTIFICATE, "a PEM certificate"),
    (
        "key.pem",
        "-----BEGIN PRIVATE KEY-----",
        "an unencrypted PKCS#8 key, as SROS2 writes them",
    ),
    ("permissions_ca.cert.pem", CERTIFICATE, "a PEM certificate"),
    ("governance.p7s", SIGNED, "an S/MIME signed document"),
    ("permissions.p7s", SIGNED, "an S/MIME signed document"),
];
const CERTIFICATE: &str = "-----BEGIN CERTIFICATE-----";
const SIGNED: &str = "multipart/signed";

/// What the node runs with.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Security {
    /// DDS Security was not asked for.
    Off,
    /// It was asked for permissively and the node runs without it: the warning to log.
    Unsecured(String),
    /// DDS Security with an enclave's files.
    #[cfg(feature = "security")]
    Secured(Enclave),
}

/// An enclave of a keystore whose files are all there.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Enclave {
    /// Its name: `/`, or `/NAME/...`.
    pub name: String,
    /// `KEYSTORE/enclaves/NAME`.
    pub directory: PathBuf,
    /// `ROS_SECURITY_STRATEGY=Enforce`: never run without it.
    pub enforce: bool,
}

impl Enclave {
    /// What to do when DDS Security refuses the enclave (`reason`): an error when enforced, else
    /// running unsecured with a warning.
    pub fn refused(&self, reason: &str) -> Result<Security, NodeError> {
        refusal(
            self.enforce,
            format!(
                "the enclave '{}' ({}) was refused: {reason}",
                self.name,
                self.directory.display()
            ),
        )
    }
}

/// Enforced, an error; permissive, running unsecured with a warning.
fn refusal(enforce: bool, message: String) -> Result<Security, NodeError> {
    if enforce {
        Err(NodeError::Security(format!(
            "{message} (ROS_SECURITY_ENABLE=true, ROS_SECURITY_STRATEGY=Enforce: the node does not \
            run unsecured)"
        )))
    } else {
        Ok(Security::Unsecured(format!(
            "DDS Security: {message}; running UNSECURED (ROS_SECURITY_STRATEGY is not Enforce): any \
            participant on the domain may read the distances and publish joint states"
        )))
    }
}

/// The security the ROS 2 environment (through `var`) and the `--enclave` argument ask for, with
/// the enclave's files checked (present, readable, of their format); an error when it is enforced
/// and cannot be given.
pub fn from_environment(
    var: impl Fn(&str) -> Option<String>,
    enclave_argument: Option<&str>,
) -> Result<Security, NodeError> {
    if var("ROS_SECURITY_ENABLE").as_deref() != Some("true") {
        return Ok(Security::Off);
    }
    let enforce = var("ROS_SECURITY_STRATEGY").as_deref() == Some("Enforce");
    let refuse = |message: String| refusal(enforce, message);
    let name = var("ROS_SECURITY_ENCLAVE_OVERRIDE")
        .filter(|e| !e.is_empty())
        .or_else(|| enclave_argument.map(str::to_string))
        .unwrap_or_else(|| "/".into());
    if !valid_enclave(&name) {
        return refuse(format!(
            "the enclave '{name}' is not an absolute name (/, or /NAME/... of letters, digits \
            and _)"
        ));
    }
    let Some(keystore) = var("ROS_SECURITY_KEYSTORE").filter(|k| !k.is_empty()) else {
        return refuse("ROS_SECURITY_KEYSTORE is not set".into());
    };
    let directory = enclave_directory(Path::new(&keystore), &name);
    for (file, header, what) in ENCLAVE_FILES {
        let path = directory.join(file);
        let problem = match std::fs::read(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Some("missing".to_string()),
            Err(e) => Some(format!("cannot be read: {e}")),
            Ok(bytes) if !contains(&bytes, header) => Some(format!("not {what} (no '{header}')")),
            Ok(_) => None,
        };
        if let Some(problem) = problem {
            return refuse(format!(
                "{}: {problem} (the enclave '{name}' of the keystore {keystore})",
                path.display()
            ));
        }
    }
    let enclave = Enclave {
        name,
        directory,
        enforce,
    };
    secured(enclave)
}

/// A complete enclave: secured, in builds that have DDS Security.
#[cfg(feature = "security")]
fn secured(enclave: Enclave) -> Result<Security, NodeError> {
    Ok(Security::Secured(enclave))
}

/// A complete enclave: refused, since this build has no DDS Security.
#[cfg(not(feature = "security"))]
fn secured(enclave: Enclave) -> Result<Security, NodeError> {
    enclave.refused(
        "this build of ODT has no DDS Security (built without the cargo feature `security`)",
    )
}

/// The participant `builder` with RustDDS's builtin DDS Security on the enclave's files (SROS2's
/// names are RustDDS's ROS defaults; SROS2's keys have no password).
#[cfg(feature = "security")]
pub(crate) fn secure(
    builder: ros2_client::dds::rustdds::DomainParticipantBuilder,
    enclave: &Enclave,
) -> ros2_client::dds::rustdds::DomainParticipantBuilder {
    use ros2_client::dds::rustdds::DomainParticipantSecurityConfigFiles;
    builder.builtin_security(
        DomainParticipantSecurityConfigFiles::with_ros_default_names(
            &enclave.directory,
            String::new(),
        ),
    )
}

fn contains(bytes: &[u8], text: &str) -> bool {
    bytes.windows(text.len()).any(|w| w == text.as_bytes())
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

    /// A keystore with the enclave `/cell/odt` complete but for `missing`: each file only has
    /// the header that makes it of its format.
    fn keystore(missing: Option<&str>) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let enclave = dir.path().join("enclaves/cell/odt");
        std::fs::create_dir_all(&enclave).unwrap();
        for (file, header, _) in ENCLAVE_FILES.iter().filter(|f| Some(f.0) != missing) {
            std::fs::write(enclave.join(file), format!("x\n{header}\nx\n")).unwrap();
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

    /// The environment of an enforced node whose enclave is `/cell/odt` of `store`.
    fn enforced(store: &tempfile::TempDir) -> Vec<(&'static str, String)> {
        vec![
            ("ROS_SECURITY_ENABLE", "true".into()),
            ("ROS_SECURITY_STRATEGY", "Enforce".into()),
            (
                "ROS_SECURITY_KEYSTORE",
                store.path().to_string_lossy().into(),
            ),
            ("ROS_SECURITY_ENCLAVE_OVERRIDE", "/cell/odt".into()),
        ]
    }

    #[test]
    fn a_file_not_of_its_format_is_named() {
        let store = keystore(None);
        let key = store.path().join("enclaves/cell/odt/key.pem");
        // A SEC1 key (`openssl ecparam -genkey` writes them): RustDDS reads PKCS#8 only.
        std::fs::write(&key, "-----BEGIN EC PRIVATE KEY-----\nx\n").unwrap();
        let vars = enforced(&store);
        let vars: Vec<(&str, &str)> = vars.iter().map(|(k, v)| (*k, v.as_str())).collect();
        let error = security(&vars, None).unwrap_err();
        assert!(
            error.contains("enclaves/cell/odt/key.pem: not an unencrypted PKCS#8 key"),
            "{error}"
        );
    }

    #[cfg(feature = "security")]
    #[test]
    fn a_complete_enclave_is_secured() {
        let store = keystore(None);
        let vars = enforced(&store);
        let vars: Vec<(&str, &str)> = vars.iter().map(|(k, v)| (*k, v.as_str())).collect();
        // The override wins over --enclave.
        assert_eq!(
            security(&vars, Some("/other")),
            Ok(Security::Secured(Enclave {
                name: "/cell/odt".into(),
                directory: store.path().join("enclaves/cell/odt"),
                enforce: true,
            }))
        );
    }

    #[cfg(not(feature = "security"))]
    #[test]
    fn a_complete_enclave_is_refused_enforced_by_a_build_without_security() {
        let store = keystore(None);
        let vars = enforced(&store);
        let vars: Vec<(&str, &str)> = vars.iter().map(|(k, v)| (*k, v.as_str())).collect();
        let error = security(&vars, Some("/other")).unwrap_err();
        assert!(
            error.contains("'/cell/odt'") && error.contains("without the cargo feature"),
            "{error}"
        );
    }
}
