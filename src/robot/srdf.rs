//! The self-collision part of an SRDF (MoveIt's Semantic Robot Description Format): its
//! `<disable_collisions link1="a" link2="b" reason="..."/>` entries, the link pairs whose
//! self-collision is not checked. The other SRDF elements (groups, end effectors, virtual
//! joints, passive joints, ...) are read past; an element SRDF does not have is an error (a
//! misspelt `<disable_colisions>` would otherwise disable nothing), and so is an SRDF whose
//! `<robot name>` is not the URDF's.
//!
//! With an SRDF, the self pairs checked are MoveIt's: every pair of links except the ones
//! it disables (adjacent links included: an SRDF lists them, as MoveIt's setup assistant
//! writes it). Without one, the robot's collision model samples its own list.

use crate::error::{Error, Result};
use std::path::Path;

/// The elements an SRDF's `<robot>` may hold (srdfdom's): any other is a misspelling, or a
/// file that is not an SRDF (a URDF's `<link>`).
pub const ELEMENTS: [&str; 10] = [
    "group",
    "group_state",
    "end_effector",
    "virtual_joint",
    "passive_joint",
    "joint_property",
    "link_sphere_approximation",
    "disable_default_collisions",
    "disable_collisions",
    "enable_collisions",
];

/// An SRDF's disabled link pairs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Srdf {
    /// The file it came from.
    pub file: std::path::PathBuf,
    /// The `name` of its `<robot>`, which must be the URDF's.
    pub robot: Option<String>,
    /// `(link1, link2, reason)` of every `<disable_collisions>`, in file order.
    pub disabled: Vec<(String, String, String)>,
}

/// Read the SRDF at `path`.
pub fn load(path: &Path) -> Result<Srdf> {
    let text = crate::input::read_to_string(path, crate::input::InputKind::Text)
        .map_err(|e| Error::file(path, format!("cannot read the SRDF: {e}")))?;
    parse(&text, path)
}

/// Parse SRDF text; `path` names it in errors.
pub fn parse(text: &str, path: &Path) -> Result<Srdf> {
    let doc = crate::robot::urdf::robot_document(text, path, " (an SRDF)")?;
    let root = doc.root_element();
    if let Some(n) = root.children().find(|n| {
        n.is_element()
            && n.tag_name().namespace().is_none()
            && !ELEMENTS.contains(&n.tag_name().name())
    }) {
        return Err(Error::input(
            path,
            format!("robot.{}", n.tag_name().name()),
            format!("not an SRDF element (known: {})", ELEMENTS.join(", ")),
        ));
    }
    let mut disabled = Vec::new();
    for (i, n) in root
        .children()
        .filter(|n| n.has_tag_name("disable_collisions"))
        .enumerate()
    {
        let attr = |name: &str| {
            n.attribute(name).map(str::to_string).ok_or_else(|| {
                Error::input(
                    path,
                    format!("disable_collisions[{i}]"),
                    format!("missing attribute {name}"),
                )
            })
        };
        disabled.push((
            attr("link1")?,
            attr("link2")?,
            n.attribute("reason").unwrap_or("").to_string(),
        ));
    }
    Ok(Srdf {
        file: path.to_path_buf(),
        robot: root.attribute("name").map(str::to_string),
        disabled,
    })
}

impl Srdf {
    /// `Err` unless the SRDF is written for the robot `name` (its `<robot name>`, spaces
    /// around either ignored; an SRDF without a name is taken). MoveIt warns of a mismatch
    /// and loads the file; here it is an error: an SRDF of another robot disables the wrong
    /// pairs.
    pub fn check_robot(&self, name: &str) -> Result<()> {
        match &self.robot {
            Some(r) if r.trim() != name.trim() => Err(Error::input(
                &self.file,
                "robot.name",
                format!("the SRDF is for robot {r:?}, the URDF is robot {name:?}"),
            )),
            _ => Ok(()),
        }
    }

    /// The disabled pairs as link indices of `links` (by name), or an error naming the entry
    /// whose link the robot does not have.
    pub fn link_pairs(&self, links: &[&str]) -> Result<Vec<(usize, usize)>> {
        let index = |i: usize, name: &str| {
            links.iter().position(|l| *l == name).ok_or_else(|| {
                Error::input(
                    &self.file,
                    format!("disable_collisions[{i}]"),
                    format!("link {name:?} is not a link of the robot"),
                )
            })
        };
        self.disabled
            .iter()
            .enumerate()
            .map(|(i, (a, b, _))| Ok((index(i, a)?, index(i, b)?)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_disabled_pairs_and_names_what_is_wrong() {
        let p = Path::new("r.srdf");
        let s = parse(
            r#"<robot name="r"><group name="arm"><chain base_link="a" tip_link="c"/></group>
               <disable_collisions link1="a" link2="b" reason="Adjacent"/>
               <disable_collisions link1="a" link2="c" reason="Never"/></robot>"#,
            p,
        )
        .unwrap();
        assert_eq!(s.disabled.len(), 2);
        assert_eq!(
            s.link_pairs(&["a", "b", "c"]).unwrap(),
            vec![(0, 1), (0, 2)]
        );
        let e = s.link_pairs(&["a", "b"]).unwrap_err().to_string();
        assert!(
            e.contains("disable_collisions[1]") && e.contains("\"c\""),
            "{e}"
        );
        let e = parse(r#"<robot><disable_collisions link1="a"/></robot>"#, p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("disable_collisions[0]") && e.contains("link2"),
            "{e}"
        );
        assert!(
            parse("<robot>", p)
                .unwrap_err()
                .to_string()
                .contains("invalid XML")
        );
        assert_eq!(s.robot.as_deref(), Some("r"));
        assert!(s.check_robot("r").is_ok());
        let e = s.check_robot("other").unwrap_err().to_string();
        assert!(e.contains("robot.name") && e.contains("\"other\""), "{e}");
        assert!(s.check_robot(" r ").is_ok());
        // srdfdom's own element names pass, and elements of another namespace
        let ok = r#"<robot name="r" xmlns:x="urn:x"><joint_property joint_name="j" property_name="p" value="1"/>
            <link_sphere_approximation link="a"/><x:note/></robot>"#;
        assert!(parse(ok, p).is_ok());
        // a misspelt element, or a URDF given as the SRDF
        for (text, key) in [
            (
                r#"<robot name="r"><disable_colisions link1="a" link2="b"/></robot>"#,
                "robot.disable_colisions",
            ),
            (r#"<robot name="r"><link name="a"/></robot>"#, "robot.link"),
        ] {
            let e = parse(text, p).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains("not an SRDF element"), "{e}");
        }
        assert!(
            parse("<srdf/>", p)
                .unwrap_err()
                .to_string()
                .contains("expected <robot>")
        );
    }
}
