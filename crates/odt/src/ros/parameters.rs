//! The node's parameters as ROS 2 tools see them (`ros2 param list/get/describe/set`, rclpy's
//! `AsyncParameterClient`): the six `rcl_interfaces` services and the start-up
//! `/parameter_events`. Every parameter of the schema is declared read-only with its value as the
//! configuration gave it: the configuration is read and checked once, so a set is refused with the
//! reason. ros2-client's own parameter services cannot say read-only, a description or a range,
//! and always use Fast DDS's request/reply mapping; these are served in the node's mapping.

use futures::{FutureExt, StreamExt};
use ros2_client::dds::Server;
use ros2_client::{Message, ServiceMapping};

use crate::config::schema::{Declared, DescriptorRange};
use crate::config::ParamValue;

use super::dds::{self, reliable};
use super::msg::{
    DescribeParametersResponse, FloatingPointRange, GetParameterTypesResponse,
    GetParametersResponse, IntegerRange, ListParametersRequest, ListParametersResponse, Parameter,
    ParameterDescriptor, ParameterEvent, ParameterNames, ParameterValue,
    SetParametersAtomicallyResponse, SetParametersRequest, SetParametersResponse,
    SetParametersResult, Time,
};
use super::names::NodeNames;
use super::node::NodeError;

/// `rcl_interfaces/msg/ParameterType`'s `PARAMETER_NOT_SET`: the answer for a name that is not a
/// parameter.
const NOT_SET: u8 = 0;

/// The node's parameters and the answers of its parameter services, without DDS.
#[derive(Clone, Debug)]
pub struct ParameterTable {
    node: String,
    /// In the schema's order, as `ros2 param list` shows them sorted anyway.
    parameters: Vec<(Parameter, ParameterDescriptor)>,
}

impl ParameterTable {
    /// The table of the node called `node` (fully qualified) with the `declared` parameters.
    pub fn new(node: String, declared: &[Declared]) -> Self {
        let parameters = declared
            .iter()
            .map(|d| {
                let parameter = Parameter {
                    name: d.descriptor.name.clone(),
                    value: value_message(&d.value),
                };
                (parameter, descriptor_message(d))
            })
            .collect();
        Self { node, parameters }
    }

    fn find(&self, name: &str) -> Option<&(Parameter, ParameterDescriptor)> {
        self.parameters.iter().find(|(p, _)| p.name == name)
    }

    /// `list_parameters`, as rclcpp answers it: the names under any of the prefixes (all without
    /// one) with at most `depth` dotted parts below it (any with 0), and their distinct prefixes.
    pub fn list(&self, request: &ListParametersRequest) -> ListParametersResponse {
        let depth = usize::try_from(request.depth).unwrap_or(usize::MAX);
        let shallow = |rest: &str| depth == 0 || rest.matches('.').count() < depth;
        let mut response = ListParametersResponse::default();
        for (parameter, _) in &self.parameters {
            let name = parameter.name.as_str();
            let listed = if request.prefixes.is_empty() {
                shallow(name)
            } else {
                request.prefixes.iter().any(|prefix| {
                    name == prefix
                        || name
                            .strip_prefix(prefix.as_str())
                            .and_then(|rest| rest.strip_prefix('.'))
                            .is_some_and(shallow)
                })
            };
            if !listed {
                continue;
            }
            response.names.push(name.to_string());
            if let Some((prefix, _)) = name.rsplit_once('.') {
                if !response.prefixes.iter().any(|p| p == prefix) {
                    response.prefixes.push(prefix.to_string());
                }
            }
        }
        response
    }

    /// `get_parameters`: each value, type 0 for a name that is not a parameter.
    pub fn get(&self, request: &ParameterNames) -> GetParametersResponse {
        let value = |name: &String| self.find(name).map(|(p, _)| p.value.clone());
        GetParametersResponse {
            values: request
                .names
                .iter()
                .map(|name| value(name).unwrap_or_default())
                .collect(),
        }
    }

