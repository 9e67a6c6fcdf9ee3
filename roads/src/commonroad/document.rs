//! A CommonRoad scenario file (formats 2018b and 2020a) as plain data:
//! its lanelets, traffic signs, intersections, obstacles and planning
//! problems. Only what tvapf uses is read; every value it needs and cannot
//! read is an error naming the element (and its line).
//!
//! Units are CommonRoad's: metres, radians, m/s, and time as an integer
//! step of `time_step_s`.

/// The file's format versions tvapf reads.
pub const SUPPORTED_VERSIONS: [&str; 2] = ["2018b", "2020a"];

/// One `<lanelet>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Lanelet {
    pub id: i64,
    /// Left bound, in driving order [m].
    pub left: Vec<[f64; 2]>,
    /// Right bound, in driving order [m].
    pub right: Vec<[f64; 2]>,
    pub predecessors: Vec<i64>,
    pub successors: Vec<i64>,
    pub adjacent_left: Option<Adjacent>,
    pub adjacent_right: Option<Adjacent>,
    /// 2018b's `<speedLimit>` [m/s].
    pub speed_limit_mps: Option<f64>,
    /// 2020a's `<laneletType>`s (e.g. "highway", "urban", "sidewalk").
    pub types: Vec<String>,
    /// 2020a's `<trafficSignRef ref>`s.
    pub traffic_signs: Vec<i64>,
}

/// An `<adjacentLeft>` or `<adjacentRight>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adjacent {
    pub id: i64,
    /// The neighbour drives the same way as this lanelet.
    pub same_direction: bool,
}

/// A 2020a `<trafficSign>`, with its elements' ids and first values.
#[derive(Debug, Clone, PartialEq)]
pub struct TrafficSign {
    pub id: i64,
    /// (`trafficSignID`, first `additionalValue`) per element.
    pub elements: Vec<(String, Option<f64>)>,
}

/// A shape in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Rectangle {
        /// [m]
        length_m: f64,
        /// [m]
        width_m: f64,
        /// [rad]
        orientation_rad: f64,
        /// [m]
        centre: [f64; 2],
    },
    Circle {
        /// [m]
        radius_m: f64,
        /// [m]
        centre: [f64; 2],
    },
    Polygon(Vec<[f64; 2]>),
}

/// A closed interval of a state variable (an `<exact>` value is a
/// degenerate one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    pub fn contains(&self, v: f64) -> bool {
        v >= self.lo && v <= self.hi
    }
}

/// An obstacle's state at one time step (the centre of its shape).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleState {
    pub time_step: i64,
    /// [m]
    pub position: [f64; 2],
    /// [rad]
    pub orientation_rad: f64,
    /// [m/s] (0 when the file gives none)
    pub velocity_mps: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    pub id: i64,
    /// A static obstacle never moves.
    pub is_static: bool,
    /// CommonRoad's obstacle type ("car", "parkedVehicle", "unknown", …).
    pub kind: String,
    /// The shape in the obstacle's own frame (centred, orientation 0
    /// along its heading, for a rectangle).
    pub shape: Shape,
    pub initial: ObstacleState,
    /// Later states of a dynamic obstacle, in time order.
    pub trajectory: Vec<ObstacleState>,
}

/// The ego's initial state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialState {
    /// [m]
    pub position: [f64; 2],
    /// [rad]
    pub orientation_rad: f64,
    /// [m/s]
    pub velocity_mps: f64,
    pub time_step: i64,
}

/// One `<goalState>`: each part that is given must hold.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GoalState {
    /// Shapes the position must lie in (any of them).
    pub shapes: Vec<Shape>,
    /// Lanelets the position must lie on (any of them).
    pub lanelets: Vec<i64>,
    pub orientation: Option<Interval>,
    /// In time steps.
    pub time_step: Option<Interval>,
    pub velocity: Option<Interval>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlanningProblem {
    pub id: i64,
    pub initial: InitialState,
    /// Reaching any of them reaches the goal.
    pub goals: Vec<GoalState>,
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq)]
pub struct Document {
    /// The file it was read from (for errors).
    pub source: String,
    pub version: String,
    /// `benchmarkID` of the root.
    pub benchmark_id: String,
    /// [s]
    pub time_step_s: f64,
    pub lanelets: Vec<Lanelet>,
    pub traffic_signs: Vec<TrafficSign>,
    /// Lanelet ids of each `<intersection>`.
    pub intersections: Vec<(i64, Vec<i64>)>,
    pub obstacles: Vec<Obstacle>,
    pub planning_problems: Vec<PlanningProblem>,
}

