//! Test support: takes control of the daemon on the prefix given as the first argument and
//! streams setpoints (a slow wobble around the held pose) once per millisecond until killed.
//! Prints "streaming" once the first setpoint is out.

use armd_client::{check, take_control, Connection};
use armd_ipc_types::Setpoint;
use std::time::Duration;

fn main() {
    let prefix = std::env::args()
        .nth(1)
        .expect("usage: setpoint-stream PREFIX");
    let conn = Connection::connect(&prefix, "setpoint-stream").expect("connect");
    let reply = conn
        .request(take_control(), Duration::from_secs(2))
        .expect("take-control");
    let token = check(&reply).expect("control granted").token;
    let state = conn
        .state_subscriber()
        .expect("state")
        .fresh(Duration::from_secs(2))
        .expect("state");
    let publisher = conn.setpoint_publisher().expect("setpoint publisher");
    let q0 = state.q_des;
    for seq in 1u64.. {
        let a = 0.01 * (seq as f64 * 0.002).sin();
        let q = [q0[0] + a, q0[1] + a, q0[2] - a];
        publisher
            .send(Setpoint {
                token,
                seq,
                q,
                ..Setpoint::default()
            })
            .expect("send");
        if seq == 1 {
            println!("streaming");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
