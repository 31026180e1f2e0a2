//! Runs Debian's real ROS 2 interface generators (rosidl 3.3.1) on `msgs/` and compiles their
//! output: as close to `colcon build` of the package as this machine gets.

use std::path::{Path, PathBuf};
use std::process::Command;

use wgail_msgs::definitions::{InterfaceKind, INTERFACE_FILES};
use wgail_tests::repo_root;

fn run(command: &mut Command, what: &str) {
    let output = command.output().unwrap_or_else(|e| {
        panic!("could not run {what} ({e}); `scripts/setup --test` installs rosidl-tools, rosidl-generator-c-cpp, python3-rosidl, python3-ament-index, librcutils-dev and g++")
    });
    assert!(
        output.status.success(),
        "{what} failed:\n{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}

/// Generates C and C++ code for `package` from the given files (relative to `base`) and merges
/// it into `include/<package>/`.
fn generate(work: &Path, package: &str, base: &Path, files: &[&str]) {
    let out = work.join("generated").join(package);
    let mut command = Command::new("rosidl");
    command.args(["generate", "-t", "c", "-t", "cpp", "-o"]).arg(&out);
    command.arg("-I").arg(repo_root().join("msgs/rust/upstream"));
    command.arg(package);
    for file in files {
        command.arg(format!("{}:{file}", base.display()));
    }
    run(&mut command, &format!("rosidl generate {package}"));
    for language in ["c", "cpp"] {
        for kind in ["msg", "srv"] {
            let from = out.join(language).join(kind);
            if from.is_dir() {
                let to = work.join("include").join(package).join(kind);
                std::fs::create_dir_all(&to).unwrap();
                run(Command::new("cp").arg("-r").arg(format!("{}/.", from.display())).arg(&to), "cp");
            }
        }
    }
}

/// Generates every interface `wgail_msgs` uses, and wgail_msgs itself from `msgs_dir`.
fn generate_all(work: &Path, msgs_dir: &Path, wgail_files: &[&str]) {
    let upstream = repo_root().join("msgs/rust/upstream");
    for package in ["builtin_interfaces", "std_msgs"] {
        let files: Vec<&str> = INTERFACE_FILES
            .iter()
            .filter(|f| f.package == package)
            .map(|f| f.path.trim_start_matches(&format!("rust/upstream/{package}/")))
            .collect();
        generate(work, package, &upstream.join(package), &files);
    }
    generate(work, "wgail_msgs", msgs_dir, wgail_files);
}

fn rosidl_include_flags() -> Vec<String> {
    let mut flags = vec![];
    for entry in std::fs::read_dir("/usr/include").unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("rosidl") || name == "rcutils" {
            flags.push(format!("-I{}", path.display()));
        }
    }
    assert!(!flags.is_empty(), "no /usr/include/rosidl* or rcutils headers: `scripts/setup --test` installs them");
    flags
}

/// The headers generated for wgail_msgs, each a `#include` line.
fn generated_headers(work: &Path) -> Vec<String> {
    let mut headers = vec![];
    for kind in ["msg", "srv"] {
        let dir = work.join("include/wgail_msgs").join(kind);
        if !dir.is_dir() {
            continue;
        }
        for entry in std::fs::read_dir(&dir).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            if name.ends_with(".h") || name.ends_with(".hpp") {
                headers.push(format!("#include \"wgail_msgs/{kind}/{name}\""));
            }
        }
    }
    headers.sort();
    headers
}

/// Compiles one C++17 translation unit that includes `headers` and runs `body` in `main`.
fn compile_cpp(work: &Path, headers: &[String], body: &str) -> std::process::Output {
    let source = work.join("all_headers.cpp");
    std::fs::write(&source, format!("{}\nint main() {{\n{body}\n}}\n", headers.join("\n"))).unwrap();
    Command::new("g++")
        .args(["-std=c++17", "-Wall", "-Werror", "-fsyntax-only"])
        .arg(format!("-I{}", work.join("include").display()))
        .args(rosidl_include_flags())
        .arg(&source)
        .output()
        .expect("g++ (scripts/setup --test installs it)")
}

fn wgail_files() -> Vec<&'static str> {
    INTERFACE_FILES.iter().filter(|f| f.package == "wgail_msgs").map(|f| f.path).collect()
}

#[test]
fn generated_c_and_cpp_for_every_interface_compile() {
    let work = tempfile::tempdir().unwrap();
    generate_all(work.path(), &repo_root().join("msgs"), &wgail_files());

    let headers = generated_headers(work.path());
    for file in INTERFACE_FILES.iter().filter(|f| f.package == "wgail_msgs") {
        let snake = snake_case(file.name);
        let kind = if file.kind == InterfaceKind::Msg { "msg" } else { "srv" };
        for ext in ["h", "hpp"] {
            let line = format!("#include \"wgail_msgs/{kind}/{snake}.{ext}\"");
            assert!(headers.contains(&line), "rosidl generated no {kind}/{snake}.{ext}");
        }
    }
    let body = r#"
        wgail_msgs::msg::DemoWeights weights;
        weights.demos.resize(1);
        weights.demos[0].operator_name = "ckpt1";
        wgail_msgs::srv::Step::Request step;
        step.actions.push_back(0.5);
        wgail_msgs__msg__EpisodeEvent event;
        (void)event;
        return weights.demos.size() == 1 && wgail_msgs::msg::EpisodeEvent::ABORT == 2 ? 0 : 1;
    "#;
    let output = compile_cpp(work.path(), &headers, body);
    assert!(output.status.success(), "generated headers do not compile:\n{}", String::from_utf8_lossy(&output.stderr));

    // The generated C support functions compile as C too.
    for entry in walk(&work.path().join("generated/wgail_msgs/c")) {
        if entry.extension().is_some_and(|e| e == "c") {
            let mut gcc = Command::new("gcc");
            gcc.args(["-std=c11", "-Wall", "-Werror", "-fsyntax-only"])
                .arg(format!("-I{}", work.path().join("include").display()))
                .args(rosidl_include_flags())
                .arg(&entry);
            run(&mut gcc, &format!("gcc {}", entry.display()));
        }
    }
}

/// The reason DemoWeight says `operator_name`: with `operator`, the generated C++ breaks.
#[test]
fn a_field_named_operator_breaks_the_generated_cpp() {
    let work = tempfile::tempdir().unwrap();
    let msgs_dir = work.path().join("bad_msgs");
    std::fs::create_dir_all(msgs_dir.join("msg")).unwrap();
    std::fs::write(msgs_dir.join("msg/Bad.msg"), "string operator\n").unwrap();
    generate_all(work.path(), &msgs_dir, &["msg/Bad.msg"]);
    let output = compile_cpp(work.path(), &generated_headers(work.path()), "return 0;");
    assert!(!output.status.success(), "expected g++ to reject a member named `operator`");
}

fn snake_case(name: &str) -> String {
    let mut out = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_ascii_uppercase() && i > 0 {
            out.push('_');
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut files = vec![];
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(walk(&path));
        } else {
            files.push(path);
        }
    }
    files
}
