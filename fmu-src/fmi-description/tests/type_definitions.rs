//! Units from `TypeDefinitions`: a Real variable without a `unit` of its own takes its
//! `declaredType`'s (FMI 2.0 `SimpleType`/`Real`, FMI 3.0 `Float64Type`), as the Reference FMUs
//! declare theirs; its own attribute wins; a type's display unit is checked like a variable's.

use fmi_description::ModelDescription;

/// Both versions' units: metres with centimetres to show, and metres per second.
const UNITS: &str = r#"  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="cm" factor="0.01"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
  </UnitDefinitions>
"#;

fn fmi2(types: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Ball" guid="{{ball}}">
  <CoSimulation modelIdentifier="Ball"/>
{UNITS}  <TypeDefinitions>
{types}    <SimpleType name="Velocity"><Real unit="m/s"/></SimpleType>
    <SimpleType name="Count"><Integer/></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="h0" valueReference="1" causality="parameter" variability="fixed"><Real declaredType="Position" start="1"/></ScalarVariable>
    <ScalarVariable name="v0" valueReference="2" causality="parameter" variability="fixed"><Real declaredType="Velocity" start="0"/></ScalarVariable>
    <ScalarVariable name="d0" valueReference="3" causality="parameter" variability="fixed"><Real declaredType="Velocity" unit="m" start="0"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="4" causality="parameter" variability="fixed"><Integer declaredType="Count" start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>
"#
    )
}

fn fmi3(types: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Ball" instantiationToken="{{ball}}">
  <CoSimulation modelIdentifier="Ball"/>
{UNITS}  <TypeDefinitions>
{types}    <Float64Type name="Velocity" unit="m/s"/>
    <Int32Type name="Count"/>
  </TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="h0" valueReference="1" causality="parameter" variability="fixed" declaredType="Position" start="1"/>
    <Float64 name="v0" valueReference="2" causality="parameter" variability="fixed" declaredType="Velocity" start="0"/>
    <Float64 name="d0" valueReference="3" causality="parameter" variability="fixed" declaredType="Velocity" unit="m" start="0"/>
    <Int32 name="n" valueReference="4" causality="parameter" variability="fixed" declaredType="Count" start="0"/>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>
"#
    )
}

fn units(md: &ModelDescription) -> Vec<(Option<&str>, Option<&str>)> {
    ["h0", "v0", "d0", "n"]
        .iter()
        .map(|name| {
            let v = md.variable(name).unwrap();
            (md.unit_of(v), md.display_unit_of(v).map(|d| d.name.as_str()))
        })
        .collect()
}

#[test]
fn a_variable_takes_its_declared_types_unit_and_display_unit() {
    let two = fmi2("    <SimpleType name=\"Position\"><Real quantity=\"Length\" unit=\"m\" displayUnit=\"cm\"/></SimpleType>\n");
    let three = fmi3("    <Float64Type name=\"Position\" quantity=\"Length\" unit=\"m\" displayUnit=\"cm\"/>\n");
    let expected = [(Some("m"), Some("cm")), (Some("m/s"), None), (Some("m"), None), (None, None)];
    for (version, xml) in [("2.0", two), ("3.0", three)] {
        let md = ModelDescription::parse_any_bytes(xml.as_bytes()).unwrap_or_else(|e| panic!("FMI {version}: {e}"));
        assert_eq!(units(&md), expected, "FMI {version}");
        // The variable's own attribute is still what `unit()` reads.
        assert_eq!(md.variable("h0").unwrap().unit(), None, "FMI {version}");
    }
}

#[test]
fn a_declared_types_display_unit_must_belong_to_its_unit() {
    let two = fmi2("    <SimpleType name=\"Position\"><Real unit=\"m\" displayUnit=\"ft\"/></SimpleType>\n");
    let three = fmi3("    <Float64Type name=\"Position\" unit=\"m\" displayUnit=\"ft\"/>\n");
    for (version, xml) in [("2.0", two), ("3.0", three)] {
        let e = ModelDescription::parse_any_bytes(xml.as_bytes()).expect_err("a display unit m does not have").to_string();
        assert!(e.contains("h0") && e.contains("displayUnit \"ft\" is not a DisplayUnit of unit \"m\""), "FMI {version}: {e}");
    }
}
