//! The library's documentation: every block and every param and port is documented,
//! `docs/stdlib.md` is the generated reference, and `blk lib` lists one block per line.

use blk::resolve::stdlib;

#[test]
fn every_library_block_and_port_is_documented() {
    let mut missing = Vec::new();
    for module in stdlib::catalog() {
        if module.doc.is_empty() {
            missing.push(format!("module {}", module.name));
        }
        for block in &module.blocks {
            if block.doc.is_empty() {
                missing.push(format!("{}::{}", module.name, block.name));
            }
            for port in &block.ports {
                if port.doc.is_empty() {
                    missing.push(format!("{}::{}.{}", module.name, block.name, port.name));
                }
            }
        }
    }
    assert!(missing.is_empty(), "undocumented: {missing:#?}");
}

#[test]
fn docs_stdlib_md_is_generated_from_the_library() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/stdlib.md");
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    let generated = stdlib::markdown();
    if committed != generated && std::env::var_os("BLK_UPDATE_DOCS").is_some() {
        std::fs::write(&path, &generated).expect("docs/stdlib.md is writable");
        return;
    }
    assert!(
        committed == generated,
        "docs/stdlib.md is stale: regenerate it with `blk lib --markdown > docs/stdlib.md` \
         (or run this test with BLK_UPDATE_DOCS=1)"
    );
}

#[test]
fn blk_lib_lists_one_block_per_line_name_first() {
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_blk"))
            .args(args)
            .output()
            .expect("blk runs")
    };
    let output = run(&["lib", "ag"]);
    assert_eq!(output.status.code(), Some(0));
    let text = String::from_utf8_lossy(&output.stdout);
    let mut lines = text.lines();
    assert!(lines.next().is_some_and(|l| l.starts_with("ag")), "{text}");
    let blocks: Vec<&str> = lines
        .map(|l| l.split_whitespace().next().unwrap_or(""))
        .collect();
    let ag = stdlib::catalog()
        .into_iter()
        .find(|m| m.name == "ag")
        .expect("ag");
    let names: Vec<&str> = ag.blocks.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(blocks, names);
    for required in [
        "AgNormalize3Vector",
        "AgDcmToQuaternion",
        "AgCpadCrossProductAttDet",
        "AgSpace123ToDcm",
        "AgSpace323ToDcm",
    ] {
        assert!(names.contains(&required), "{required}");
    }
    // Each line: the name, then the first sentence of the block's documentation.
    for (line, block) in text.lines().skip(1).zip(&ag.blocks) {
        let rest = line
            .trim_start()
            .strip_prefix(block.name.as_str())
            .expect("name first");
        assert_eq!(rest.trim(), block.summary(), "{line}");
        assert!(!rest.trim().is_empty(), "{line}");
    }
    // Every library at once, and a wrong name.
    let all = String::from_utf8_lossy(&run(&["lib"]).stdout).to_string();
    for (module, _) in blk::resolve::stdlib::MODULES {
        assert!(
            all.lines().any(|l| l.starts_with(module)),
            "{module} in {all}"
        );
    }
    assert!(all.contains("GrvSphericalHarmonics"));
    let wrong = run(&["lib", "nope"]);
    assert_eq!(wrong.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("ag"));
}

/// The 52 flight-control elements of the BOOM report (§3.1), in the report's order (the
/// quantizer and the Euler transformation are one element each in the report, two blocks
/// and one block with a direction param here).
const FCS_ELEMENTS: &[&str] = &[
    "FcsGain",
    "FcsSum",
    "FcsMultiply",
    "FcsSquareRoot",
    "FcsCube",
    "FcsAbsoluteValue",
    "FcsSine",
    "FcsCosine",
    "FcsTangent",
    "FcsArcSine",
    "FcsArcCosine",
    "FcsArcTangent",
    "FcsQuantizationFixedPoint",
    "FcsQuantizationFloatingPoint",
    "FcsMagnitudeAndPhase",
    "FcsRms",
    "FcsInversion",
    "FcsExponential",
    "FcsConstant",
    "FcsModulo",
    "FcsTrigger",
    "FcsSwitch",
    "FcsPositiveTrigger",
    "FcsHold",
    "FcsJitter",
    "FcsAcceleration",
    "FcsOneDTableLookupWithInterpolation",
    "FcsOneDTableLookupWithoutInterpolation",
    "FcsInertialBodyEulerAngleTransformation",
    "FcsSingleAxisTransformation",
    "FcsPolynomialFilter",
    "FcsStateSpaceFilter",
    "FcsSigmoid",
    "FcsAnd",
    "FcsOr",
    "FcsNot",
    "FcsXor",
    "FcsUniformNoise",
    "FcsGaussianNoise",
    "FcsProportionalNavigationGuidance",
    "FcsSeeker",
    "FcsPositiveCrossing",
    "FcsNegativeCrossing",
    "FcsZeroOrderHold",
    "FcsGps",
    "FcsSingleAxisAccelerometer",
    "FcsThreeAxisAccelerometer",
    "FcsSingleAxisMagnetometer",
    "FcsThreeAxisMagnetometer",
    "FcsSingleAxisRateGyroscope",
    "FcsThreeAxisRateGyroscope",
    "FcsSolarSensor",
    "FcsInertialMeasurementUnit",
];

#[test]
fn blk_lib_fcs_lists_every_boom_element_one_per_line_name_first() {
    let (code, listing, stderr) = super::support::blk(&["lib", "fcs"]);
    assert_eq!(code, 0, "{stderr}");
    let names: Vec<&str> = listing
        .lines()
        .skip(1)
        .filter_map(|line| line.split_whitespace().next())
        .collect();
    let mut last = 0;
    for (k, element) in FCS_ELEMENTS.iter().enumerate() {
        let at = names
            .iter()
            .position(|name| name == element)
            .unwrap_or_else(|| panic!("{element} not in `blk lib fcs`:\n{listing}"));
        // In the report's order; the sensors (§3.1.41–49, from `FcsGps`) follow the
        // crossings and the zero-order hold in the file.
        assert!(at >= last, "{element} out of order");
        last = if k + 1 < FCS_ELEMENTS.len() && FCS_ELEMENTS[k + 1] == "FcsGps" {
            0
        } else {
            at
        };
    }
}
