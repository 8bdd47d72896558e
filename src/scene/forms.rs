//! How values may be written in a scene where serde's derived forms are not enough: the
//! ladder (a name or a list).

use std::fmt;

use serde::de::{self, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::schema::Ladder;

const LADDER_EXPECTED: &str = "\"geometric\", \"adaptive\" or a list of temperatures";

impl Serialize for Ladder {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Ladder::Geometric => s.serialize_str("geometric"),
            Ladder::Adaptive => s.serialize_str("adaptive"),
            Ladder::List(l) => l.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Ladder {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Ladder, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Ladder;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(LADDER_EXPECTED)
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Ladder, E> {
                match v {
                    "geometric" => Ok(Ladder::Geometric),
                    "adaptive" => Ok(Ladder::Adaptive),
                    _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
                }
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Ladder, A::Error> {
                let mut l = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(4096));
                while let Some(t) = seq.next_element::<f64>()? {
                    l.push(t);
                }
                Ok(Ladder::List(l))
            }
        }
        d.deserialize_any(V)
    }
}
