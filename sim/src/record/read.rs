//! Reads a recording back with the `mcap` crate: metadata, attachments,
//! channels and every message, decoded by the protobuf schema the file
//! carries (so the report and the tests need no generated code and read
//! fields by name, as Foxglove does).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use foxglove::prost_types::field_descriptor_proto::Type as FieldType;
use foxglove::prost_types::{DescriptorProto, FileDescriptorSet};
use prost::Message as _;

use crate::error::Error;

/// A decoded field value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Num(f64),
    Text(String),
    Bytes(Vec<u8>),
    Msg(Msg),
}

/// A decoded message: its fields by name, each with every value it had
/// (one for a singular field, any number for a repeated one).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Msg {
    pub fields: BTreeMap<String, Vec<Value>>,
}

impl Msg {
    /// A numeric field; proto3 leaves zeros out, so absent reads as 0.
    pub fn num(&self, name: &str) -> f64 {
        match self.fields.get(name).and_then(|v| v.first()) {
            Some(Value::Num(x)) => *x,
            _ => 0.0,
        }
    }

    pub fn text(&self, name: &str) -> &str {
        match self.fields.get(name).and_then(|v| v.first()) {
            Some(Value::Text(s)) => s,
            _ => "",
        }
    }

    pub fn bytes(&self, name: &str) -> &[u8] {
        match self.fields.get(name).and_then(|v| v.first()) {
            Some(Value::Bytes(b)) => b,
            _ => &[],
        }
    }

    pub fn msg(&self, name: &str) -> Option<&Msg> {
        self.msgs(name).next()
    }

    /// Every message value of a repeated field.
    pub fn msgs<'a>(&'a self, name: &str) -> impl Iterator<Item = &'a Msg> + 'a {
        self.fields
            .get(name)
            .into_iter()
            .flatten()
            .filter_map(|v| match v {
                Value::Msg(m) => Some(m),
                _ => None,
            })
    }

    /// Every numeric value of a repeated field.
    pub fn nums<'a>(&'a self, name: &str) -> impl Iterator<Item = f64> + 'a {
        self.fields
            .get(name)
            .into_iter()
            .flatten()
            .filter_map(|v| match v {
                Value::Num(x) => Some(*x),
                _ => None,
            })
    }

    pub fn texts<'a>(&'a self, name: &str) -> impl Iterator<Item = &'a str> + 'a {
        self.fields
            .get(name)
            .into_iter()
            .flatten()
            .filter_map(|v| match v {
                Value::Text(s) => Some(s.as_str()),
                _ => None,
            })
    }

    /// A `Vector3`/`Point3`-like sub-message as [x, y, z].
    pub fn xyz(&self, name: &str) -> Option<[f64; 3]> {
        self.msg(name).map(|m| [m.num("x"), m.num("y"), m.num("z")])
    }
}

/// Why a message or schema could not be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct DecodeError(pub String);

/// Decodes the messages of one schema (a protobuf FileDescriptorSet).
pub struct Decoder {
    root: String,
    types: HashMap<String, DescriptorProto>,
}

impl Decoder {
    pub fn new(schema_name: &str, descriptor_set: &[u8]) -> Result<Self, DecodeError> {
        let set = FileDescriptorSet::decode(descriptor_set)
            .map_err(|e| DecodeError(format!("schema {schema_name}: {e}")))?;
        let mut types = HashMap::new();
        fn add(types: &mut HashMap<String, DescriptorProto>, scope: &str, d: &DescriptorProto) {
            let name = format!("{scope}.{}", d.name());
            for n in &d.nested_type {
                add(types, &name, n);
            }
            types.insert(name, d.clone());
        }
        for f in &set.file {
            let scope = if f.package().is_empty() {
                String::new()
            } else {
                format!(".{}", f.package())
            };
            for d in &f.message_type {
                add(&mut types, &scope, d);
            }
        }
        let root = format!(".{schema_name}");
        if !types.contains_key(&root) {
            return Err(DecodeError(format!(
                "schema {schema_name}: no such message in its descriptors"
            )));
        }
        Ok(Self { root, types })
    }

    /// The root message's field names, in field-number order.
    pub fn field_names(&self) -> Vec<String> {
        let mut f: Vec<_> = self.types[&self.root].field.iter().collect();
        f.sort_by_key(|f| f.number());
        f.iter().map(|f| f.name().to_string()).collect()
    }

    pub fn decode(&self, data: &[u8]) -> Result<Msg, DecodeError> {
        self.decode_type(&self.root, data).map_err(DecodeError)
    }

