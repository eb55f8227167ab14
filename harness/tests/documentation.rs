//! Each FMU's `documentation/index.html`: `package` puts it into the archive and stops on a
//! mistake in its text. (That the page shows every variable with its unit and start value is
//! checked in fmi2-schema's tests/docs_page.rs.)

mod common;

use std::io::Read;
use std::path::Path;

use fmi2_schema::ModelDescription;
use harness::package::{self, DOCUMENTATION_ENTRY, PackageError};

fn model_description(root: &Path, name: &str) -> ModelDescription {
    let xml = std::fs::read(root.join("modelDescription").join(format!("{name}.xml"))).unwrap();
    ModelDescription::parse_bytes(&xml).unwrap()
}

#[test]
fn the_identifier_page_tells_the_u_delay_story() {
    let root = package::workspace_root();
    let md = model_description(&root, "ServoIdentifier");
    let page = package::documentation_page(&root, "ServoIdentifier", &md).unwrap();
    for needed in ["id=\"u-delay\"", "Jacobi", "sequential", "t_{k+1}", "about 5 %", "ServoPlant <code>x</code>"] {
        assert!(page.contains(needed), "missing {needed:?}");
    }
}

#[test]
fn a_variable_missing_from_the_text_stops_packaging() {
    let real = package::workspace_root();
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("modelDescription");
    std::fs::create_dir(&dir).unwrap();
    std::fs::copy(real.join("modelDescription/ServoPlant.xml"), dir.join("ServoPlant.xml")).unwrap();
    let text = std::fs::read_to_string(real.join("modelDescription/ServoPlant.md")).unwrap();
    std::fs::write(dir.join("ServoPlant.md"), text.replace("\nseed ", "\nseeds ")).unwrap();
    let out = root.path().join("out");
    let e = package::package_one(root.path(), "ServoPlant", &out).unwrap_err();
    assert!(matches!(e, PackageError::Docs { .. }), "{e}");
    let shown = e.to_string();
    assert!(shown.contains("ServoPlant.md: line ") && shown.ends_with("no variable named \"seeds\" in the model description"), "{shown}");
    assert!(!out.exists(), "nothing is written");
}

#[test]
fn the_packaged_fmu_carries_the_page() {
    let root = package::workspace_root();
    let dist = common::servo_fmus();
    for (name, _) in package::FMUS {
        let fmu = dist.join(format!("{name}.fmu"));
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
        let mut page = String::new();
        zip.by_name(DOCUMENTATION_ENTRY).unwrap().read_to_string(&mut page).unwrap();
        let md = model_description(&root, name);
        assert_eq!(page, package::documentation_page(&root, name, &md).unwrap(), "{name}");
        let loaded = fmi_importer::Fmu::load(&fmu).unwrap();
        let info = harness::cli::info_text(&loaded);
        let expected = format!("documentation:    {DOCUMENTATION_ENTRY} ({} bytes)", page.len());
        assert!(info.contains(&expected), "{info}");
        // `info` shows each display unit right after the unit, in the variable's row.
        for v in md.model_variables.variables.iter().filter(|v| v.display_unit().is_some()) {
            let want = [v.unit().unwrap(), v.display_unit().unwrap()];
            let row = info.lines().find(|l| l.split_whitespace().next() == Some(v.name.as_str())).unwrap();
            let words: Vec<&str> = row.split_whitespace().collect();
            assert!(words.windows(2).any(|w| w == want), "{name}.{}: {row}", v.name);
        }
        assert!(info.contains("1 rad = 57.29577951308232 deg"), "{info}");
    }
}
