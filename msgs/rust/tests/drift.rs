//! The Rust types must match the `.msg`/`.srv` files field by field: names, types and order.
//! serde-reflection reads each type's real serde layout, which is what goes on the wire.

use std::collections::BTreeSet;
use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_reflection::{ContainerFormat, Format, Tracer, TracerConfig};
use wgail_msgs::definitions::{InterfaceKind, INTERFACE_FILES};
use wgail_msgs::idl::{self, ArraySize, BaseType, FieldType, MessageDefinition, Primitive};
use wgail_msgs::*;

/// The serde format a field of this ROS type must have.
fn expected_format(ty: &FieldType) -> Format {
    let base = match &ty.base {
        BaseType::Primitive(p) => match p {
            Primitive::Bool => Format::Bool,
            Primitive::Byte | Primitive::Char | Primitive::Uint8 => Format::U8,
            Primitive::Int8 => Format::I8,
            Primitive::Int16 => Format::I16,
            Primitive::Uint16 => Format::U16,
            Primitive::Int32 => Format::I32,
            Primitive::Uint32 => Format::U32,
            Primitive::Int64 => Format::I64,
            Primitive::Uint64 => Format::U64,
            Primitive::Float32 => Format::F32,
            Primitive::Float64 => Format::F64,
        },
        BaseType::String { .. } | BaseType::WString { .. } => Format::Str,
        // The Rust types carry their ROS names.
        BaseType::Message { name, .. } => Format::TypeName(name.clone()),
    };
    match ty.array {
        ArraySize::Single => base,
        ArraySize::Unbounded | ArraySize::Bounded(_) => Format::Seq(Box::new(base)),
        ArraySize::Fixed(size) => Format::TupleArray { content: Box::new(base), size },
    }
}

/// Compares a Rust type's serde layout with a parsed definition.
fn compare<T: DeserializeOwned>(definition: &MessageDefinition) -> Result<(), String> {
    let mut tracer = Tracer::new(TracerConfig::default());
    tracer.trace_simple_type::<T>().map_err(|e| e.to_string())?;
    let registry = tracer.registry().map_err(|e| e.to_string())?;
    let rust_name = std::any::type_name::<T>().rsplit("::").next().unwrap();
    let Some(ContainerFormat::Struct(actual)) = registry.get(rust_name) else {
        return Err(format!("{rust_name} is not a struct with named fields"));
    };
    let actual: Vec<(String, Format)> = actual.iter().map(|f| (f.name.clone(), f.value.clone())).collect();
    let mut expected: Vec<(String, Format)> =
        definition.fields.iter().map(|f| (f.name.clone(), expected_format(&f.ty))).collect();
    if expected.is_empty() {
        // rosidl's placeholder member for empty structures.
        expected.push(("structure_needs_at_least_one_member".into(), Format::U8));
    }
    if actual == expected {
        Ok(())
    } else {
        Err(format!(
            "{rust_name} drifted from {}/{}:\n  Rust:       {actual:?}\n  definition: {expected:?}",
            definition.package, definition.name
        ))
    }
}

fn check_message<T: RosMessage>(checked: &mut BTreeSet<String>) {
    let definition = definitions::message_definition(&T::type_name()).unwrap();
    compare::<T>(&definition).unwrap_or_else(|e| panic!("{e}"));
    assert!(checked.insert(T::type_name()), "{} checked twice", T::type_name());
}

fn check_service<S: RosService>(checked: &mut BTreeSet<String>) {
    let file = INTERFACE_FILES
        .iter()
        .find(|f| f.kind == InterfaceKind::Srv && f.package == S::PACKAGE && f.name == S::NAME)
        .unwrap_or_else(|| panic!("no definition file for {}", S::type_name()));
    let (request, response) = idl::parse_service(file.package, file.name, file.text).unwrap();
    compare::<S::Request>(&request).unwrap_or_else(|e| panic!("{e}"));
    compare::<S::Response>(&response).unwrap_or_else(|e| panic!("{e}"));
    assert!(checked.insert(S::type_name()), "{} checked twice", S::type_name());
}

