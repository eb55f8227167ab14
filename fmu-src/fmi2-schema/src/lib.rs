//! FMI 2.0 `modelDescription.xml` as serde types (quick-xml), plus the consistency checks
//! the standard asks for that a schema cannot express (unique names and value references,
//! ModelStructure indices in range, start values where they are required).
//!
//! Unknown attributes and elements (vendor annotations, TypeDefinitions we do not use) are
//! ignored, as the standard allows tools to add them.

pub mod build;
mod codegen;
#[cfg(feature = "docs")]
pub mod docs_page;
pub mod fmi3;
mod locate;
mod model;
mod validate;

pub use codegen::rust_source;
pub use model::*;
pub use validate::SchemaError;

impl ModelDescription {
    /// Parses and validates a modelDescription document.
    ///
    /// Syntax errors, missing required attributes and attribute values of the wrong type are
    /// reported with the line and the element; so are the consistency checks of
    /// [`ModelDescription::validate`] that concern one element.
    pub fn parse(xml: &str) -> Result<Self, SchemaError> {
        let positions = locate::scan(xml)?;
        let mut md: ModelDescription = quick_xml::de::from_str(xml).map_err(|e| SchemaError::Xml(e.to_string()))?;
        md.fmi3_arrays = fmi3::declared_arrays(xml);
        md.validate().map_err(|e| locate::place(e, &positions))?;
        Ok(md)
    }

    /// Parses raw bytes, refusing anything that is not UTF-8 (FMI 2.0 requires it).
    pub fn parse_bytes(bytes: &[u8]) -> Result<Self, SchemaError> {
        if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
            return Err(SchemaError::Syntax {
                line: 1,
                message: "the document is UTF-16 (it starts with a UTF-16 byte order mark); FMI 2.0 requires UTF-8".into(),
            });
        }
        let text = std::str::from_utf8(bytes).map_err(|e| {
            let offset = e.valid_up_to();
            SchemaError::NotUtf8 { line: bytes[..offset].iter().filter(|&&b| b == b'\n').count() + 1, offset }
        })?;
        Self::parse(text.strip_prefix('\u{feff}').unwrap_or(text))
    }

    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.model_variables.variables.iter().find(|v| v.name == name)
    }

    /// The `UnitDefinitions` entry of a unit name.
    pub fn unit_definition(&self, name: &str) -> Option<&Unit> {
        self.unit_definitions.iter().flat_map(|d| &d.units).find(|u| u.name == name)
    }

    /// The display unit a variable asks to be shown in (`displayUnit`), from its unit's
    /// definition; `None` when it names none (validation refused one that does not exist).
    pub fn display_unit_of(&self, v: &ScalarVariable) -> Option<&DisplayUnit> {
        let shown = v.display_unit()?;
        self.unit_definition(v.unit()?)?.display_units.iter().find(|d| d.name == shown)
    }
}
