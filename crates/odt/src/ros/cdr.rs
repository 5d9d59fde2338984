//! The CDR encoding the node's messages travel in, as ros2-client writes and reads them: a
//! 4-byte encapsulation header (CDR, little endian) and plain CDR (XCDR1). Exposed so the wire
//! tests can check each message type against an independent implementation.

use serde::de::DeserializeOwned;
use serde::Serialize;
use thiserror::Error;

use ros2_client::dds::rustdds::serialization::{
    deserialize_from_cdr_with_rep_id, to_writer_with_rep_id, RepresentationIdentifier,
};

use super::msg;

/// Why a sample cannot be decoded or encoded.
#[derive(Debug, Error)]
pub enum CdrError {
    /// The sample is shorter than the 4-byte encapsulation header; holds its length, bytes.
    #[error("{0} bytes is too short for a CDR encapsulation header")]
    TooShort(usize),
    /// The encapsulation header names another representation than plain CDR; holds its first
    /// two bytes.
    #[error("encapsulation {0:02x?} is not CDR (XCDR1) little or big endian")]
    Encapsulation([u8; 2]),
    /// The body is not a valid encoding of the type (too short, a bad string, ...).
    #[error("cannot decode {type_name}: {message}")]
    Decode {
        /// The ROS 2 name of the type decoded.
        type_name: String,
        /// What the deserializer says.
        message: String,
    },
    /// Bytes are left after the message, more than CDR's final padding.
    #[error("{type_name}: {trailing} bytes after the message")]
    Trailing {
        /// The ROS 2 name of the type decoded.
        type_name: String,
        /// The bytes left over.
        trailing: usize,
    },
    /// The value cannot be serialized (as CDR, or as JSON in [`roundtrip`]).
    #[error("cannot encode: {0}")]
    Encode(String),
    /// [`roundtrip`] was given a type that is not among [`TYPE_NAMES`].
    #[error("unknown type '{0}' (known: {known})", known = TYPE_NAMES.join(", "))]
    UnknownType(String),
}

const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The bytes a publisher sends for `value`, encapsulation header first.
pub fn encode<T: Serialize>(value: &T) -> Result<Vec<u8>, CdrError> {
    let mut bytes = CDR_LE.to_vec();
    to_writer_with_rep_id(&mut bytes, value, RepresentationIdentifier::CDR_LE)
        .map_err(|e| CdrError::Encode(e.to_string()))?;
    Ok(bytes)
}

/// Decodes a whole sample; bytes left over beyond CDR's final padding are an error.
pub fn decode<T: DeserializeOwned>(bytes: &[u8], type_name: &str) -> Result<T, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::TooShort(bytes.len()));
    }
    let encoding = match [bytes[0], bytes[1]] {
        [0x00, 0x01] => RepresentationIdentifier::CDR_LE,
        [0x00, 0x00] => RepresentationIdentifier::CDR_BE,
        other => return Err(CdrError::Encapsulation(other)),
    };
    let body = &bytes[4..];
    let (value, used) =
        deserialize_from_cdr_with_rep_id::<T>(body, encoding).map_err(|e| CdrError::Decode {
            type_name: type_name.into(),
            message: e.to_string(),
        })?;
    // A writer pads the sample to a multiple of 4 bytes.
    if body.len() - used.min(body.len()) >= 4 {
        return Err(CdrError::Trailing {
            type_name: type_name.into(),
            trailing: body.len() - used,
        });
    }
    Ok(value)
}

/// Every type [`roundtrip`] knows, by its ROS 2 name.
pub const TYPE_NAMES: &[&str] = &[
    "sensor_msgs/msg/JointState",
    "odt_msgs/msg/CylinderDistance",
    "odt_msgs/msg/DistanceArray",
    "odt_msgs/msg/PairDistance",
    "odt_msgs/msg/PairDistanceArray",
    "odt_msgs/msg/SafetyState",
    "visualization_msgs/msg/MarkerArray",
    "diagnostic_msgs/msg/DiagnosticArray",
    "sensor_msgs/msg/PointCloud2",
    "tf2_msgs/msg/TFMessage",
    "rcl_interfaces/msg/ParameterValue",
    "rcl_interfaces/msg/ParameterDescriptor",
    "rcl_interfaces/msg/SetParametersResult",
    "rcl_interfaces/msg/ParameterEvent",
    "odt_msgs/srv/SaveMap_Request",
    "odt_msgs/srv/SaveMap_Response",
    "std_srvs/srv/Empty_Request",
    "std_srvs/srv/Empty_Response",
];

fn roundtrip_as<T: Serialize + DeserializeOwned>(
    bytes: &[u8],
    type_name: &str,
) -> Result<(serde_json::Value, Vec<u8>), CdrError> {
    let value: T = decode(bytes, type_name)?;
    let json = serde_json::to_value(&value).map_err(|e| CdrError::Encode(e.to_string()))?;
    Ok((json, encode(&value)?))
}

/// Decodes a sample of the named type and encodes it again: the value (as JSON, with the
/// `.msg` field names; NaN and infinities as null) and the re-encoded bytes.
pub fn roundtrip(type_name: &str, bytes: &[u8]) -> Result<(serde_json::Value, Vec<u8>), CdrError> {
    match type_name {
        "sensor_msgs/msg/JointState" => roundtrip_as::<msg::JointState>(bytes, type_name),
        "odt_msgs/msg/CylinderDistance" => roundtrip_as::<msg::CylinderDistance>(bytes, type_name),
        "odt_msgs/msg/DistanceArray" => roundtrip_as::<msg::DistanceArray>(bytes, type_name),
        "odt_msgs/msg/PairDistance" => roundtrip_as::<msg::PairDistance>(bytes, type_name),
        "odt_msgs/msg/PairDistanceArray" => {
            roundtrip_as::<msg::PairDistanceArray>(bytes, type_name)
        }
        "odt_msgs/msg/SafetyState" => roundtrip_as::<msg::SafetyState>(bytes, type_name),
        "visualization_msgs/msg/MarkerArray" => roundtrip_as::<msg::MarkerArray>(bytes, type_name),
        "diagnostic_msgs/msg/DiagnosticArray" => {
            roundtrip_as::<msg::DiagnosticArray>(bytes, type_name)
        }
        "sensor_msgs/msg/PointCloud2" => roundtrip_as::<msg::PointCloud2>(bytes, type_name),
        "tf2_msgs/msg/TFMessage" => roundtrip_as::<msg::TFMessage>(bytes, type_name),
        "rcl_interfaces/msg/ParameterValue" => {
            roundtrip_as::<msg::ParameterValue>(bytes, type_name)
        }
        "rcl_interfaces/msg/ParameterDescriptor" => {
            roundtrip_as::<msg::ParameterDescriptor>(bytes, type_name)
        }
        "rcl_interfaces/msg/SetParametersResult" => {
            roundtrip_as::<msg::SetParametersResult>(bytes, type_name)
        }
        "rcl_interfaces/msg/ParameterEvent" => {
            roundtrip_as::<msg::ParameterEvent>(bytes, type_name)
        }
        "odt_msgs/srv/SaveMap_Request" => roundtrip_as::<msg::SaveMapRequest>(bytes, type_name),
        "odt_msgs/srv/SaveMap_Response" => roundtrip_as::<msg::SaveMapResponse>(bytes, type_name),
        "std_srvs/srv/Empty_Request" | "std_srvs/srv/Empty_Response" => {
            roundtrip_as::<msg::Empty>(bytes, type_name)
        }
        other => Err(CdrError::UnknownType(other.into())),
    }
}