#[test]
fn every_rust_type_matches_its_definition_and_every_definition_has_a_type() {
    let mut checked = BTreeSet::new();
    check_message::<DemoWeight>(&mut checked);
    check_message::<DemoWeights>(&mut checked);
    check_message::<EnvSpec>(&mut checked);
    check_message::<EpisodeEvent>(&mut checked);
    check_message::<Observation>(&mut checked);
    check_message::<SimStatus>(&mut checked);
    check_message::<TrainerStatus>(&mut checked);
    check_message::<RecorderStatus>(&mut checked);
    check_message::<StepRecord>(&mut checked);
    check_service::<MarkDemo>(&mut checked);
    check_service::<Reset>(&mut checked);
    check_service::<Step>(&mut checked);
    check_message::<builtin_interfaces::Time>(&mut checked);
    check_message::<builtin_interfaces::Duration>(&mut checked);
    check_message::<geometry_msgs::Quaternion>(&mut checked);
    check_message::<geometry_msgs::Vector3>(&mut checked);
    check_message::<geometry_msgs::Point>(&mut checked);
    check_message::<geometry_msgs::Pose>(&mut checked);
    check_message::<geometry_msgs::Twist>(&mut checked);
    check_message::<geometry_msgs::PoseWithCovariance>(&mut checked);
    check_message::<geometry_msgs::TwistWithCovariance>(&mut checked);
    check_message::<geometry_msgs::Wrench>(&mut checked);
    check_message::<geometry_msgs::WrenchStamped>(&mut checked);
    check_message::<nav_msgs::Odometry>(&mut checked);
    check_message::<std_msgs::Header>(&mut checked);
    check_message::<std_msgs::Bool>(&mut checked);
    check_message::<std_msgs::Float64MultiArray>(&mut checked);
    check_message::<std_msgs::MultiArrayLayout>(&mut checked);
    check_message::<std_msgs::MultiArrayDimension>(&mut checked);
    check_message::<sensor_msgs::JointState>(&mut checked);
    check_message::<sensor_msgs::Joy>(&mut checked);
    check_message::<sensor_msgs::Imu>(&mut checked);
    check_message::<rosgraph_msgs::Clock>(&mut checked);
    check_service::<std_srvs::Trigger>(&mut checked);
    check_service::<controller_manager_msgs::SwitchController>(&mut checked);

    let defined: BTreeSet<String> = INTERFACE_FILES
        .iter()
        .map(|f| {
            let kind = if f.kind == InterfaceKind::Msg { "msg" } else { "srv" };
            format!("{}/{kind}/{}", f.package, f.name)
        })
        .collect();
    assert_eq!(checked, defined, "every definition needs a Rust type, and every type a definition");
}

#[test]
fn constants_match_their_definitions() {
    let definition = definitions::message_definition("wgail_msgs/EpisodeEvent").unwrap();
    let constants: Vec<(&str, &str)> =
        definition.constants.iter().map(|c| (c.name.as_str(), c.value.as_str())).collect();
    let rust = [
        ("START", EpisodeEvent::START.to_string()),
        ("END", EpisodeEvent::END.to_string()),
        ("ABORT", EpisodeEvent::ABORT.to_string()),
    ];
    let rust: Vec<(&str, &str)> = rust.iter().map(|(n, v)| (*n, v.as_str())).collect();
    assert_eq!(constants, rust);

    let file = INTERFACE_FILES.iter().find(|f| f.name == "MarkDemo").unwrap();
    let (request, _) = idl::parse_service(file.package, file.name, file.text).unwrap();
    let marks: Vec<(&str, &str)> = request.constants.iter().map(|c| (c.name.as_str(), c.value.as_str())).collect();
    assert_eq!(constants, marks, "MarkDemo's kinds are EpisodeEvent's");
    assert_eq!([MarkDemoRequest::START, MarkDemoRequest::END, MarkDemoRequest::ABORT], [0, 1, 2]);

    for (name, rust) in [("Reset", ResetRequest::PROBE), ("Step", StepRequest::PROBE)] {
        let file = INTERFACE_FILES.iter().find(|f| f.name == name).unwrap();
        let (request, _) = idl::parse_service(file.package, file.name, file.text).unwrap();
        let probes: Vec<(&str, &str)> = request.constants.iter().map(|c| (c.name.as_str(), c.value.as_str())).collect();
        assert_eq!(probes, [("PROBE", rust.to_string().as_str())], "{name}'s probe index");
    }
}

