//! Where a run's code came from, and the CPU it ran on.

use wgail_rl::checkpoint::Provenance;

/// The commit this build was made from (`-dirty` if the tree had changes); `None` outside git.
pub fn git_commit() -> Option<String> {
    Some(env!("WGAIL_GIT_COMMIT")).filter(|c| !c.is_empty()).map(str::to_owned)
}

/// The CPU this process runs on: its model, as `/proc/cpuinfo` names it (`None` elsewhere), and
/// the widest vector instructions it has, which decide libtorch's kernels and so a seed's result.
pub fn cpu() -> serde_json::Value {
    let model = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|info| cpu_model(&info));
    serde_json::json!({ "model": model, "vector_isa": vector_isa() })
}

/// The first CPU's model in `/proc/cpuinfo`'s text, with its family and model numbers, which
/// tell apart CPUs that share a name (a VM's "AMD EPYC", say).
fn cpu_model(info: &str) -> Option<String> {
    let field = |name: &str| {
        info.lines().find_map(|line| {
            let (key, value) = line.split_once(':')?;
            (key.trim() == name).then(|| value.trim().to_owned())
        })
    };
    let name = field("model name")?;
    Some(match (field("cpu family"), field("model")) {
        (Some(family), Some(model)) => format!("{name} (family {family}, model {model})"),
        _ => name,
    })
}

/// AVX-512 or AVX2, the widest the CPU has, or else the architecture's name.
fn vector_isa() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512";
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return "avx2";
        }
    }
    std::env::consts::ARCH
}

/// A checkpoint's provenance for a run starting now, from this build, on `dataset` (the bags
/// a learned reward trains on; `None` for the env reward).
pub fn provenance(dataset: Option<serde_json::Value>) -> Provenance {
    let created_unix_s = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    Provenance { git_commit: git_commit(), created_unix_s, dataset }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cpu_model_names_the_first_cpu_with_its_family_and_model_numbers() {
        let info = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 26\nmodel\t\t: 2\n\
                    model name\t: AMD EPYC\n\nprocessor\t: 1\ncpu family\t: 25\nmodel\t\t: 1\nmodel name\t: Other\n";
        assert_eq!(cpu_model(info).as_deref(), Some("AMD EPYC (family 26, model 2)"));
        assert_eq!(cpu_model("model name\t: Neoverse\n").as_deref(), Some("Neoverse"));
        assert_eq!(cpu_model("processor\t: 0\n"), None);
    }
}