    /// `get_parameter_types`: each type, 0 for a name that is not a parameter.
    pub fn types(&self, request: &ParameterNames) -> GetParameterTypesResponse {
        let of = |name: &String| self.find(name).map_or(NOT_SET, |(p, _)| p.value.r#type);
        GetParameterTypesResponse {
            types: request.names.iter().map(of).collect(),
        }
    }

    /// `describe_parameters`: each descriptor; for a name that is not a parameter, the name with
    /// type 0.
    pub fn describe(&self, request: &ParameterNames) -> DescribeParametersResponse {
        let of = |name: &String| {
            self.find(name).map_or_else(
                || ParameterDescriptor {
                    name: name.clone(),
                    ..ParameterDescriptor::default()
                },
                |(_, d)| d.clone(),
            )
        };
        DescribeParametersResponse {
            descriptors: request.names.iter().map(of).collect(),
        }
    }

    /// `set_parameters`: each refused, with the reason.
    pub fn set(&self, request: &SetParametersRequest) -> SetParametersResponse {
        SetParametersResponse {
            results: request
                .parameters
                .iter()
                .map(|p| self.refusal(&p.name))
                .collect(),
        }
    }

    /// `set_parameters_atomically`: refused, with the reason of the first parameter (none set).
    pub fn set_atomically(
        &self,
        request: &SetParametersRequest,
    ) -> SetParametersAtomicallyResponse {
        let first = request.parameters.first().map(|p| p.name.as_str());
        SetParametersAtomicallyResponse {
            result: first.map_or_else(
                || SetParametersResult {
                    successful: false,
                    reason: "no parameters given".into(),
                },
                |name| self.refusal(name),
            ),
        }
    }

    fn refusal(&self, name: &str) -> SetParametersResult {
        let reason = if self.find(name).is_some() {
            format!(
                "parameter '{name}' is read-only: ODT reads its configuration once, at start-up; \
                 change the params file (or -p) and restart {}",
                self.node
            )
        } else {
            format!("parameter '{name}' is not a parameter of {}", self.node)
        };
        SetParametersResult {
            successful: false,
            reason,
        }
    }

    /// The `/parameter_events` message that declares every parameter.
    pub fn declaration(&self, stamp: Time) -> ParameterEvent {
        ParameterEvent {
            stamp,
            node: self.node.clone(),
            new_parameters: self.parameters.iter().map(|(p, _)| p.clone()).collect(),
            ..ParameterEvent::default()
        }
    }
}

fn value_message(value: &ParamValue) -> ParameterValue {
    let mut message = ParameterValue::default();
    match value {
        ParamValue::Bool(v) => (message.r#type, message.bool_value) = (1, *v),
        ParamValue::Integer(v) => (message.r#type, message.integer_value) = (2, *v),
        ParamValue::Double(v) => (message.r#type, message.double_value) = (3, *v),
        ParamValue::String(v) => (message.r#type, message.string_value) = (4, v.clone()),
        ParamValue::BoolArray(v) => (message.r#type, message.bool_array_value) = (6, v.clone()),
        ParamValue::IntegerArray(v) => {
            (message.r#type, message.integer_array_value) = (7, v.clone())
        }
        ParamValue::DoubleArray(v) => (message.r#type, message.double_array_value) = (8, v.clone()),
        ParamValue::StringArray(v) => (message.r#type, message.string_array_value) = (9, v.clone()),
        // The schema types every array it declares; an untyped one is empty whatever its type.
        ParamValue::EmptyArray => message.r#type = 9,
    }
    message
}

fn descriptor_message(declared: &Declared) -> ParameterDescriptor {
    let d = &declared.descriptor;
    let mut message = ParameterDescriptor {
        name: d.name.clone(),
        r#type: d.ros_type as u8,
        description: d.description.clone(),
        additional_constraints: d.additional_constraints.clone(),
        read_only: d.read_only,
        ..ParameterDescriptor::default()
    };
    match d.range {
        Some(DescriptorRange::Double { from, to }) => {
            message.floating_point_range.push(FloatingPointRange {
                from_value: from,
                to_value: to,
                step: 0.0,
            })
        }
        Some(DescriptorRange::Integer { from, to }) => message.integer_range.push(IntegerRange {
            from_value: from,
            to_value: to,
            step: 0,
        }),
        None => {}
    }
    message
}

/// The six parameter services of a node, created in its request/reply mapping.
pub(crate) struct ParameterServers {
    list: Server<ListParametersRequest, ListParametersResponse>,
    get: Server<ParameterNames, GetParametersResponse>,
    types: Server<ParameterNames, GetParameterTypesResponse>,
    describe: Server<ParameterNames, DescribeParametersResponse>,
    set: Server<SetParametersRequest, SetParametersResponse>,
    set_atomically: Server<SetParametersRequest, SetParametersAtomicallyResponse>,
}

impl ParameterServers {
    /// Creates the services under the node's name (`~/list_parameters`, ...).
    pub(crate) fn new(
        node: &mut ros2_client::dds::Node,
        names: &NodeNames,
        mapping: ServiceMapping,
    ) -> Result<Self, NodeError> {
        Ok(Self {
            list: dds::server(
                node,
                names,
                mapping,
                "~/list_parameters",
                "rcl_interfaces",
                "ListParameters",
            )?,
            get: dds::server(
                node,
                names,
                mapping,
                "~/get_parameters",
                "rcl_interfaces",
                "GetParameters",
            )?,
            types: dds::server(
                node,
                names,
                mapping,
                "~/get_parameter_types",
                "rcl_interfaces",
                "GetParameterTypes",
            )?,
            describe: dds::server(
                node,
                names,
                mapping,
                "~/describe_parameters",
                "rcl_interfaces",
                "DescribeParameters",
            )?,
            set: dds::server(
                node,
                names,
                mapping,
                "~/set_parameters",
                "rcl_interfaces",
                "SetParameters",
            )?,
            set_atomically: dds::server(
                node,
                names,
                mapping,
                "~/set_parameters_atomically",
                "rcl_interfaces",
                "SetParametersAtomically",
            )?,
        })
    }

    /// Answers every request with `table`, until `stop` receives or its sender is dropped (the
    /// node rebuilds its DDS, or stops).
    pub(crate) async fn serve(self, table: ParameterTable, stop: smol::channel::Receiver<()>) {
        let answers = async {
            futures::join!(
                answer(&self.list, |q| table.list(q)),
                answer(&self.get, |q| table.get(q)),
                answer(&self.types, |q| table.types(q)),
                answer(&self.describe, |q| table.describe(q)),
                answer(&self.set, |q| table.set(q)),
                answer(&self.set_atomically, |q| table.set_atomically(q)),
            )
        };
        futures::select! {
            _ = answers.fuse() => {}
            _ = stop.recv().fuse() => {}
        }
    }
}

/// Answers each request `server` receives with `respond`. A request that cannot be read gets no
/// answer (its client times out), as rclcpp does.
async fn answer<Q, A>(server: &Server<Q, A>, respond: impl Fn(&Q) -> A)
where
    Q: Message + Clone + 'static,
    A: Message + 'static,
{
    let mut requests = std::pin::pin!(server.receive_request_stream());
    while let Some(request) = requests.next().await {
        if let Ok((id, request)) = request {
            // A client gone before its answer is no fault of the node's.
            let _ = server.send_response(id, respond(&request));
        }
    }
}

/// The `/parameter_events` publisher, as rclcpp's QoS but transient local: a monitor that joins
/// later (with transient local) still gets the declaration.
pub(crate) fn events_publisher(
    node: &mut ros2_client::dds::Node,
    names: &NodeNames,
) -> Result<ros2_client::dds::Publisher<ParameterEvent>, NodeError> {
    let qos = reliable(1).durability(ros2_client::qos::Durability::TransientLocal);
    dds::publisher(node, names, "/parameter_events", qos)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::schema::declared;
    use crate::config::{ParamOrigin, Parameters};

    fn table(assignments: &[&str]) -> ParameterTable {
        let mut parameters = Parameters::default();
        for a in assignments {
            parameters
                .set_from_assignment(a, ParamOrigin::Assignment)
                .unwrap();
        }
        ParameterTable::new("/odt".into(), &declared(&parameters))
    }

    fn names(names: &[&str]) -> ParameterNames {
        ParameterNames {
            names: names.iter().map(|n| n.to_string()).collect(),
        }
    }

    #[test]
    fn values_are_as_set_or_by_default_with_their_declared_type() {
        let t = table(&["map.resolution:=0.1", "distance.max_distance:=2"]);
        let values = t.get(&names(&[
            "map.resolution",
            "distance.max_distance",
            "map.prob_hit",
            "nope",
        ]));
        let v = &values.values;
        assert_eq!((v[0].r#type, v[0].double_value), (3, 0.1));
        // Given as an integer, declared a double: the value as a double.
        assert_eq!((v[1].r#type, v[1].double_value), (3, 2.0));
        assert_eq!((v[2].r#type, v[2].double_value), (3, 0.7));
        assert_eq!(v[3], ParameterValue::default());
        let types = t.types(&names(&["world_from_root.translation", "nope"]));
        assert_eq!(types.types, vec![8, 0]);
    }

    #[test]
    fn list_entries_fill_in_their_templates_and_inherit() {
        let t = table(&[
            "safety.warning_distance:=0.3",
            "safety.cylinders.names:=[tool]",
            "safety.cylinders.tool.stop_distance:=0.05",
        ]);
        let v = t.get(&names(&[
            "safety.cylinders.tool.warning_distance",
            "safety.cylinders.tool.stop_distance",
        ]));
        assert_eq!(v.values[0].double_value, 0.3);
        assert_eq!(v.values[1].double_value, 0.05);
    }

    #[test]
    fn lists_as_rclcpp_by_prefix_and_depth() {
        let t = table(&[]);
        let all = t.list(&ListParametersRequest::default());
        assert!(all.names.iter().any(|n| n == "world_frame"));
        assert!(all.names.iter().any(|n| n == "map.resolution"));
        assert!(all.prefixes.iter().any(|p| p == "map"));
        assert!(!all.prefixes.iter().any(|p| p.is_empty()));
        let top = t.list(&ListParametersRequest {
            prefixes: vec![],
            depth: 1,
        });
        assert!(
            top.names.iter().all(|n| !n.contains('.')),
            "{:?}",
            top.names
        );
        assert!(top.names.iter().any(|n| n == "world_frame"));
        let map = t.list(&ListParametersRequest {
            prefixes: vec!["map".into()],
            depth: 1,
        });
        assert!(map.names.iter().any(|n| n == "map.resolution"));
        assert!(map
            .names
            .iter()
            .all(|n| n.starts_with("map.") && n.matches('.').count() == 1));
        assert_eq!(map.prefixes, vec!["map".to_string()]);
    }

    #[test]
    fn descriptors_are_read_only_with_ranges() {
        let t = table(&[]);
        let d = t.describe(&names(&["map.prob_hit", "clouds.threads", "nope"]));
        let hit = &d.descriptors[0];
        assert!(hit.read_only);
        assert_eq!(hit.r#type, 3);
        assert_eq!(hit.floating_point_range.len(), 1);
        assert_eq!(hit.floating_point_range[0].from_value, 0.5);
        assert_eq!(d.descriptors[1].integer_range[0].from_value, 1);
        assert_eq!(
            (d.descriptors[2].name.as_str(), d.descriptors[2].r#type),
            ("nope", 0)
        );
    }

    #[test]
    fn every_set_is_refused_with_a_reason() {
        let t = table(&[]);
        let request = SetParametersRequest {
            parameters: vec![
                Parameter {
                    name: "map.resolution".into(),
                    value: value_message(&ParamValue::Double(0.2)),
                },
                Parameter {
                    name: "nope".into(),
                    ..Parameter::default()
                },
            ],
        };
        let results = t.set(&request).results;
        assert!(results.iter().all(|r| !r.successful));
        assert!(
            results[0].reason.contains("read-only"),
            "{}",
            results[0].reason
        );
        assert!(
            results[1].reason.contains("not a parameter"),
            "{}",
            results[1].reason
        );
        let atomic = t.set_atomically(&request).result;
        assert!(!atomic.successful && atomic.reason.contains("read-only"));
    }

    #[test]
    fn the_declaration_carries_every_parameter() {
        let t = table(&[]);
        let event = t.declaration(Time::default());
        assert_eq!(event.node, "/odt");
        assert_eq!(
            event.new_parameters.len(),
            t.list(&ListParametersRequest::default()).names.len()
        );
    }
}
