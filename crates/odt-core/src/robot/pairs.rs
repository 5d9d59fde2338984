//! Which pairs of one robot's cylinders may collide, as MoveIt's allowed-collision matrix has
//! it: not cylinders of one rigid body (one link, or links joined by fixed joints), not those of
//! adjacent bodies (joined by one moving joint) unless asked, and not the link pairs an SRDF's
//! `<disable_collisions>` or the params file name.

use super::srdf::Srdf;
use super::{RobotError, RobotModel};

/// What decides which of a robot's own pairs count.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairRules {
    /// Count the pairs of adjacent bodies too (MoveIt leaves them out).
    pub adjacent: bool,
    /// The SRDF whose disabled pairs do not count.
    pub srdf: Option<Srdf>,
    /// Link pairs that do not count, from the params file (`pairs.disabled`).
    pub disabled: Vec<(String, String)>,
}

/// Why a pair of a robot's cylinders does not count.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Exclusion {
    /// One link, or links joined by fixed joints: they move as one.
    SameBody,
    /// Links of bodies joined by one moving joint.
    Adjacent,
    /// Disabled by the SRDF: its reason and the element's line.
    Srdf {
        /// The SRDF's reason, such as `Never`.
        reason: String,
        /// The line of the `<disable_collisions>` element.
        line: usize,
    },
    /// Disabled by the params file.
    Listed,
}

impl Exclusion {
    /// A short name: `same body`, `adjacent`, `srdf: REASON`, `listed`.
    pub fn describe(&self) -> String {
        match self {
            Exclusion::SameBody => "same body".into(),
            Exclusion::Adjacent => "adjacent".into(),
            Exclusion::Srdf { reason, line } => format!("srdf line {line}: {reason}"),
            Exclusion::Listed => "listed".into(),
        }
    }
}

/// A pair of a robot's cylinders (by index, the lower first) and why it does not count, if not.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OwnPair {
    /// The two cylinders, by index in [`RobotModel::cylinders`], the lower first.
    pub cylinders: (usize, usize),
    /// `None` when the pair counts.
    pub excluded: Option<Exclusion>,
}

