fn main() {
    wgail_build::emit_runtime_rpaths();
    wgail_build::emit_git_commit();
}
