//! Errors name the element and the line.

use fmi_description::{ModelDescription, SchemaError};

const GOOD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{g}" vendorAttribute="ignored">
  <CoSimulation modelIdentifier="M" canHandleVariableCommunicationStepSize="true"/>
  <VendorAnnotations><Tool name="t"><Whatever a="b"/></Tool></VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="1"/></Outputs>
  </ModelStructure>
</fmiModelDescription>
"#;

fn err(xml: &str) -> SchemaError {
    ModelDescription::parse(xml).expect_err("must be refused")
}

#[test]
fn the_good_document_parses() {
    let md = ModelDescription::parse(GOOD).unwrap();
    assert_eq!(md.model_variables.variables.len(), 3);
}

#[test]
fn syntax_errors_have_a_line() {
    let e = err(&GOOD.replace("</ModelVariables>", ""));
    assert!(matches!(e, SchemaError::Syntax { .. }), "{e}");
    assert_eq!(e.line(), Some(13), "{e}");
    let e = err(&GOOD.replace(r#"<Real/></ScalarVariable>"#, r#"<Real/></ScalarVariabl>"#));
    assert_eq!(e.line(), Some(7), "{e}");
    assert!(e.to_string().starts_with("line 7: "), "{e}");
}

#[test]
fn attribute_errors_name_element_attribute_and_line() {
    let e = err(&GOOD.replace(r#"name="y" valueReference="1""#, r#"name="y" valueReference="one""#));
    assert_eq!(e.to_string(), r#"line 7, <ScalarVariable name="y">: attribute valueReference="one": not an unsigned 32-bit integer"#);
    let e = err(&GOOD.replace(r#"<Integer start="3"/>"#, r#"<Integer start="3.5"/>"#));
    assert_eq!(e.to_string(), r#"line 8, <Integer>: attribute start="3.5": not a 32-bit integer"#);
    let e = err(&GOOD.replace(r#"causality="output""#, r#"causality="outptu""#));
    assert!(e.to_string().starts_with(r#"line 7, <ScalarVariable name="y">: attribute causality="outptu": not one of"#), "{e}");
    let e = err(&GOOD.replace(r#" guid="{g}""#, ""));
    assert_eq!(e.to_string(), "line 2, <fmiModelDescription>: missing required attribute guid");
    let e = err(&GOOD.replace(r#"<Unknown index="2" dependencies="1"/>"#, r#"<Unknown index="2" dependencies="1 x"/>"#));
    assert_eq!(e.to_string(), r#"line 11, <Unknown>: attribute dependencies="1 x": not a positive integer"#);
    let e = err(&GOOD.replace(r#"canHandleVariableCommunicationStepSize="true""#, r#"canHandleVariableCommunicationStepSize="yes""#));
    assert_eq!(e.line(), Some(3), "{e}");
    let e = err(&GOOD.replace(r#"name="u" valueReference="0""#, r#"name="u" valueReference="0" valueReference="0""#));
    assert!(e.to_string().starts_with(r#"line 6, <ScalarVariable name="u">: "#) && e.to_string().contains("duplicated attribute"), "{e}");
}

#[test]
fn consistency_errors_get_the_line_of_their_element() {
    let e = err(&GOOD.replace(r#"name="k""#, r#"name="u""#));
    assert_eq!(e.to_string(), r#"line 8, <ScalarVariable name="u">: ModelVariables: duplicate variable name "u""#);
    let e = err(&GOOD.replace(r#"<Unknown index="2""#, r#"<Unknown index="9""#));
    assert!(e.to_string().starts_with("line 11, <Outputs/Unknown>: ModelStructure/Outputs: Unknown index=\"9\""), "{e}");
    let e = err(&GOOD.replace(r#"<Integer start="3"/>"#, r#"<Integer/>"#));
    assert!(e.to_string().starts_with(r#"line 8, <ScalarVariable name="k">: ScalarVariable "k": "#), "{e}");
    let e = err(&GOOD.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="3.0""#));
    assert_eq!(e.line(), Some(2));
}

#[test]
fn a_document_that_is_not_a_model_description_is_refused() {
    assert!(err("").to_string().contains("no root element"));
    assert!(err("<a/>").to_string().contains("the root element must be fmiModelDescription"));
    assert!(
        err("<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\"/><x/>").to_string().contains("more than one root element")
    );
    let unclosed = err("<fmiModelDescription fmiVersion=\"2.0\">\n<ModelVariables>\n").to_string();
    assert_eq!(unclosed, "line 3: unclosed element <ModelVariables> in <fmiModelDescription>");
}

/// GOOD with unit definitions, and `u` shown in degrees.
fn with_units(real_u: &str) -> String {
    let units = r#"<UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="deg" factor="57.29577951308232"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <ModelVariables>"#;
    GOOD.replacen("<ModelVariables>", units, 1).replace(r#"<Real start="0"/></ScalarVariable>"#, &format!("{real_u}</ScalarVariable>"))
}

#[test]
fn unit_definitions_and_display_units_are_read() {
    let md = ModelDescription::parse(&with_units(r#"<Real unit="rad" displayUnit="deg" start="0"/>"#)).unwrap();
    let u = md.variable("u").unwrap();
    assert_eq!((u.unit(), u.display_unit()), (Some("rad"), Some("deg")));
    let deg = md.display_unit_of(u).expect("deg is defined");
    assert_eq!(deg.convert(std::f64::consts::PI), 180.0);
    let rad = md.unit_definition("rad").unwrap();
    assert_eq!(rad.base_unit.as_ref().unwrap().exponents()[7], ("rad", 1));
    assert_eq!(md.unit_definition("s").unwrap().display_units.len(), 0);
    assert!(md.display_unit_of(md.variable("y").unwrap()).is_none());
}

#[test]
fn a_display_unit_must_exist_in_its_units_definition() {
    let e = err(&with_units(r#"<Real unit="rad" displayUnit="grad" start="0"/>"#));
    assert_eq!(
        e.to_string(),
        r#"line 10, <ScalarVariable name="u">: ScalarVariable "u": displayUnit "grad" is not a DisplayUnit of unit "rad" (its display units: deg)"#
    );
    let e = err(&with_units(r#"<Real unit="s" displayUnit="deg" start="0"/>"#));
    assert!(e.to_string().ends_with(r#"displayUnit "deg" is not a DisplayUnit of unit "s" (its display units: none)"#), "{e}");
    let e = err(&with_units(r#"<Real unit="m" displayUnit="mm" start="0"/>"#));
    assert!(e.to_string().ends_with(r#"displayUnit "mm": unit "m" is not defined in UnitDefinitions"#), "{e}");
    let e = err(&with_units(r#"<Real displayUnit="deg" start="0"/>"#));
    assert_eq!(e.line(), Some(10), "{e}");
    assert!(e.to_string().ends_with(r#"displayUnit "deg" without a unit (of its own or of its declaredType)"#), "{e}");
    // Without UnitDefinitions at all.
    let e = err(&GOOD.replace(r#"<Real start="0"/>"#, r#"<Real unit="rad" displayUnit="deg" start="0"/>"#));
    assert_eq!(e.line(), Some(6), "{e}");
}

#[test]
fn broken_unit_definitions_are_refused_with_the_element_and_line() {
    let good = with_units(r#"<Real unit="rad" displayUnit="deg" start="0"/>"#);
    let cases = [
        (r#"<Unit name="s">"#, r#"<Unit name="rad">"#, r#"line 7, <Unit name="rad">: UnitDefinitions: duplicate unit name "rad""#),
        (
            r#"factor="57.29577951308232"/>"#,
            r#"factor="57.29577951308232"/><DisplayUnit name="deg"/>"#,
            r#"line 6, <Unit name="rad">: UnitDefinitions: Unit "rad": duplicate DisplayUnit name "deg""#,
        ),
        (
            r#"factor="57.29577951308232""#,
            r#"factor="0""#,
            r#"line 6, <Unit name="rad">: UnitDefinitions: Unit "rad": DisplayUnit "deg": factor 0 must be a finite number other than 0"#,
        ),
        (r#"factor="57.29577951308232""#, r#"factor="deg""#, r#"line 6, <DisplayUnit>: attribute factor="deg": not a number"#),
        (r#"<BaseUnit rad="1"/>"#, r#"<BaseUnit rad="1.5"/>"#, r#"line 6, <BaseUnit>: attribute rad="1.5": not a 32-bit integer"#),
        (r#"<DisplayUnit name="deg""#, r#"<DisplayUnit"#, "line 6, <DisplayUnit>: missing required attribute name"),
        (r#"<Unit name="s">"#, r#"<Unit>"#, "line 7, <Unit>: missing required attribute name"),
        (
            r#"<BaseUnit rad="1"/><DisplayUnit name="deg" factor="57.29577951308232"/>"#,
            r#"<DisplayUnit name="deg" factor="57.29577951308232"/><BaseUnit rad="1"/>"#,
            r#"line 6, <BaseUnit>: <BaseUnit> must come before the <DisplayUnit> elements of <Unit name="rad">"#,
        ),
        (r#"<BaseUnit s="1"/>"#, r#"<BaseUnit s="1"/><BaseUnit s="1"/>"#, r#"line 7, <BaseUnit>: a second <BaseUnit> in <Unit name="s">"#),
        (
            r#"<BaseUnit s="1"/>"#,
            r#"<Annotations/>"#,
            r#"line 7, <Annotations>: <Unit name="s"> may contain only <BaseUnit> and <DisplayUnit> elements"#,
        ),
        (r#"<Unit name="s">"#, r#"<Thing/><Unit name="s">"#, "line 7, <Thing>: <UnitDefinitions> may contain only <Unit> elements"),
    ];
    for (from, to, expected) in cases {
        assert!(good.contains(from), "{from}");
        assert_eq!(err(&good.replacen(from, to, 1)).to_string(), expected, "{from} -> {to}");
    }
}