    /// Protobuf's scoping rule: a relative type name is looked up in the
    /// referring message's scope, then in each enclosing one.
    fn resolve(&self, from: &str, name: &str) -> Option<String> {
        if name.starts_with('.') {
            return self.types.contains_key(name).then(|| name.to_string());
        }
        let mut scope = from;
        loop {
            let candidate = format!("{scope}.{name}");
            if self.types.contains_key(&candidate) {
                return Some(candidate);
            }
            match scope.rfind('.') {
                Some(k) => scope = &scope[..k],
                None => return None,
            }
        }
    }

    fn decode_type(&self, type_name: &str, mut data: &[u8]) -> Result<Msg, String> {
        let d = self
            .types
            .get(type_name)
            .ok_or_else(|| format!("unknown message type {type_name}"))?;
        let mut out = Msg::default();
        while !data.is_empty() {
            let key = varint(&mut data)?;
            let (number, wire) = ((key >> 3) as i32, key & 7);
            let field = d.field.iter().find(|f| f.number() == number);
            let value = match wire {
                0 => {
                    let v = varint(&mut data)?;
                    Value::Num(match field.map(|f| f.r#type()) {
                        Some(FieldType::Int32 | FieldType::Int64 | FieldType::Enum) => {
                            v as i64 as f64
                        }
                        // Zigzag: what the SDK's derive writes for i32/i64.
                        Some(FieldType::Sint32 | FieldType::Sint64) => {
                            ((v >> 1) as i64 ^ -((v & 1) as i64)) as f64
                        }
                        _ => v as f64,
                    })
                }
                1 => {
                    let b = take(&mut data, 8)?;
                    let raw = u64::from_le_bytes(b.try_into().expect("8 bytes"));
                    match field.map(|f| f.r#type()) {
                        Some(FieldType::Double) | None => Value::Num(f64::from_bits(raw)),
                        Some(FieldType::Sfixed64) => Value::Num(raw as i64 as f64),
                        _ => Value::Num(raw as f64),
                    }
                }
                5 => {
                    let b = take(&mut data, 4)?;
                    let raw = u32::from_le_bytes(b.try_into().expect("4 bytes"));
                    match field.map(|f| f.r#type()) {
                        Some(FieldType::Float) | None => Value::Num(f32::from_bits(raw) as f64),
                        Some(FieldType::Sfixed32) => Value::Num(raw as i32 as f64),
                        _ => Value::Num(raw as f64),
                    }
                }
                2 => {
                    let len = varint(&mut data)? as usize;
                    let b = take(&mut data, len)?;
                    match field.map(|f| f.r#type()) {
                        Some(FieldType::String) => {
                            Value::Text(String::from_utf8_lossy(b).into_owned())
                        }
                        Some(FieldType::Message) => {
                            let f = field.expect("matched above");
                            let t = self.resolve(type_name, f.type_name()).ok_or_else(|| {
                                format!("{type_name}: unknown message type {}", f.type_name())
                            })?;
                            Value::Msg(self.decode_type(&t, b)?)
                        }
                        Some(FieldType::Double) => {
                            // A packed repeated double.
                            let name = field.expect("matched above").name().to_string();
                            let vals = out.fields.entry(name).or_default();
                            for c in b.chunks_exact(8) {
                                let raw = u64::from_le_bytes(c.try_into().expect("8 bytes"));
                                vals.push(Value::Num(f64::from_bits(raw)));
                            }
                            continue;
                        }
                        _ => Value::Bytes(b.to_vec()),
                    }
                }
                w => return Err(format!("{type_name}: unsupported wire type {w}")),
            };
            if let Some(f) = field {
                out.fields
                    .entry(f.name().to_string())
                    .or_default()
                    .push(value);
            }
        }
        Ok(out)
    }
}

fn varint(data: &mut &[u8]) -> Result<u64, String> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let (&b, rest) = data.split_first().ok_or("truncated varint")?;
        *data = rest;
        v |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return Ok(v);
        }
    }
    Err("varint too long".into())
}

fn take<'a>(data: &mut &'a [u8], n: usize) -> Result<&'a [u8], String> {
    if data.len() < n {
        return Err("truncated field".into());
    }
    let (head, rest) = data.split_at(n);
    *data = rest;
    Ok(head)
}

/// One channel of a recording.
#[derive(Debug, Clone)]
pub struct ChannelInfo {
    pub topic: String,
    pub schema: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub count: usize,
}

/// A message with its log time [s of simulation].
#[derive(Debug, Clone)]
pub struct Stamped {
    pub t_s: f64,
    pub msg: Msg,
}

