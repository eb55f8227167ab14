fn main() {
    println!("cargo:rerun-if-changed=src/logger_shim.c");
    cc::Build::new().file("src/logger_shim.c").warnings(true).compile("abi_logger_shim");
}
