//! Errors name the element and the line.

use fmi2_schema::{ModelDescription, SchemaError};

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
}
