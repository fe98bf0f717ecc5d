//! A CARLA leaderboard / Bench2Drive route file (`<routes><route id=".." town="..">` with
//! `<scenarios><scenario name=".." type=".."/>`): for each route id, its town and the type of
//! its first scenario, which names the scenario a roll-out of that route drove.

use quick_xml::events::Event;
use std::collections::BTreeMap;
use std::path::Path;

/// What a route file says of one route.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RouteEntry {
    pub town: String,
    /// The `type` of the route's first `<scenario>` (CARLA's scenario class, e.g.
    /// `ParkedObstacle`); empty for a route without one.
    pub scenario: String,
}

/// The routes of `path` by id; an error names the file and what is wrong.
pub fn read(path: &Path) -> Result<BTreeMap<String, RouteEntry>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// The routes of a route file's text by id.
pub fn parse(text: &str) -> Result<BTreeMap<String, RouteEntry>, String> {
    let mut reader = quick_xml::Reader::from_str(text);
    let mut routes = BTreeMap::new();
    let mut current: Option<(String, RouteEntry)> = None;
    loop {
        let event = reader.read_event().map_err(|e| format!("not a route file: {e} at byte {}", reader.buffer_position()))?;
        let decoder = reader.decoder();
        match &event {
            Event::Start(e) | Event::Empty(e) => {
                let attr = |name: &[u8]| -> Result<Option<String>, String> {
                    for a in e.attributes() {
                        let a = a.map_err(|err| format!("bad attribute: {err}"))?;
                        if a.key.as_ref() == name {
                            return a
                                .decode_and_unescape_value(decoder)
                                .map(|v| Some(v.into_owned()))
                                .map_err(|err| format!("bad attribute value: {err}"));
                        }
                    }
                    Ok(None)
                };
                match e.name().as_ref() {
                    b"route" => {
                        let id = attr(b"id")?.ok_or("a <route> without an id")?;
                        let entry = RouteEntry { town: attr(b"town")?.unwrap_or_default(), scenario: String::new() };
                        if matches!(event, Event::Empty(_)) {
                            routes.insert(id, entry);
                        } else {
                            current = Some((id, entry));
                        }
                    }
                    b"scenario" => {
                        if let Some((_, entry)) = current.as_mut().filter(|(_, en)| en.scenario.is_empty()) {
                            entry.scenario = attr(b"type")?.unwrap_or_default();
                        }
                    }
                    _ => {}
                }
            }
            Event::End(e) if e.name().as_ref() == b"route" => {
                if let Some((id, entry)) = current.take() {
                    routes.insert(id, entry);
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if routes.is_empty() {
        return Err("no <route> elements".into());
    }
    Ok(routes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn routes_by_id_with_their_first_scenario() {
        let text = r#"<routes><route id="1773" town="Town12"><waypoints><position x="1" y="2" z="3"/></waypoints>
            <scenarios><scenario name="ParkedObstacle_1" type="ParkedObstacle"><distance value="40"/></scenario>
            <scenario name="X" type="Other"/></scenarios></route><route id="7" town="Town13"/></routes>"#;
        let r = parse(text).unwrap();
        assert_eq!(r["1773"], RouteEntry { town: "Town12".into(), scenario: "ParkedObstacle".into() });
        assert_eq!(r["7"], RouteEntry { town: "Town13".into(), scenario: String::new() });
        assert!(parse("<routes></routes>").unwrap_err().contains("no <route>"));
        assert!(parse("<routes><route town=\"a\"></route></routes>").unwrap_err().contains("without an id"));
    }
}
