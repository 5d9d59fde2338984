//! DDS for the node: the domain and networks from the ROS 2 environment, the participant, and
//! the factories of nodes, topics and endpoints with the QoS the node uses.

use std::net::{IpAddr, Ipv4Addr};

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, NodeName, NodeOptions, QosProfile, ServiceMapping,
    ServiceTypeName,
};

use crate::config::RequestReplyMapping;

use super::msg::RosMessage;
use super::names::NodeNames;
use super::security::Security;
use super::NodeError;

/// Where the node's DDS traffic may go, from the ROS 2 environment variables.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DdsSettings {
    /// `ROS_DOMAIN_ID`, 0 when unset.
    pub domain_id: u16,
    /// `ROS_LOCALHOST_ONLY=1` or `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`: loopback only.
    pub localhost_only: bool,
}

/// The largest domain id whose ports fit in UDP (RTPS port mapping with the default gains).
const MAX_DOMAIN_ID: u16 = 232;

impl DdsSettings {
    /// A ROS 2 context on its own DomainParticipant in the settings' domain and networks, secured
    /// as `security` asks, with the security it runs with: a permissive enclave that DDS Security
    /// refuses runs unsecured, with the warning why.
    pub fn context(&self, security: &Security) -> Result<(Context, Security), NodeError> {
        let builder = || {
            let participant = DomainParticipantBuilder::new(self.domain_id);
            if self.localhost_only {
                participant.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
            } else {
                participant
            }
        };
        let (participant, security) = match security {
            #[cfg(feature = "security")]
            Security::Secured(enclave) => match super::security::secure(builder(), enclave).build()
            {
                Ok(participant) => (Ok(participant), security.clone()),
                Err(e) => {
                    let unsecured = enclave.refused(&e.to_string())?;
                    (builder().build(), unsecured)
                }
            },
            Security::Off | Security::Unsecured(_) => (builder().build(), security.clone()),
        };
        let participant =
            participant.map_err(|e| NodeError::Dds(format!("domain participant: {e}")))?;
        let context =
            Context::from_domain_participant(participant).map_err(dds_error("context"))?;
        Ok((context, security))
    }

    /// Reads `ROS_DOMAIN_ID`, `ROS_LOCALHOST_ONLY` and `ROS_AUTOMATIC_DISCOVERY_RANGE` through
    /// `var` (the caller owns the environment).
    pub fn from_environment(var: impl Fn(&str) -> Option<String>) -> Result<Self, NodeError> {
        let bad = |variable: &str, message: String| NodeError::Environment {
            variable: variable.into(),
            message,
        };
        let domain_id = match var("ROS_DOMAIN_ID").map(|v| v.trim().to_string()) {
            None => 0,
            Some(v) if v.is_empty() => 0,
            Some(v) => v
                .parse::<u16>()
                .ok()
                .filter(|&d| d <= MAX_DOMAIN_ID)
                .ok_or_else(|| {
                    bad(
                        "ROS_DOMAIN_ID",
                        format!("'{v}' is not a domain id (an integer from 0 to {MAX_DOMAIN_ID})"),
                    )
                })?,
        };
        let localhost_flag = match var("ROS_LOCALHOST_ONLY").as_deref().map(str::trim) {
            None | Some("") | Some("0") => false,
            Some("1") => true,
            Some(other) => {
                return Err(bad(
                    "ROS_LOCALHOST_ONLY",
                    format!("'{other}' is neither 0 nor 1"),
                ))
            }
        };
        let range = var("ROS_AUTOMATIC_DISCOVERY_RANGE").map(|v| v.trim().to_ascii_uppercase());
        let localhost_range = match range.as_deref() {
            None | Some("") | Some("SUBNET") | Some("SYSTEM_DEFAULT") => false,
            // OFF allows no automatic discovery at all; loopback only is the nearest ODT offers.
            Some("LOCALHOST") | Some("OFF") => true,
            Some(other) => {
                return Err(bad(
                    "ROS_AUTOMATIC_DISCOVERY_RANGE",
                    format!("'{other}' is not one of SUBNET, LOCALHOST, OFF, SYSTEM_DEFAULT"),
                ))
            }
        };
        Ok(Self {
            domain_id,
            localhost_only: localhost_flag || localhost_range,
        })
    }
}

