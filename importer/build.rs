// Compiles the C shim that receives the FMU's variadic logger calls (Rust cannot define a
// C-variadic function on stable) and forwards the formatted text to Rust.
fn main() {
    println!("cargo:rerun-if-changed=csrc/logger_shim.c");
    cc::Build::new().file("csrc/logger_shim.c").warnings(true).compile("fmi_importer_logger_shim");
}
