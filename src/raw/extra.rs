//! Deserializing records that keep their unknown keys in an `extra` map, without serde's
//! `#[serde(flatten)]`. Flatten buffers every value of the object into an untyped tree
//! before typing it, which made parsing a frame annotation several times slower; the
//! visitor written by [`deserialize_with_extra!`] types the known keys straight from the
//! input and only the unknown ones become [`serde_json::Value`]s.
//!
//! The generated impl behaves as the derived one with flatten did: a missing required key
//! is `missing_field`, a repeated known key is `duplicate_field`, a missing or null
//! `Option` key is `None`, a missing defaulted key is `Default::default()`.

use serde::de::{Deserialize, Deserializer, Visitor};
use std::borrow::Cow;

/// An object key, borrowed from the input where it can be.
pub struct Key<'de>(pub Cow<'de, str>);

impl<'de> Deserialize<'de> for Key<'de> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct KeyVisitor;
        impl<'de> Visitor<'de> for KeyVisitor {
            type Value = Key<'de>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an object key")
            }
            fn visit_borrowed_str<E: serde::de::Error>(self, v: &'de str) -> Result<Key<'de>, E> {
                Ok(Key(Cow::Borrowed(v)))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Key<'de>, E> {
                Ok(Key(Cow::Owned(v.to_owned())))
            }
            fn visit_string<E: serde::de::Error>(self, v: String) -> Result<Key<'de>, E> {
                Ok(Key(Cow::Owned(v)))
            }
        }
        d.deserialize_str(KeyVisitor)
    }
}

/// `impl Deserialize` for struct `$ty` with the known keys `required` (must be present),
/// `defaulted` (missing means `Default::default()`, which is `None` for an `Option`) and
/// an `extra: serde_json::Map<String, Value>` field that receives every other key.
macro_rules! deserialize_with_extra {
    ($ty:ident, $what:literal, required { $($req:ident),* $(,)? }, defaulted { $($def:ident),* $(,)? } $(, renamed { $($ren:ident = $renkey:literal),* $(,)? })? ) => {
        impl<'de> serde::Deserialize<'de> for $ty {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct V;
                impl<'de> serde::de::Visitor<'de> for V {
                    type Value = $ty;
                    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                        f.write_str($what)
                    }
                    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<$ty, A::Error> {
                        use serde::de::Error as _;
                        $(let mut $req = None;)*
                        $(let mut $def = None;)*
                        $($(let mut $ren = None;)*)?
                        let mut extra = serde_json::Map::new();
                        while let Some($crate::raw::extra::Key(key)) = map.next_key()? {
                            match key.as_ref() {
                                $(stringify!($req) => {
                                    if $req.is_some() {
                                        return Err(A::Error::duplicate_field(stringify!($req)));
                                    }
                                    $req = Some(map.next_value()?);
                                })*
                                $(stringify!($def) => {
                                    if $def.is_some() {
                                        return Err(A::Error::duplicate_field(stringify!($def)));
                                    }
                                    $def = Some(map.next_value()?);
                                })*
                                $($($renkey => {
                                    if $ren.is_some() {
                                        return Err(A::Error::duplicate_field($renkey));
                                    }
                                    $ren = Some(map.next_value()?);
                                })*)?
                                _ => {
                                    extra.insert(key.into_owned(), map.next_value()?);
                                }
                            }
                        }
                        Ok($ty {
                            $($req: $req.ok_or_else(|| A::Error::missing_field(stringify!($req)))?,)*
                            $($def: $def.unwrap_or_default(),)*
                            $($($ren: $ren.ok_or_else(|| A::Error::missing_field($renkey))?,)*)?
                            extra,
                        })
                    }
                }
                d.deserialize_map(V)
            }
        }
    };
}
pub(crate) use deserialize_with_extra;

#[cfg(test)]
mod tests {
    use crate::raw::{metric::MetricStep, Actor, FrameAnno};
    use serde_json::{json, Value};

    fn actor() -> Value {
        json!({"id": 7, "type": "vehicle.audi.tt", "speed_kmh": 3.0,
               "transform": {"location": {"x": 1.0, "y": 2.0, "z": 0.0}, "rotation": {"roll": 0.0, "pitch": 0.0, "yaw": 90.0}},
               "velocity": {"x": 0.5, "y": 0.0, "z": 0.0}, "bounding_box_extent": {"x": 2.0, "y": 1.0, "z": 0.8},
               "color": "1,2,3"})
    }