impl RobotModel {
    /// Every pair of the robot's cylinders, in index order, and why it does not count where it
    /// does not. A link the SRDF or the list names that the URDF lacks is an error: the SRDF
    /// would be another robot's.
    pub fn own_pairs(&self, rules: &PairRules) -> Result<Vec<OwnPair>, RobotError> {
        let tree = self.tree();
        let links = tree.links();
        // Each link's body: links joined by fixed joints share one (union-find).
        let mut body: Vec<usize> = (0..links.len()).collect();
        fn root(body: &mut [usize], mut i: usize) -> usize {
            while body[i] != i {
                body[i] = body[body[i]];
                i = body[i];
            }
            i
        }
        let ends = |joint: &super::JointDefinition| {
            (
                tree.link_index(&joint.parent_link),
                tree.link_index(&joint.child_link),
            )
        };
        for joint in tree.joints() {
            if let (super::JointKind::Fixed, (Some(p), Some(c))) = (joint.kind, ends(joint)) {
                let (rp, rc) = (root(&mut body, p), root(&mut body, c));
                body[rc] = rp;
            }
        }
        let bodies: Vec<usize> = (0..links.len()).map(|i| root(&mut body, i)).collect();
        let mut adjacent = std::collections::HashSet::new();
        for joint in tree.joints() {
            if let (Some(p), Some(c)) = ends(joint) {
                let (bp, bc) = (bodies[p], bodies[c]);
                if bp != bc {
                    adjacent.insert((bp.min(bc), bp.max(bc)));
                }
            }
        }
        // Disabled link pairs, by link index.
        let mut disabled = std::collections::HashMap::new();
        let link = |name: &str, place: &dyn Fn() -> String| {
            tree.link_index(name)
                .ok_or_else(|| RobotError::UnknownPairLink {
                    place: place(),
                    link: name.to_string(),
                })
        };
        if let Some(srdf) = &rules.srdf {
            for pair in &srdf.disabled {
                let place = || format!("{}: line {}", srdf.path.display(), pair.line);
                let (a, b) = (link(&pair.link1, &place)?, link(&pair.link2, &place)?);
                disabled
                    .entry((a.min(b), a.max(b)))
                    .or_insert(Exclusion::Srdf {
                        reason: pair.reason.clone(),
                        line: pair.line,
                    });
            }
        }
        for (first, second) in &rules.disabled {
            let place = || "parameter 'pairs.disabled'".to_string();
            let (a, b) = (link(first, &place)?, link(second, &place)?);
            disabled
                .entry((a.min(b), a.max(b)))
                .or_insert(Exclusion::Listed);
        }
        let cylinder_link = &self.cylinder_link;
        let mut pairs = Vec::new();
        for i in 0..cylinder_link.len() {
            for j in i + 1..cylinder_link.len() {
                let (li, lj) = (cylinder_link[i], cylinder_link[j]);
                let (bi, bj) = (bodies[li], bodies[lj]);
                let excluded = if bi == bj {
                    Some(Exclusion::SameBody)
                } else if let Some(reason) = disabled.get(&(li.min(lj), li.max(lj))) {
                    Some(reason.clone())
                } else if !rules.adjacent && adjacent.contains(&(bi.min(bj), bi.max(bj))) {
                    Some(Exclusion::Adjacent)
                } else {
                    None
                };
                pairs.push(OwnPair {
                    cylinders: (i, j),
                    excluded,
                });
            }
        }
        Ok(pairs)
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use nalgebra::Isometry3;

    use super::*;
    use crate::robot::{derive_description, PackageMap, UrdfRobot};

    /// base -j1- l1 -j2- l2 =fixed= flange -j3- l3, a cylinder on each link.
    const URDF: &str = r#"<robot name="arm">
  <link name="base"><collision><geometry><cylinder radius="0.1" length="0.2"/></geometry></collision></link>
  <link name="l1"><collision><geometry><cylinder radius="0.05" length="0.3"/></geometry></collision></link>
  <link name="l2"><collision><geometry><cylinder radius="0.05" length="0.3"/></geometry></collision></link>
  <link name="flange"><collision><geometry><cylinder radius="0.04" length="0.02"/></geometry></collision></link>
  <link name="l3"><collision><geometry><cylinder radius="0.03" length="0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="mount" type="fixed"><parent link="l2"/><child link="flange"/><origin xyz="0 0 0.3"/></joint>
  <joint name="j3" type="continuous"><parent link="flange"/><child link="l3"/><axis xyz="0 0 1"/></joint>
</robot>"#;

    fn arm() -> RobotModel {
        let urdf = UrdfRobot::parse(URDF, Path::new("arm.urdf")).unwrap();
        let description = derive_description(&urdf, &PackageMap::default(), 0.0).unwrap();
        RobotModel::new(
            urdf,
            description,
            None,
            "world".into(),
            Isometry3::identity(),
        )
        .unwrap()
    }

    fn srdf(body: &str) -> Srdf {
        Srdf::parse(
            &format!("<robot name=\"arm\">{body}</robot>"),
            Path::new("arm.srdf"),
        )
        .unwrap()
    }

    /// The pairs by link names, with their exclusions as `describe` gives them ("" when counted).
    fn by_links(model: &RobotModel, rules: &PairRules) -> Vec<(String, String, String)> {
        let names: Vec<&str> = model.cylinders().iter().map(|c| c.link.as_str()).collect();
        model
            .own_pairs(rules)
            .unwrap()
            .into_iter()
            .map(|p| {
                let why = p.excluded.map(|e| e.describe()).unwrap_or_default();
                (
                    names[p.cylinders.0].into(),
                    names[p.cylinders.1].into(),
                    why,
                )
            })
            .collect()
    }

    #[test]
    fn pairs_leave_out_one_body_adjacent_bodies_and_what_the_srdf_and_the_list_disable() {
        let model = arm();
        let rules = PairRules {
            adjacent: false,
            srdf: Some(srdf(
                r#"<group name="arm"><chain base_link="base" tip_link="l3"/></group>
                   <disable_collisions link1="l3" link2="base" reason="Never"/>"#,
            )),
            disabled: vec![("l1".into(), "flange".into())],
        };
        let expected = [
            ("base", "l1", "adjacent"),
            ("base", "l2", ""),
            ("base", "flange", ""),
            ("base", "l3", "srdf line 2: Never"),
            ("l1", "l2", "adjacent"),
            ("l1", "flange", "listed"),
            ("l1", "l3", ""),
            ("l2", "flange", "same body"),
            // l3 hangs on the flange, which is fixed to l2: one body, so adjacent to both.
            ("l2", "l3", "adjacent"),
            ("flange", "l3", "adjacent"),
        ];
        let expected: Vec<(String, String, String)> = expected
            .iter()
            .map(|(a, b, w)| (a.to_string(), b.to_string(), w.to_string()))
            .collect();
        assert_eq!(by_links(&model, &rules), expected);
        // With adjacent pairs counted, only one body stays out (and what is disabled).
        let counted: Vec<_> = by_links(
            &model,
            &PairRules {
                adjacent: true,
                ..rules
            },
        )
        .into_iter()
        .filter(|(_, _, why)| why.is_empty() || why == "same body")
        .map(|(a, b, why)| format!("{a}-{b}{}", if why.is_empty() { "" } else { " x" }))
        .collect();
        assert_eq!(
            counted,
            [
                "base-l1",
                "base-l2",
                "base-flange",
                "l1-l2",
                "l1-l3",
                "l2-flange x",
                "l2-l3",
                "flange-l3"
            ]
        );
    }

    #[test]
    fn an_srdf_or_a_list_naming_a_link_the_urdf_lacks_is_an_error() {
        let model = arm();
        let rules = PairRules {
            srdf: Some(srdf(
                r#"<disable_collisions link1="l1" link2="gripper" reason="Never"/>"#,
            )),
            ..PairRules::default()
        };
        let error = model.own_pairs(&rules).unwrap_err().to_string();
        assert_eq!(
            error,
            "arm.srdf: line 1: link 'gripper' is not a link of the robot's URDF"
        );
        let rules = PairRules {
            disabled: vec![("l1".into(), "l9".into())],
            ..PairRules::default()
        };
        let error = model.own_pairs(&rules).unwrap_err().to_string();
        assert_eq!(
            error,
            "parameter 'pairs.disabled': link 'l9' is not a link of the robot's URDF"
        );
    }

    #[test]
    fn srdf_errors_name_the_file_line_and_element() {
        let error = Srdf::parse(
            "<robot name=\"arm\">\n<disable_collisions link1=\"a\" reason=\"Never\"/></robot>",
            Path::new("x.srdf"),
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            error,
            "x.srdf: line 2: <disable_collisions>: needs both 'link1' and 'link2'"
        );
        let error = Srdf::parse(
            "<robot><disable_collisions link1=\"a\" link2=\"b\" resaon=\"x\"/></robot>",
            Path::new("x.srdf"),
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            error,
            "x.srdf: line 1: <disable_collisions>: unknown attribute 'resaon'"
        );
        let error = Srdf::parse("<robot><group></robot>", Path::new("x.srdf"))
            .unwrap_err()
            .to_string();
        assert!(
            error.starts_with("x.srdf: line 1: malformed XML"),
            "{error}"
        );
        let error = Srdf::parse("<links/>", Path::new("x.srdf"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            error,
            "x.srdf: line 1: malformed XML: the file has no <robot> element"
        );
    }
}
