//! Which pairs of a model's cylinders may collide. Cylinders of different robots always may
//! (unless the params file says otherwise). Within one robot it is as MoveIt's allowed-collision
//! matrix has it: not cylinders of one rigid body (one link, or links joined by fixed joints),
//! not those of adjacent bodies (joined by one moving joint) unless asked, and not the link
//! pairs the robot's SRDF `<disable_collisions>` or the params file name.

use super::srdf::Srdf;
use super::{RobotError, RobotModel};

/// Which cylinders a pair joins: of another robot, or of the same robot (the values of
/// `odt_msgs/PairDistance.kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PairKind {
    /// A cylinder of another robot.
    Robot = 0,
    /// A cylinder of the same robot that may collide with it.
    Own = 1,
}

impl PairKind {
    /// The constant's name in `odt_msgs/PairDistance`: `ROBOT` or `SELF`.
    pub fn name(self) -> &'static str {
        match self {
            PairKind::Robot => "ROBOT",
            PairKind::Own => "SELF",
        }
    }
}

/// What decides which pairs count.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PairRules {
    /// Count the pairs of a robot's adjacent bodies too (MoveIt leaves them out).
    pub adjacent: bool,
    /// Per robot, in [`RobotModel::parts`] order, the SRDF whose disabled pairs of its links do
    /// not count (it names the robot's links as its URDF does, without the robot's prefix).
    pub srdfs: Vec<Option<Srdf>>,
    /// Link pairs that do not count, by the model's link names, from the params file
    /// (`pairs.disabled`).
    pub disabled: Vec<(String, String)>,
}

/// Why a pair of cylinders does not count.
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

/// A pair of cylinders (by index, the lower first), its kind, and why it does not count, if not.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pairing {
    /// The two cylinders, by index in [`RobotModel::cylinders`], the lower first.
    pub cylinders: (usize, usize),
    /// Of two robots, or of one.
    pub kind: PairKind,
    /// `None` when the pair counts.
    pub excluded: Option<Exclusion>,
}