/// The comparison itself must catch drift, or the test above proves nothing.
#[test]
fn the_comparison_catches_renamed_reordered_and_retyped_fields() {
    let definition = definitions::message_definition("wgail_msgs/DemoWeight").unwrap();

    #[derive(Deserialize)]
    #[allow(dead_code)]
    struct DemoWeight {
        demo_id: String,
        operator: String, // renamed
        steps: u32,
        mean_weight: f64,
        min_weight: f64,
        max_weight: f64,
    }
    assert!(compare::<DemoWeight>(&definition).unwrap_err().contains("operator"));

    mod reordered {
        #[derive(serde::Deserialize)]
        #[allow(dead_code)]
        pub struct DemoWeight {
            pub operator_name: String,
            pub demo_id: String,
            pub steps: u32,
            pub mean_weight: f64,
            pub min_weight: f64,
            pub max_weight: f64,
        }
    }
    assert!(compare::<reordered::DemoWeight>(&definition).is_err());

    mod retyped {
        #[derive(serde::Deserialize)]
        #[allow(dead_code)]
        pub struct DemoWeight {
            pub demo_id: String,
            pub operator_name: String,
            pub steps: u64,
            pub mean_weight: f64,
            pub min_weight: f64,
            pub max_weight: f64,
        }
    }
    assert!(compare::<retyped::DemoWeight>(&definition).unwrap_err().contains("U64"));
}

/// The ROS package lists every file in `msgs/msg` and `msgs/srv`, and the crate compiles each in.
#[test]
fn the_ros_package_the_crate_and_the_files_agree() {
    let msgs_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut on_disk = BTreeSet::new();
    for sub in ["msg", "srv"] {
        for entry in std::fs::read_dir(msgs_dir.join(sub)).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            on_disk.insert(format!("{sub}/{name}"));
        }
    }
    let compiled_in: BTreeSet<String> =
        INTERFACE_FILES.iter().filter(|f| f.package == "wgail_msgs").map(|f| f.path.to_owned()).collect();
    assert_eq!(on_disk, compiled_in, "msgs/rust/src/definitions.rs must list every file in msgs/msg and msgs/srv");

    let cmake = std::fs::read_to_string(msgs_dir.join("CMakeLists.txt")).unwrap();
    for path in &on_disk {
        assert!(cmake.contains(&format!("\"{path}\"")), "CMakeLists.txt does not list {path}");
    }
}

#[test]
fn switch_controllers_strictness_constants_and_the_quaternions_default_match_their_definitions() {
    use controller_manager_msgs::SwitchControllerRequest as Request;
    let file = INTERFACE_FILES.iter().find(|f| f.name == "SwitchController").unwrap();
    let (request, _) = idl::parse_service(file.package, file.name, file.text).unwrap();
    let constants: Vec<(&str, &str)> = request.constants.iter().map(|c| (c.name.as_str(), c.value.as_str())).collect();
    let rust = [Request::BEST_EFFORT, Request::STRICT, Request::AUTO, Request::FORCE_AUTO].map(|v| v.to_string());
    assert_eq!(
        constants,
        [("BEST_EFFORT", &*rust[0]), ("STRICT", &*rust[1]), ("AUTO", &*rust[2]), ("FORCE_AUTO", &*rust[3])]
    );

    let quaternion = definitions::message_definition("geometry_msgs/Quaternion").unwrap();
    let defaults: Vec<Option<&str>> = quaternion.fields.iter().map(|f| f.default.as_deref()).collect();
    assert_eq!(defaults, [Some("0"), Some("0"), Some("0"), Some("1")]);
    assert_eq!(geometry_msgs::Quaternion::default(), geometry_msgs::Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 });
}