impl Document {
    pub fn lanelet(&self, id: i64) -> Option<&Lanelet> {
        self.lanelets.iter().find(|l| l.id == id)
    }
}

/// What is wrong with a CommonRoad file: the file, the element, its line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}{}: {element}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct DocumentError {
    pub source_name: String,
    pub line: Option<u32>,
    pub element: String,
    pub message: String,
}

type Node<'a> = roxmltree::Node<'a, 'a>;

/// Parses a scenario file's text; `source` names it in errors.
pub fn parse(xml: &str, source: &str) -> Result<Document, DocumentError> {
    let doc = roxmltree::Document::parse(xml.trim_start_matches('\u{feff}')).map_err(|e| {
        DocumentError {
            source_name: source.to_string(),
            line: Some(e.pos().row),
            element: "xml".into(),
            message: e.to_string(),
        }
    })?;
    let p = Parser { doc: &doc, source };
    let root = doc.root_element();
    if root.tag_name().name() != "commonRoad" {
        return Err(p.err(root, "the root element must be <commonRoad>"));
    }
    let version = root
        .attribute("commonRoadVersion")
        .unwrap_or("")
        .to_string();
    if !SUPPORTED_VERSIONS.contains(&version.as_str()) {
        return Err(p.err(
            root,
            &format!(
                "commonRoadVersion \"{version}\" is not supported; tvapf reads {}",
                SUPPORTED_VERSIONS.join(" and ")
            ),
        ));
    }
    let time_step_s = p.attr_f64(root, "timeStepSize")?;
    if time_step_s <= 0.0 {
        return Err(p.err(root, "timeStepSize must be positive"));
    }
    let mut d = Document {
        source: source.to_string(),
        version,
        benchmark_id: root.attribute("benchmarkID").unwrap_or("").to_string(),
        time_step_s,
        lanelets: Vec::new(),
        traffic_signs: Vec::new(),
        intersections: Vec::new(),
        obstacles: Vec::new(),
        planning_problems: Vec::new(),
    };
    for n in root.children().filter(|n| n.is_element()) {
        match n.tag_name().name() {
            "lanelet" => d.lanelets.push(p.lanelet(n)?),
            "trafficSign" => d.traffic_signs.push(p.traffic_sign(n)?),
            "intersection" => d.intersections.push(p.intersection(n)?),
            "obstacle" => {
                let role = p.child_text(n, "role")?;
                d.obstacles.push(p.obstacle(n, role.trim() == "static")?)
            }
            "staticObstacle" => d.obstacles.push(p.obstacle(n, true)?),
            "dynamicObstacle" => d.obstacles.push(p.obstacle(n, false)?),
            "planningProblem" => d.planning_problems.push(p.planning_problem(n)?),
            _ => {}
        }
    }
    if d.lanelets.is_empty() {
        return Err(p.err(root, "no <lanelet>"));
    }
    Ok(d)
}

/// Reads and parses a scenario file.
pub fn load(path: &std::path::Path) -> Result<Document, DocumentError> {
    let source = path.display().to_string();
    let xml = std::fs::read_to_string(path).map_err(|e| DocumentError {
        source_name: source.clone(),
        line: None,
        element: "file".into(),
        message: e.to_string(),
    })?;
    parse(&xml, &source)
}

struct Parser<'d> {
    doc: &'d roxmltree::Document<'d>,
    source: &'d str,
}

impl<'d> Parser<'d> {
    fn err(&self, n: Node, message: &str) -> DocumentError {
        let id = n
            .attribute("id")
            .map(|i| format!(" id=\"{i}\""))
            .unwrap_or_default();
        DocumentError {
            source_name: self.source.to_string(),
            line: Some(self.doc.text_pos_at(n.range().start).row),
            element: format!("<{}{id}>", n.tag_name().name()),
            message: message.to_string(),
        }
    }

