use super::*;

/// The example from the crate docs, so the documented file is the tested one.
static EXAMPLE: std::sync::LazyLock<String> = std::sync::LazyLock::new(|| {
    let docs = include_str!("../lib.rs");
    let lines: Vec<&str> = docs.lines().map(|line| line.strip_prefix("//!").unwrap_or("")).collect();
    let start = lines.iter().position(|line| line.trim() == "```yaml").unwrap() + 1;
    let end = start + lines[start..].iter().position(|line| line.trim() == "```").unwrap();
    lines[start..end].iter().map(|line| format!("{}\n", line.strip_prefix(' ').unwrap_or(line))).collect()
});

fn parse(text: &str, overrides: &[&str]) -> Result<Description, DescriptionError> {
    let overrides: Vec<String> = overrides.iter().map(|text| text.to_string()).collect();
    Description::parse(text, Path::new("/cfg/launch.yaml"), Path::new("/run"), &overrides)
}

fn message(text: &str, overrides: &[&str]) -> String {
    parse(text, overrides).unwrap_err().to_string()
}

fn arguments<'a>(description: &'a Description, node: &str) -> Vec<&'a str> {
    let node = description.nodes.iter().find(|candidate| candidate.name == node).unwrap();
    node.arguments.iter().map(String::as_str).collect()
}

#[test]
fn example_translates_to_command_lines() {
    let description = parse(&EXAMPLE, &[]).unwrap();
    let names: Vec<&str> = description.nodes.iter().map(|node| node.name.as_str()).collect();
    assert_eq!(names, ["sim", "recorder", "operator", "trainer", "policy"]);
    let common = ["--domain", "42", "--loopback"];
    let expected: [(&str, &[&str]); 5] = [
        ("sim", &["--namespace", "/sim0", "--task", "HalfCheetah-v5", "--real-time-factor", "20.0"]),
        ("recorder", &["--output", "/run/bag", "--namespace", "/sim0", "--namespace", "/sim1"]),
        ("operator", &["--checkpoint", "/cfg/../experts/HalfCheetah-v5/ckpt3", "--demos", "3"]),
        (
            "trainer",
            &[
                "--bag",
                "/run/bag",
                "--out",
                "/run/train",
                "--set",
                "schedule.warmup_steps=40960",
                "--set",
                "ppo.num_envs=8",
            ],
        ),
        ("policy", &["--checkpoint", "/run/train"]),
    ];
    for (node, own) in expected {
        let whole: Vec<&str> = common.iter().chain(own).copied().collect();
        assert_eq!(arguments(&description, node), whole, "node {node}");
    }
    let sim = &description.nodes[0];
    assert_eq!(sim.executable, "wgail-sim");
    assert_eq!(sim.stop_after, ["policy"]);
    assert_eq!(description.nodes[3].start_after, ["recorder"]);
}

#[test]
fn a_nodes_own_parameter_replaces_the_global_one_in_place() {
    let text = "/**:\n  ros__parameters: {a: 1, b: 2}\nn:\n  executable: x\n  arguments: [run, 7]\n  ros__parameters: {c: 3, b: 9}\n";
    assert_eq!(arguments(&parse(text, &[]).unwrap(), "n"), ["run", "7", "--a", "1", "--c", "3", "--b", "9"]);
}

#[test]
fn numbers_keep_their_kind() {
    let text = "n:\n  executable: x\n  ros__parameters: {f: 20.0, g: 0.25, h: 2.5e-4, i: 20, s: '20.0'}\n";
    assert_eq!(
        arguments(&parse(text, &[]).unwrap(), "n"),
        ["--f", "20.0", "--g", "0.25", "--h", "0.00025", "--i", "20", "--s", "20.0"]
    );
}

#[test]
fn substitutions_apply_to_every_string() {
    let text = "n:\n  executable: ${config_dir}/bin/x\n  arguments: ['${run_dir}']\n  ros__parameters:\n    l: ['${run_dir}/a']\n    m: {k: '${config_dir}'}\n";
    let description = parse(text, &[]).unwrap();
    assert_eq!(description.nodes[0].executable, "/cfg/bin/x");
    assert_eq!(arguments(&description, "n"), ["/run", "--l", "/run/a", "--m", "k=/cfg"]);
}

#[test]
fn config_dir_is_absolute() {
    let description =
        Description::parse("n:\n  executable: ${config_dir}/x\n", Path::new("launch.yaml"), Path::new("/run"), &[])
            .unwrap();
    let expected = std::env::current_dir().unwrap().join("x");
    assert_eq!(Path::new(&description.nodes[0].executable), expected);
}