/// Metadata records by name.
pub type Metadata = BTreeMap<String, BTreeMap<String, String>>;

/// The summary section of a closed MCAP file.
fn closed_summary(path: &Path, bytes: &[u8]) -> Result<mcap::Summary, Error> {
    mcap::Summary::read(bytes)
        .map_err(|e| Error::recording(path, e))?
        .ok_or_else(|| Error::recording(path, "no summary section (the file was not closed)"))
}

fn metadata_of(path: &Path, bytes: &[u8], summary: &mcap::Summary) -> Result<Metadata, Error> {
    let mut out = Metadata::new();
    for index in &summary.metadata_indexes {
        let m = mcap::read::metadata(bytes, index).map_err(|e| Error::recording(path, e))?;
        out.insert(m.name, m.metadata);
    }
    Ok(out)
}

/// The metadata of the closed MCAP file `bytes` (read from `path`),
/// without decoding a message: enough to tell what the file is.
pub fn metadata(path: &Path, bytes: &[u8]) -> Result<Metadata, Error> {
    metadata_of(path, bytes, &closed_summary(path, bytes)?)
}

/// A whole recording, decoded.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Metadata records by name.
    pub metadata: Metadata,
    pub attachments: BTreeMap<String, Vec<u8>>,
    pub channels: BTreeMap<String, ChannelInfo>,
    pub messages: BTreeMap<String, Vec<Stamped>>,
}

impl Recording {
    /// Reads and decodes every message of `path`; errors name the file.
    pub fn read(path: &Path) -> Result<Self, Error> {
        Self::read_selected(path, |_, _| true)
    }

