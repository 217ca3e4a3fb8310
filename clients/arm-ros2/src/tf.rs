//! /tf from armd's joint angles: the frames of the description (`urdf.rs`), parent to
//! child, so that RViz draws the arm without robot_state_publisher. (With it, start
//! arm-ros2 with `--no-tf`: two publishers of one frame make tf jump between them.)

use crate::msgs::Time;
use crate::msgs::{Header, Quaternion, TfMessage, Transform, TransformStamped, Vector3};
use crate::urdf::{BASE_FRAME, TOOL_FRAME};

const IN_TO_M: f64 = 0.0254;

fn about(axis: [f64; 3], angle: f64) -> Quaternion {
    let (s, c) = (angle / 2.0).sin_cos();
    Quaternion {
        x: axis[0] * s,
        y: axis[1] * s,
        z: axis[2] * s,
        w: c,
    }
}

/// The transforms of the description's chain at joint angles `q`, stamped `stamp_ns`.
pub fn transforms(q: [f64; 3], link_length_in: f64, stamp_ns: i64) -> TfMessage {
    let len = link_length_in * IN_TO_M;
    let (z, y) = ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]);
    // parent, child, translation, rotation: the joints of urdf.rs in order.
    let chain = [
        (BASE_FRAME, "link1", [0.0; 3], about(z, q[0])),
        ("link1", "link2", [0.0; 3], about(y, q[1])),
        ("link2", "elbow", [0.0, 0.0, len], about(y, -q[1])),
        ("elbow", "link3", [0.0; 3], about(y, q[2])),
        ("link3", TOOL_FRAME, [len, 0.0, 0.0], about(y, 0.0)),
    ];
    let stamp = Time::from_nanos(stamp_ns);
    TfMessage {
        transforms: chain
            .iter()
            .map(|&(parent, child, t, rotation)| TransformStamped {
                header: Header {
                    stamp,
                    frame_id: parent.to_string(),
                },
                child_frame_id: child.to_string(),
                transform: Transform {
                    translation: Vector3 {
                        x: t[0],
                        y: t[1],
                        z: t[2],
                    },
                    rotation,
                },
            })
            .collect(),
    }
}