#[test]
fn overrides_replace_append_and_reach_map_entries() {
    let description = parse(
        &EXAMPLE,
        &[
            "trainer.steps=4096",
            "trainer.bag=/other",
            "/**.domain=163",
            "trainer.set.schedule.warmup_steps=2048",
            "recorder.namespace=[/a, /b]",
            "sim.loopback=false",
        ],
    )
    .unwrap();
    assert_eq!(
        arguments(&description, "trainer"),
        [
            "--domain",
            "163",
            "--loopback",
            "--bag",
            "/other",
            "--out",
            "/run/train",
            "--set",
            "schedule.warmup_steps=2048",
            "--set",
            "ppo.num_envs=8",
            "--steps",
            "4096",
        ]
    );
    assert_eq!(
        arguments(&description, "recorder"),
        ["--domain", "163", "--loopback", "--output", "/run/bag", "--namespace", "/a", "--namespace", "/b"]
    );
    assert_eq!(&arguments(&description, "sim")[..3], ["--domain", "163", "--namespace"]);
}

#[test]
fn a_global_override_does_not_beat_a_nodes_own_parameter() {
    let text = "/**:\n  ros__parameters: {domain: 1}\nn:\n  executable: x\n  ros__parameters: {domain: 2}\n";
    assert_eq!(arguments(&parse(text, &["/**.domain=3"]).unwrap(), "n"), ["--domain", "2"]);
}

#[test]
fn a_map_entry_override_creates_the_map() {
    let text = "n:\n  executable: x\n";
    assert_eq!(arguments(&parse(text, &["n.set.a.b=1"]).unwrap(), "n"), ["--set", "a.b=1"]);
}

#[test]
fn bad_overrides_are_named() {
    assert_eq!(
        message(&EXAMPLE, &["nobody.x=1"]),
        "/cfg/launch.yaml: override \"nobody.x=1\": unknown node \"nobody\""
    );
    assert!(message(&EXAMPLE, &["trainer.x"]).contains("override \"trainer.x\": expected NODE.KEY=VALUE"));
    assert!(message(&EXAMPLE, &["trainer=1"]).contains("expected NODE.KEY=VALUE"));
    assert!(message(&EXAMPLE, &["trainer.bag.x=1"]).contains("parameter bag is not a map"));
    assert!(message(&EXAMPLE, &["trainer.x=[1"]).contains("the value is not valid YAML"));
    assert!(message(&EXAMPLE, &["trainer.x="]).contains("node trainer: parameter x holds null"));
}

#[test]
fn structural_errors_name_node_and_key() {
    let cases = [
        ("n:\n  executable: x\n  colour: red\n", "node n: unknown key \"colour\""),
        ("bad-name:\n  executable: x\n", "node name \"bad-name\" is invalid"),
        ("n:\n  arguments: [a]\n", "node n: the required key executable is missing"),
        ("n:\n  executable: x\n  start_after: [m]\n", "node n: start_after names unknown node \"m\""),
        ("n:\n  executable: x\n  stop_after: [n]\n", "node n: stop_after names the node itself"),
        (
            "/**:\n  executable: x\nn:\n  executable: x\n",
            "/**: only ros__parameters and env are allowed, not \"executable\"",
        ),
        ("n:\n  executable: [x]\n", "node n: executable must be a non-empty string"),
        ("n:\n  executable: x\n  start_after: m\n", "node n: start_after must be a list of node names"),
        ("n:\n  executable: x\n  arguments: [[a]]\n", "node n: arguments must be a list of strings"),
        ("n:\n  executable: x\n  ros__parameters: [a]\n", "node n: ros__parameters must be a map"),
        ("n: x\n", "node n: must be a map"),
        ("- n\n", "the top level must be a map"),
        ("# nothing\n", "no nodes are declared"),
        ("/**:\n  ros__parameters: {a: 1}\n", "no nodes are declared"),
        ("n: [\n", "not valid YAML"),
    ];
    for (text, expected) in cases {
        let message = message(text, &[]);
        assert!(message.starts_with("/cfg/launch.yaml: "), "{message}");
        assert!(message.contains(expected), "for {text:?}: {message}");
    }
}

#[test]
fn start_after_cycles_are_shown() {
    let text = "a:\n  executable: x\n  start_after: [c]\nb:\n  executable: x\n  start_after: [a]\nc:\n  executable: x\n  start_after: [b]\n";
    assert!(message(text, &[]).ends_with("start_after forms a cycle: a -> c -> b -> a"));
}

