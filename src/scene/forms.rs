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

/// A table of the scene, read only from a TOML table: serde would otherwise also accept
/// a struct written as an array (`mesh = [4, 1]`), by position.
struct Table<T>(T);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Table<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Table<T>, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = Table<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table")
            }
            fn visit_map<A: de::MapAccess<'de>>(self, map: A) -> Result<Table<T>, A::Error> {
                T::deserialize(de::value::MapAccessDeserializer::new(map)).map(Table)
            }
        }
        d.deserialize_map(V(std::marker::PhantomData))
    }
}

/// `deserialize_with` for a table.
pub(super) fn table<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<T, D::Error> {
    Table::<T>::deserialize(d).map(|t| t.0)
}

/// `deserialize_with` for an optional table (called only when the key is present).
pub(super) fn opt_table<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Option<T>, D::Error> {
    table(d).map(Some)
}

/// `deserialize_with` for an optional array of tables (`[[material.types]]`).
pub(super) fn opt_tables<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Option<Vec<T>>, D::Error> {
    let v = Vec::<Table<T>>::deserialize(d)?;
    Ok(Some(v.into_iter().map(|t| t.0).collect()))
}

/// The seed: any u64. TOML integers stop at 2^63 - 1, so a seed from 2^63 on is written
/// (and stored) as a quoted decimal string, `seed = "18446744073709551615"`; below it,
/// as an integer, as always.
pub(super) mod seed {
    use super::*;

    const EXPECTED: &str =
        "an integer seed in 0..=18446744073709551615 (from 2^63 on, as a quoted string)";

    pub fn serialize<S: Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
        if *v <= i64::MAX as u64 {
            s.serialize_u64(*v)
        } else {
            s.serialize_str(&v.to_string())
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = u64;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(EXPECTED)
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<u64, E> {
                Ok(v)
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<u64, E> {
                u64::try_from(v).map_err(|_| E::invalid_value(de::Unexpected::Signed(v), &self))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<u64, E> {
                match v.parse::<u64>() {
                    Ok(n) if v.bytes().all(|b| b.is_ascii_digit()) => Ok(n),
                    _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}
