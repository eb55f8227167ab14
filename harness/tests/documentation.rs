//! Each FMU's `documentation/index.html`: generated from its model description and the text
//! beside it, it shows every variable with its unit and start value, and `package` puts it
//! into the archive.

use std::io::Read;
use std::path::Path;

use fmi2_schema::{ModelDescription, StartValue};
use harness::package::{self, DOCUMENTATION_ENTRY, PackageError};

fn model_description(root: &Path, name: &str) -> ModelDescription {
    let xml = std::fs::read(root.join("modelDescription").join(format!("{name}.xml"))).unwrap();
    ModelDescription::parse_bytes(&xml).unwrap()
}

/// The text of the cells of the row `<tr id="var-NAME">`, tags removed, entities decoded.
fn row_cells(page: &str, name: &str) -> Vec<String> {
    let open = format!("<tr id=\"var-{name}\">");
    let start = page
        .find(&open)
        .unwrap_or_else(|| panic!("no row for {name}"));
    assert_eq!(
        page.matches(&open).count(),
        1,
        "{name} has more than one row"
    );
    let row = &page[start..start + page[start..].find("</tr>").unwrap()];
    row.split("<td")
        .skip(1)
        .map(|cell| {
            let inner = &cell[cell.find('>').unwrap() + 1..cell.find("</td>").unwrap()];
            let mut text = String::new();
            let mut in_tag = false;
            for c in inner.chars() {
                match c {
                    '<' => in_tag = true,
                    '>' => in_tag = false,
                    c if !in_tag => text.push(c),
                    _ => {}
                }
            }
            quick_xml::escape::unescape(&text).unwrap().into_owned()
        })
        .collect()
}

/// The start cell against the model description's value, read back as a number: `0.25 (14.32
/// deg)` is 0.25; outputs say `calculated`.
fn assert_start(name: &str, cell: &str, start: Option<StartValue>) {
    let first = cell.split(' ').next().unwrap_or("");
    match start {
        Some(StartValue::Real(x)) => assert_eq!(
            first.parse::<f64>().ok(),
            Some(x),
            "{name}: start cell {cell:?}"
        ),
        Some(StartValue::Integer(i)) => assert_eq!(cell, i.to_string(), "{name}"),
        Some(StartValue::Boolean(b)) => assert_eq!(cell, b.to_string(), "{name}"),
        Some(StartValue::String(s)) => assert_eq!(cell, format!("{s:?}"), "{name}"),
        None => assert_eq!(cell, "calculated", "{name}"),
    }
}

#[test]
fn every_variable_appears_with_its_unit_start_and_description() {
    let root = package::workspace_root();
    for (name, _) in package::FMUS {
        let md = model_description(&root, name);
        let page = package::documentation_page(&root, name, &md).unwrap();
        let mut with_display_unit = 0;
        for v in &md.model_variables.variables {
            let cells = row_cells(&page, &v.name);
            // Variable, type, causality and variability, start, unit, range, description, source.
            assert_eq!(cells[0], v.name);
            assert_eq!(
                cells[2],
                format!("{} {}", v.causality.name(), v.variability.name()),
                "{name}.{}",
                v.name
            );
            assert_start(&v.name, &cells[3], v.start());
            let unit = match (v.unit(), v.display_unit()) {
                (Some(u), Some(d)) => format!("{u}, shown in {d}"),
                (Some(u), None) => u.to_string(),
                (None, _) => String::new(),
            };
            assert_eq!(cells[4], unit, "{name}.{}", v.name);
            assert_eq!(
                cells[6],
                v.description.clone().unwrap_or_default(),
                "{name}.{}",
                v.name
            );
            with_display_unit += usize::from(v.display_unit().is_some());
        }
        // The check above covers display units only if some variable has one.
        assert!(
            with_display_unit >= 5,
            "{name}: {with_display_unit} variables with a display unit"
        );
        for hint in ["<script", "<link", "<img", " src=", "href=\"http", "url("] {
            assert!(
                !page.contains(hint),
                "{name}: the page refers outside itself ({hint})"
            );
        }
    }
}

#[test]
fn the_identifier_page_tells_the_u_delay_story() {
    let root = package::workspace_root();
    let md = model_description(&root, "ServoIdentifier");
    let page = package::documentation_page(&root, "ServoIdentifier", &md).unwrap();
    for needed in [
        "id=\"u-delay\"",
        "Jacobi",
        "sequential",
        "t_{k+1}",
        "about 5 %",
        "ServoPlant <code>x</code>",
    ] {
        assert!(page.contains(needed), "missing {needed:?}");
    }
}

#[test]
fn a_variable_missing_from_the_text_stops_packaging() {
    let real = package::workspace_root();
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("modelDescription");
    std::fs::create_dir(&dir).unwrap();
    std::fs::copy(
        real.join("modelDescription/ServoPlant.xml"),
        dir.join("ServoPlant.xml"),
    )
    .unwrap();
    let text = std::fs::read_to_string(real.join("modelDescription/ServoPlant.md")).unwrap();
    std::fs::write(
        dir.join("ServoPlant.md"),
        text.replace("\nseed ", "\nseeds "),
    )
    .unwrap();
    let out = root.path().join("out");
    let e = package::package_one(root.path(), "ServoPlant", &out).unwrap_err();
    assert!(matches!(e, PackageError::Docs { .. }), "{e}");
    let shown = e.to_string();
    assert!(
        shown.contains("ServoPlant.md: line ")
            && shown.ends_with("no variable named \"seeds\" in the model description"),
        "{shown}"
    );
    assert!(!out.exists(), "nothing is written");
}

#[test]
fn the_packaged_fmu_carries_the_page() {
    let root = package::workspace_root();
    let rel = package::release_dir(&root);
    if !package::FMUS
        .iter()
        .all(|(n, _)| rel.join(format!("lib{n}.so")).exists())
    {
        eprintln!(
            "SKIPPED: the FMU libraries are not built in {}",
            rel.display()
        );
        return;
    }
    let out = tempfile::tempdir().unwrap();
    for (name, _) in package::FMUS {
        let fmu = package::package_one(&root, name, out.path()).unwrap();
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
        let mut page = String::new();
        zip.by_name(DOCUMENTATION_ENTRY)
            .unwrap()
            .read_to_string(&mut page)
            .unwrap();
        let md = model_description(&root, name);
        assert_eq!(
            page,
            package::documentation_page(&root, name, &md).unwrap(),
            "{name}"
        );
        let loaded = harness::import::Fmu::load(&fmu).unwrap();
        let info = harness::cli::info_text(&loaded);
        let expected = format!(
            "documentation:    {DOCUMENTATION_ENTRY} ({} bytes)",
            page.len()
        );
        assert!(info.contains(&expected), "{info}");
        // `info` shows each display unit right after the unit, in the variable's row.
        for v in md
            .model_variables
            .variables
            .iter()
            .filter(|v| v.display_unit().is_some())
        {
            let want = [v.unit().unwrap(), v.display_unit().unwrap()];
            let row = info
                .lines()
                .find(|l| l.split_whitespace().next() == Some(v.name.as_str()))
                .unwrap();
            let words: Vec<&str> = row.split_whitespace().collect();
            assert!(
                words.windows(2).any(|w| w == want),
                "{name}.{}: {row}",
                v.name
            );
        }
        assert!(info.contains("1 rad = 57.29577951308232 deg"), "{info}");
    }
}