/// A ROS 2 node of `context` named by `names`, with or without /rosout.
pub fn new_node(
    context: &Context,
    names: &NodeNames,
    rosout: bool,
) -> Result<ros2_client::dds::Node, NodeError> {
    let node_name = NodeName::new(&names.namespace, &names.node)
        .map_err(|e| NodeError::Dds(format!("node name '{}': {e}", names.fully_qualified())))?;
    context
        .new_node(
            node_name,
            // The node serves its parameters itself (ros/parameters.rs).
            NodeOptions::new()
                .enable_rosout(rosout)
                .start_parameter_services(false),
        )
        .map_err(|e| NodeError::Dds(format!("node: {e}")))
}

/// Starts the node's spinner on a thread of its own: it keeps graph discovery
/// (ros_discovery_info) up to date.
pub fn spin(node: &mut ros2_client::dds::Node) -> Result<(), NodeError> {
    let spinner = node.spinner().map_err(dds_error("spinner"))?;
    std::thread::spawn(move || smol::block_on(spinner.spin()));
    Ok(())
}

/// A ros2-client error creating `what`, as the node's error.
pub(crate) fn dds_error(what: &str) -> impl Fn(ros2_client::CreateError) -> NodeError + '_ {
    move |e| NodeError::Dds(format!("{what}: {e}"))
}

/// Volatile, keep last `depth`, with `reliability`.
pub(crate) fn qos(reliability: Reliability, depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(reliability)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// Reliable, and a publication that finds the window full fails at once: a subscriber that does
/// not acknowledge must never hold up the node (ros2-client's default waits up to 100 ms).
pub fn reliable(depth: usize) -> QosProfile {
    qos(
        Reliability::Reliable {
            when_full: WhenFull::Fail,
        },
        depth,
    )
}

/// The ROS type name of `M`.
pub(crate) fn type_name<M: RosMessage>() -> MessageTypeName {
    MessageTypeName::new(M::PACKAGE, M::NAME)
}

/// `name` resolved for this node (expanded, remapped), as ros2-client takes it.
pub fn resolved(names: &NodeNames, name: &str) -> Result<Name, NodeError> {
    let resolved = names.resolve(name)?;
    Name::parse(&resolved).map_err(|e| NodeError::Dds(format!("name '{resolved}': {e}")))
}

/// A publisher of `M` on the topic `name`, resolved for this node.
pub fn publisher<M: RosMessage>(
    node: &mut ros2_client::dds::Node,
    names: &NodeNames,
    name: &str,
    qos: QosProfile,
) -> Result<ros2_client::dds::Publisher<M>, NodeError> {
    let topic = node
        .create_topic(&resolved(names, name)?, type_name::<M>(), &qos)
        .map_err(dds_error(name))?;
    node.create_publisher::<M>(&topic, Some(qos))
        .map_err(dds_error(name))
}

/// A subscription to `M` on the topic `name`, resolved for this node.
pub fn subscription<M: RosMessage + 'static>(
    node: &mut ros2_client::dds::Node,
    names: &NodeNames,
    name: &str,
    qos: QosProfile,
) -> Result<ros2_client::dds::Subscription<M>, NodeError> {
    let topic = node
        .create_topic(&resolved(names, name)?, type_name::<M>(), &qos)
        .map_err(dds_error(name))?;
    node.create_subscription::<M>(&topic, Some(qos))
        .map_err(dds_error(name))
}

/// The service `name` of type `package/Name`, resolved for this node, in `mapping`.
pub(crate) fn server<Req, Resp>(
    node: &mut ros2_client::dds::Node,
    names: &NodeNames,
    mapping: ServiceMapping,
    name: &str,
    package: &str,
    type_name: &str,
) -> Result<ros2_client::dds::Server<Req, Resp>, NodeError>
where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
{
    node.create_server::<Req, Resp>(
        mapping,
        &resolved(names, name)?,
        &ServiceTypeName::new(package, type_name),
        reliable(10),
        reliable(10),
    )
    .map_err(dds_error(&format!("service {name}")))
}