    fn child<'a>(&self, n: Node<'a>, tag: &str) -> Result<Node<'a>, DocumentError>
    where
        'd: 'a,
    {
        n.children()
            .find(|c| c.has_tag_name(tag))
            .ok_or_else(|| self.err(n, &format!("missing <{tag}>")))
    }

    fn child_text<'a>(&self, n: Node<'a>, tag: &str) -> Result<&'a str, DocumentError>
    where
        'd: 'a,
    {
        Ok(self.child(n, tag)?.text().unwrap_or(""))
    }

    fn number(&self, n: Node, text: &str) -> Result<f64, DocumentError> {
        let v: f64 = text
            .trim()
            .parse()
            .map_err(|_| self.err(n, &format!("not a number: \"{}\"", text.trim())))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(n, &format!("not finite: {v}")))
        }
    }

    fn child_f64(&self, n: Node, tag: &str) -> Result<f64, DocumentError> {
        let c = self.child(n, tag)?;
        self.number(c, c.text().unwrap_or(""))
    }

    fn attr_f64(&self, n: Node, attr: &str) -> Result<f64, DocumentError> {
        let text = n
            .attribute(attr)
            .ok_or_else(|| self.err(n, &format!("missing attribute {attr}")))?;
        self.number(n, text)
    }

    fn id(&self, n: Node, attr: &str) -> Result<i64, DocumentError> {
        let text = n
            .attribute(attr)
            .ok_or_else(|| self.err(n, &format!("missing attribute {attr}")))?;
        text.trim()
            .parse()
            .map_err(|_| self.err(n, &format!("{attr} is not an integer: \"{text}\"")))
    }

    fn point(&self, n: Node) -> Result<[f64; 2], DocumentError> {
        Ok([self.child_f64(n, "x")?, self.child_f64(n, "y")?])
    }

    /// The `<point>`s under `n`, at least `min` of them (`what` names
    /// the element in the error).
    fn points(&self, n: Node, min: usize, what: &str) -> Result<Vec<[f64; 2]>, DocumentError> {
        let pts = n
            .children()
            .filter(|c| c.has_tag_name("point"))
            .map(|c| self.point(c))
            .collect::<Result<Vec<_>, _>>()?;
        if pts.len() < min {
            return Err(self.err(n, &format!("{what} needs at least {min} points")));
        }
        Ok(pts)
    }

    fn bound(&self, lanelet: Node, tag: &str) -> Result<Vec<[f64; 2]>, DocumentError> {
        self.points(self.child(lanelet, tag)?, 2, "a bound")
    }

    fn refs(&self, n: Node, tag: &str) -> Result<Vec<i64>, DocumentError> {
        n.children()
            .filter(|c| c.has_tag_name(tag))
            .map(|c| self.id(c, "ref"))
            .collect()
    }

    fn adjacent(&self, n: Node, tag: &str) -> Result<Option<Adjacent>, DocumentError> {
        let Some(c) = n.children().find(|c| c.has_tag_name(tag)) else {
            return Ok(None);
        };
        let same_direction = match c.attribute("drivingDir") {
            Some("same") => true,
            Some("opposite") => false,
            other => {
                return Err(self.err(
                    c,
                    &format!("drivingDir must be \"same\" or \"opposite\", got {other:?}"),
                ))
            }
        };
        Ok(Some(Adjacent {
            id: self.id(c, "ref")?,
            same_direction,
        }))
    }

    fn lanelet(&self, n: Node) -> Result<Lanelet, DocumentError> {
        let speed_limit_mps = match n.children().find(|c| c.has_tag_name("speedLimit")) {
            Some(c) => Some(self.number(c, c.text().unwrap_or(""))?),
            None => None,
        };
        Ok(Lanelet {
            id: self.id(n, "id")?,
            left: self.bound(n, "leftBound")?,
            right: self.bound(n, "rightBound")?,
            predecessors: self.refs(n, "predecessor")?,
            successors: self.refs(n, "successor")?,
            adjacent_left: self.adjacent(n, "adjacentLeft")?,
            adjacent_right: self.adjacent(n, "adjacentRight")?,
            speed_limit_mps,
            types: n
                .children()
                .filter(|c| c.has_tag_name("laneletType"))
                .map(|c| c.text().unwrap_or("").trim().to_string())
                .collect(),
            traffic_signs: self.refs(n, "trafficSignRef")?,
        })
    }

    fn traffic_sign(&self, n: Node) -> Result<TrafficSign, DocumentError> {
        let elements = n
            .children()
            .filter(|c| c.has_tag_name("trafficSignElement"))
            .map(|e| {
                let id = self.child_text(e, "trafficSignID")?.trim().to_string();
                let value = match e.children().find(|c| c.has_tag_name("additionalValue")) {
                    Some(v) => Some(self.number(v, v.text().unwrap_or(""))?),
                    None => None,
                };
                Ok((id, value))
            })
            .collect::<Result<_, DocumentError>>()?;
        Ok(TrafficSign {
            id: self.id(n, "id")?,
            elements,
        })
    }

    fn intersection(&self, n: Node) -> Result<(i64, Vec<i64>), DocumentError> {
        let mut lanelets = Vec::new();
        for d in n.descendants().filter(|d| d.is_element()) {
            if let Some(r) = d.attribute("ref") {
                if let Ok(id) = r.trim().parse() {
                    lanelets.push(id);
                }
            }
        }
        Ok((self.id(n, "id")?, lanelets))
    }

    /// `<exact>` or `<intervalStart>`/`<intervalEnd>` under `tag`.
    fn interval(&self, n: Node, tag: &str) -> Result<Option<Interval>, DocumentError> {
        let Some(c) = n.children().find(|c| c.has_tag_name(tag)) else {
            return Ok(None);
        };
        if let Some(e) = c.children().find(|e| e.has_tag_name("exact")) {
            let v = self.number(e, e.text().unwrap_or(""))?;
            return Ok(Some(Interval { lo: v, hi: v }));
        }
        let lo = self.child_f64(c, "intervalStart")?;
        let hi = self.child_f64(c, "intervalEnd")?;
        if lo > hi {
            return Err(self.err(c, &format!("intervalStart {lo} > intervalEnd {hi}")));
        }
        Ok(Some(Interval { lo, hi }))
    }

    fn exact(&self, n: Node, tag: &str) -> Result<f64, DocumentError> {
        match self.interval(n, tag)? {
            Some(i) if i.lo == i.hi => Ok(i.lo),
            Some(i) => Ok(0.5 * (i.lo + i.hi)),
            None => Err(self.err(n, &format!("missing <{tag}>"))),
        }
    }

    fn shape(&self, n: Node) -> Result<Shape, DocumentError> {
        let centre = |c: Node| match c.children().find(|e| e.has_tag_name("center")) {
            Some(e) => self.point(e),
            None => Ok([0.0, 0.0]),
        };
        match n.tag_name().name() {
            "rectangle" => {
                let orientation_rad = match n.children().find(|c| c.has_tag_name("orientation")) {
                    Some(o) => self.number(o, o.text().unwrap_or(""))?,
                    None => 0.0,
                };
                let (length_m, width_m) =
                    (self.child_f64(n, "length")?, self.child_f64(n, "width")?);
                if length_m <= 0.0 || width_m <= 0.0 {
                    return Err(self.err(n, "length and width must be positive"));
                }
                Ok(Shape::Rectangle {
                    length_m,
                    width_m,
                    orientation_rad,
                    centre: centre(n)?,
                })
            }
            "circle" => Ok(Shape::Circle {
                radius_m: self.child_f64(n, "radius")?,
                centre: centre(n)?,
            }),
            "polygon" => Ok(Shape::Polygon(self.points(n, 3, "a polygon")?)),
            other => Err(self.err(n, &format!("unknown shape <{other}>"))),
        }
    }

    fn first_shape(&self, n: Node) -> Result<Shape, DocumentError> {
        let s = self.child(n, "shape")?;
        let inner = s
            .children()
            .find(|c| c.is_element())
            .ok_or_else(|| self.err(s, "empty <shape>"))?;
        self.shape(inner)
    }

    fn obstacle_state(&self, n: Node) -> Result<ObstacleState, DocumentError> {
        let pos = self.child(n, "position")?;
        let point = self.child(pos, "point")?;
        Ok(ObstacleState {
            time_step: self.exact(n, "time")?.round() as i64,
            position: self.point(point)?,
            orientation_rad: self.exact(n, "orientation")?,
            velocity_mps: self
                .interval(n, "velocity")?
                .map_or(0.0, |v| 0.5 * (v.lo + v.hi)),
        })
    }

    fn obstacle(&self, n: Node, is_static: bool) -> Result<Obstacle, DocumentError> {
        let trajectory = match n.children().find(|c| c.has_tag_name("trajectory")) {
            Some(t) => t
                .children()
                .filter(|c| c.has_tag_name("state"))
                .map(|c| self.obstacle_state(c))
                .collect::<Result<Vec<_>, _>>()?,
            None => Vec::new(),
        };
        if !is_static && trajectory.is_empty() {
            return Err(self.err(
                n,
                "a dynamic obstacle without a <trajectory> (occupancy sets and signal \
                 series are not supported)",
            ));
        }
        Ok(Obstacle {
            id: self.id(n, "id")?,
            is_static,
            kind: self.child_text(n, "type")?.trim().to_string(),
            shape: self.first_shape(n)?,
            initial: self.obstacle_state(self.child(n, "initialState")?)?,
            trajectory,
        })
    }

    fn goal_state(&self, n: Node) -> Result<GoalState, DocumentError> {
        let mut g = GoalState {
            orientation: self.interval(n, "orientation")?,
            time_step: self.interval(n, "time")?,
            velocity: self.interval(n, "velocity")?,
            ..GoalState::default()
        };
        if let Some(pos) = n.children().find(|c| c.has_tag_name("position")) {
            for c in pos.children().filter(|c| c.is_element()) {
                match c.tag_name().name() {
                    "lanelet" => g.lanelets.push(self.id(c, "ref")?),
                    "point" => {
                        let p = self.point(c)?;
                        g.shapes.push(Shape::Circle {
                            radius_m: 0.0,
                            centre: p,
                        })
                    }
                    _ => g.shapes.push(self.shape(c)?),
                }
            }
        }
        Ok(g)
    }

    fn planning_problem(&self, n: Node) -> Result<PlanningProblem, DocumentError> {
        let init = self.child(n, "initialState")?;
        let point = self.child(self.child(init, "position")?, "point")?;
        Ok(PlanningProblem {
            id: self.id(n, "id")?,
            initial: InitialState {
                position: self.point(point)?,
                orientation_rad: self.exact(init, "orientation")?,
                velocity_mps: self.exact(init, "velocity")?,
                time_step: self.exact(init, "time")?.round() as i64,
            },
            goals: n
                .children()
                .filter(|c| c.has_tag_name("goalState"))
                .map(|c| self.goal_state(c))
                .collect::<Result<_, _>>()?,
        })
    }
}

