//! FMI 2.0 `modelDescription.xml` as serde types (quick-xml), plus the consistency checks
//! the standard asks for that a schema cannot express (unique names and value references,
//! ModelStructure indices in range, start values where they are required).
//!
//! Unknown attributes and elements (vendor annotations, TypeDefinitions we do not use) are
//! ignored, as the standard allows tools to add them.

pub mod build;
mod codegen;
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
        let md: ModelDescription =
            quick_xml::de::from_str(xml).map_err(|e| SchemaError::Xml(e.to_string()))?;
        md.validate().map_err(|e| locate::place(e, &positions))?;
        Ok(md)
    }

    /// Parses raw bytes, refusing anything that is not UTF-8.
    pub fn parse_bytes(bytes: &[u8]) -> Result<Self, SchemaError> {
        let text = std::str::from_utf8(bytes).map_err(|e| SchemaError::NotUtf8 {
            offset: e.valid_up_to(),
        })?;
        Self::parse(text.strip_prefix('\u{feff}').unwrap_or(text))
    }

    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.model_variables.variables.iter().find(|v| v.name == name)
    }
}