impl RobotModel {
    /// Every pair of the model's cylinders, in index order, and why it does not count where it
    /// does not. A link an SRDF or the list names that the model lacks is an error: the SRDF
    /// would be another robot's.
    pub fn pairings(&self, rules: &PairRules) -> Result<Vec<Pairing>, RobotError> {
        let tree = self.tree();
        let links = tree.links();
        let part_of_link: Vec<Option<usize>> =
            (0..links.len()).map(|l| self.part_of_link(l)).collect();
        // Each link's body: links of one robot joined by fixed joints share one (union-find).
        // The joints that mount a cell's robots join no bodies.
        let mut body: Vec<usize> = (0..links.len()).collect();
        fn root(body: &mut [usize], mut i: usize) -> usize {
            while body[i] != i {
                body[i] = body[body[i]];
                i = body[i];
            }
            i
        }
        let ends = |joint: &super::JointDefinition| match (
            tree.link_index(&joint.parent_link),
            tree.link_index(&joint.child_link),
        ) {
            (Some(p), Some(c))
                if part_of_link[p].is_some() && part_of_link[p] == part_of_link[c] =>
            {
                Some((p, c))
            }
            _ => None,
        };
        for joint in tree.joints() {
            if let (super::JointKind::Fixed, Some((p, c))) = (joint.kind, ends(joint)) {
                let (rp, rc) = (root(&mut body, p), root(&mut body, c));
                body[rc] = rp;
            }
        }
        let bodies: Vec<usize> = (0..links.len()).map(|i| root(&mut body, i)).collect();
        let mut adjacent = std::collections::HashSet::new();
        for joint in tree.joints() {
            if let Some((p, c)) = ends(joint) {
                let (bp, bc) = (bodies[p], bodies[c]);
                if bp != bc {
                    adjacent.insert((bp.min(bc), bp.max(bc)));
                }
            }
        }
        // Disabled link pairs, by link index.
        let mut disabled = std::collections::HashMap::new();
        let link = |name: &str, prefix: &str, place: &dyn Fn() -> String| {
            tree.link_index(&format!("{prefix}{name}"))
                .ok_or_else(|| RobotError::UnknownPairLink {
                    place: place(),
                    link: name.to_string(),
                })
        };
        for (part, srdf) in self.parts().iter().zip(&rules.srdfs) {
            let Some(srdf) = srdf else { continue };
            let prefix = part.prefix();
            for pair in &srdf.disabled {
                let place = || format!("{}: line {}", srdf.path.display(), pair.line);
                let a = link(&pair.link1, &prefix, &place)?;
                let b = link(&pair.link2, &prefix, &place)?;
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
            let (a, b) = (link(first, "", &place)?, link(second, "", &place)?);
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
                let kind = if part_of_link[li] == part_of_link[lj] {
                    PairKind::Own
                } else {
                    PairKind::Robot
                };
                let own = kind == PairKind::Own;
                let excluded = if own && bi == bj {
                    Some(Exclusion::SameBody)
                } else if let Some(reason) = disabled.get(&(li.min(lj), li.max(lj))) {
                    Some(reason.clone())
                } else if own && !rules.adjacent && adjacent.contains(&(bi.min(bj), bi.max(bj))) {
                    Some(Exclusion::Adjacent)
                } else {
                    None
                };
                pairs.push(Pairing {
                    cylinders: (i, j),
                    kind,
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
            .pairings(rules)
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
            srdfs: vec![Some(srdf(
                r#"<group name="arm"><chain base_link="base" tip_link="l3"/></group>
                   <disable_collisions link1="l3" link2="base" reason="Never"/>"#,
            ))],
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
    fn a_cell_counts_every_pair_of_two_robots_and_each_robots_own_pairs_by_its_rules() {
        let at = |x: f64| {
            let mut robot = arm();
            robot.world_from_root = Isometry3::translation(x, 0.0, 0.0);
            robot
        };
        let cell = RobotModel::combine("world", vec![("a".into(), at(0.0)), ("b".into(), at(1.0))])
            .unwrap();
        // Names are prefixed, every robot stands where it was put.
        assert_eq!(cell.cylinders()[5].name, "b/base");
        assert_eq!(cell.cylinders()[5].link, "b/base");
        assert!(cell.tree().joint_index("b/j3").is_some());
        let mut positions = cell.unknown_positions();
        cell.set_positions(&mut positions, [("b/j1", 0.0)]).unwrap();
        let placement = cell.place(&positions);
        let base = placement.world_from_cylinder[5].unwrap();
        assert!((base.translation.vector.x - 1.0).abs() < 1e-12);
        assert!(
            placement.world_from_cylinder[0].is_some(),
            "a's base is fixed"
        );
        assert!(
            placement.world_from_cylinder[1].is_none(),
            "a's j1 is unknown"
        );
        // The self filter takes every robot's cylinders where they stand.
        let filter = crate::robot::SelfFilter::new(&cell, &placement, 0.0);
        for (x, on) in [(0.0, true), (1.0, true), (0.5, false), (1.15, false)] {
            let point = nalgebra::Point3::new(x, 0.0, 0.05);
            assert_eq!(filter.contains(&point), on, "{x}");
        }
        // b's SRDF names b's links; the list names the cell's links, across robots too.
        let rules = PairRules {
            adjacent: false,
            srdfs: vec![
                None,
                Some(srdf(
                    r#"<disable_collisions link1="l3" link2="base" reason="Never"/>"#,
                )),
            ],
            disabled: vec![("a/l3".into(), "b/l3".into())],
        };
        let pairs = cell.pairings(&rules).unwrap();
        assert_eq!(pairs.len(), 45);
        let robot_pairs: Vec<_> = pairs.iter().filter(|p| p.kind == PairKind::Robot).collect();
        assert_eq!(robot_pairs.len(), 25);
        // The mount joins no bodies: the two bases are a pair like any other of two robots.
        let excluded: Vec<_> = robot_pairs
            .iter()
            .filter_map(|p| p.excluded.as_ref().map(|e| (p.cylinders, e.describe())))
            .collect();
        assert_eq!(excluded, [((4, 9), "listed".to_string())]);
        let own = |robot: usize| -> Vec<String> {
            pairs
                .iter()
                .filter(|p| {
                    p.kind == PairKind::Own && cell.part_of_cylinder(p.cylinders.0) == robot
                })
                .map(|p| p.excluded.as_ref().map_or(String::new(), |e| e.describe()))
                .collect()
        };
        let alone = |rules: &PairRules| -> Vec<String> {
            arm()
                .pairings(rules)
                .unwrap()
                .into_iter()
                .map(|p| p.excluded.map_or(String::new(), |e| e.describe()))
                .collect()
        };
        assert_eq!(own(0), alone(&PairRules::default()));
        assert_eq!(
            own(1),
            alone(&PairRules {
                srdfs: vec![rules.srdfs[1].clone()],
                ..PairRules::default()
            })
        );
    }

    #[test]
    fn an_srdf_or_a_list_naming_a_link_the_urdf_lacks_is_an_error() {
        let model = arm();
        let rules = PairRules {
            srdfs: vec![Some(srdf(
                r#"<disable_collisions link1="l1" link2="gripper" reason="Never"/>"#,
            ))],
            ..PairRules::default()
        };
        let error = model.pairings(&rules).unwrap_err().to_string();
        assert_eq!(
            error,
            "arm.srdf: line 1: link 'gripper' is not a link of the robot's URDF"
        );
        let rules = PairRules {
            disabled: vec![("l1".into(), "l9".into())],
            ..PairRules::default()
        };
        let error = model.pairings(&rules).unwrap_err().to_string();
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