/// Whether `p` lies in the polygon `poly` (even-odd rule).
pub fn in_polygon(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

impl Shape {
    /// Whether the point lies in the shape (its boundary included, to
    /// 1 mm).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        match self {
            Shape::Rectangle {
                length_m,
                width_m,
                orientation_rad,
                centre,
            } => {
                let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
                let (s, c) = orientation_rad.sin_cos();
                let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
                u.abs() <= 0.5 * length_m + 1e-3 && v.abs() <= 0.5 * width_m + 1e-3
            }
            Shape::Circle { radius_m, centre } => {
                (p[0] - centre[0]).hypot(p[1] - centre[1]) <= radius_m + 1e-3
            }
            Shape::Polygon(pts) => in_polygon(pts, p),
        }
    }

    /// The shape's outline as a polygon (a circle as 16 points) [m].
    pub fn outline(&self) -> Vec<[f64; 2]> {
        match self {
            Shape::Rectangle {
                length_m,
                width_m,
                orientation_rad,
                centre,
            } => {
                let (s, c) = orientation_rad.sin_cos();
                [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
                    .iter()
                    .map(|(a, b)| {
                        let (u, v) = (a * 0.5 * length_m, b * 0.5 * width_m);
                        [centre[0] + c * u - s * v, centre[1] + s * u + c * v]
                    })
                    .collect()
            }
            Shape::Circle { radius_m, centre } => (0..16)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 16.0;
                    [
                        centre[0] + radius_m * a.cos(),
                        centre[1] + radius_m * a.sin(),
                    ]
                })
                .collect(),
            Shape::Polygon(pts) => pts.clone(),
        }
    }
}

