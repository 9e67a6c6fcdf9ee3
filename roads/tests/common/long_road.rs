//! A generated two-way road of any length for scaling tests and benches: a
//! meander of straights, clothoids and arcs (turning left, then right, so
//! it never crosses itself), in OpenDRIVE text.

use roads::{GeometryKind, PlanGeometry};

/// Curvature of the arcs [1/m] (R = 500 m).
const ARC_CURVATURE: f64 = 1.0 / 500.0;
/// One bend: straight, clothoid in, arc, clothoid out [m].
const BEND_M: [f64; 4] = [200.0, 50.0, 100.0, 50.0];

/// The plan view of a meander `length_m` long.
pub fn meander(length_m: f64) -> Vec<PlanGeometry> {
    let mut geoms: Vec<PlanGeometry> = Vec::new();
    let (mut s, mut x, mut y, mut hdg) = (0.0, 0.0, 0.0, 0.0);
    let mut bend = 0usize;
    while s < length_m - 1e-9 {
        let k = if bend.is_multiple_of(2) {
            ARC_CURVATURE
        } else {
            -ARC_CURVATURE
        };
        let kinds = [
            GeometryKind::Line,
            GeometryKind::Spiral {
                curv_start: 0.0,
                curv_end: k,
            },
            GeometryKind::Arc { curvature: k },
            GeometryKind::Spiral {
                curv_start: k,
                curv_end: 0.0,
            },
        ];
        for (kind, len) in kinds.into_iter().zip(BEND_M) {
            let len = len.min(length_m - s);
            if len <= 1e-9 {
                break;
            }
            let g = PlanGeometry {
                s,
                x,
                y,
                hdg,
                length: len,
                kind,
            };
            let end = g.eval(len);
            (x, y, hdg) = (end.x, end.y, end.heading);
            s += len;
            geoms.push(g);
        }
        bend += 1;
    }
    geoms
}

/// An OpenDRIVE file holding one two-way road (a 3.5 m lane each way,
/// 50 km/h) along [`meander`].
pub fn meander_xodr(length_m: f64) -> String {
    let mut plan = String::new();
    for g in meander(length_m) {
        let shape = match g.kind {
            GeometryKind::Line => "<line/>".to_string(),
            GeometryKind::Arc { curvature } => format!("<arc curvature=\"{curvature:e}\"/>"),
            GeometryKind::Spiral {
                curv_start,
                curv_end,
            } => format!("<spiral curvStart=\"{curv_start:e}\" curvEnd=\"{curv_end:e}\"/>"),
            GeometryKind::ParamPoly3 { .. } => unreachable!("the meander has no cubics"),
        };
        plan.push_str(&format!(
            "<geometry s=\"{:.12e}\" x=\"{:.12e}\" y=\"{:.12e}\" hdg=\"{:.15e}\" length=\"{:.12e}\">{shape}</geometry>\n",
            g.s, g.x, g.y, g.hdg, g.length
        ));
    }
    let lane = |id: i32| {
        format!(
            "<lane id=\"{id}\" type=\"driving\" level=\"false\"><width sOffset=\"0\" a=\"3.5\" b=\"0\" c=\"0\" d=\"0\"/><speed sOffset=\"0\" max=\"50\" unit=\"km/h\"/></lane>"
        )
    };
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<OpenDRIVE>
<header revMajor="1" revMinor="6" name="meander" version="1" vendor="tvapf"/>
<road name="meander" length="{length_m}" id="1" junction="-1" rule="RHT">
<link/>
<planView>
{plan}</planView>
<elevationProfile><elevation s="0" a="0" b="0" c="0" d="0"/></elevationProfile>
<lateralProfile/>
<lanes>
<laneSection s="0">
<left>{left}</left>
<center><lane id="0" type="none" level="false"/></center>
<right>{right}</right>
</laneSection>
</lanes>
</road>
</OpenDRIVE>
"#,
        left = lane(1),
        right = lane(-1),
    )
}