    /// Reads `path`, decoding only the messages `keep(topic, k)` accepts,
    /// `k` counting the topic's messages from 0 (the others are counted in
    /// `channels` but not kept: a decoded message costs far more memory
    /// than its encoded bytes).
    pub fn read_selected(path: &Path, keep: impl Fn(&str, usize) -> bool) -> Result<Self, Error> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        super::integrity::check(&bytes).map_err(|e| Error::recording(path, e))?;
        Self::decode_selected(path, &bytes, keep)
    }

    /// [`Recording::read_selected`] of the bytes read from `path`, which
    /// the caller has checked with [`super::integrity::check`].
    pub fn decode_selected(
        path: &Path,
        bytes: &[u8],
        keep: impl Fn(&str, usize) -> bool,
    ) -> Result<Self, Error> {
        let err = |e: &dyn std::fmt::Display| Error::recording(path, e);
        let summary = closed_summary(path, bytes)?;
        let mut rec = Recording {
            metadata: metadata_of(path, bytes, &summary)?,
            ..Recording::default()
        };
        for index in &summary.attachment_indexes {
            let a = mcap::read::attachment(bytes, index).map_err(|e| err(&e))?;
            rec.attachments.insert(a.name, a.data.into_owned());
        }
        let mut decoders: HashMap<u16, Decoder> = HashMap::new();
        for m in mcap::MessageStream::new(bytes).map_err(|e| err(&e))? {
            let m = m.map_err(|e| err(&e))?;
            let ch = &m.channel;
            let info = rec
                .channels
                .entry(ch.topic.clone())
                .or_insert_with(|| ChannelInfo {
                    topic: ch.topic.clone(),
                    schema: ch.schema.as_ref().map_or(String::new(), |s| s.name.clone()),
                    schema_encoding: ch
                        .schema
                        .as_ref()
                        .map_or(String::new(), |s| s.encoding.clone()),
                    message_encoding: ch.message_encoding.clone(),
                    count: 0,
                });
            info.count += 1;
            if !keep(&ch.topic, info.count - 1) {
                continue;
            }
            let Some(schema) = &ch.schema else { continue };
            if ch.message_encoding != "protobuf" {
                continue;
            }
            let decoder = match decoders.entry(ch.id) {
                std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::hash_map::Entry::Vacant(v) => {
                    v.insert(Decoder::new(&schema.name, &schema.data).map_err(|e| err(&e))?)
                }
            };
            let msg = decoder
                .decode(&m.data)
                .map_err(|e| err(&format!("{} at {} ns: {e}", ch.topic, m.log_time)))?;
            rec.messages
                .entry(ch.topic.clone())
                .or_default()
                .push(Stamped {
                    t_s: m.log_time as f64 * 1e-9,
                    msg,
                });
        }
        Ok(rec)
    }

    /// The messages of a topic, in log-time order.
    pub fn topic(&self, topic: &str) -> &[Stamped] {
        self.messages.get(topic).map_or(&[], |v| v.as_slice())
    }

    /// Actor ids, from their `/actors/<id>/state` topics.
    pub fn actor_ids(&self) -> Vec<String> {
        self.channels
            .keys()
            .filter_map(|t| t.strip_prefix("/actors/")?.strip_suffix("/state"))
            .map(str::to_string)
            .collect()
    }

    /// The road's lane borders from the first `/scene` road entity, as
    /// polylines of [x, y].
    pub fn road_lines(&self) -> Vec<Vec<[f64; 2]>> {
        self.entity_lines(super::scene::ROAD_ENTITY)
    }

    /// A CommonRoad run's goal region outlines (none otherwise).
    pub fn goal_lines(&self) -> Vec<Vec<[f64; 2]>> {
        self.entity_lines(super::scene::GOAL_ENTITY)
    }

    /// The lines of the first `/scene` entity `id`, as polylines of [x, y].
    fn entity_lines(&self, id: &str) -> Vec<Vec<[f64; 2]>> {
        for s in self.topic(super::topics::SCENE) {
            for e in s.msg.msgs("entities") {
                if e.text("id") != id {
                    continue;
                }
                return e
                    .msgs("lines")
                    .map(|l| l.msgs("points").map(|p| [p.num("x"), p.num("y")]).collect())
                    .collect();
            }
        }
        Vec::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::messages::{Instance, PlanStep};
    use foxglove::Encode;

    fn round_trip<T: Encode>(msg: &T) -> Msg {
        let schema = T::get_schema().expect("derived types have a schema");
        let mut buf = Vec::new();
        msg.encode(&mut buf).unwrap();
        Decoder::new(&schema.name, &schema.data)
            .unwrap()
            .decode(&buf)
            .unwrap()
    }

    #[test]
    fn derived_messages_decode_by_field_name() {
        let msg = Instance {
            t_s: 12.5,
            maneuver: "overtake".into(),
            iterations: 7,
            cost: -3.25,
            known: vec!["L1".into(), "O1".into()],
            plan: vec![
                PlanStep {
                    s_m: 1.0,
                    speed_mps: 10.0,
                    ..PlanStep::default()
                },
                PlanStep {
                    s_m: 6.0,
                    d_m: -1.75,
                    ..PlanStep::default()
                },
            ],
            ..Instance::default()
        };
        let m = round_trip(&msg);
        assert_eq!(m.num("t_s"), 12.5);
        assert_eq!(m.num("cost"), -3.25);
        assert_eq!(m.num("iterations"), 7.0);
        assert_eq!(m.text("maneuver"), "overtake");
        assert_eq!(m.texts("known").collect::<Vec<_>>(), ["L1", "O1"]);
        let plan: Vec<_> = m.msgs("plan").collect();
        assert_eq!(plan.len(), 2);
        assert_eq!(plan[0].num("speed_mps"), 10.0);
        assert_eq!(plan[1].num("d_m"), -1.75);
        assert_eq!(m.num("absent"), 0.0);
    }

    #[test]
    fn signed_integers_keep_their_sign() {
        use crate::record::messages::VisibleRegion;
        let msg = Instance {
            visible: [-1, 1, -2, i32::MIN, i32::MAX]
                .into_iter()
                .map(|lane_id| VisibleRegion {
                    lane_id,
                    ..VisibleRegion::default()
                })
                .collect(),
            ..Instance::default()
        };
        let m = round_trip(&msg);
        let ids: Vec<f64> = m.msgs("visible").map(|v| v.num("lane_id")).collect();
        assert_eq!(ids, [-1.0, 1.0, -2.0, i32::MIN as f64, i32::MAX as f64]);
    }

    #[test]
    fn well_known_schemas_decode_too() {
        use foxglove::schemas::{FrameTransform, Vector3};
        let msg = FrameTransform {
            child_frame_id: "ego".into(),
            translation: Some(Vector3 {
                x: 1.5,
                y: -2.0,
                z: 0.25,
            }),
            ..FrameTransform::default()
        };
        let m = round_trip(&msg);
        assert_eq!(m.text("child_frame_id"), "ego");
        assert_eq!(m.xyz("translation"), Some([1.5, -2.0, 0.25]));
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        let schema = Instance::get_schema().unwrap();
        let d = Decoder::new(&schema.name, &schema.data).unwrap();
        assert!(d.decode(&[0x0a, 0xff]).is_err());
        assert!(d.decode(&[0xff; 12]).is_err());
        assert!(Decoder::new("x.Nope", &schema.data).is_err());
    }
}