impl Lanelet {
    /// The lanelet's outline: its left bound, then its right bound back.
    pub fn outline(&self) -> Vec<[f64; 2]> {
        self.left
            .iter()
            .chain(self.right.iter().rev())
            .copied()
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shared(name: &str) -> std::path::PathBuf {
        crate::commonroad::shared_data()
            .join("commonroad")
            .join(name)
    }

    #[test]
    fn reads_the_three_shared_scenarios() {
        let d = load(&shared("ZAM_Over-1_1.xml")).unwrap();
        assert_eq!((d.version.as_str(), d.time_step_s), ("2018b", 0.1));
        assert_eq!(d.lanelets.len(), 2);
        assert_eq!(d.lanelets[0].speed_limit_mps, Some(23.0));
        let adj = d.lanelets[0].adjacent_left.unwrap();
        assert_eq!((adj.id, adj.same_direction), (1001, false));
        assert_eq!(d.obstacles.len(), 1);
        assert!(d.obstacles[0].is_static);
        let pp = &d.planning_problems[0];
        assert_eq!(pp.initial.velocity_mps, 20.0);
        assert_eq!(pp.goals[0].time_step, Some(Interval { lo: 0.0, hi: 30.0 }));
        assert!(pp.goals[0].shapes[0].contains([87.8, 3.3]));

        let d = load(&shared("DEU_Test-1_1_T-1.xml")).unwrap();
        assert_eq!(d.version, "2020a");
        assert_eq!(d.obstacles.iter().filter(|o| o.is_static).count(), 1);
        let dynamic = d.obstacles.iter().find(|o| !o.is_static).unwrap();
        assert!(dynamic.trajectory.len() > 10);
        assert_eq!(d.planning_problems[0].goals[0].lanelets, vec![3]);

        let d = load(&shared("ZAM-Ramp-1_1-T-1.xml")).unwrap();
        assert_eq!(d.lanelets.len(), 11);
        assert_eq!(d.obstacles.len(), 3);
    }

    #[test]
    fn bad_files_name_the_element_and_line() {
        let e = parse(
            "<commonRoad commonRoadVersion=\"2017a\" timeStepSize=\"0.1\"/>",
            "x.xml",
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("2017a") && e.to_string().starts_with("x.xml:1"),
            "{e}"
        );
        let e = parse("<nope/>", "x.xml").unwrap_err();
        assert!(e.to_string().contains("<commonRoad>"), "{e}");
        let text = "<commonRoad commonRoadVersion=\"2020a\" timeStepSize=\"0.1\">\n\
                    <lanelet id=\"1\">\n<leftBound><point><x>0</x><y>NaN</y></point>\
                    <point><x>1</x><y>0</y></point></leftBound></lanelet></commonRoad>";
        let e = parse(text, "x.xml").unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
        let e = parse("<commonRoad", "x.xml").unwrap_err();
        assert_eq!(e.element, "xml");
        let text = "<commonRoad commonRoadVersion=\"2020a\" timeStepSize=\"0.1\">\n\
                    <lanelet id=\"1\"><leftBound><point><x>0</x><y>0</y></point>\
                    <point><x>1</x><y>0</y></point></leftBound></lanelet></commonRoad>";
        let e = parse(text, "x.xml").unwrap_err();
        assert!(
            e.to_string()
                .contains("<lanelet id=\"1\">: missing <rightBound>"),
            "{e}"
        );
    }
}