/// ros2-client's request/reply mapping for the one the configuration names.
pub(crate) fn service_mapping(mapping: RequestReplyMapping) -> ServiceMapping {
    match mapping {
        RequestReplyMapping::FastRtps => ServiceMapping::Enhanced,
        RequestReplyMapping::CycloneDds => ServiceMapping::Cyclone,
    }
}

/// The threads RustDDS started for one participant (its discovery and its event loop), by their
/// Linux thread ids: RustDDS ends them on any error of their wait (an `EINTR` after `SIGSTOP` and
/// `SIGCONT` among them), and the participant is then deaf and mute for good.
pub(crate) struct DdsThreads(Vec<u32>);

impl DdsThreads {
    /// The RustDDS threads running now (by the names it gives them, as Linux keeps their first
    /// 15 bytes); none where that cannot be read.
    pub(crate) fn running() -> Self {
        let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
            return Self(Vec::new());
        };
        let ids = tasks
            .filter_map(|task| task.ok())
            .filter_map(|task| task.file_name().to_str()?.parse::<u32>().ok())
            .filter(|&id| is_rustdds(id))
            .collect();
        Self(ids)
    }

    /// The threads of `self` that were not running in `before`: those a participant built in
    /// between started.
    pub(crate) fn started_since(self, before: &Self) -> Self {
        Self(
            self.0
                .into_iter()
                .filter(|id| !before.0.contains(id))
                .collect(),
        )
    }

    /// How many threads are watched (0: the participant cannot be watched).
    pub(crate) fn count(&self) -> usize {
        self.0.len()
    }

    /// True if one of the threads has ended.
    pub(crate) fn one_ended(&self) -> bool {
        self.0.iter().any(|&id| !is_rustdds(id))
    }
}

/// True if this process has a thread `id` that RustDDS named.
fn is_rustdds(id: u32) -> bool {
    std::fs::read_to_string(format!("/proc/self/task/{id}/comm"))
        .is_ok_and(|name| name.starts_with("RustDDS"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(vars: &[(&str, &str)]) -> Result<DdsSettings, NodeError> {
        DdsSettings::from_environment(|name| {
            vars.iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| v.to_string())
        })
    }

    #[test]
    fn the_ros_environment_sets_domain_and_range() {
        let local = |domain_id, localhost_only| DdsSettings {
            domain_id,
            localhost_only,
        };
        assert_eq!(settings(&[]).unwrap(), local(0, false));
        assert_eq!(
            settings(&[("ROS_DOMAIN_ID", " 42 ")]).unwrap(),
            local(42, false)
        );
        assert_eq!(settings(&[("ROS_DOMAIN_ID", "")]).unwrap(), local(0, false));
        assert_eq!(
            settings(&[("ROS_LOCALHOST_ONLY", "1")]).unwrap(),
            local(0, true)
        );
        assert_eq!(
            settings(&[("ROS_LOCALHOST_ONLY", "0")]).unwrap(),
            local(0, false)
        );
        for range in ["LOCALHOST", "localhost", "OFF"] {
            let got = settings(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", range)]).unwrap();
            assert_eq!(got, local(0, true), "{range}");
        }
        for range in ["SUBNET", "SYSTEM_DEFAULT", ""] {
            let got = settings(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", range)]).unwrap();
            assert_eq!(got, local(0, false), "{range}");
        }
        for (name, value) in [
            ("ROS_DOMAIN_ID", "233"),
            ("ROS_DOMAIN_ID", "-1"),
            ("ROS_DOMAIN_ID", "seven"),
            ("ROS_LOCALHOST_ONLY", "yes"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "GALAXY"),
        ] {
            let error = settings(&[(name, value)]).unwrap_err().to_string();
            assert!(error.contains(name) && error.contains(value), "{error}");
        }
    }
}
