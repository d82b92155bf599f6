//! Static transforms (`/tf_static`, `--tf`, a configuration's transforms) and lookups between
//! frames.
//!
//! Every edge stores `parent_from_child` (a [`TransformStamped`] maps child coordinates into
//! the parent). [`FrameGraph::lookup`] composes edges in either direction along the unique
//! path (breadth-first) and returns `target_from_source`. Frame names are compared without a
//! leading `/` (ROS 1 `tf_prefix` style).
//!
//! The transforms a user gives (the text form of [`parse_transform`], range-checked against
//! `reckon_core::limits`) are held together by [`GivenTransforms`]: an edge given twice with
//! different values, a reverse edge that is not the inverse, or an edge that closes a chain
//! with a different transform is refused naming both, since a graph keeps one of them and the
//! other would be dropped silently.
//!
//! Against a recording's (or a graph's) `/tf_static` the user's transforms win:
//! [`GivenWins`] takes out every recorded transform of an edge a `--tf` gives (the same parent
//! and child, or the reverse edge), so the given one is what a filter uses, and tells each
//! edge's first recorded value that differs from the given one (an [`Overridden`]) for the
//! command to say.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use reckon_core::msg::{Header, TransformStamped};
use std::collections::{HashMap, VecDeque};

/// Normalised frame name.
pub fn frame_key(name: &str) -> &str {
    name.trim_start_matches('/')
}

/// A set of static transforms.
#[derive(Debug, Clone, Default)]
pub struct FrameGraph {
    /// frame → [(neighbour, neighbour_from_frame)]
    adj: HashMap<String, Vec<(String, Isometry3<f64>)>>,
}

impl FrameGraph {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds (or replaces) one transform. Errors on non-finite values or a zero quaternion.
    pub fn insert(&mut self, t: &TransformStamped) -> Result<(), String> {
        let parent = frame_key(&t.header.frame_id).to_string();
        let child = frame_key(&t.child_frame_id).to_string();
        if parent.is_empty() || child.is_empty() || parent == child {
            return Err(format!(
                "transform '{}' → '{}': parent and child must be distinct, non-empty frames",
                t.header.frame_id, t.child_frame_id
            ));
        }
        if !t.translation.iter().all(|v| v.is_finite()) {
            return Err(format!(
                "transform {parent} → {child}: non-finite translation"
            ));
        }
        let q = reckon_core::rotation::normalize_quat(&t.rotation)
            .ok_or_else(|| format!("transform {parent} → {child}: invalid quaternion"))?;
        let parent_from_child = Isometry3::from_parts(Translation3::from(t.translation), q);
        self.remove_edge(&parent, &child);
        self.adj
            .entry(parent.clone())
            .or_default()
            .push((child.clone(), parent_from_child.inverse()));
        self.adj
            .entry(child)
            .or_default()
            .push((parent, parent_from_child));
        Ok(())
    }

    fn remove_edge(&mut self, a: &str, b: &str) {
        if let Some(v) = self.adj.get_mut(a) {
            v.retain(|(n, _)| n != b);
        }
        if let Some(v) = self.adj.get_mut(b) {
            v.retain(|(n, _)| n != a);
        }
    }

    /// True if any transform mentions `frame`.
    pub fn knows(&self, frame: &str) -> bool {
        self.adj
            .get(frame_key(frame))
            .is_some_and(|v| !v.is_empty())
    }

    /// `target_from_source`, identity for the same frame, `None` when not connected.
    pub fn lookup(&self, target: &str, source: &str) -> Option<Isometry3<f64>> {
        let (target, source) = (frame_key(target), frame_key(source));
        if target == source {
            return Some(Isometry3::identity());
        }
        // BFS from source; value = frame_from_source
        let mut seen: HashMap<&str, Isometry3<f64>> = HashMap::new();
        seen.insert(source, Isometry3::identity());
        let mut q = VecDeque::from([source]);
        while let Some(f) = q.pop_front() {
            let f_from_source = seen[f];
            for (n, n_from_f) in self.adj.get(f).map(|v| v.as_slice()).unwrap_or(&[]) {
                if seen.contains_key(n.as_str()) {
                    continue;
                }
                let n_from_source = n_from_f * f_from_source;
                if n == target {
                    return Some(n_from_source);
                }
                seen.insert(n.as_str(), n_from_source);
                q.push_back(n.as_str());
            }
        }
        None
    }
}