#[test]
fn untranslatable_values_name_node_and_key() {
    let cases = [
        ("n:\n  executable: x\n  ros__parameters: {p: ~}\n", "node n: parameter p holds null"),
        ("n:\n  executable: x\n  ros__parameters: {p: [[1]]}\n", "node n: parameter p holds a nested list"),
        ("n:\n  executable: x\n  ros__parameters: {p: {k: {j: 1}}}\n", "node n: parameter p holds a nested map"),
        ("/**:\n  ros__parameters: {p: [{k: 1}]}\nn:\n  executable: x\n", "node n: parameter p holds a nested map"),
    ];
    for (text, expected) in cases {
        assert!(message(text, &[]).contains(expected), "{}", message(text, &[]));
    }
}

#[test]
fn unknown_substitutions_are_named() {
    let text = "n:\n  executable: x\n  ros__parameters: {p: '${home}/x'}\n";
    assert!(message(text, &[]).contains("node n: unknown substitution ${home}"));
    let text = "n:\n  executable: '${run_dir'\n";
    assert!(message(text, &[]).contains("node n: unclosed substitution in \"${run_dir\""));
}

#[test]
fn load_names_an_unreadable_file() {
    let error = Description::load(Path::new("/no/such/launch.yaml"), Path::new("/run"), &[]).unwrap_err();
    assert!(error.to_string().starts_with("/no/such/launch.yaml: cannot read the file"), "{error}");
}

#[test]
fn a_plain_program_gets_no_global_parameters() {
    let text = "/**:\n  ros__parameters:\n    domain: 42\nreport:\n  executable: wgail\n  arguments: [report, run]\n  ros_node: false\nsim:\n  executable: wgail-sim\n";
    let description = parse(text, &[]).unwrap();
    assert_eq!(arguments(&description, "report"), ["report", "run"]);
    assert_eq!(arguments(&description, "sim"), ["--domain", "42"]);
    assert!(
        message("a:\n  executable: x\n  ros_node: 1\n", &[]).contains("ros_node"),
        "{}",
        message("a:\n  executable: x\n  ros_node: 1\n", &[])
    );
}

/// The shipped launch descriptions load, and every checkpoint, skill or robot description they
/// name exists.
#[test]
fn the_shipped_launch_descriptions_load_and_name_existing_experts() {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    for file in ["demo.yaml", "record-halfcheetah.yaml", "robot.yaml"] {
        let description = Description::load(&configs.join(file), Path::new("/run"), &[]).unwrap();
        assert!(description.nodes.iter().any(|node| node.name == "recorder"), "{file}");
        for node in &description.nodes {
            for pair in node.arguments.windows(2) {
                if pair[0] == "--skill" || (pair[0] == "--checkpoint" && !pair[1].starts_with("/run")) {
                    assert!(Path::new(&pair[1]).join("state.json").exists(), "{file}: {}: no {}", node.name, pair[1]);
                }
                if pair[0] == "--robot" {
                    assert!(Path::new(&pair[1]).is_file(), "{file}: {}: no {}", node.name, pair[1]);
                }
            }
        }
    }
}

#[test]
fn env_reaches_ros_nodes_from_the_global_entry_and_their_own() {
    let text = "/**:\n  env:\n    ROS_SECURITY_ENABLE: true\n    ROS_SECURITY_KEYSTORE: ${run_dir}/keys\n\
                sim:\n  executable: wgail-sim\n  env:\n    ROS_SECURITY_KEYSTORE: /elsewhere\n    WGAIL_X: 3\n\
                report:\n  executable: wgail\n  ros_node: false\n";
    let description = parse(text, &[]).unwrap();
    let env = |name: &str| description.nodes.iter().find(|n| n.name == name).unwrap().env.clone();
    let pairs = |list: &[(&str, &str)]| list.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect::<Vec<_>>();
    assert_eq!(
        env("sim"),
        pairs(&[("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_KEYSTORE", "/elsewhere"), ("WGAIL_X", "3")])
    );
    assert_eq!(env("report"), pairs(&[]));
    let err = message("sim:\n  executable: wgail-sim\n  env: [a]\n", &[]);
    assert!(err.ends_with("node sim: env must be a map of variable names to strings"), "{err}");
    let err = message("/**:\n  executable: x\nsim:\n  executable: wgail-sim\n", &[]);
    assert!(err.ends_with("/**: only ros__parameters and env are allowed, not \"executable\""), "{err}");
}
