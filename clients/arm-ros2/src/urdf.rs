//! The arm's URDF, generated from what the daemon runs with: the link length of `[model]`
//! and the limits it publishes (`Limits`: joint range, speed, torque).
//!
//! armd's θ3 is link 3's angle from the horizontal (the motor angle of a CRS-style
//! parallel drive), not relative to link 2 as a URDF joint is. So the elbow has two joints
//! in series: `elbow_level` mimics joint2 with multiplier −1, which turns the frame back to
//! level, and `joint3` turns link 3 from there by θ3. /joint_states then carries armd's
//! angles unchanged and robot_state_publisher (which fills mimic joints) places link 3
//! where the arm has it. The model's mass parameters are lumped (the report's p1..p5), not
//! per-link inertias, so the links carry no `<inertial>`: the description is for display
//! and planning, not for a dynamics simulator.

use armd_ipc_types::Limits;
use std::fmt::Write;

/// The names armd's joints have on ROS 2, base yaw first.
pub use armd_plan::ros::JOINTS;
/// The frames: the base (fixed), and the tool at the end of link 3.
pub const BASE_FRAME: &str = "base_link";
pub const TOOL_FRAME: &str = "tool0";

const IN_TO_M: f64 = 0.0254;
const RADIUS_M: f64 = 0.015;

struct Joint<'a> {
    name: &'a str,
    parent: &'a str,
    child: &'a str,
    xyz: [f64; 3],
    axis: [f64; 3],
    /// lower, upper (rad), velocity (rad/s), effort (N·m).
    limit: [f64; 4],
    mimic: Option<&'a str>,
}

fn joint(out: &mut String, j: &Joint) {
    let [x, y, z] = j.xyz;
    let [ax, ay, az] = j.axis;
    let [lo, hi, v, e] = j.limit;
    let _ = writeln!(
        out,
        "  <joint name=\"{}\" type=\"revolute\">\n    <parent link=\"{}\"/>\n    \
         <child link=\"{}\"/>\n    <origin xyz=\"{x} {y} {z}\" rpy=\"0 0 0\"/>\n    \
         <axis xyz=\"{ax} {ay} {az}\"/>\n    \
         <limit lower=\"{lo}\" upper=\"{hi}\" velocity=\"{v}\" effort=\"{e}\"/>",
        j.name, j.parent, j.child
    );
    if let Some(m) = j.mimic {
        let _ = writeln!(
            out,
            "    <mimic joint=\"{m}\" multiplier=\"-1\" offset=\"0\"/>"
        );
    }
    out.push_str("  </joint>\n");
}

/// A joint about +y at its parent's origin (the arm's plane is x–z before the base turns).
fn pitch<'a>(name: &'a str, parent: &'a str, child: &'a str, limit: [f64; 4]) -> Joint<'a> {
    Joint {
        name,
        parent,
        child,
        xyz: [0.0; 3],
        axis: [0.0, 1.0, 0.0],
        limit,
        mimic: None,
    }
}

/// A link with a cylinder of `length_m` along its local z (`rpy` turns it).
fn link(out: &mut String, name: &str, length_m: f64, center: [f64; 3], rpy: [f64; 3]) {
    let [x, y, z] = center;
    let [r, p, w] = rpy;
    let _ = writeln!(
        out,
        "  <link name=\"{name}\">\n    <visual>\n      \
         <origin xyz=\"{x} {y} {z}\" rpy=\"{r} {p} {w}\"/>\n      \
         <geometry><cylinder radius=\"{RADIUS_M}\" length=\"{length_m}\"/></geometry>\n    \
         </visual>\n  </link>"
    );
}

/// The URDF of the arm whose links are `link_length_in` long, limited by `l`.
pub fn urdf(link_length_in: f64, l: &Limits) -> String {
    let len = link_length_in * IN_TO_M;
    let lim = |i: usize| {
        [
            l.q_min_rad[i],
            l.q_max_rad[i],
            l.qd_max_rad_s[i],
            l.tau_max_nm[i],
        ]
    };
    let mut out = String::from("<?xml version=\"1.0\"?>\n<robot name=\"armd\">\n");
    link(&mut out, BASE_FRAME, 0.05, [0.0, 0.0, -0.025], [0.0; 3]);
    joint(
        &mut out,
        &Joint {
            name: JOINTS[0],
            parent: BASE_FRAME,
            child: "link1",
            xyz: [0.0; 3],
            axis: [0.0, 0.0, 1.0],
            limit: lim(0),
            mimic: None,
        },
    );
    out.push_str("  <link name=\"link1\"/>\n");
    // θ2 from vertical-up toward +x: a turn about +y takes z to (sin θ2, 0, cos θ2).
    joint(&mut out, &pitch(JOINTS[1], "link1", "link2", lim(1)));
    link(&mut out, "link2", len, [0.0, 0.0, len / 2.0], [0.0; 3]);
    let [lo, hi, v, _] = lim(1);
    joint(
        &mut out,
        &Joint {
            name: "elbow_level",
            parent: "link2",
            child: "elbow",
            xyz: [0.0, 0.0, len],
            axis: [0.0, 1.0, 0.0],
            limit: [-hi, -lo, v, 0.0],
            mimic: Some(JOINTS[1]),
        },
    );
    out.push_str("  <link name=\"elbow\"/>\n");
    // θ3 from horizontal, positive down: a turn about +y takes x to (cos θ3, 0, −sin θ3).
    joint(&mut out, &pitch(JOINTS[2], "elbow", "link3", lim(2)));
    let half_pi = std::f64::consts::FRAC_PI_2;
    link(
        &mut out,
        "link3",
        len,
        [len / 2.0, 0.0, 0.0],
        [0.0, half_pi, 0.0],
    );
    let _ = writeln!(
        out,
        "  <joint name=\"tool_joint\" type=\"fixed\">\n    <parent link=\"link3\"/>\n    \
         <child link=\"{TOOL_FRAME}\"/>\n    <origin xyz=\"{len} 0 0\" rpy=\"0 0 0\"/>\n  \
         </joint>\n  <link name=\"{TOOL_FRAME}\"/>"
    );
    out.push_str("</robot>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_description_names_the_joints_and_carries_the_limits() {
        let l = Limits {
            q_min_rad: [-2.0, -1.0, -1.5],
            q_max_rad: [2.0, 1.0, 1.5],
            qd_max_rad_s: [14.0, 15.0, 19.0],
            tau_max_nm: [5.0; 3],
            ..Limits::default()
        };
        let u = urdf(10.0, &l);
        for j in JOINTS {
            assert_eq!(u.matches(&format!("<joint name=\"{j}\"")).count(), 1, "{u}");
        }
        assert!(u.contains("lower=\"-1.5\" upper=\"1.5\" velocity=\"19\" effort=\"5\""));
        assert!(u.contains("<mimic joint=\"joint2\" multiplier=\"-1\""));
        assert!(u.contains("<origin xyz=\"0.254 0 0\""), "{u}");
    }
}