/// Parses `"PARENT CHILD X Y Z ROLL PITCH YAW"` (metres, radians; `R = Rz·Ry·Rx`), the
/// format of `--tf` and an ESKF file's `frames.transforms`: x, y, z within the shared distance
/// limit, roll, pitch, yaw within one turn (`reckon_core::limits`).
pub fn parse_transform(s: &str) -> Result<TransformStamped, String> {
    let parts: Vec<&str> = s.split_whitespace().collect();
    if parts.len() != 8 {
        return Err(format!(
            "\"{s}\": expected 8 fields \"PARENT CHILD X Y Z ROLL PITCH YAW\", got {}",
            parts.len()
        ));
    }
    let mut v = [0.0; 6];
    for (k, p) in parts[2..].iter().enumerate() {
        let x = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("\"{s}\": '{p}' is not a finite number"))?;
        let (what, r) = match k {
            0..=2 => (["x", "y", "z"][k], reckon_core::limits::distance_m("", x)),
            _ => (
                ["roll", "pitch", "yaw"][k - 3],
                reckon_core::limits::angle_rad("", x),
            ),
        };
        v[k] = r.map_err(|e| {
            format!(
                "\"{s}\": {what} = {}: {}",
                reckon_core::limits::show(x),
                e.rule
            )
        })?;
    }
    Ok(transform_from_xyz_rpy(
        parts[0],
        parts[1],
        [v[0], v[1], v[2]],
        [v[3], v[4], v[5]],
    ))
}

/// A transform in the text form of [`parse_transform`] (angles from its quaternion).
pub fn describe(t: &TransformStamped) -> String {
    let (r, p, y) = reckon_core::rotation::normalize_quat(&t.rotation)
        .map_or((f64::NAN, f64::NAN, f64::NAN), |q| q.euler_angles());
    let v = [t.translation.x, t.translation.y, t.translation.z, r, p, y];
    format!("{} {} {}", t.header.frame_id, t.child_frame_id, numbers(&v))
}

/// How far apart two transforms of the same edge may be and still count as the same one.
pub const SAME_TRANSLATION_M: f64 = 1e-6;
/// See [`SAME_TRANSLATION_M`].
pub const SAME_ROTATION_RAD: f64 = 1e-6;

/// One given edge, with where it came from.
#[derive(Debug, Clone)]
struct Given {
    parent: String,
    child: String,
    parent_from_child: Isometry3<f64>,
    label: String,
}

/// The static transforms a user gave (see the module docs): each edge once, consistent with
/// every chain the others already make.
#[derive(Debug, Clone, Default)]
pub struct GivenTransforms {
    edges: Vec<Given>,
}

