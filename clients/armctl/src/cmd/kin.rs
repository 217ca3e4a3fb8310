//! `armctl ik` and `armctl fk`.

use super::input_error;
use armd_client::outln;
use armd_core::model::Kinematics;
use armd_core::{Cartesian, Joints};
use serde_json::json;

pub fn ik(p: [f64; 3], as_json: bool) -> anyhow::Result<()> {
    let q = Kinematics::default()
        .ik(&Cartesian::from(p))
        .map_err(|e| input_error(format!("no joint solution: {e}")))?;
    if as_json {
        outln!("{}", json!({ "q": [q[0], q[1], q[2]] }))?;
    } else {
        outln!("{:.6} {:.6} {:.6}", q[0], q[1], q[2])?;
    }
    Ok(())
}

pub fn fk(q: [f64; 3], as_json: bool) -> anyhow::Result<()> {
    let p = Kinematics::default().fk(&Joints::from(q));
    if as_json {
        outln!("{}", json!({ "x": p[0], "y": p[1], "z": p[2] }))?;
    } else {
        outln!("{:.6} {:.6} {:.6}", p[0], p[1], p[2])?;
    }
    Ok(())
}
