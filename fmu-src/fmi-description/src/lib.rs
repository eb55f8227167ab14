//! FMI 2.0 `modelDescription.xml` as serde types (quick-xml), plus the consistency checks
//! the standard asks for that a schema cannot express (unique names and value references,
//! ModelStructure indices in range, start values where they are required).
//!
//! FMI 3.0 documents are read by [`fmi3_read`] into the same structures (normalized, with
//! what only FMI 3.0 says kept beside them); [`ModelDescription::parse_any_bytes`] picks the
//! reader by the document's `fmiVersion`. [`fmi3`] writes the FMI 3.0 document of an FMI 2.0 one.
//!
//! Unknown attributes and elements (vendor annotations, TypeDefinitions we do not use) are
//! ignored, as the standard allows tools to add them.

pub mod build;
mod codegen;
#[cfg(feature = "docs")]
pub mod docs_page;
pub mod fmi3;
pub mod fmi3_read;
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
        let positions = locate::scan(xml, &locate::FMI2)?;
        let mut md: ModelDescription = quick_xml::de::from_str(xml).map_err(|e| SchemaError::Xml(e.to_string()))?;
        md.fmi3_arrays = fmi3::declared_arrays(xml);
        md.fmi3_event_indicators = fmi3::declared_event_indicators(xml);
        md.validate().map_err(|e| locate::place(e, &positions))?;
        Ok(md)
    }

    /// Parses raw bytes, refusing anything that is not UTF-8 (FMI 2.0 requires it).
    pub fn parse_bytes(bytes: &[u8]) -> Result<Self, SchemaError> {
        Self::parse(utf8_text(bytes)?)
    }

    /// Parses an FMI 2.0 or an FMI 3.0 document, by its `fmiVersion` (`3.x` is read as FMI
    /// 3.0, anything else as FMI 2.0, whose reader then refuses a version other than 2.0).
    /// An FMI 3.0 description comes back normalized (see [`fmi3_read`]).
    pub fn parse_any_bytes(bytes: &[u8]) -> Result<Self, SchemaError> {
        let text = utf8_text(bytes)?;
        match declared_version(text) {
            Some(v) if v.trim().starts_with("3.") => fmi3_read::parse(text),
            _ => Self::parse(text),
        }
    }

    /// Whether the description is an FMI 3.0 one.
    pub fn is_fmi3(&self) -> bool {
        self.fmi3.is_some()
    }

    /// The variable with a value reference (FMI 3.0 value references name one variable;
    /// in FMI 2.0 the first of its aliases).
    pub fn variable_by_vr(&self, vr: u32) -> Option<&ScalarVariable> {
        self.model_variables.variables.iter().find(|v| v.value_reference == vr)
    }

    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.model_variables.variables.iter().find(|v| v.name == name)
    }

    /// The `UnitDefinitions` entry of a unit name.
    pub fn unit_definition(&self, name: &str) -> Option<&Unit> {
        self.unit_definitions.iter().flat_map(|d| &d.units).find(|u| u.name == name)
    }

    /// The Real type a variable declares with `declaredType`, if it is one of `TypeDefinitions`.
    fn declared_real_type(&self, v: &ScalarVariable) -> Option<&RealType> {
        let name = v.real.as_ref()?.declared_type.as_deref()?;
        self.type_definitions.iter().flat_map(|d| &d.simple_types).find(|t| t.name == name)?.real.as_ref()
    }

    /// A Real variable's unit: its own `unit`, else its declared type's (FMI 2.0 section
    /// 2.2.7: the variable's attribute, when present, overrides the type's).
    pub fn unit_of<'a>(&'a self, v: &'a ScalarVariable) -> Option<&'a str> {
        v.unit().or_else(|| self.declared_real_type(v)?.unit.as_deref())
    }

    /// The `displayUnit` a Real variable gives, else its declared type's.
    pub fn display_unit_name_of<'a>(&'a self, v: &'a ScalarVariable) -> Option<&'a str> {
        v.display_unit().or_else(|| self.declared_real_type(v)?.display_unit.as_deref())
    }

    /// The display unit a variable asks to be shown in (`displayUnit`, its own or its type's),
    /// from its unit's definition; `None` when it names none (validation refused one that does
    /// not exist).
    pub fn display_unit_of(&self, v: &ScalarVariable) -> Option<&DisplayUnit> {
        let shown = self.display_unit_name_of(v)?;
        self.unit_definition(self.unit_of(v)?)?.display_units.iter().find(|d| d.name == shown)
    }
}

/// The document as text: UTF-8 only (both FMI 2.0 and FMI 3.0 require it), without a byte
/// order mark.
fn utf8_text(bytes: &[u8]) -> Result<&str, SchemaError> {
    if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
        return Err(SchemaError::Syntax {
            line: 1,
            message: "the document is UTF-16 (it starts with a UTF-16 byte order mark); FMI 2.0 and 3.0 require UTF-8".into(),
        });
    }
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let offset = e.valid_up_to();
        SchemaError::NotUtf8 { line: bytes[..offset].iter().filter(|&&b| b == b'\n').count() + 1, offset }
    })?;
    Ok(text.strip_prefix('\u{feff}').unwrap_or(text))
}

/// The `fmiVersion` attribute of the root element, if the document gets that far; whatever
/// is wrong before it is left to the reader to report, with its line.
fn declared_version(xml: &str) -> Option<String> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(xml);
    loop {
        match reader.read_event() {
            Ok(Event::Start(e) | Event::Empty(e)) => {
                let version = e.attributes().flatten().find(|a| a.key.as_ref() == b"fmiVersion")?;
                return version.unescape_value().ok().map(|v| v.into_owned());
            }
            Ok(Event::Eof) | Err(_) => return None,
            Ok(_) => {}
        }
    }
}