impl GivenTransforms {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `t`, given as `label` (e.g. `--tf "base_link imu_link 0 0 1 0 0 0"`, named in
    /// errors). An edge the others already connect is accepted when it agrees with them within
    /// [`SAME_TRANSLATION_M`] and [`SAME_ROTATION_RAD`] (a repeated or inverse edge) and then
    /// adds nothing; otherwise the error names it and the edges it contradicts.
    pub fn add(&mut self, label: impl Into<String>, t: &TransformStamped) -> Result<(), String> {
        let label = label.into();
        let parent = frame_key(&t.header.frame_id).to_string();
        let child = frame_key(&t.child_frame_id).to_string();
        if parent.is_empty() || child.is_empty() || parent == child {
            return Err(format!(
                "{label}: parent and child must be distinct, non-empty frames"
            ));
        }
        if !t.translation.iter().all(|v| v.is_finite()) {
            return Err(format!("{label}: non-finite translation"));
        }
        let q = reckon_core::rotation::normalize_quat(&t.rotation)
            .ok_or_else(|| format!("{label}: invalid quaternion"))?;
        let parent_from_child = Isometry3::from_parts(Translation3::from(t.translation), q);
        if let Some((known, path)) = self.chain(&parent, &child) {
            let d = known.inverse() * parent_from_child;
            let (dt, dr) = (d.translation.vector.norm(), d.rotation.angle());
            if dt <= SAME_TRANSLATION_M && dr <= SAME_ROTATION_RAD {
                return Ok(());
            }
            let what = if path.len() == 1 {
                let e = &self.edges[path[0]];
                let how = if e.parent == parent {
                    "the same edge"
                } else {
                    "the reverse edge"
                };
                format!("{how}, {}", e.label)
            } else {
                format!(
                    "the chain {} of {}",
                    self.chain_frames(&child, &path).join(" → "),
                    path.iter()
                        .map(|&i| self.edges[i].label.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            };
            return Err(format!(
                "{label} contradicts {what}: {parent} → {child} differs by {} m and {} rad                  (a frame graph keeps one transform per pair of frames: give each transform once)",
                round_for_message(dt),
                round_for_message(dr)
            ));
        }
        self.edges.push(Given {
            parent,
            child,
            parent_from_child,
            label,
        });
        Ok(())
    }

    /// `parent_from_child` along the given edges, with the edges of the path (in order from
    /// `child`), when they connect the two frames.
    fn chain(&self, parent: &str, child: &str) -> Option<(Isometry3<f64>, Vec<usize>)> {
        // breadth-first from child; value: (frame_from_child, edge used to reach, previous)
        let mut seen: HashMap<&str, Reached<'_>> = HashMap::new();
        seen.insert(child, (Isometry3::identity(), None));
        let mut q = VecDeque::from([child]);
        while let Some(f) = q.pop_front() {
            let f_from_child = seen[f].0;
            for (i, e) in self.edges.iter().enumerate() {
                let (n, n_from_f) = if e.child == f {
                    (e.parent.as_str(), e.parent_from_child)
                } else if e.parent == f {
                    (e.child.as_str(), e.parent_from_child.inverse())
                } else {
                    continue;
                };
                if seen.contains_key(n) {
                    continue;
                }
                seen.insert(n, (n_from_f * f_from_child, Some((i, f))));
                if n == parent {
                    let mut path = Vec::new();
                    let mut at = n;
                    while let Some((_, Some((i, prev)))) = seen.get(at) {
                        path.push(*i);
                        at = *prev;
                    }
                    path.reverse();
                    return Some((seen[n].0, path));
                }
                q.push_back(n);
            }
        }
        None
    }

    /// The frames a path from `child` passes through.
    fn chain_frames(&self, child: &str, path: &[usize]) -> Vec<String> {
        let mut frames = vec![child.to_string()];
        for &i in path {
            let e = &self.edges[i];
            let at = frames.last().expect("one frame");
            let next = if e.child == *at { &e.parent } else { &e.child };
            frames.push(next.clone());
        }
        frames.reverse();
        frames
    }
}

/// How far a recorded transform may be from the given one of the same edge (metres of
/// translation, radians of rotation) and still count as the same: then nothing is said.
pub const SAME_AS_GIVEN: f64 = 1e-9;

/// One given edge that recorded transforms may not replace.
#[derive(Debug, Clone)]
struct Pinned {
    parent: String,
    child: String,
    parent_from_child: Isometry3<f64>,
    given: TransformStamped,
    told: bool,
}

/// The transforms a user gave, held against those a recording (or a graph) brings: see the
/// module docs.
#[derive(Debug, Clone)]
pub struct GivenWins {
    pinned: Vec<Pinned>,
    source: &'static str,
}

/// A recorded transform taken out for a given one that differs from it (more than
/// [`SAME_AS_GIVEN`]); its `Display` says both, as `x y z roll pitch yaw`.
#[derive(Debug, Clone, PartialEq)]
pub struct Overridden {
    /// Where the recorded transform came from (`the recording's`, `the graph's`).
    pub source: &'static str,
    /// The topic the recorded transform came on.
    pub topic: String,
    /// The given transform (its parent and child name the edge).
    pub given: TransformStamped,
    /// The recorded transform, as recorded (its parent may be the given child).
    pub recorded: TransformStamped,
    /// The recorded transform as `given`'s parent → child: `x y z roll pitch yaw`; `None`
    /// when it is not a transform (a non-finite translation, a zero quaternion).
    pub recorded_as_given: Option<[f64; 6]>,
}

impl GivenWins {
    /// The given transforms `tfs` (held together by [`GivenTransforms`] already); a degenerate
    /// one (which a graph refuses anyway) is left out.
    pub fn new(tfs: &[TransformStamped]) -> Self {
        let pinned = tfs
            .iter()
            .filter_map(|t| {
                Some(Pinned {
                    parent: frame_key(&t.header.frame_id).to_string(),
                    child: frame_key(&t.child_frame_id).to_string(),
                    parent_from_child: isometry_of(t)?,
                    given: t.clone(),
                    told: false,
                })
            })
            .collect();
        Self {
            pinned,
            source: "the recording's",
        }
    }

    /// The same, for transforms that come from `source` (`the graph's`; default: `the
    /// recording's`), as the messages name it.
    pub fn from_source(mut self, source: &'static str) -> Self {
        self.source = source;
        self
    }

    /// True when no transform was given: [`GivenWins::screen`] then changes nothing.
    pub fn is_empty(&self) -> bool {
        self.pinned.is_empty()
    }

    /// Takes out of `tfs` (recorded on `topic`) every transform of a given edge, keeping the
    /// others in order. Returns, for each edge whose recorded value differs from the given one
    /// and was not told before, what was overridden.
    pub fn screen(&mut self, topic: &str, tfs: &mut Vec<TransformStamped>) -> Vec<Overridden> {
        let mut told = Vec::new();
        if self.pinned.is_empty() {
            return told;
        }
        tfs.retain(|t| {
            let (parent, child) = (frame_key(&t.header.frame_id), frame_key(&t.child_frame_id));
            let Some(p) = self.pinned.iter_mut().find(|p| {
                (p.parent == parent && p.child == child) || (p.parent == child && p.child == parent)
            }) else {
                return true;
            };
            let recorded = isometry_of(t).map(|iso| {
                if p.parent == parent {
                    iso
                } else {
                    iso.inverse()
                }
            });
            let same = recorded.is_some_and(|r| {
                let d = p.parent_from_child.inverse() * r;
                let q = d.rotation.quaternion();
                let angle = 2.0 * q.imag().norm().atan2(q.w.abs());
                d.translation.vector.norm() <= SAME_AS_GIVEN && angle <= SAME_AS_GIVEN
            });
            if !same && !p.told {
                p.told = true;
                told.push(Overridden {
                    source: self.source,
                    topic: topic.to_string(),
                    given: p.given.clone(),
                    recorded: t.clone(),
                    recorded_as_given: recorded.map(|r| xyz_rpy(&r)),
                });
            }
            false
        });
        told
    }
}

impl std::fmt::Display for Overridden {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let g = &self.given;
        let (parent, child) = (frame_key(&g.header.frame_id), frame_key(&g.child_frame_id));
        let given = isometry_of(g).map_or([f64::NAN; 6], |i| xyz_rpy(&i));
        let reversed = frame_key(&self.recorded.header.frame_id) != parent;
        let recorded = match (self.recorded_as_given, reversed) {
            (None, _) => "is not a valid transform".to_string(),
            (Some(v), false) => format!("is {}", numbers(&v)),
            (Some(v), true) => {
                let back = isometry_of(&self.recorded).map_or([f64::NAN; 6], |i| xyz_rpy(&i));
                format!(
                    "gives the reverse edge {child} → {parent} as {}, that is {parent} → \
                     {child} {}",
                    numbers(&back),
                    numbers(&v)
                )
            }
        };
        write!(
            f,
            "{parent} → {child}: --tf gives {}, {} {} {recorded} (x y z in m, roll pitch yaw in \
             rad); the --tf value is used",
            numbers(&given),
            self.source,
            self.topic
        )
    }
}

/// `parent_from_child` of `t`, `None` for a non-finite translation or a zero quaternion.
fn isometry_of(t: &TransformStamped) -> Option<Isometry3<f64>> {
    if !t.translation.iter().all(|v| v.is_finite()) {
        return None;
    }
    let q = reckon_core::rotation::normalize_quat(&t.rotation)?;
    Some(Isometry3::from_parts(Translation3::from(t.translation), q))
}

/// `x y z roll pitch yaw` of `iso` (`R = Rz·Ry·Rx`).
fn xyz_rpy(iso: &Isometry3<f64>) -> [f64; 6] {
    let (r, p, y) = iso.rotation.euler_angles();
    let t = iso.translation.vector;
    [t.x, t.y, t.z, r, p, y]
}

/// Numbers as [`describe`] writes them (up to 9 decimals, no trailing zeros), space-separated.
fn numbers(v: &[f64]) -> String {
    v.iter().map(|&x| number(x)).collect::<Vec<_>>().join(" ")
}

fn number(x: f64) -> String {
    let x = if x == 0.0 { 0.0 } else { x };
    let s = format!("{x:.9}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// A frame reached by [`GivenTransforms::chain`]: `frame_from_child`, and the edge and frame
/// it was reached from.
type Reached<'a> = (Isometry3<f64>, Option<(usize, &'a str)>);

/// A difference as a message shows it: 6 significant digits.
fn round_for_message(x: f64) -> String {
    reckon_core::limits::show(format!("{x:.6e}").parse().unwrap_or(x))
}

/// A static transform from `x y z roll pitch yaw` (metres, radians; `R = Rz·Ry·Rx`).
pub fn transform_from_xyz_rpy(
    parent: &str,
    child: &str,
    xyz: [f64; 3],
    rpy: [f64; 3],
) -> TransformStamped {
    let q = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    TransformStamped {
        header: Header {
            stamp_ns: 0,
            frame_id: parent.to_string(),
        },
        child_frame_id: child.to_string(),
        translation: Vector3::new(xyz[0], xyz[1], xyz[2]),
        rotation: *q.quaternion(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::FRAC_PI_2;

    fn given(list: &[&str]) -> Result<GivenTransforms, String> {
        let mut g = GivenTransforms::new();
        for s in list {
            g.add(format!("--tf \"{s}\""), &parse_transform(s)?)?;
        }
        Ok(g)
    }

    #[test]
    fn issue34_a_transform_given_twice_differently_is_refused_naming_both() {
        // the same edge twice, identical: one edge
        let g = given(&[
            "base_link imu_link 0 0 1 0 0 0",
            "base_link imu_link 0 0 1 0 0 0",
        ])
        .expect("identical duplicates pass");
        assert_eq!(g.edges.len(), 1);
        // the same edge, 0.5 m apart in z
        let e = given(&[
            "base_link imu_link 0 0 1 0 0 0",
            "base_link imu_link 0 0 0.5 0 0 0",
        ])
        .expect_err("contradiction");
        assert!(
            e.contains("--tf \"base_link imu_link 0 0 0.5 0 0 0\" contradicts the same edge")
                && e.contains("--tf \"base_link imu_link 0 0 1 0 0 0\"")
                && e.contains("differs by 0.5 m and 0 rad"),
            "{e}"
        );
        // the reverse edge as the exact inverse (child 1 m above the parent: parent 1 m below
        // the child), also with a leading '/': the same edge
        given(&[
            "base_link imu_link 0 0 1 0 0 0",
            "/imu_link base_link 0 0 -1 0 0 0",
        ])
        .expect("the inverse agrees");
        // the reverse edge not inverted (a sign slip): 2 m apart
        let e = given(&[
            "base_link imu_link 0 0 1 0 0 0",
            "imu_link base_link 0 0 1 0 0 0",
        ])
        .expect_err("contradiction");
        assert!(
            e.contains("contradicts the reverse edge") && e.contains("by 2 m"),
            "{e}"
        );
        // a yaw of 0.3 against 0.1 about the same axis: 0.2 rad apart
        let e = given(&["odom gps 0 0 0 0 0 0.1", "odom gps 0 0 0 0 0 0.3"]).expect_err("yaw");
        assert!(e.contains("by 0 m and 0.2 rad"), "{e}");
    }

    #[test]
    fn issue34_an_edge_contradicting_a_chain_names_the_chain() {
        // base → mast 1 m up, mast → gps 0.2 m forward: base → gps is (0.2, 0, 1)
        let chain = ["base_link mast 0 0 1 0 0 0", "mast gps 0.2 0 0 0 0 0"];
        let mut list = chain.to_vec();
        list.push("base_link gps 0.2 0 1 0 0 0");
        given(&list).expect("the closing edge agrees with the chain");
        list.pop();
        list.push("base_link gps 0.2 0 1.3 0 0 0");
        let e = given(&list).expect_err("0.3 m off the chain");
        assert!(
            e.contains("contradicts the chain base_link → mast → gps of")
                && e.contains(chain[0])
                && e.contains(chain[1])
                && e.contains("by 0.3 m"),
            "{e}"
        );
    }

    #[test]
    fn issue34_transform_numbers_are_held_to_the_limit_table() {
        let e = parse_transform("base_link imu_link 1e308 0 0 0 0 0").expect_err("1e308 m");
        assert!(
            e.contains("x = 1e308") && e.contains("within ±10000000"),
            "{e}"
        );
        let e = parse_transform("base_link imu_link 0 0 0 0 0 7").expect_err("7 rad");
        assert!(e.contains("yaw = 7"), "{e}");
        parse_transform("base_link imu_link 1e7 0 0 0 0 6.28").expect("at the limits");
    }

    #[test]
    fn issue34_a_given_transform_wins_over_a_recorded_one_and_is_told_once() {
        let tf = |s: &str| parse_transform(s).unwrap();
        let mut wins = GivenWins::new(&[tf("base_link imu_link 0 0 0.1 0 0 0.05")]);
        // the recorded mount has no yaw; an unrelated edge on either side of it stays
        let mut recorded = vec![
            tf("base_link gps 1 0 0 0 0 0"),
            tf("/base_link imu_link 0 0 0.1 0 0 0"),
            tf("odom base_link 0 0 0 0 0 0"),
        ];
        let told = wins.screen("/tf_static", &mut recorded);
        assert_eq!(
            recorded.iter().map(describe).collect::<Vec<_>>(),
            ["base_link gps 1 0 0 0 0 0", "odom base_link 0 0 0 0 0 0"]
        );
        assert_eq!(told.len(), 1);
        assert_eq!(
            told[0].to_string(),
            "base_link → imu_link: --tf gives 0 0 0.1 0 0 0.05, the recording's /tf_static is \
             0 0 0.1 0 0 0 (x y z in m, roll pitch yaw in rad); the --tf value is used"
        );
        // the same again (a /tf_static published twice): taken out, not told again
        let mut again = vec![tf("base_link imu_link 0 0 0.1 0 0 0")];
        assert!(wins.screen("/tf_static", &mut again).is_empty());
        assert!(again.is_empty());
        // a live graph's transforms are named as the graph's
        let mut live =
            GivenWins::new(&[tf("base_link imu_link 0 0 0.1 0 0 0.05")]).from_source("the graph's");
        let mut recorded = vec![tf("base_link imu_link 0 0 0.1 0 0 0")];
        let told = live.screen("/tf_static", &mut recorded);
        assert!(
            told[0]
                .to_string()
                .contains(", the graph's /tf_static is 0 0 0.1 0 0 0 (")
        );
    }

    #[test]
    fn issue34_the_reverse_edge_is_compared_inverted_and_agreement_is_not_told() {
        let tf = |s: &str| parse_transform(s).unwrap();
        let given = [tf("base_link imu_link 0 0 1 0 0 0")];
        // the exact inverse, and the same edge 1e-10 m off: the same, nothing said
        let mut wins = GivenWins::new(&given);
        let mut recorded = vec![
            tf("imu_link base_link 0 0 -1 0 0 0"),
            tf("base_link imu_link 0 0 1.0000000001 0 0 0"),
        ];
        assert!(wins.screen("/tf_static", &mut recorded).is_empty());
        assert!(recorded.is_empty());
        // 1e-8 m off: told
        let mut wins = GivenWins::new(&given);
        let mut recorded = vec![tf("base_link imu_link 0 0 1.00000001 0 0 0")];
        assert_eq!(wins.screen("/tf_static", &mut recorded).len(), 1);
        // the reverse edge not inverted (child 1 m below the parent, as base_link → imu_link)
        let mut wins = GivenWins::new(&given);
        let mut recorded = vec![tf("imu_link base_link 0 0 1 0 0 0")];
        let told = wins.screen("/tf_static", &mut recorded);
        assert!(recorded.is_empty());
        assert_eq!(
            told[0].to_string(),
            "base_link → imu_link: --tf gives 0 0 1 0 0 0, the recording's /tf_static gives the \
             reverse edge imu_link → base_link as 0 0 1 0 0 0, that is base_link → imu_link \
             0 0 -1 0 0 0 (x y z in m, roll pitch yaw in rad); the --tf value is used"
        );
        assert_eq!(
            told[0].recorded_as_given,
            Some([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
        );
        // a rotation of 0.2 rad about z as the reverse edge: as given, −0.2
        let mut wins = GivenWins::new(&[tf("odom gps 0 0 0 0 0 0.1")]);
        let mut recorded = vec![tf("gps odom 0 0 0 0 0 0.2")];
        let v = wins.screen("/tf_static", &mut recorded)[0]
            .recorded_as_given
            .unwrap();
        assert_relative_eq!(v[5], -0.2, epsilon = 1e-12);
        // nothing given: nothing taken out
        let mut none = GivenWins::new(&[]);
        let mut recorded = vec![tf("base_link imu_link 0 0 1 0 0 0")];
        assert!(none.is_empty() && none.screen("/tf_static", &mut recorded).is_empty());
        assert_eq!(recorded.len(), 1);
    }

    #[test]
    fn a_transform_is_described_in_the_form_it_is_parsed_from() {
        let s = "base_link imu_link 0 -0.3 0.52 1.5 0 -1.25";
        assert_eq!(describe(&parse_transform(s).unwrap()), s);
    }

    #[test]
    fn husky_imu_mount_maps_axes_as_documented() {
        // base_x = −imu_z, base_y = −imu_x, base_z = +imu_y (data README)
        let mut g = FrameGraph::new();
        g.insert(&transform_from_xyz_rpy(
            "base_link",
            "imu_link",
            [0.0, -0.3, 0.52],
            [FRAC_PI_2, 0.0, -FRAC_PI_2],
        ))
        .unwrap();
        let t = g.lookup("base_link", "/imu_link").unwrap();
        let r = t.rotation;
        assert_relative_eq!(r * Vector3::z(), -Vector3::x(), epsilon = 1e-9);
        assert_relative_eq!(r * Vector3::x(), -Vector3::y(), epsilon = 1e-9);
        assert_relative_eq!(r * Vector3::y(), Vector3::z(), epsilon = 1e-9);
        // the mean accelerometer reading at rest (README) becomes ≈ (0.049, 0.007, 9.799)
        let a = r * Vector3::new(-0.007, 9.799, -0.049);
        assert_relative_eq!(a, Vector3::new(0.049, 0.007, 9.799), epsilon = 1e-9);
        // inverse direction and chains
        let back = g.lookup("imu_link", "base_link").unwrap();
        assert_relative_eq!(
            (back * t).to_homogeneous(),
            Isometry3::identity().to_homogeneous(),
            epsilon = 1e-12
        );
        g.insert(&transform_from_xyz_rpy(
            "odom",
            "base_link",
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
        ))
        .unwrap();
        let p = g.lookup("odom", "imu_link").unwrap() * nalgebra::Point3::origin();
        assert_relative_eq!(p.coords, Vector3::new(1.0, -0.3, 0.52), epsilon = 1e-12);
        assert!(g.lookup("map", "imu_link").is_none());
    }
}
