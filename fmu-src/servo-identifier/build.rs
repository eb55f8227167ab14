//! Generates the value references and the variable table from modelDescription/ServoIdentifier.xml,
//! the one source of truth, so Rust and XML cannot drift.

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../modelDescription/ServoIdentifier.xml");
    println!("cargo:rerun-if-changed={path}");
    let xml = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let md = fmi2_schema::ModelDescription::parse(&xml).unwrap_or_else(|e| panic!("{path}: {e}"));
    let code = fmi2_schema::rust_source(&md).unwrap_or_else(|e| panic!("{path}: {e}"));
    let out = std::path::Path::new(&std::env::var("OUT_DIR").unwrap()).join("model_description.rs");
    std::fs::write(out, code).unwrap();
}