    fn frame() -> Value {
        let v3 = json!([1.0, 2.0, 3.0]);
        json!({"frame": 3, "timestamp": 0.6, "location": v3, "rotation": v3, "velocity": v3, "acceleration": v3,
               "angular_velocity": v3, "forward_vector": v3, "right_vector": v3, "speed": 4.5, "speed_limit": 50.0,
               "lane_info": {"lane_id": -1, "lane_type": "Driving", "lane_width": 3.5, "is_junction": false},
               "lane_change_count": 0,
               "control": {"throttle": 0.3, "brake": 0.0, "steer": 0.01, "gear": 1, "hand_brake": false, "reverse": false},
               "expert": {"throttle": 0.5, "brake": 0.0, "steer": 0.0, "target_speed": 8.0},
               "target_point": [10.0, 0.5], "target_point_next": [20.0, 1.0], "distance_to_front_vehicle": -1.0,
               "other_vehicles": [actor()], "walkers": [], "traffic_lights": [], "stop_signs": [],
               "weather_id": 4, "static_objects": []})
    }

    #[test]
    fn unknown_keys_go_to_extra_and_known_ones_are_typed() {
        let a: FrameAnno = serde_json::from_value(frame()).unwrap();
        assert_eq!((a.frame, a.speed, a.front_vehicle_info.is_none()), (3, 4.5, true));
        assert_eq!(a.extra.keys().collect::<Vec<_>>(), ["static_objects", "weather_id"]);
        assert_eq!(a.other_vehicles[0].type_id, "vehicle.audi.tt");
        assert_eq!(a.other_vehicles[0].extra["color"], "1,2,3");
        // Serializing puts the unknown keys back beside the known ones.
        let back = serde_json::to_value(&a).unwrap();
        assert_eq!(back["weather_id"], 4);
        assert_eq!(back["other_vehicles"][0]["type"], "vehicle.audi.tt");
        let again: FrameAnno = serde_json::from_value(back).unwrap();
        assert_eq!(again, a);
        // From text, with borrowed keys, the same.
        let text = serde_json::to_string(&frame()).unwrap();
        assert_eq!(serde_json::from_str::<FrameAnno>(&text).unwrap(), a);
    }

    #[test]
    fn missing_duplicate_and_null_keys_behave_as_derived_serde() {
        let mut f = frame();
        f.as_object_mut().unwrap().remove("speed");
        let e = serde_json::from_value::<FrameAnno>(f).unwrap_err().to_string();
        assert!(e.contains("missing field `speed`"), "{e}");
        let mut f = frame();
        f["front_vehicle_info"] = Value::Null;
        assert!(serde_json::from_value::<FrameAnno>(f).unwrap().front_vehicle_info.is_none());
        let text = serde_json::to_string(&frame()).unwrap().replacen("\"speed\":4.5", "\"speed\":4.5,\"speed\":5.0", 1);
        let e = serde_json::from_str::<FrameAnno>(&text).unwrap_err().to_string();
        assert!(e.contains("duplicate field `speed`"), "{e}");
        let mut a = actor();
        a.as_object_mut().unwrap().remove("type");
        let e = serde_json::from_value::<Actor>(a).unwrap_err().to_string();
        assert!(e.contains("missing field `type`"), "{e}");
        assert!(serde_json::from_value::<FrameAnno>(json!([1, 2])).is_err());
        // The path of a bad value is still named.
        let mut f = frame();
        f["other_vehicles"][0]["velocity"]["x"] = "fast".into();
        let text = serde_json::to_string(&f).unwrap();
        let de = &mut serde_json::Deserializer::from_str(&text);
        let e = serde_path_to_error::deserialize::<_, FrameAnno>(de).unwrap_err();
        assert_eq!(e.path().to_string(), "other_vehicles[0].velocity.x");
    }

    #[test]
    fn metric_steps_default_what_they_lack() {
        let v3 = json!([0.0, 0.0, 0.0]);
        let s: MetricStep = serde_json::from_value(json!({"location": v3, "rotation": v3, "velocity": v3, "acceleration": v3,
            "angular_velocity": v3, "speed": 1.0, "forward_vector": v3}))
        .unwrap();
        assert!(s.control.is_none() && s.other_vehicles.is_empty() && s.timestamp.is_none());
        assert_eq!(s.extra.keys().collect::<Vec<_>>(), ["forward_vector"]);
    }
}
