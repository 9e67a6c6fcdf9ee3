//! What the importer checks in an OpenDRIVE road beyond what xodr checks,
//! so that a bad file is refused with the record, the attribute and the
//! value at fault.
//!
//! xodr drops the records it cannot use (a NaN width, a geometry of length
//! −100) and, when nothing is left, says only "no lanes found". The raw
//! records of the road are read here once more, with their line numbers:
//! a number that is not finite is always an error; a geometry or road
//! length that is not above zero is the reason when the load failed (xodr
//! drops such a geometry with a warning when the rest of the road stands).
//! After the load, lane widths must not be negative and the road must have
//! a driving lane of positive width.

use crate::lanes::LaneLayout;

/// Widths below this are a file error, not round-off [m].
const NEGATIVE_WIDTH_TOL_M: f64 = 1e-6;

/// The numeric attributes of each record the importer reads.
const NUMERIC_ATTRIBUTES: [(&str, &[&str]); 12] = [
    ("geometry", &["s", "x", "y", "hdg", "length"]),
    ("arc", &["curvature"]),
    ("spiral", &["curvStart", "curvEnd"]),
    ("poly3", &["a", "b", "c", "d"]),
    // `pRange` is a word (arcLength, normalized); a `<speed>`'s `max` may
    // be "no limit".
    (
        "paramPoly3",
        &["aU", "bU", "cU", "dU", "aV", "bV", "cV", "dV"],
    ),
    ("elevation", &["s", "a", "b", "c", "d"]),
    ("superelevation", &["s", "a", "b", "c", "d"]),
    ("laneOffset", &["s", "a", "b", "c", "d"]),
    ("laneSection", &["s"]),
    ("width", &["sOffset", "a", "b", "c", "d"]),
    ("border", &["sOffset", "a", "b", "c", "d"]),
    ("speed", &["sOffset"]),
];

/// The first fault in the records of the `<road>` with `road_id` (the
/// first road when `None`): that road's id, and the fault's line, record,
/// attribute and value. With `strict`, lengths that are not above zero
/// count too.
pub(crate) fn record_fault(
    xml: &str,
    road_id: Option<&str>,
    strict: bool,
) -> Option<(String, String)> {
    let doc = roxmltree::Document::parse(xml.trim_start_matches('\u{feff}')).ok()?;
    let road = doc
        .root_element()
        .children()
        .filter(|n| n.has_tag_name("road"))
        .find(|n| road_id.is_none_or(|id| n.attribute("id") == Some(id)))?;
    let id = road.attribute("id").unwrap_or_default().to_string();
    let line = |n: roxmltree::Node| doc.text_pos_at(n.range().start).row;
    if strict {
        if let Some(fault) = length_fault(road, "length") {
            return Some((id, format!("line {}: <road> {fault}", line(road))));
        }
    }
    for node in road.descendants() {
        let tag = node.tag_name().name();
        let Some((_, attrs)) = NUMERIC_ATTRIBUTES.iter().find(|(t, _)| *t == tag) else {
            continue;
        };
        let fault = attrs
            .iter()
            .find_map(|a| finite_fault(node, a))
            .or_else(|| (strict && tag == "geometry").then(|| length_fault(node, "length"))?);
        if let Some(fault) = fault {
            return Some((id, format!("line {}: <{tag}> {fault}", line(node))));
        }
    }
    None
}

/// `attr` is present but not a finite number.
fn finite_fault(node: roxmltree::Node, attr: &str) -> Option<String> {
    let raw = node.attribute(attr)?;
    match raw.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => None,
        _ => Some(format!("{attr} = \"{raw}\": not a finite number")),
    }
}

/// `attr` is missing or not a number above zero.
fn length_fault(node: roxmltree::Node, attr: &str) -> Option<String> {
    match node.attribute(attr) {
        None => Some(format!("has no {attr}")),
        Some(raw) => match raw.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => None,
            _ => Some(format!("{attr} = \"{raw}\": must be a number above 0")),
        },
    }
}

/// The first lane whose width is negative somewhere (sampled at its
/// section's stations).
pub(crate) fn negative_width(lanes: &LaneLayout) -> Option<String> {
    for sec in &lanes.sections {
        for lane in sec.left.iter().chain(&sec.right) {
            if lane.outer_border.is_some() {
                continue;
            }
            let low = sec
                .stations()
                .map(|s| (s, lane.width.value(s)))
                .find(|(_, w)| *w < -NEGATIVE_WIDTH_TOL_M);
            if let Some((s, w)) = low {
                return Some(format!(
                    "lane {} of the lane section at s = {} m has width {w:.4} m at s = {s:.3} m; widths must not be negative",
                    lane.id, sec.s_start
                ));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROAD: &str = r#"<OpenDRIVE><header/>
<road id="7" length="LEN">
<planView>
<geometry s="0" x="0" y="0" hdg="HDG" length="GLEN"><line/></geometry>
</planView>
<lanes><laneSection s="0"><right>
<lane id="-1" type="driving"><width sOffset="0" a="WIDTH" b="0" c="0" d="0"/></lane>
</right></laneSection></lanes>
</road></OpenDRIVE>"#;

    fn road(len: &str, hdg: &str, glen: &str, width: &str) -> String {
        ROAD.replace("GLEN", glen)
            .replace("LEN", len)
            .replace("HDG", hdg)
            .replace("WIDTH", width)
    }

    fn fault(xml: &str, road_id: Option<&str>, strict: bool) -> Option<String> {
        record_fault(xml, road_id, strict).map(|(id, f)| {
            assert_eq!(id, "7");
            f
        })
    }

    #[test]
    fn names_line_record_attribute_and_value() {
        let f = fault(&road("100", "inf", "100", "3"), None, false).unwrap();
        assert_eq!(f, "line 4: <geometry> hdg = \"inf\": not a finite number");
        let f = fault(&road("100", "0", "100", "NaN"), Some("7"), false).unwrap();
        assert_eq!(f, "line 7: <width> a = \"NaN\": not a finite number");
        assert_eq!(fault(&road("100", "0", "100", "3"), None, true), None);
    }

    #[test]
    fn lengths_count_only_when_strict() {
        let xml = road("100", "0", "-100", "3");
        assert_eq!(fault(&xml, None, false), None);
        assert_eq!(
            fault(&xml, None, true).unwrap(),
            "line 4: <geometry> length = \"-100\": must be a number above 0"
        );
        assert_eq!(
            fault(&road("0", "0", "100", "3"), None, true).unwrap(),
            "line 2: <road> length = \"0\": must be a number above 0"
        );
    }

    #[test]
    fn another_road_or_bad_xml_has_no_fault_here() {
        assert_eq!(
            record_fault(&road("100", "nan", "100", "3"), Some("8"), false),
            None
        );
        assert_eq!(record_fault("<OpenDRIVE>", None, true), None);
    }
}
