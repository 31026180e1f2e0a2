fn main() {
    wgail_build::emit_runtime_rpaths()
}
